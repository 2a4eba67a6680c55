"""Instruction check ("jig"): one leg plays an instruction at a step, the base driven along x.

The protocol of ARCHITECTURE.md ("Instruction check"), deterministic and without learning, so it
compares instructions alone. The robot of a spec stands at the default pose in front of a
staircase of the instruction's height and tread; the base moves at the instruction's speed along
+x at the standing height, pitch zero. Both legs run the spec's PD law every physics step
(``tau = kp (q* - q) - kd qd`` on the legs, ``tau = kd_w (v / r - qd)`` on the wheels, clipped to
the torque limits), their targets updated at 50 Hz. When the instruction leg's wheel pushes on the
riser (xy contact force above 30 N on 3 consecutive frames, the paper's trigger) its hip and knee
targets become the default pose plus the instruction's offsets. The result says whether the
wheel ends on the first tread without pushing on the riser.

How the base is driven: the free joint becomes one slide joint along x with a huge armature
(``BASE_ARMATURE``) whose position and velocity are reset to the planned ``v t`` and ``v`` after
every step. A mocap base was tried first: MuJoCo gives mocap bodies zero velocity, so a wheel on
a mocap base sees its spin as slip and rides on friction (the flat-ground xy force jumped between
0 and 25 N). A free base welded to a mocap body rolls correctly but the soft weld lags the target
by about 7 mm at 0.5 m/s and yields under riser impacts. The slide joint has the true velocity
(contacts see rolling) and, being 1e6 kg, does not feel the legs.

The other leg keeps its default pose; its wheel meets the riser too (both wheels share x) and is
dragged, which the scored leg cannot feel (the robot does not collide with itself).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import mujoco
import numpy as np

from controllers.clearance import contact_offset, wheel_step_clearance
from controllers.instruction import Instruction
from models import names
from models.errors import CtbcError, InvalidValueError
from models.kinematic_tree import body_poses, default_joint_angles, robot_tree
from models.mjcf import build_mjcf
from models.robot_spec import RobotSpec
from models.terrain_mjcf import terrain_elements
from models.terrain_shapes import Stairs

BASE_JOINT = "jig_base_x"
#: Reflected inertia of the base slide joint [kg]: 1e6 kg makes the legs' forces move it < 1 um.
BASE_ARMATURE = 1e6
#: Control decimation: physics steps per target update (200 Hz / 4 = 50 Hz, FACTS.md).
DECIMATION = 4
#: Stairs per jig terrain and their width [m] (both wheels stand on them).
STAIR_COUNT = 3
STAIR_WIDTH = 1.0
#: The run stops when the lifted wheel comes this close to touching the second riser [m].
STOP_MARGIN = 0.02


@dataclass(frozen=True)
class JigResult:
    """Outcome of one :func:`run_jig` (world frame, x forward, z up).

    Attributes:
        cleared: Triggered, the lifted wheel ends on the first tread (centre within
            ``height_tolerance`` of ``h + r``, past the edge) and ``max_riser_force`` stays within
            the limit.
        triggered: The contact trigger fired on the instruction leg.
        trigger_time: When it fired [s] (``None`` if it did not).
        final_wheel_height: Height of the lifted wheel's bottom (centre z minus r) at the end [m].
        final_wheel_x_past_edge: Wheel-centre x minus the first riser's x at the end [m].
        max_riser_force: Largest xy contact force on the lifted wheel after trigger + grace [N].
        max_force_before_trigger: Largest xy contact force on it before the trigger [N].
        max_joint_speed: ``{"hip", "knee"}`` largest |speed| of the lifted leg after the trigger
            [rad/s].
        max_torque: ``{"hip", "knee"}`` largest |applied torque| after the trigger [N m].
        min_clearance: Smallest signed wheel-to-step distance of the simulated wheel after
            trigger + grace (negative: the tyre presses in) [m]; ``None`` if not triggered.
        edge_x: World x of the first riser [m].
        step_height: Riser height [m].
        tread: Tread depth [m].
        speed: Base speed [m/s].
        sim_time: Simulated time [s].
    """

    cleared: bool
    triggered: bool
    trigger_time: float | None
    final_wheel_height: float
    final_wheel_x_past_edge: float
    max_riser_force: float
    max_force_before_trigger: float
    max_joint_speed: dict[str, float]
    max_torque: dict[str, float]
    min_clearance: float | None
    edge_x: float
    step_height: float
    tread: float
    speed: float
    sim_time: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (an endless tread is written as ``None``)."""
        data = asdict(self)
        if math.isinf(self.tread):
            data["tread"] = None
        return data


def _check(name: str, value: float, ok: bool, valid: str) -> None:
    if not ok or (isinstance(value, float) and math.isnan(value)):
        raise InvalidValueError(name, value, valid)


def build_jig_model(
    spec: RobotSpec, instruction: Instruction, approach_time: float = 0.3
) -> tuple[mujoco.MjModel, float]:
    """The jig's MuJoCo model and the world x of its first riser [m].

    The riser stands where the wheel, rolling from base x = 0 at ``instruction.speed``, touches
    it after ``approach_time`` [s]: ``c_x + v t_a + d_c`` with ``c_x`` the wheel centre's x in the
    base frame and ``d_c`` :func:`controllers.clearance.contact_offset`.

    Raises:
        InvalidValueError: A non-positive speed or approach time, or an instruction planned for
            another wheel radius or joint set.
    """
    r, step = spec.wheel_radius, instruction.step
    _check("speed", instruction.speed, instruction.speed > 0, "> 0 m/s (the jig drives the base)")
    _check("approach_time", approach_time, approach_time > 0, "> 0 s")
    if abs(instruction.wheel_radius - r) > 1e-9:
        raise InvalidValueError(
            "wheel_radius",
            instruction.wheel_radius,
            f"the spec's wheel radius {r} m",
            "build the instruction for this robot (or the spec with its radius)",
        )
    expected = {k: names.joint_name(k, instruction.leg) for k in ("hip", "knee")}  # type: ignore[arg-type]
    if any(instruction.joints.get(k) != v for k, v in expected.items()):
        raise InvalidValueError("joints", instruction.joints, f"the spec's joints {expected}")
    q0 = default_joint_angles(spec)
    wheel = names.link_name("wheel", instruction.leg)  # type: ignore[arg-type]
    wheel_x = float(body_poses(robot_tree(spec), q0)[wheel][1][0])  # base frame, default pose
    edge_x = wheel_x + instruction.speed * approach_time + contact_offset(r, step.height)
    finite = math.isfinite(step.tread)
    stairs = Stairs(
        step_height=step.height,
        tread=step.tread if finite else 1.0,
        count=STAIR_COUNT if finite else 1,
        start_x=edge_x,
        width=STAIR_WIDTH,
        platform_length=1.0 if finite else 5.0,
    )
    terrain = terrain_elements(stairs, prefix="jig_", include_ground=True)
    root = ET.fromstring(
        build_mjcf(spec, floor=False, world_geoms=terrain.geoms, assets=terrain.assets)
    )
    base = root.find(f"worldbody/body[@name='{names.BASE_LINK}']")
    free = None if base is None else base.find("freejoint")
    if base is None or free is None:
        raise RuntimeError("build_mjcf no longer makes a free-floating base_Link")
    base.remove(free)
    slide = {"name": BASE_JOINT, "type": "slide", "axis": "1 0 0"}
    base.insert(0, ET.Element("joint", slide, armature=f"{BASE_ARMATURE:g}"))
    for key in root.iter("keyframe"):  # its qpos has the free joint's 7 numbers
        root.remove(key)
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    for name, angle in q0.items():
        model.qpos0[model.joint(name).qposadr[0]] = angle
    return model, edge_x


def run_jig(
    spec: RobotSpec,
    instruction: Instruction,
    *,
    trigger_threshold: float = 30.0,
    trigger_frames: int = 3,
    riser_force_limit: float = 20.0,
    settle_time: float = 0.3,
    grace_time: float = 0.1,
    time_limit: float = 4.0,
    approach_time: float = 0.3,
    height_tolerance: float = 0.005,
) -> JigResult:
    """Play ``instruction`` on its leg when the wheel meets the riser; score the landing.

    Args:
        spec: The robot (its PD gains, torque limits and default pose are used).
        instruction: The lift; its step, speed and leg set the experiment.
        trigger_threshold: xy contact force above which a frame counts as contact [N]
            (paper: 30 N).
        trigger_frames: Consecutive 50 Hz frames of contact that fire the trigger (paper: 3).
        riser_force_limit: Largest xy force the lifted wheel may feel after the grace period
            [N]. 20 N: below the trigger threshold (what the trigger would not call contact) and
            above rolling on flat ground (under 10 N here after start-up).
        settle_time: Time the run goes on after the instruction ends [s]; 0.3 s lets the wheel
            land and roll without reaching the second riser (at 0.5 m/s on a 0.30 m tread).
        grace_time: Time after the trigger during which the wheel may still push [s].
        time_limit: Longest simulated time [s].
        approach_time: Rolling time from the start to the first contact [s].
        height_tolerance: Allowed |wheel-centre z - (h + r)| at the end [m] (the tyre sinks
            about 1 mm).

    Returns:
        The measurements (deterministic: same inputs, same result).

    Raises:
        InvalidValueError: An argument out of range (see also :func:`build_jig_model`).
    """
    _check("trigger_threshold", trigger_threshold, trigger_threshold > 0, "> 0 N")
    _check("trigger_frames", trigger_frames, trigger_frames >= 1, "an integer >= 1")
    for name, value in (("settle_time", settle_time), ("grace_time", grace_time)):
        _check(name, value, value >= 0, ">= 0 s")
    _check("time_limit", time_limit, time_limit > 0, "> 0 s")
    model, edge_x = build_jig_model(spec, instruction, approach_time)
    data = mujoco.MjData(model)
    side, r, h, v = instruction.leg, spec.wheel_radius, instruction.step.height, instruction.speed
    dt = model.opt.timestep
    q0 = default_joint_angles(spec)
    leg_joints = list(names.LEG_JOINT_NAMES)
    wheel_joints = list(names.WHEEL_JOINT_NAMES)
    leg_q = np.array([model.joint(n).qposadr[0] for n in leg_joints])
    leg_v = np.array([model.joint(n).dofadr[0] for n in leg_joints])
    wheel_v = np.array([model.joint(n).dofadr[0] for n in wheel_joints])
    leg_act = np.array([model.actuator(n).id for n in leg_joints])
    wheel_act = np.array([model.actuator(n).id for n in wheel_joints])
    limit = model.actuator_ctrlrange[:, 1]
    base_q, base_v = model.joint(BASE_JOINT).qposadr[0], model.joint(BASE_JOINT).dofadr[0]
    roles = {role: leg_joints.index(instruction.joints[role]) for role in ("hip", "knee")}
    sensor = model.sensor(names.wheel_contact_sensor(side)).adr[0]  # type: ignore[arg-type]
    wheel_body = model.body(names.link_name("wheel", side)).id  # type: ignore[arg-type]
    default = np.array([q0[n] for n in leg_joints])
    target = default.copy()
    data.qvel[base_v] = v
    data.qvel[wheel_v] = v / r
    mujoco.mj_forward(model, data)

    frames_on, t_trigger = 0, None
    before, riser, speeds, torques = 0.0, 0.0, np.zeros(2), np.zeros(2)
    path: list[tuple[float, float]] = []
    end = time_limit
    tread = instruction.step.tread
    # Beyond this the wheel would meet the second riser: the landing is over, stop there.
    x_stop = edge_x + tread - contact_offset(r, h) - STOP_MARGIN
    steps = 0
    while data.time < end - 0.5 * dt and data.xpos[wheel_body, 0] < x_stop:
        force_xy = float(np.hypot(*data.sensordata[sensor : sensor + 2]))
        lifting = t_trigger is not None
        if steps % DECIMATION == 0:
            frames_on = frames_on + 1 if force_xy > trigger_threshold else 0
            if not lifting and frames_on >= trigger_frames:
                t_trigger = data.time
                end = min(time_limit, t_trigger + instruction.duration + settle_time)
            if t_trigger is not None:
                hip, knee = instruction.offsets_at(data.time - t_trigger)
                target[roles["hip"]] = default[roles["hip"]] + hip
                target[roles["knee"]] = default[roles["knee"]] + knee
        tau = spec.leg_kp * (target - data.qpos[leg_q]) - spec.leg_kd * data.qvel[leg_v]
        data.ctrl[leg_act] = np.clip(tau, -limit[leg_act], limit[leg_act])
        tau_w = spec.wheel_kd * (v / r - data.qvel[wheel_v])
        data.ctrl[wheel_act] = np.clip(tau_w, -limit[wheel_act], limit[wheel_act])
        if t_trigger is None:
            before = max(before, force_xy)
        else:
            idx = list(roles.values())
            speeds = np.maximum(speeds, np.abs(data.qvel[leg_v[idx]]))
            torques = np.maximum(torques, np.abs(data.ctrl[leg_act[idx]]))
            if data.time >= t_trigger + grace_time - 1e-9:
                riser = max(riser, force_xy)
                path.append((data.xpos[wheel_body, 0], data.xpos[wheel_body, 2]))
        mujoco.mj_step(model, data)
        # Kinematic drive: the 1e6 kg slide barely moves off the plan; put it back exactly.
        data.qpos[base_q], data.qvel[base_v] = v * data.time, v
        mujoco.mj_forward(model, data)  # sensors and poses of the new state, no one-step lag
        steps += 1

    wheel_x, wheel_z = (float(c) for c in data.xpos[wheel_body, [0, 2]])
    stable = bool(np.all(np.isfinite(data.qpos)))
    clearance = None
    if path:
        xs, zs = np.array(path).T
        clearance = float(wheel_step_clearance(xs, zs, r, h, edge_x, tread).min())
    on_tread = abs(wheel_z - (h + r)) <= height_tolerance and wheel_x > edge_x
    return JigResult(
        cleared=t_trigger is not None and stable and on_tread and riser <= riser_force_limit,
        triggered=t_trigger is not None,
        trigger_time=t_trigger,
        final_wheel_height=wheel_z - r,
        final_wheel_x_past_edge=wheel_x - edge_x,
        max_riser_force=riser,
        max_force_before_trigger=before,
        max_joint_speed={"hip": float(speeds[0]), "knee": float(speeds[1])},
        max_torque={"hip": float(torques[0]), "knee": float(torques[1])},
        min_clearance=clearance,
        edge_x=edge_x,
        step_height=h,
        tread=instruction.step.tread,
        speed=v,
        sim_time=float(data.time),
    )


def highest_cleared_step(
    spec: RobotSpec,
    make_instruction: Callable[[float], Instruction],
    heights: Sequence[float],
    **jig_options: Any,
) -> dict[str, Any]:
    """Run the jig per step height; report every result and the highest height cleared.

    Args:
        spec: The robot.
        make_instruction: Step height [m] -> the instruction to check; a ``CtbcError`` it
            raises (e.g. an infeasible optimized lift) is recorded for that height.
        heights: Step heights to try [m].
        **jig_options: Passed to :func:`run_jig`.

    Returns:
        JSON-ready ``{"results": [{"height", "result" | "error"}], "cleared": [heights],
        "highest_cleared": float | None}``.
    """
    results: list[dict[str, Any]] = []
    cleared: list[float] = []
    for height in heights:
        try:
            result = run_jig(spec, make_instruction(float(height)), **jig_options)
        except CtbcError as exc:
            results.append({"height": float(height), "error": str(exc)})
            continue
        results.append({"height": float(height), "result": result.to_dict()})
        if result.cleared:
            cleared.append(float(height))
    return {
        "results": results,
        "cleared": cleared,
        "highest_cleared": max(cleared) if cleared else None,
    }
