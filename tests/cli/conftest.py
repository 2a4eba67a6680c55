"""Helpers shared by the CLI tests."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest


def assert_one_line_exit_2(argv: list[str], needle: str, cwd: Path) -> None:
    """``ctbc ARGV`` (a real process) exits 2 with one stderr line containing ``needle``."""
    out = subprocess.run(
        [sys.executable, "-m", "ctbc_hybrid.cli", *argv], capture_output=True, text=True, cwd=cwd
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    assert needle in lines[0]


@pytest.fixture
def one_line_exit_2() -> Callable[[list[str], str, Path], None]:
    """:func:`assert_one_line_exit_2`, for tests (conftest modules are not importable here)."""
    return assert_one_line_exit_2
