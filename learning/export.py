"""Export a trained run for deployment: ONNX networks plus one ``deploy.json``.

``DIR/`` after :func:`export_policy`::

    actor.onnx         obs (B, 31) [+ velocity_estimate (B, 3)] -> actions (B, 8); the running
                       observation normalisation is inside, so it takes the raw (Table I scaled)
                       observation
    estimator.onnx     history (B, H * 31) -> velocity_estimate (B, 3) [m/s] (runs with an
                       estimator only); its own normalisation inside
    deploy.json        everything a controller must reproduce: joint order, default pose, PD
                       gains, action scales and the fused-action law, control rate, observation
                       layout and scales, history rule, k_ff, trigger settings, instruction files,
                       and the ONNX files' input/output names and shapes
    instructions/      the run's lift instructions (L.json, R.json), for the residual mode
                       (k_ff > 0: trigger and instruction stay in the deployed controller)

The ONNX files are checked against the torch networks with onnxruntime on random inputs before
``deploy.json`` is written; the largest difference is recorded in it.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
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
from learning.evaluation import LoadedPolicy
from learning.observations import ACTOR_LAYOUT
from learning.train import variant_env_config
from models import names
from models.errors import InvalidValueError
from models.kinematic_tree import default_joint_angles

ACTOR_ONNX = "actor.onnx"
ESTIMATOR_ONNX = "estimator.onnx"
DEPLOY_JSON = "deploy.json"
DEPLOY_FORMAT = "ctbc-deploy/1"
#: Tolerance of the onnxruntime-vs-torch check at export, relative to the output's largest
#: magnitude (at least 1) [-].
ONNX_TOLERANCE = 1e-4

#: What each actor observation term holds, before its scale.
TERM_MEANING = {
    "base_ang_vel": "IMU angular velocity in the base frame [rad/s]",
    "projected_gravity": "unit gravity direction in the base frame (0, 0, -1 when level)",
    "leg_joint_pos": "leg joint angle minus default angle [rad], joints in leg_joints order",
    "joint_vel": "joint velocity [rad/s], all 8 joints in joint order",
    "last_actions": "the previous step's fused action a (see actions.fused), joint order",
    "commands": "velocity command (vx [m/s], vy [m/s], yaw rate [rad/s])",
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
    obs = torch.randn(2, ACTOR_LAYOUT.size, generator=rng)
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
    tmp = out_dir / f".{DEPLOY_JSON}.tmp"
    tmp.write_text(json.dumps(record, indent=1) + "\n")
    tmp.replace(out_dir / DEPLOY_JSON)
    return record


def _env_value(policy: LoadedPolicy, name: str) -> Any:
    """A field of the run's saved env config (the default for records without it)."""
    saved = policy.record.get("env", {})
    return saved.get(name, getattr(EnvConfig(num_envs=1), name))


def deploy_record(
    policy: LoadedPolicy, onnx_files: dict[str, Any], onnx_errors: dict[str, float]
) -> dict[str, Any]:
    """The ``deploy.json`` content of a loaded run (see the module docstring)."""
    spec, train = policy.spec, policy.train_config
    switches = variant_env_config(EnvConfig(num_envs=1), train.variant)
    sim_dt, decimation = float(_env_value(policy, "sim_dt")), int(_env_value(policy, "decimation"))
    dt = sim_dt * decimation
    q0 = default_joint_angles(spec)
    scale = [
        spec.wheel_action_scale if j in names.WHEEL_JOINT_NAMES else spec.leg_action_scale
        for j in names.JOINT_NAMES
    ]
    torque_limits = [getattr(spec, f"{j.split('_')[0]}_torque_limit") for j in names.JOINT_NAMES]
    terms = []
    for term, sl in zip(ACTOR_LAYOUT.terms, ACTOR_LAYOUT.slices.values(), strict=True):
        terms.append(
            {
                "name": term.name,
                "slice": [sl.start, sl.stop],
                "size": term.size,
                "scale": list(term.scale) if isinstance(term.scale, tuple) else term.scale,
                "training_noise": term.noise,
                "meaning": TERM_MEANING.get(term.name, ""),
            }
        )
    history = None
    if train.estimator:
        history = {
            "length": train.history_length,
            "frame": "the observation vector above (31 values, scaled, not normalised)",
            "order": "oldest first: the last frame is the current observation",
            "reset": "at start (and after any reset) every frame is the first observation",
        }
    saved_env = policy.record.get("env", {})
    return {
        "format": DEPLOY_FORMAT,
        "robot": spec.name,
        "policy": {
            "run_dir": str(policy.run_dir) if policy.run_dir else None,
            "iteration": policy.iteration,
            "variant": train.variant,
            "estimator": train.estimator,
        },
        "control": {"dt_s": dt, "rate_hz": 1.0 / dt, "sim_dt_s": sim_dt, "decimation": decimation},
        "joints": {
            "order": list(names.JOINT_NAMES),
            "leg_joints": list(names.LEG_JOINT_NAMES),
            "wheel_joints": list(names.WHEEL_JOINT_NAMES),
            "default_position_rad": [float(q0[j]) + 0.0 for j in names.JOINT_NAMES],
            "torque_limit_nm": torque_limits,
        },
        "pd": {
            "leg_kp": spec.leg_kp,
            "leg_kd": spec.leg_kd,
            "wheel_kd": spec.wheel_kd,
            "law": "legs: tau = leg_kp (q_target - q) - leg_kd qd; "
            "wheels: tau = wheel_kd (qd_target - qd); clipped to torque_limit_nm",
        },
        "actions": {
            "size": len(names.JOINT_NAMES),
            "order": list(names.JOINT_NAMES),
            "leg_action_scale": spec.leg_action_scale,
            "wheel_action_scale": spec.wheel_action_scale,
            "scale": scale,
            "policy_clip": float(_env_value(policy, "action_clip")),
            "k_fb": float(_env_value(policy, "k_fb")),
            "fused": "a = k_fb clip(a_pi, -policy_clip, policy_clip) + k_ff a_ff",
            "targets": "legs: q_target = default_position_rad + scale a; "
            "wheels: qd_target = scale a",
        },
        "observation": {
            "size": ACTOR_LAYOUT.size,
            "terms": terms,
            "value": "term value times its scale, concatenated in this order; "
            "actor.onnx normalises it itself",
        },
        "history": history,
        "feedforward": {
            "k_ff": policy.k_ff,
            "use_instruction": switches.use_instruction,
            "use_trigger": switches.use_trigger,
            "trigger": saved_env.get("trigger", dataclasses.asdict(switches.trigger)),
            "periodic": saved_env.get("periodic", dataclasses.asdict(switches.periodic)),
            "instructions": {side: f"instructions/{side}.json" for side in policy.instructions},
            "a_ff": "hip and knee of a lifting leg: the instruction's PD-target offsets [rad] at "
            "the time since its lift started (Instruction.targets_at), divided by "
            "leg_action_scale; 0 for every other joint and leg",
        },
        "onnx": onnx_files,
        "onnx_max_abs_error": onnx_errors,
    }
