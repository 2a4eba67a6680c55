"""``ctbc export``: ONNX networks that match torch, and a deploy file a controller can follow."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
import torch
from tensordict import TensorDict

from controllers.instruction import Instruction
from ctbc_hybrid.cli import main
from learning.env import make_env
from learning.env_config import EnvConfig
from learning.estimator import HISTORY_GROUP, VELOCITY_GROUP
from learning.evaluation import load_policy
from learning.export import (
    ACTOR_ONNX,
    DEPLOY_JSON,
    ESTIMATOR_ONNX,
    contract_hash,
    validate_deploy,
)
from learning.observations import ACTOR_LAYOUT
from learning.train import TrainConfig, train
from models import names
from models.errors import InvalidValueError
from models.presets import get_robot

SPEC = get_robot("tron1")
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple[Path, Path]:
    """A run trained for 2 iterations (estimator on) and its export through the CLI."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("export")
    run, out = root / "run", root / "deploy"
    env = make_env(SPEC, EnvConfig(num_envs=16), "cosine")
    config = TrainConfig(num_steps_per_env=8, save_interval=1)
    train(SPEC, EnvConfig(num_envs=16), config, env.instructions, run, iterations=2, progress=False)
    assert main(["export", "--policy", str(run), "--out", str(out)]) == 0
    torch.set_num_threads(threads)
    return run, out


def _raw_inputs(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    return {
        "policy": rng.normal(0.0, 1.0, (n, ACTOR_LAYOUT.size)).astype(np.float32),
        HISTORY_GROUP: rng.normal(0.0, 1.0, (n, 5 * ACTOR_LAYOUT.size)).astype(np.float32),
    }


def test_onnx_estimator_and_actor_match_torch(exported) -> None:
    run, out = exported
    policy = load_policy(run)
    estimator = ort.InferenceSession(str(out / ESTIMATOR_ONNX))
    actor = ort.InferenceSession(str(out / ACTOR_ONNX))
    x = _raw_inputs(17, np.random.default_rng(0))
    (estimate,) = estimator.run(None, {"history": x[HISTORY_GROUP]})
    (actions,) = actor.run(None, {"obs": x["policy"], "velocity_estimate": estimate})
    obs = TensorDict(
        {k: torch.from_numpy(v) for k, v in x.items()} | {VELOCITY_GROUP: torch.zeros(17, 3)},
        batch_size=[17],
    )
    with torch.no_grad():
        want_estimate = policy.actor.estimate(obs).numpy()
        want_actions = policy.actor(obs).numpy()
    assert actions.shape == (17, 8)
    np.testing.assert_allclose(estimate, want_estimate, atol=1e-5, rtol=0)
    np.testing.assert_allclose(actions, want_actions, atol=1e-5, rtol=0)
    # The normalisation is inside: feeding pre-normalised obs would give other actions.
    normalised = policy.actor.obs_normalizer(torch.from_numpy(x["policy"])).detach().numpy()
    (other,) = actor.run(None, {"obs": normalised, "velocity_estimate": estimate})
    assert not np.allclose(other, actions, atol=1e-3)


def test_deploy_json_describes_the_controller(exported) -> None:
    run, out = exported
    deploy = json.loads((out / DEPLOY_JSON).read_text())
    policy = load_policy(run)
    validate_deploy(deploy)
    assert deploy["format"] == "ctbc-deploy/2"
    assert deploy["contract_sha256"] == contract_hash(deploy)
    joints = {j["name"]: j for j in deploy["joints"]}
    assert [j["name"] for j in deploy["joints"]] == list(names.JOINT_NAMES)
    assert deploy["actions"]["order"] == list(names.JOINT_NAMES)
    hip, wheel = joints["hip_L_Joint"], joints["wheel_R_Joint"]
    assert (hip["control"], hip["kp"], hip["kd"]) == ("position", SPEC.leg_kp, SPEC.leg_kd)
    assert hip["action_scale"] == SPEC.leg_action_scale
    assert hip["velocity_limit_rad_s"] == SPEC.hip_velocity_limit
    assert (wheel["control"], wheel["kd"]) == ("velocity", SPEC.wheel_kd)
    assert wheel["action_scale"] == SPEC.wheel_action_scale
    assert deploy["pd"]["rate"] == "physics_step"
    assert deploy["control"]["rate_hz"] == pytest.approx(50.0)
    assert deploy["latency"]["actuation_delay_physics_steps"] == 0
    assert deploy["history"]["length"] == 5
    assert deploy["history"]["flatten"] == "whole_frames_oldest_first"
    assert deploy["estimator"] | {"frame": "base", "units": "m/s"} == deploy["estimator"]
    assert deploy["actions"]["k_ff"] == pytest.approx(policy.k_ff)
    # The env's heading commands: gain and clip as data.
    c = policy.env_config.commands
    assert deploy["commands"]["mode"] == "heading"
    assert deploy["commands"]["heading_gain_per_s"] == c.heading_gain
    assert deploy["commands"]["yaw_rate_clip_rad_s"] == list(c.yaw_rate)
    # The trigger's rules as data, and one table per leg (what the env plays).
    trigger = deploy["trigger"]
    assert trigger["kind"] == "contact" and trigger["threshold_n"] == 30.0
    assert (trigger["compare"], trigger["window_frames"], trigger["lift_steps"]) == (">", 3, 30)
    assert trigger["tie_break"] == {"rule": "larger_force_this_frame", "equal": "left"}
    table = deploy["instruction"]["legs"]["L"]
    ins = policy.instructions["L"]
    np.testing.assert_array_equal(table["t_s"], ins.t)
    np.testing.assert_array_equal(table["hip_target_offset_rad"], ins.hip_target)
    assert deploy["instruction"]["after_end"] == "hold_last"
    # The ONNX files carry the contract's essentials and its hash.
    meta = ort.InferenceSession(str(out / ACTOR_ONNX)).get_modelmeta().custom_metadata_map
    assert meta["ctbc_contract_sha256"] == deploy["contract_sha256"]
    assert meta["joint_names"].split(",") == list(names.JOINT_NAMES)
    assert meta["history_length"] == "5"
    # The observation terms tile the 31 inputs in order, with Table I's scales.
    terms = deploy["observation"]["terms"]
    assert [t["name"] for t in terms] == ACTOR_LAYOUT.names()
    starts = [t["slice"][0] for t in terms] + [deploy["observation"]["size"]]
    assert starts[0] == 0 and all(
        t["slice"][1] == s for t, s in zip(terms, starts[1:], strict=True)
    )
    assert next(t for t in terms if t["name"] == "joint_vel")["scale"] == [0.05] * 8
    # The instructions travel with the networks, unchanged (provenance).
    for side in ("L", "R"):
        copied = Instruction.load(out / "instructions" / f"{side}.json")
        assert copied.to_dict() == policy.instructions[side].to_dict()
    # The ONNX names and shapes in the file are the files' own.
    for key, spec in deploy["onnx"].items():
        session = ort.InferenceSession(str(out / spec["file"]))
        got = [{"name": i.name, "shape": i.shape} for i in session.get_inputs()]
        assert got == [{"name": i["name"], "shape": i["shape"]} for i in spec["inputs"]], key
        assert [o.name for o in session.get_outputs()] == [o["name"] for o in spec["outputs"]]
    assert deploy["onnx"]["actor"]["inputs"][1]["shape"] == ["batch", 3]
    assert deploy["onnx"]["estimator"]["inputs"][0]["shape"] == ["batch", 5 * 31]


def test_export_refuses_a_non_empty_folder_without_force(exported, capsys) -> None:
    run, out = exported
    capsys.readouterr()
    assert main(["export", "--policy", str(run), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--force" in err and len(err.strip().splitlines()) == 1


def test_a_run_without_estimator_exports_a_single_actor_over_an_old_export(tmp_path) -> None:
    out = tmp_path / "deploy"
    out.mkdir()
    (out / ESTIMATOR_ONNX).write_text("an earlier export's")
    run = REPO / "tests" / "fixtures" / "legacy-no-estimator"
    assert main(["export", "--policy", str(run), "--out", str(out), "--force"]) == 0
    deploy = json.loads((out / DEPLOY_JSON).read_text())
    assert deploy["history"] is None and set(deploy["onnx"]) == {"actor"}
    assert not (out / ESTIMATOR_ONNX).exists()
    policy = load_policy(run)
    x = np.random.default_rng(1).normal(0.0, 1.0, (5, 31)).astype(np.float32)
    (actions,) = ort.InferenceSession(str(out / ACTOR_ONNX)).run(None, {"obs": x})
    with torch.no_grad():
        want = policy.actor(TensorDict({"policy": torch.from_numpy(x)}, batch_size=[5])).numpy()
    np.testing.assert_allclose(actions, want, atol=1e-4, rtol=1e-5)


def test_bad_policy_is_one_line_and_exit_2(tmp_path, capsys) -> None:
    # In this process: a new interpreter cost 7 CPU s importing torch and MuJoCo for a refusal
    # (tests/cli/test_cli.py::test_a_real_process_prints_one_line_and_exits_2 keeps that path).
    argv = ["export", "--policy", str(tmp_path / "no-such-run"), "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "--policy" in lines[0] and "no-such-run" in lines[0]
    assert "Traceback" not in captured.err and captured.out == ""
    assert not (tmp_path / "out").exists()


def test_the_schema_refuses_a_record_that_breaks_it(exported) -> None:
    _, out = exported
    deploy = json.loads((out / DEPLOY_JSON).read_text())
    broken = json.loads(json.dumps(deploy))
    broken["trigger"]["compare"] = "about"
    with pytest.raises(InvalidValueError, match="trigger"):
        validate_deploy(broken)
    del broken["trigger"]
    with pytest.raises(InvalidValueError, match="trigger"):
        validate_deploy(broken)
