"""A bad budget is refused before torch or MuJoCo load: the answer comes at once."""

import pytest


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
def test_train_refuses_a_bad_budget_before_the_heavy_imports(
    tmp_path, until_heavy, argv, field
) -> None:
    done = until_heavy("train", "--out", str(tmp_path / "run"), *argv)
    assert done.returncode == 2 and done.stdout == ""  # a heavy import would exit 3
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0]
    assert not (tmp_path / "run").exists()


#: Run in a new interpreter: ``ctbc ARGV`` for each JSON argv list of ``sys.argv[1]``, in one
#: process; prints one JSON line per argv: its exit status and the heavy modules it tried to
#: import (each attempt is refused and ends that argv, so every later argv is checked afresh).
EVERY_HELP = """
import contextlib, io, json, sys
from importlib.abc import MetaPathFinder

HEAVY = ("torch", "mujoco", "casadi", "pinocchio")


class HeavyImport(BaseException):
    pass


class Heavy(MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.partition(".")[0] in HEAVY:
            raise HeavyImport(name)


sys.meta_path.insert(0, Heavy())
from ctbc_hybrid.cli import main

for argv in json.loads(sys.argv[1]):
    heavy, out = None, io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            code = main(argv)
    except SystemExit as exc:
        code = exc.code
    except HeavyImport as exc:
        code, heavy = None, str(exc)
    print(json.dumps({"argv": argv, "code": code, "heavy": heavy}), flush=True)
"""

#: Every ``--help`` of the commands whose parsers take defaults from the lift planners, the jig
#: and the URDF import (CasADi, Pinocchio, MuJoCo), and argument refusals of each.
LIGHT_HELP = [
    ["model", "--help"],
    ["model", "export", "--help"],
    ["model", "check", "--help"],
    ["model", "import", "--help"],
    ["model", "fields", "--help"],
    ["profile", "--help"],
    ["jig", "--help"],
    ["bench", "--help"],
    ["bench", "profile", "--help"],
    ["bench", "env", "--help"],
    ["bench", "train", "--help"],
]
LIGHT_REFUSALS = [
    ["model", "export", "--robot", "tron1"],  # --out missing
    ["model", "import", "--urdf", "x.urdf", "--name", "x", "--out", "d", "--tyre", "foam"],
    ["profile", "--out", "lift.json", "--knots", "many"],
    ["profile", "--out", "lift.json"],  # no --step-height: the handler's refusal
    ["jig", "--leg", "X"],
    ["bench", "profile", "--knots", "many"],
]


def test_help_and_bad_arguments_load_no_heavy_module() -> None:
    import json
    import subprocess
    import sys

    argvs = LIGHT_HELP + LIGHT_REFUSALS
    done = subprocess.run(
        [sys.executable, "-c", EVERY_HELP, json.dumps(argvs)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = [json.loads(line) for line in done.stdout.splitlines()]
    assert [row["argv"] for row in rows] == argvs
    loaded = [(row["argv"], row["heavy"]) for row in rows if row["heavy"] is not None]
    assert loaded == [], loaded
    codes = [row["code"] for row in rows]
    assert codes == [0] * len(LIGHT_HELP) + [2] * len(LIGHT_REFUSALS)
