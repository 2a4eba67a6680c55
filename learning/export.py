"""Export a trained run for deployment: ONNX networks plus one ``deploy.json``, the contract.

``DIR/`` after :func:`export_policy`::

    actor.onnx         obs (B, O) [+ velocity_estimate (B, 3)] -> actions (B, J); the running
                       observation normalisation is inside, so it takes the raw (Table I scaled)
                       observation; O = 31 and J = 8 for LimX's joints, the robot's own
                       otherwise (a hip-knee-wheel robot: 25 and 6, no phantom abad)
    estimator.onnx     history (B, H * O) -> velocity_estimate (B, 3) [m/s] (runs with an
                       estimator only); its own normalisation inside
    deploy.json        format ``ctbc-deploy/2``: everything a controller must reproduce, as data
                       where data fits: the joints (name, control mode, default pose, kp/kd,
                       action scale, torque and speed limits, from the robot), the PD law and its
                       rate, the actuation latency, the command generator (heading gain and
                       clip), the observation terms and scales, the history's flattening, the
                       estimator output's meaning, frame and units, the fused-action law, the
                       trigger's full rule set, one instruction table per leg with its
                       interpolation and hold rule, and the ONNX files' names and shapes;
                       ``contract_sha256`` hashes the rest (:func:`contract_hash`)
    instructions/      the run's lift instructions (L.json, R.json), kept as provenance (a
                       controller reads deploy.json's tables)

The ONNX files are checked against the torch networks with onnxruntime on random inputs before
``deploy.json`` is written; the largest difference is recorded in it. The record is validated
against ``ctbc_hybrid/deploy/deploy.schema.json``, and each ONNX file's metadata carries the
essentials (joint order, default pose, kp/kd, action scale and clip, observation names, sizes and
scales, history length, the contract's format and hash), so the network never travels without its
contract; :mod:`ctbc_hybrid.deploy.runner` refuses a pair whose hashes differ.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import hashlib
import json
import logging
import shutil
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch

from learning.env_config import EnvConfig
from learning.estimator import EstimatorActor
from learning.evaluation import LoadedPolicy, Protocol
from learning.observations import ObsLayout, actor_layout
from learning.train import variant_env_config
from models import names
from models.errors import InvalidValueError
from models.kinematic_tree import Joint, default_joint_angles, robot_tree
from models.robot_spec import RobotSpec, robot_joint_names

ACTOR_ONNX = "actor.onnx"
ESTIMATOR_ONNX = "estimator.onnx"
DEPLOY_JSON = "deploy.json"
DEPLOY_FORMAT = "ctbc-deploy/2"
#: The JSON Schema of ``deploy.json`` (shipped in the package beside the deploy runner).
SCHEMA_PATH = Path(__file__).resolve().parents[1] / "ctbc_hybrid" / "deploy" / "deploy.schema.json"
#: Tolerance of the onnxruntime-vs-torch check at export, relative to the output's largest
#: magnitude (at least 1) [-].
ONNX_TOLERANCE = 1e-4

#: What each actor observation term holds, before its scale.
TERM_MEANING = {
    "base_ang_vel": "base angular velocity in the base frame [rad/s] (the free joint's qvel[3:6])",
    "projected_gravity": "unit gravity direction (0, 0, -1) rotated into the base frame",
    "leg_joint_pos": "angle minus default angle [rad] of the joints with observed_position, "
    "in joint order",
    "joint_vel": "joint velocity [rad/s], every joint in joint order",
    "last_actions": "the fused action a of the step just taken (see actions.fused), joint order",
    "commands": "velocity command (vx [m/s], vy [m/s], yaw rate [rad/s], see commands)",
}


class _ActorWithEstimate(torch.nn.Module):
    """ONNX view of an ``EstimatorActor``: ``(obs, velocity_estimate) -> actions``."""

    def __init__(self, actor: EstimatorActor) -> None:
        super().__init__()
        self.obs_normalizer = copy.deepcopy(actor.obs_normalizer)
        self.mlp = copy.deepcopy(actor.mlp)
        assert actor.distribution is not None
        self.deterministic_output = actor.distribution.as_deterministic_output_module()

    def forward(self, obs: torch.Tensor, velocity_estimate: torch.Tensor) -> torch.Tensor:
        latent = torch.cat([self.obs_normalizer(obs), velocity_estimate], dim=-1)
        return self.deterministic_output(self.mlp(latent))


@contextlib.contextmanager
def _quiet_exporter() -> Iterator[None]:
    """Silence torch.onnx's registration warnings and deprecation notices during an export."""
    logger = logging.getLogger("torch.onnx")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def _export(
    module: torch.nn.Module,
    inputs: tuple[torch.Tensor, ...],
    input_names: list[str],
    output_name: str,
    path: Path,
) -> None:
    """torch.onnx (the torch.export-based exporter) with a dynamic batch axis."""
    batch = torch.export.Dim("batch", min=1, max=65536)
    module = module.eval()
    with _quiet_exporter(), torch.no_grad():
        program = torch.onnx.export(
            module,
            inputs,
            None,
            input_names=input_names,
            output_names=[output_name],
            dynamo=True,
            external_data=False,
            dynamic_shapes=tuple({0: batch} for _ in inputs),
            verbose=False,
        )
        assert program is not None
        tmp = path.with_name(f".{path.name}.tmp")
        program.save(str(tmp))
    tmp.replace(path)


def _onnx_io(path: Path) -> dict[str, Any]:
    """Input/output names, shapes (``"batch"`` for the dynamic axis) and dtypes of a file."""
    import onnx

    model = onnx.load(str(path))

    def describe(values: Any) -> list[dict[str, Any]]:
        out = []
        for v in values:
            dims = [d.dim_param or d.dim_value for d in v.type.tensor_type.shape.dim]
            dtype = onnx.helper.tensor_dtype_to_np_dtype(v.type.tensor_type.elem_type)
            out.append({"name": v.name, "shape": dims, "dtype": str(np.dtype(dtype))})
        return out

    return {
        "file": path.name,
        "inputs": describe(model.graph.input),
        "outputs": describe(model.graph.output),
        "opset": max(o.version for o in model.opset_import if o.domain in ("", "ai.onnx")),
    }


def _check_onnx(path: Path, module: torch.nn.Module, inputs: tuple[torch.Tensor, ...]) -> float:
    """Largest |onnxruntime - torch| on ``inputs``.

    Raises:
        InvalidValueError: Above ``ONNX_TOLERANCE`` times ``max(1, max |torch output|)``.
    """
    import onnxruntime as ort

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    feed = {i.name: x.numpy() for i, x in zip(session.get_inputs(), inputs, strict=True)}
    (got,) = session.run(None, feed)
    with torch.no_grad():
        want = module(*inputs).numpy()
    error = float(np.max(np.abs(got - want)))
    tolerance = ONNX_TOLERANCE * max(1.0, float(np.max(np.abs(want))))
    if not error <= tolerance:
        raise InvalidValueError(
            "ONNX file",
            str(path),
            f"onnxruntime within {tolerance:.3g} of torch",
            f"it differs by {error:.3g}: a torch.onnx exporter problem, please report it",
        )
    return error


def check_output_dir(out_dir: Path, force: bool) -> None:
    """Refuse a non-empty ``out_dir`` (or a file there) unless ``force``.

    Raises:
        InvalidValueError: ``out_dir`` is a file, or a non-empty folder without ``force``.
    """
    if out_dir.exists() and not out_dir.is_dir():
        raise InvalidValueError("--out", str(out_dir), "a folder, not a file")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not force:
        raise InvalidValueError(
            "--out", str(out_dir), "a new or empty folder", "pass --force to overwrite"
        )


def export_policy(policy: LoadedPolicy, out_dir: Path, force: bool = False) -> dict[str, Any]:
    """Write the ONNX files, the instructions and ``deploy.json``; returns the deploy record.

    Raises:
        InvalidValueError: ``out_dir`` not usable (see :func:`check_output_dir`); an ONNX file
            that does not reproduce the torch network.
    """
    out_dir = Path(out_dir)
    check_output_dir(out_dir, force)
    out_dir.mkdir(parents=True, exist_ok=True)
    # An earlier export's files must not survive beside this one's (e.g. an estimator.onnx).
    for name in (
        DEPLOY_JSON,
        ACTOR_ONNX,
        ESTIMATOR_ONNX,
        "instructions/L.json",
        "instructions/R.json",
    ):
        (out_dir / name).unlink(missing_ok=True)
    actor = policy.actor
    rng = torch.Generator().manual_seed(0)
    obs = torch.randn(2, actor_layout(policy.spec.layout).size, generator=rng)
    onnx_files: dict[str, Any] = {}
    errors: dict[str, float] = {}
    if isinstance(actor, EstimatorActor):
        estimator = copy.deepcopy(actor.estimator).eval()
        history = torch.randn(2, estimator.length * estimator.frame_dim, generator=rng)
        path = out_dir / ESTIMATOR_ONNX
        _export(estimator, (history,), ["history"], "velocity_estimate", path)
        errors["estimator"] = _check_onnx(path, estimator, (history,))
        onnx_files["estimator"] = _onnx_io(path)
        wrapper: torch.nn.Module = _ActorWithEstimate(actor).eval()
        actor_inputs: tuple[torch.Tensor, ...] = (obs, torch.randn(2, 3, generator=rng))
        actor_names = ["obs", "velocity_estimate"]
    else:
        wrapper = actor.as_onnx(verbose=False).eval()  # rsl-rl's own: obs -> actions
        actor_inputs, actor_names = (obs,), ["obs"]
    path = out_dir / ACTOR_ONNX
    _export(wrapper, actor_inputs, actor_names, "actions", path)
    errors["actor"] = _check_onnx(path, wrapper, actor_inputs)
    onnx_files["actor"] = _onnx_io(path)
    instructions = out_dir / "instructions"
    instructions.mkdir(exist_ok=True)
    for side, ins in policy.instructions.items():
        source = policy.run_dir / "instructions" / f"{side}.json" if policy.run_dir else None
        if source is not None and source.is_file():
            shutil.copyfile(source, instructions / f"{side}.json")
        else:
            ins.save(instructions / f"{side}.json")
    record = deploy_record(policy, onnx_files, errors)
    validate_deploy(record)
    metadata = onnx_metadata(record)
    for spec in onnx_files.values():
        write_onnx_metadata(out_dir / spec["file"], metadata)
    tmp = out_dir / f".{DEPLOY_JSON}.tmp"
    tmp.write_text(json.dumps(record, indent=1) + "\n")
    tmp.replace(out_dir / DEPLOY_JSON)
    return record


def _env_value(policy: LoadedPolicy, name: str) -> Any:
    """A field of the run's saved env config (the default for records without it)."""
    saved = policy.record.get("env", {})
    return saved.get(name, getattr(EnvConfig(num_envs=1), name))


def _robot_joints(spec: RobotSpec) -> list[Joint]:
    """The robot's actuated joints in the action order (``spec.layout.joint_names``).

    Raises:
        InvalidValueError: The robot's joints are not the ones the env acts on.
    """
    order = spec.layout.joint_names
    tree = {b.joint.name: b.joint for b in robot_tree(spec) if b.joint is not None}
    if set(tree) != set(order):
        raise InvalidValueError("robot joints", sorted(tree), f"the env's joints {list(order)}")
    return [tree[name] for name in order]


def _trigger_record(policy: LoadedPolicy, switches: EnvConfig, dt: float) -> dict[str, Any]:
    """The lift scheduler's rule set as data (contact trigger or periodic schedule)."""
    saved_env = policy.record.get("env", {})
    if switches.use_trigger:
        t = saved_env.get("trigger", dataclasses.asdict(switches.trigger))
        follow = t.get("follow_delay")
        return {
            "kind": "contact",
            "force": {
                "quantity": "sum over the wheel's contacts of |f_normal| * hypot(n_x, n_y)",
                "meaning": "the horizontal part of the normal contact force the world exerts on "
                "the wheel (friction left out), world frame [N]",
                "frame": "world",
                "contacts": names.WHEEL_NORMAL_CONTACTS,
                "contact_choice": "the largest by normal force",
                "mujoco_sensor": {side: names.wheel_normal_sensor(side) for side in names.SIDES},
                "mujoco_sensor_layout": "per contact: force in the contact frame (normal first, "
                "3), contact normal in the world frame (3)",
                "sampled_physics_step": "last",
                "sampled_state": "the last physics step's forward pass (MuJoCo computes sensors "
                "before integrating: the state at the start of that step)",
                "nan": "not_over",
            },
            "legs": list(names.SIDES),
            "threshold_n": float(t["threshold"]),
            "compare": ">",
            "window_frames": int(t["window"]),
            "window_rule": "all",
            "frames_before_reset": "not_over",
            "arm_delay_steps": round(float(t["arm_delay"]) / dt),
            "arm_rule": "k >= arm_delay_steps, k the control steps since the reset (1 at the "
            "first)",
            "candidate": ["stable", "armed", "idle", "other_leg_not_lifting"],
            "max_starts_per_step": 1,
            "tie_break": {"rule": "larger_force_this_frame", "equal": "left"},
            "during_other_lift": "retry",
            "during_other_lift_meaning": "a stable contact while the other leg lifts starts "
            "nothing and is not queued; it is a candidate again every control step, so it "
            "lifts at the first step after the other lift ends while still stable",
            "lift_steps": round(float(t["lift_duration"]) / dt),
            "refractory_steps": round(float(t["refractory"]) / dt),
            "refractory_start": "lift_end",
            "follow_delay_steps": None if follow is None else round(float(follow) / dt),
            "follow_rule": "a contact trigger at step k starts the other leg at step k + "
            "follow_delay_steps when it is idle then (it waits while busy); the other leg's own "
            "trigger cancels it; a follow schedules none",
            "lift_time_at_trigger_s": 0.0,
            "timing": "the trigger runs after control step k's physics; a lift started then "
            "plays its instruction at time 0 in step k + 1's action, dt later each step",
        }
    p = saved_env.get("periodic", dataclasses.asdict(switches.periodic))
    return {
        "kind": "periodic",
        "legs": list(names.SIDES),
        "period_steps": round(float(p["period"]) / dt),
        "lift_steps": round(float(p["lift_duration"]) / dt),
        "refractory_steps": 0,
        "first_step": max(1, round(float(p["arm_delay"]) / dt)),
        "first_leg": int(p["first_leg"]),
        "rule": "lift n (0, 1, ...) starts after control step first_step + n period_steps on leg "
        "(first_leg + n) % 2",
        "lift_time_at_trigger_s": 0.0,
        "timing": "as the contact trigger: a lift started after step k's physics plays its "
        "instruction at time 0 in step k + 1's action",
    }


def _instruction_record(
    policy: LoadedPolicy, switches: EnvConfig, lift_duration: float, scale: dict[str, float]
) -> dict[str, Any] | None:
    """One table per leg of what the fused action plays, with its interpolation and hold rule."""
    if not switches.use_instruction:
        return None
    release = float(_env_value(policy, "instruction_release"))
    legs = {}
    for side in names.SIDES:
        ins = policy.instructions[side]
        assert ins.hip_target is not None and ins.knee_target is not None
        hip, knee = names.joint_name("hip", side), names.joint_name("knee", side)
        legs[side] = {
            "hip_joint": hip,
            "knee_joint": knee,
            "method": ins.method,
            "t_s": ins.t.tolist(),
            "hip_target_offset_rad": ins.hip_target.tolist(),
            "knee_target_offset_rad": ins.knee_target.tolist(),
        }
    return {
        "meaning": "PD-target offsets from the default pose [rad] of a lifting leg's hip and "
        "knee at the time since its lift started",
        "interpolation": "linear",
        "before_start": 0.0,
        "after_end": "hold_last",
        "lift_duration_s": lift_duration,
        "release_s": release,
        "time": "lift_time while lifting"
        if release == 0
        else "time since the lift started while the leg is busy (lifting or refractory)",
        "weight": "1 while lifting, else 0"
        if release == 0
        else "clip(1 - (time - lift_duration_s) / release_s, 0, 1) while busy, else 0",
        "a_ff": "a_ff[hip_joint] = weight * hip(time) / action_scale[hip_joint], the same for "
        "the knee; 0 for every other joint",
        "legs": legs,
        "action_scale": {
            k: scale[k] for leg in legs.values() for k in (leg["hip_joint"], leg["knee_joint"])
        },
    }


_PD_RECORD: dict[str, Any] = {
    "rate": "physics_step",
    "law": {
        "position": "tau = kp (q_target - q) - kd qd",
        "velocity": "tau = kd (qd_target - qd)",
    },
    "clip": "tau to +-torque_limit_nm",
    "targets": "constant over the control step; q and qd read anew at every physics "
    "step (a torque held over the control step is not this law)",
    "mujoco": "position / velocity actuators (kp, kv = kd, forcerange) under the "
    "implicitfast integrator realise this law exactly; motors need the runner to "
    "compute tau every physics step",
}

_ESTIMATOR_RECORD: dict[str, Any] = {
    "input": "history",
    "output": "velocity_estimate",
    "components": ["vx", "vy", "vz"],
    "meaning": "base linear velocity",
    "frame": "base",
    "units": "m/s",
    "feeds": "actor.onnx's velocity_estimate input, unscaled",
}


def _joint_records(spec: Any) -> list[dict[str, Any]]:
    """Each joint's control mode, default position, gains, action scale and limits.

    A spec with a ``joint_map`` (an imported robot) adds each joint's own name on the robot,
    ``robot_joint``, and ``robot_sign``: the robot's angle, velocity, torque and targets are
    ``robot_sign`` x the contract's (the presets' contracts are as before).
    """
    q0 = default_joint_angles(spec)
    own = robot_joint_names(spec) if spec.joint_map else {}
    joints = []
    for joint in _robot_joints(spec):
        wheel = joint.name in spec.layout.wheel_joint_names
        record = {
            "name": joint.name,
            "control": "velocity" if wheel else "position",
            "default_position_rad": float(q0[joint.name]) + 0.0,
            "kp": 0.0 if wheel else spec.leg_kp,
            "kd": spec.wheel_kd if wheel else spec.leg_kd,
            "action_scale": spec.wheel_action_scale if wheel else spec.leg_action_scale,
            "torque_limit_nm": joint.torque_limit,
            "velocity_limit_rad_s": joint.velocity_limit,
            "observed_position": not wheel,
        }
        if own:  # a robot with its own joint names (RobotSpec.joint_map, e.g. its URDF's)
            robot_name, sign = own[joint.name]
            record.update(robot_joint=robot_name, robot_sign=int(sign))
        joints.append(record)
    return joints


def _observation_record(layout: ObsLayout) -> dict[str, Any]:
    """The actor observation's terms in order: slices, scales, training noise, meaning."""
    terms = []
    for term, sl in zip(layout.terms, layout.slices.values(), strict=True):
        term_scale = term.scale if isinstance(term.scale, tuple) else (term.scale,) * term.size
        terms.append(
            {
                "name": term.name,
                "slice": [sl.start, sl.stop],
                "size": term.size,
                "scale": [float(v) for v in term_scale],
                "training_noise": term.noise,
                "meaning": TERM_MEANING[term.name],
            }
        )
    return {
        "size": layout.size,
        "dtype": "float32",
        "terms": terms,
        "value": "each term's value times its scale (elementwise), concatenated in this "
        "order; actor.onnx normalises it itself; read after the control step's physics",
    }


def _commands_record(policy: LoadedPolicy) -> dict[str, Any]:
    """The velocity command a runner sends, and how a heading command becomes a yaw rate.

    The forward speed is the success protocol's on the robot's scale (``Protocol.for_robot``:
    the paper's 0.5 m/s for a preset, a smaller robot's own).
    """
    commands = policy.env_config.commands
    heading = commands.heading
    return {
        "mode": "yaw_rate" if heading is None else "heading",
        "vx_mps": Protocol().for_robot(policy.spec).speed,
        "vy_mps": 0.0,
        "heading_rad": float(heading[0]) if heading is not None else None,
        "heading_gain_per_s": None if heading is None else commands.heading_gain,
        "yaw_rate_clip_rad_s": [float(v) for v in commands.yaw_rate],
        "yaw_rate_rad_s": 0.0 if heading is None else None,
        "trained_vx_mps": [float(v) for v in commands.vx],
        "yaw": "atan2(2 (w z + x y), 1 - 2 (y^2 + z^2)) of the base quaternion (w, x, y, z)",
        "rule": "yaw rate = clip(heading_gain_per_s * wrap(heading_rad - yaw), "
        "yaw_rate_clip_rad_s), wrap to (-pi, pi]"
        if heading is not None
        else "yaw rate = yaw_rate_rad_s",
        "update": "at the reset and after every control step's physics, from that state, "
        "before the observation",
    }


def _actions_record(policy: LoadedPolicy, joints: list[dict[str, Any]]) -> dict[str, Any]:
    """How the policy's output and the instruction fuse into joint targets."""
    return {
        "size": len(joints),
        "order": [j["name"] for j in joints],
        "policy_clip": float(_env_value(policy, "action_clip")),
        "k_fb": float(_env_value(policy, "k_fb")),
        "k_ff": policy.k_ff,
        "fused": "a = k_fb clip(a_pi, -policy_clip, policy_clip) + k_ff a_ff",
        "targets": "position joints: q_target = default_position_rad + action_scale a; "
        "velocity joints: qd_target = action_scale a",
        "last_actions": "the observation's last_actions is the fused a of the step just "
        "taken (0 after a reset)",
    }


def _history_record(train: Any, layout: ObsLayout) -> dict[str, Any]:
    """The estimator's observation history: length, frame and flattening order."""
    return {
        "length": train.history_length,
        "frame_size": layout.size,
        "frame": "the observation vector (scaled, not normalised)",
        "flatten": "whole_frames_oldest_first",
        "flatten_meaning": "history[i * frame_size:(i + 1) * frame_size] is frame i, frame "
        "0 the oldest and the last the current observation (not term by term)",
        "reset_fill": "first_observation",
        "update": "after each control step, the new observation is pushed before the "
        "estimator runs",
    }


def deploy_record(
    policy: LoadedPolicy, onnx_files: dict[str, Any], onnx_errors: dict[str, float]
) -> dict[str, Any]:
    """The ``deploy.json`` content of a loaded run (see the module docstring), hashed."""
    spec, train = policy.spec, policy.train_config
    switches = variant_env_config(EnvConfig(num_envs=1), train.variant)
    sim_dt, decimation = float(_env_value(policy, "sim_dt")), int(_env_value(policy, "decimation"))
    dt = sim_dt * decimation
    joints = _joint_records(spec)
    observation = actor_layout(spec.layout)
    scale = {str(j["name"]): float(j["action_scale"]) for j in joints}
    trigger = _trigger_record(policy, switches, dt)
    lift = trigger["lift_steps"] * dt
    randomization = policy.record.get("env", {}).get("randomization", {})
    trained_delay = randomization.get("step_delay_range", [0.0, 0.0])
    record: dict[str, Any] = {
        "format": DEPLOY_FORMAT,
        "robot": spec.name,
        "policy": {
            "run_dir": str(policy.run_dir) if policy.run_dir else None,
            "iteration": policy.iteration,
            "variant": train.variant,
            "estimator": train.estimator,
        },
        "control": {"dt_s": dt, "rate_hz": 1.0 / dt, "sim_dt_s": sim_dt, "decimation": decimation},
        "base": {"free_joint": names.FREE_JOINT, "imu_site": names.IMU_SITE},
        "joints": joints,
        "pd": copy.deepcopy(_PD_RECORD),
        "latency": {
            "actuation_delay_physics_steps": 0,
            "actuation_delay_s": 0.0,
            "rule": "physics step j (0-based) of a control step applies the previous control "
            "step's targets while j < actuation_delay_physics_steps, then this step's",
            "trained_with_s": [float(v) for v in trained_delay],
        },
        "commands": _commands_record(policy),
        "observation": _observation_record(observation),
        "history": _history_record(train, observation) if train.estimator else None,
        "estimator": copy.deepcopy(_ESTIMATOR_RECORD) if train.estimator else None,
        "actions": _actions_record(policy, joints),
        "trigger": trigger,
        "instruction": _instruction_record(policy, switches, lift, scale),
        "onnx": onnx_files,
        "onnx_max_abs_error": onnx_errors,
    }
    record["contract_sha256"] = contract_hash(record)
    return record


def contract_hash(record: dict[str, Any]) -> str:
    """SHA-256 of a deploy record's canonical JSON (sorted keys), its own hash left out."""
    body = {k: v for k, v in record.items() if k != "contract_sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def onnx_metadata(record: dict[str, Any]) -> dict[str, str]:
    """The contract's essentials as ONNX metadata (comma-separated, as mjlab writes them)."""

    def csv(values: list[Any]) -> str:
        return ",".join(str(v) for v in values)

    joints, obs = record["joints"], record["observation"]
    history = record["history"]
    return {
        "ctbc_deploy_format": record["format"],
        "ctbc_contract_sha256": record["contract_sha256"],
        "joint_names": csv([j["name"] for j in joints]),
        "default_joint_pos": csv([j["default_position_rad"] for j in joints]),
        "joint_stiffness": csv([j["kp"] for j in joints]),
        "joint_damping": csv([j["kd"] for j in joints]),
        "action_scale": csv([j["action_scale"] for j in joints]),
        "action_clip": str(record["actions"]["policy_clip"]),
        "observation_names": csv([t["name"] for t in obs["terms"]]),
        "observation_sizes": csv([t["size"] for t in obs["terms"]]),
        "observation_scales": csv([s for t in obs["terms"] for s in t["scale"]]),
        "history_length": str(history["length"] if history else 0),
        "control_dt": str(record["control"]["dt_s"]),
    }


def write_onnx_metadata(path: Path, metadata: dict[str, str]) -> None:
    """Put ``metadata`` in an ONNX file's ``metadata_props`` (replacing same-named keys)."""
    import onnx

    model = onnx.load(str(path))
    kept = [p for p in model.metadata_props if p.key not in metadata]
    del model.metadata_props[:]
    model.metadata_props.extend(kept)
    for key, value in metadata.items():
        model.metadata_props.add(key=key, value=value)
    tmp = path.with_name(f".{path.name}.tmp")
    onnx.save(model, str(tmp))
    tmp.replace(path)


def validate_deploy(record: dict[str, Any]) -> None:
    """Check a deploy record against the package's JSON Schema (``deploy.schema.json``).

    Raises:
        InvalidValueError: The record breaks the schema (the first error, with its path).
    """
    import jsonschema

    schema = json.loads(SCHEMA_PATH.read_text())
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(record), key=lambda e: list(e.absolute_path))
    if errors:
        first = errors[0]
        where = "/".join(str(p) for p in first.absolute_path) or "(top level)"
        raise InvalidValueError(
            f"deploy.json {where}", first.instance, f"the schema: {first.message}"
        )
