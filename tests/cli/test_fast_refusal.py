"""A bad budget is refused before torch or MuJoCo load: the answer comes at once."""

import subprocess
import sys

import pytest

#: Runs ``ctbc ARGV`` and prints the heavy modules it had loaded when it returned.
PROBE = """
import sys
from ctbc_hybrid.cli import main
rc = main(sys.argv[1:])
print("LOADED", sorted(m for m in ("torch", "mujoco", "pinocchio", "casadi") if m in sys.modules))
sys.exit(rc)
"""


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["--minutes", "nan"], "--minutes"),
        (["--minutes", "inf"], "--minutes"),
        (["--minutes", "-1"], "--minutes"),
        (["--iterations", "0"], "--iterations"),
        (["--envs", "0"], "--envs"),
    ],
)
def test_train_refuses_a_bad_budget_before_the_heavy_imports(tmp_path, argv, field) -> None:
    command = [sys.executable, "-c", PROBE, "train", "--out", str(tmp_path / "run"), *argv]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "LOADED []" in done.stdout
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0]
    assert not (tmp_path / "run").exists()
