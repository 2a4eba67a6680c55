"""Fixtures shared by every test folder: one miniature recipe run, made once per session."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

#: The miniature every recipe test shares: the whole tron1 recipe at 1 % of its iterations on
#: 16 envs (a few seconds a stage).
MINI_SCALE = "0.01"
MINI_CFG = ("--cfg", "env.num_envs=16")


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


@pytest.fixture(scope="session")
def mini_run(tmp_path_factory) -> MiniRun:
    """The shared miniature recipe run (about 40 s): kill -9 in stairs-curriculum, --resume."""
    from ctbc_hybrid.cli import main
    from learning.train import CHECKPOINT, load_checkpoint

    run = tmp_path_factory.mktemp("recipe") / "tron1-mini"
    argv = ["train", "--recipe", "tron1", "--out", str(run), "--no-progress", *MINI_CFG]
    process = subprocess.Popen(
        [sys.executable, "-m", "ctbc_hybrid.cli", *argv, "--budget-scale", MINI_SCALE],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    checkpoint = run / "stages" / "stairs-curriculum" / "run" / CHECKPOINT
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline and process.poll() is None:
            if checkpoint.is_file() and load_checkpoint(checkpoint)["iter"] >= 3:
                break
            time.sleep(0.05)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert checkpoint.is_file(), "the miniature never reached stairs-curriculum"
    killed_at = int(load_checkpoint(checkpoint)["iter"])
    assert main([*argv, "--resume"]) == 0
    return MiniRun(run, "stairs-curriculum", killed_at)


@pytest.fixture(scope="session")
def mini_policy(mini_run) -> Path:
    """The miniature run's policy (its last stage's kept snapshot), a run directory of its own."""
    return mini_run.path / "stages" / "stairs-refine" / "kept"
