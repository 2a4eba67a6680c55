"""Fixtures shared by every test folder: one miniature recipe run, made once per session, the
figures a block saves, and the checks of protocol rows."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from matplotlib.figure import Figure

# Torch's OpenMP threads sleep while they wait instead of spinning (libgomp reads this when
# torch loads, after this module; the miniature's own process inherits it). The suite shares
# two cores with other work: a spinning thread takes the core its partner needs, and a PPO
# update of the miniature's 2 update threads (train.update_threads) took 54-121 s instead of
# 4-5 s, 27-31 s of CPU instead of 2. Nothing a test checks depends on it (the wait policy
# changes no result), and no setting or record of a run changes; an OMP_WAIT_POLICY already
# set is kept.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

#: The miniature every recipe test shares: the whole tron1 recipe at 1 % of its iterations on
#: 16 envs (a few seconds a stage), a kept snapshot every 4 of its iterations (the recipe's 100
#: x 0.01 would keep one every iteration): each "best" stage scores 3 candidates (iterations
#: 4, 8 and its last) instead of 6, each a protocol run per validation seed, which was half the
#: miniature's CPU time; and one PPO epoch an iteration, not 5 (no test of the miniature reads
#: what it learned; an iteration took 0.17-0.24 CPU s instead of 0.30-0.33).
MINI_SCALE = "0.01"
MINI_CFG = (
    "--cfg", "env.num_envs=16",
    "--cfg", "train.snapshot_interval=400",
    "--cfg", "train.num_learning_epochs=1",
)  # fmt: skip


@dataclass(frozen=True)
class MiniRun:
    """A miniature ``ctbc train --recipe tron1`` run, killed with SIGKILL mid-stage, resumed.

    Attributes:
        path: The run folder.
        killed_stage: The stage the process was in when it was killed.
        killed_at: The iteration of that stage's last checkpoint at the kill.
    """

    path: Path
    killed_stage: str
    killed_at: int


#: The miniature's kill comes once its stairs-curriculum checkpoint has this iteration.
KILL_AT = 3
#: How long the miniature may go without writing anything before it counts as stuck [s]: a
#: wait for progress, not for the whole run, so a loaded machine (other training, other test
#: runs) only makes it slower.
STALL_S = 600.0


def _newest_write(run: Path) -> float:
    """The latest modification time of any file in ``run`` (0 when there is none)."""
    return max((f.stat().st_mtime for f in run.rglob("*") if f.is_file()), default=0.0)


def _kill_the_miniature(run: Path, argv: list[str], log: Path) -> int:
    """Run the miniature in a process, SIGKILL it once stairs-curriculum has checkpointed
    :data:`KILL_AT`; returns that checkpoint's iteration.

    The wait ends when the process stops writing for :data:`STALL_S`, not at a fixed time.
    """
    from learning.train import CHECKPOINT, load_checkpoint

    checkpoint = run / "stages" / "stairs-curriculum" / "run" / CHECKPOINT
    with log.open("w") as out:
        process = subprocess.Popen(
            [sys.executable, "-m", "ctbc_hybrid.cli", *argv, "--budget-scale", MINI_SCALE],
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    seen, last_progress, last_write = 0.0, time.monotonic(), 0.0
    try:
        while process.poll() is None:
            time.sleep(0.05)
            stamp = checkpoint.stat().st_mtime if checkpoint.is_file() else 0.0
            if stamp != seen:  # a new checkpoint: read it once
                seen = stamp
                if int(load_checkpoint(checkpoint)["iter"]) >= KILL_AT:
                    break
            now = time.monotonic()
            if now - last_progress > 5.0:
                written = _newest_write(run)
                if written == last_write and now - last_progress > STALL_S:
                    break
                if written != last_write:
                    last_write, last_progress = written, now
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    tail = log.read_text()[-2000:]
    assert checkpoint.is_file(), f"the miniature never reached stairs-curriculum:\n{tail}"
    killed_at = int(load_checkpoint(checkpoint)["iter"])
    assert killed_at >= KILL_AT, f"the miniature stalled at iteration {killed_at}:\n{tail}"
    return killed_at


@pytest.fixture(scope="session")
def mini_run(tmp_path_factory) -> MiniRun:
    """The shared miniature recipe run (about 40 s idle): kill -9 in stairs-curriculum, --resume."""
    from ctbc_hybrid.cli import main

    run = tmp_path_factory.mktemp("recipe") / "tron1-mini"
    argv = ["train", "--recipe", "tron1", "--out", str(run), "--no-progress", *MINI_CFG]
    killed_at = _kill_the_miniature(run, argv, run.parent / "killed.log")
    assert main([*argv, "--resume"]) == 0
    return MiniRun(run, "stairs-curriculum", killed_at)


@pytest.fixture(scope="session")
def mini_policy(mini_run) -> Path:
    """The miniature run's policy (its last stage's kept snapshot), a run directory of its own."""
    from learning.recipe import load_recipe

    return mini_run.path / "stages" / load_recipe("tron1").stages[-1].name / "kept"


@contextlib.contextmanager
def recorded_figures() -> Iterator[dict[str, Figure]]:
    """Every matplotlib figure saved inside the block, by the file name it was saved as.

    A name written through a temporary file (``.NAME.tmp.png``) is recorded as ``NAME.png``, so a
    test finds the figure behind the PNG a command wrote and asserts what it shows (axes,
    lines, points, labels) instead of the file's size.
    """
    saved: dict[str, Figure] = {}
    original = Figure.savefig

    def savefig(self: Figure, fname, *args, **kwargs):
        name = re.sub(r"^\.(.+)\.tmp(\.\w+)$", r"\1\2", Path(fname).name)
        saved[name] = self
        return original(self, fname, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Figure, "savefig", savefig)
        yield saved


@pytest.fixture(scope="session")
def record_figures() -> Callable[[], contextlib.AbstractContextManager[dict[str, Figure]]]:
    """:func:`recorded_figures`, for tests and module-scoped fixtures."""
    return recorded_figures


def assert_success_rows(rows: list[dict], envs: int) -> None:
    """Protocol rows that hold together: ``envs`` each, a whole count, its rate and interval.

    ``rate`` is ``successes / envs`` exactly and ``ci95`` (where a row has one) the Wilson
    interval of that count, rounded to 3 places, as ``learning.evaluation`` reports them.
    """
    from learning.evaluation import wilson_interval

    assert rows
    for row in rows:
        k = row["successes"]
        assert isinstance(k, int) and 0 <= k <= envs and row["envs"] == envs, row
        assert row["rate"] == k / envs, row
        if "ci95" in row:
            assert row["ci95"] == pytest.approx(list(wilson_interval(k, envs)), abs=5e-4), row


@pytest.fixture(scope="session")
def success_rows() -> Callable[[list[dict], int], None]:
    """:func:`assert_success_rows`, for tests (conftest modules are not importable here)."""
    return assert_success_rows


@pytest.fixture(scope="session", autouse=True)
def _plans_made_once() -> Iterator[None]:
    """Each named instruction pair (``"optimized"``, ``"cosine"``) planned once per session.

    ``learning.env.build_instructions`` builds two lift NLPs and solves them cold on every call
    (5-30 s, a few dozen envs in the suite); its result depends only on the robot, the lift's
    duration, the commands' mean speed, the design step and the cosine's lift, so equal calls
    get a copy of the first call's instructions (the same arrays a new cold solve gives).
    Instruction objects
    and files given by the caller are planned as before.
    """
    import copy
    import json

    import numpy as np

    from learning import env as env_module

    build = env_module.build_instructions
    made: dict[tuple, dict] = {}

    def build_once(
        spec,
        config,
        instruction="optimized",
        design_step_height=env_module.DESIGN_STEP,
        cosine_lift=env_module.PAPER_LIFT_HEIGHT,
    ):
        if not isinstance(instruction, str):
            return build(spec, config, instruction, design_step_height, cosine_lift)
        key = (
            json.dumps(spec.to_dict(), sort_keys=True, default=str),
            env_module.lift_duration(config),
            float(np.mean(config.commands.vx)),
            instruction,
            float(design_step_height),
            float(cosine_lift),
        )
        if key not in made:
            made[key] = build(spec, config, instruction, design_step_height, cosine_lift)
        return copy.deepcopy(made[key])

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(env_module, "build_instructions", build_once)
        yield
