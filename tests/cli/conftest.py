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
