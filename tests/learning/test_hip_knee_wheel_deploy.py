"""A hip-knee-wheel robot trained, evaluated, exported and run: only its 6 real joints.

Tron1 without its abduction joints (``RobotSpec.without_abad``), started from the shipped
``tron1-flat`` (``learning.layout_transfer``) and trained for one iteration: the checkpoint's
actor reads 25 inputs and drives 6 joints, the deploy contract and the ONNX files list those 6
(no phantom abad a motor driver would have to ignore), and the deploy runner follows the
contract: step-synced against the env, the same observations and actions, with an actor that
drives to the stairs and lifts its legs there.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from ctbc_hybrid.cli import main
from learning.env_config import EnvConfig
from learning.evaluation import load_policy
from learning.export import ACTOR_ONNX, DEPLOY_JSON, ESTIMATOR_ONNX
from models.presets import tron1

SPEC = tron1().without_abad()
#: The robot's real joints, no abad: hip, knee, wheel of the left leg, then the right.
JOINTS = [f"{kind}_{side}_Joint" for side in "LR" for kind in ("hip", "knee", "wheel")]


@pytest.fixture(scope="module")
def exported(hkw_run, tmp_path_factory) -> tuple[Path, Path]:
    """The shared hip-knee-wheel run (tests/learning/conftest.py: started from tron1-flat,
    trained for 1 iteration, estimator on) and its export."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("hkw-deploy") / "deploy"
    assert main(["export", "--policy", str(hkw_run), "--out", str(out)]) == 0
    torch.set_num_threads(threads)
    return hkw_run, out


def test_the_policy_reads_25_inputs_and_drives_6_joints(exported) -> None:
    run, _ = exported
    policy = load_policy(run)
    assert policy.spec == SPEC and policy.spec.layout.num_joints == 6
    history = policy.new_history(2)
    obs = {"policy": np.zeros((2, 25), np.float32), "critic": np.zeros((2, 111), np.float32)}
    groups = history.start(obs, np.zeros((2, 3)))
    assert policy.act(groups).shape == (2, 6)


def test_the_deploy_contract_lists_only_the_robots_joints(exported) -> None:
    _, out = exported
    deploy = json.loads((out / DEPLOY_JSON).read_text())
    assert [j["name"] for j in deploy["joints"]] == JOINTS
    assert deploy["actions"]["order"] == JOINTS and deploy["actions"]["size"] == 6
    assert [j["control"] for j in deploy["joints"]] == ["position", "position", "velocity"] * 2
    assert not any("abad" in json.dumps(j) for j in deploy["joints"])
    obs = deploy["observation"]
    assert obs["size"] == 25 and [t["size"] for t in obs["terms"]] == [3, 3, 4, 6, 6, 3]
    assert deploy["history"]["frame_size"] == 25
    assert deploy["onnx"]["actor"]["inputs"][0]["shape"] == ["batch", 25]
    assert deploy["onnx"]["actor"]["outputs"][0]["shape"] == ["batch", 6]
    meta = {p.key: p.value for p in onnx.load(str(out / ACTOR_ONNX)).metadata_props}
    assert meta["joint_names"].split(",") == JOINTS and meta["observation_sizes"] == "3,3,4,6,6,3"
    estimator = ort.InferenceSession(str(out / ESTIMATOR_ONNX))
    actor = ort.InferenceSession(str(out / ACTOR_ONNX))
    history = np.zeros((3, deploy["history"]["length"] * 25), np.float32)
    (estimate,) = estimator.run(None, {"history": history})
    (actions,) = actor.run(None, {"obs": history[:, -25:], "velocity_estimate": estimate})
    assert actions.shape == (3, 6)


def test_the_deploy_runner_follows_the_env_on_six_joints(exported, tmp_path, capsys) -> None:
    run, _ = exported
    result = tmp_path / "compare.json"
    argv = ["deploy", "compare", "--policy", str(run), "--heights", "0.08", "--episodes", "1"]
    assert main([*argv, "--json", str(result)]) == 0
    capsys.readouterr()
    (row,) = json.loads(result.read_text())["rows"]
    assert row["compared_steps"] > 100 and row["same_outcome"] == 1
    # The transferred actor reaches the first riser: both trigger lifts at the same steps.
    (lifts,) = row["lift_steps"]
    assert len(lifts["env"]) >= 1 and lifts["runner"] == lifts["env"]
    # Synced, the runner plays the env's actor output: downstream of the network everything is
    # equal to the bit (ctbc_hybrid.deploy.agreement.compare; with the runner's own ONNX action
    # this run's observations differed by 1e-3 after its wheel met the riser).
    diff = row["max_abs_diff"]
    assert diff["obs"] == 0.0 and diff["fused"] == 0.0 and diff["torques"] == 0.0, diff
    assert diff["actions"] < 1e-4


def test_the_deploy_scene_ends_a_trial_on_the_robots_own_bodies() -> None:
    import xml.etree.ElementTree as ET

    from learning.deploy_scene import TERMINATION_BODIES, stairs_scene

    root = ET.fromstring(stairs_scene(SPEC, 0.08))
    sensors = root.find("custom/text[@name='ctbc_termination_sensors']")
    assert sensors is not None and sensors.get("data") == "contact_force_base_Link"
    assert [a.get("name") for a in root.iter("position")] == [j for j in JOINTS if "wheel" not in j]
    assert len(TERMINATION_BODIES) == 3  # LimX's: the base and both abad links


def test_a_small_robots_deploy_scene_and_command_are_on_its_own_scale(exported) -> None:
    """The hobby hip-knee-wheel biped's scene: its tread and terminations, not Tron1's."""
    import xml.etree.ElementTree as ET

    from learning.deploy_scene import stairs_scene
    from learning.evaluation import Protocol
    from learning.robot_settings import env_config_for_robot
    from models.urdf_import import import_urdf

    fixture = Path(__file__).parents[1] / "fixtures" / "hobby_biped_hkw.urdf"
    hobby = import_urdf(fixture, "hobby_hkw", samples=2).spec

    def custom(spec, name):
        root = ET.fromstring(stairs_scene(spec, 0.03))
        element = root.find(f"custom/numeric[@name='{name}']")
        assert element is not None
        return [float(v) for v in (element.get("data") or "").split()]

    own, protocol = env_config_for_robot(hobby, EnvConfig(num_envs=1)), Protocol()
    assert custom(hobby, "ctbc_stairs")[1] == pytest.approx(protocol.for_robot(hobby).tread)
    trial = custom(hobby, "ctbc_trial")
    assert trial[4:] == pytest.approx([own.contact_termination, own.min_base_height])
    assert trial[5] < 0.5 * EnvConfig().min_base_height  # Tron1's would end it standing
    tron = custom(tron1(), "ctbc_trial")
    assert tron[4:] == [EnvConfig().contact_termination, EnvConfig().min_base_height]
    _, out = exported
    deploy = json.loads((out / DEPLOY_JSON).read_text())
    assert deploy["commands"]["vx_mps"] == pytest.approx(protocol.for_robot(SPEC).speed)
