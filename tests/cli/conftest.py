"""Helpers shared by the CLI tests."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest


def assert_one_line_exit_2(
    argv: list[str], needle: str, cwd: Path, real_process: bool = False
) -> None:
    """``ctbc ARGV`` exits 2 with one stderr line containing ``needle`` and no traceback.

    In this process by default (``ctbc_hybrid.cli.main`` in ``cwd``, its stderr and stdout
    captured; an exception other than the CLI's own error path fails the test as it would print
    a traceback), which spares each case the 1.5-8 s of a new interpreter importing torch and
    MuJoCo; ``real_process`` runs ``python -m ctbc_hybrid.cli`` instead (kept for a few cases:
    ``test_a_real_process_prints_one_line_and_exits_2``).
    """
    if real_process:
        out = subprocess.run(
            [sys.executable, "-m", "ctbc_hybrid.cli", *argv],
            capture_output=True,
            text=True,
            cwd=cwd,
        )
        code, stderr = out.returncode, out.stderr
    else:
        from ctbc_hybrid.cli import main

        err, std = io.StringIO(), io.StringIO()
        here = os.getcwd()
        os.chdir(cwd)
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
                try:
                    code = main(argv)
                except SystemExit as exc:  # argparse's usage errors
                    code = exc.code  # type: ignore[assignment]
        finally:
            os.chdir(here)
        stderr = err.getvalue()
    assert code == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert needle in lines[0]


@pytest.fixture
def one_line_exit_2() -> Callable[..., None]:
    """:func:`assert_one_line_exit_2`, for tests (conftest modules are not importable here)."""
    return assert_one_line_exit_2


#: The miniature study every compare test shares (see :func:`mini_study`).
STUDY_HEIGHTS = "0.08,0.12"


def _study_argv(run: Path, out: Path) -> list[str]:
    """``ctbc compare ablations`` in miniature: ``run`` as seed 0's reference, the no-ff arm
    (the miniature's settings, tests/conftest.py's ``MINI_CFG``)."""
    return [
        "compare", "ablations", "--recipe", "tron1", "--seeds", "0", "--arms", "no-ff",
        "--use", f"0={run}", "--budget-scale", "0.01", "--until", "stairs-curriculum",
        "--cfg", "env.num_envs=16", "--cfg", "train.snapshot_interval=400",
        "--cfg", "train.num_learning_epochs=1",
        "--heights", STUDY_HEIGHTS, "--eval-envs", "2",
        "--eval-seeds", "0,1", "--backend", "local", "--out", str(out),
    ]  # fmt: skip


def _file_times(path: Path) -> dict[str, int]:
    """Every file under ``path`` with its modification time [ns]."""
    return {str(p): p.stat().st_mtime_ns for p in sorted(path.rglob("*")) if p.is_file()}


@pytest.fixture(scope="session")
def mini_study(mini_run, tmp_path_factory) -> tuple[Path, dict, dict[str, int]]:
    """A miniature ``ctbc compare ablations`` (the no-ff arm up to stairs-curriculum, from the
    miniature recipe run's flat-drive): its folder, its report and the reference run's files
    before it ran."""
    import json

    from ctbc_hybrid.cli import main

    out = tmp_path_factory.mktemp("study")
    before = _file_times(mini_run.path)
    assert main(_study_argv(mini_run.path, out)) == 0
    return out, json.loads((out / "compare_ablations.json").read_text()), before


@pytest.fixture(scope="session")
def study_argv() -> Callable[[Path, Path], list[str]]:
    """The miniature study's argv for a reference run and an out folder."""
    return _study_argv


@pytest.fixture(scope="session")
def file_times() -> Callable[[Path], dict[str, int]]:
    """Every file under a folder with its modification time [ns]."""
    return _file_times


#: The one ``ctbc bench train`` the bench tests share: 4 envs (the report's arithmetic, not the
#: rate, is under test), 3 iterations (a save interval that does not divide the default
#: snapshot interval), 2 repeats (medians of two), one learning epoch (a ``--cfg`` setting
#: the report must echo).
BENCH_TRAIN_ARGV = [
    "bench", "train", "--envs", "4", "--iterations", "3", "--repeats", "2",
    "--cfg", "train.num_learning_epochs=1",
]  # fmt: skip


@pytest.fixture(scope="session")
def bench_train_report() -> dict:
    """The JSON report of :data:`BENCH_TRAIN_ARGV`, run once per session (it exits 0)."""
    import json

    from ctbc_hybrid.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(list(BENCH_TRAIN_ARGV))
    text = out.getvalue()
    assert code == 0, text
    return json.loads(text[text.index("{") :])


#: Run in a new interpreter: ``ctbc ARGV`` until the first import of a heavy module, which prints
#: HEAVY and ends the process (exit 3), or to its end.
UNTIL_HEAVY = """
import sys
from importlib.abc import MetaPathFinder


class Heavy(MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.partition(".")[0] in ("torch", "mujoco", "casadi", "pinocchio"):
            print("HEAVY", name, flush=True)
            raise SystemExit(3)


sys.meta_path.insert(0, Heavy())
from ctbc_hybrid.cli import main

sys.exit(main(sys.argv[1:]))
"""


@pytest.fixture(scope="session")
def until_heavy() -> Callable[..., subprocess.CompletedProcess[str]]:
    """``ctbc ARGV`` in a new interpreter, stopped (exit 3, ``HEAVY name``) at a heavy import."""

    def run(*argv: str) -> subprocess.CompletedProcess[str]:
        command = [sys.executable, "-c", UNTIL_HEAVY, *argv]
        return subprocess.run(command, capture_output=True, text=True, timeout=120)

    return run
