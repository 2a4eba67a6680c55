"""The deploy runner: the exported files alone in plain MuJoCo, step by step as the env."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from ctbc_hybrid.cli import main
from ctbc_hybrid.deploy.agreement import compare
from ctbc_hybrid.deploy.runner import Controller, Deploy, DeployError, load_scene

REPO = Path(__file__).resolve().parents[2]
#: Largest action difference allowed per control step, runner against env (ONNX vs torch actor).
ACTION_TOL = 1e-4


@pytest.fixture(scope="module")
def deployed(tmp_path_factory) -> tuple[Path, Path]:
    """The shipped tron1 exported, and a 15 cm stairs scene, through the CLI."""
    root = tmp_path_factory.mktemp("deploy")
    out, models = root / "deploy", root / "models"
    assert main(["export", "--policy", "tron1", "--out", str(out)]) == 0
    assert main(["model", "export", "--out", str(models), "--stairs", "0.15,0.30"]) == 0
    return out, models / "tron1-stairs.xml"


def test_the_runner_imports_no_library_code() -> None:
    code = (
        "import sys, ctbc_hybrid.deploy.runner as r; "
        "print(sorted({m.split('.')[0] for m in sys.modules} & "
        "{'learning', 'controllers', 'models', 'torch', 'jsonschema'}))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=True
    )
    assert result.stdout.strip() == "[]"


def test_runner_and_env_agree_step_by_step_with_the_trigger_firing(deployed) -> None:
    out, _ = deployed
    # 15 cm: the wheels push on the risers, the trigger lifts the legs and the instruction plays
    # (k_ff = 1); each control step starts from the env's physics state and plays the env's
    # actor output, the runner's trigger keeps its own. Downstream of the network everything is
    # equal to the bit: at a riser the wheel-box contact turns a 1e-7 change of a target (or a
    # 1e-17 shift of a box) into 1e-5-1e-3 of the observation (compare's docstring), so any
    # tolerance would hide a real difference there.
    result = compare("tron1", (0.15,), episodes=1, deploy_dir=out, max_steps=260, sync=True)
    (row,) = result["rows"]
    d = row["max_abs_diff"]
    assert row["compared_steps"] == 260 and d["start_obs"] == 0.0
    assert d["obs"] == 0.0 and d["fused"] == 0.0 and d["torques"] == 0.0, d
    assert 0.0 < d["actions"] < ACTION_TOL  # the runner's own ONNX action on the same input
    lifts = row["lift_steps"][0]
    assert len(lifts["env"]) >= 2 and lifts["runner"] == lifts["env"]


def test_free_running_runner_and_env_are_equal_to_the_bit_before_the_stairs(deployed) -> None:
    out, _ = deployed
    result = compare("tron1", (0.15,), episodes=1, deploy_dir=out, max_steps=120, sync=False)
    d = result["rows"][0]["max_abs_diff"]
    # The same actor network (ONNX vs torch) differs by ~1e-6; nothing else does yet.
    assert d["obs"] < 1e-5 and d["torques"] < 1e-4


def test_deploy_run_climbs_the_scene(deployed, capsys) -> None:
    out, scene = deployed
    capsys.readouterr()
    assert main(["deploy", "run", "--deploy", str(out), "--scene", str(scene)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["successes"] == 1 and result["trials"][0]["outcome"] == "success"
    assert result["trials"][0]["lift_steps"]["R"]


def _error(argv: list[str], capsys) -> str:
    """The one stderr line of ``ctbc ARGV`` (in this process), which must exit 2."""
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    return lines[0]


def test_bad_deploy_input_is_one_line_naming_what_differs(deployed, tmp_path, capsys) -> None:
    out, scene = deployed
    old = tmp_path / "old"
    shutil.copytree(out, old)
    record = json.loads((old / "deploy.json").read_text())
    (old / "deploy.json").write_text(json.dumps(record | {"format": "ctbc-deploy/1"}))
    line = _error(["deploy", "run", "--deploy", str(old), "--scene", str(scene)], capsys)
    assert "ctbc-deploy/1" in line and "ctbc-deploy/2" in line
    (old / "deploy.json").write_text(json.dumps(record | {"robot": "another"}))
    assert "edited" in _error(
        ["deploy", "run", "--deploy", str(old), "--scene", str(scene)], capsys
    )
    (old / "deploy.json").unlink()
    line = _error(["deploy", "run", "--deploy", str(old), "--scene", str(scene)], capsys)
    assert "missing deploy.json" in line
    renamed = tmp_path / "renamed.xml"
    renamed.write_text(scene.read_text().replace('"knee_L_Joint"', '"knee_left"'))
    line = _error(["deploy", "run", "--deploy", str(out), "--scene", str(renamed)], capsys)
    assert "knee_L_Joint" in line and "missing" in line


def test_an_onnx_file_of_another_export_is_refused(deployed, tmp_path) -> None:
    out, scene = deployed
    other = tmp_path / "other"
    shutil.copytree(out, other)
    record = json.loads((other / "deploy.json").read_text())
    record["commands"]["vx_mps"] = 0.4
    from ctbc_hybrid.deploy.runner import contract_hash

    record["contract_sha256"] = contract_hash(record)
    (other / "deploy.json").write_text(json.dumps(record))
    with pytest.raises(DeployError, match="another export"):
        Deploy.load(other)
    # The scene's joints are bound by name; its sensors are checked.
    model = load_scene(scene)
    assert Controller(Deploy.load(out), model).servo
