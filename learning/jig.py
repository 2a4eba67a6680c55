"""Instruction check ("jig"): one leg plays an instruction at a step, the base driven along x.

The protocol of ARCHITECTURE.md ("Instruction check"), deterministic and without learning, so it
compares instructions alone. The robot of a spec starts at the default pose in front of a
staircase of the instruction's height and tread; the base moves at the instruction's speed along
+x at the standing height, pitch zero. Both legs run the spec's PD law every physics step
(``tau = kp (q* - q) - kd qd`` on the legs, ``tau = kd_w (v / r - qd)`` on the wheels, clipped to
the torque limits); targets change at 50 Hz. When the instruction leg's wheel pushes on the riser
(xy contact force above ``JIG_TRIGGER_THRESHOLD`` on 3 consecutive frames, the paper's 3-frame
window) its hip and knee targets become the default pose plus the instruction's PD-target
offsets (``Instruction.targets_at``). The result says whether the
wheel ends on the first tread without pushing on the riser after a short grace period.

How the base is driven: the free joint becomes one slide joint along x with a huge armature
(``BASE_ARMATURE``) whose position and velocity are reset to ``v t`` and ``v`` after every step.
A mocap base was tried first: MuJoCo gives mocap bodies (and so their children) no velocity from
the mocap motion, so the wheel's spin reads as slip and it skids on friction (the flat-ground xy
force jumped between 0 and 25 N). A free base welded to a mocap body rolls correctly, but the soft
weld trails its target by about 7 mm at 0.5 m/s and gives under impacts. The slide joint has the
true velocity (contacts see rolling) and, at 1e6 kg, does not feel the legs.

What the kinematic base means for the numbers: only the leg's PD compliance presses a blocked
wheel onto the riser (a free robot adds its body's inertia), so the xy force builds slowly and
the trigger can fire well after the first contact; an unloaded wheel spinning against a riser
climbs it on friction, so the wheel often ends on the tread anyway and the riser force is what
tells a clean lift from a dragged one. That force is taken from the contacts at the riser and its
edge, not from the wheel's net force: a wheel that lands while its leg still swings forward skids
on the tread (up to about 100 N of friction here), which is a landing fault, not riser contact;
``max_horizontal_force`` reports it. The other leg keeps the default pose; its wheel meets the
riser too and is dragged, which the scored leg cannot feel (no self-collision).
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any, cast

import mujoco
import numpy as np

from controllers.clearance import contact_offset, wheel_step_clearance
from controllers.defaults import JIG_TRIGGER_THRESHOLD as JIG_TRIGGER_THRESHOLD  # [N], run_jig
from controllers.instruction import Instruction
from models import names
from models.errors import CtbcError, InvalidValueError
from models.kinematic_tree import body_poses, default_joint_angles, robot_tree
from models.mjcf import build_mjcf
from models.names import Side
from models.robot_spec import RobotSpec
from models.terrain_mjcf import terrain_elements
from models.terrain_shapes import Stairs

BASE_JOINT = "jig_base_x"
#: Reflected inertia of the base slide joint [kg]: the legs' forces move it by < 1 um per step.
BASE_ARMATURE = 1e6
#: Physics steps per target update (200 Hz / 4 = 50 Hz, LimX's decimation, FACTS.md).
DECIMATION = 4
#: Steps of the jig staircase and its width [m] (both wheels meet it).
STAIR_COUNT = 3
STAIR_WIDTH = 1.0
#: The run stops when the lifted wheel comes this close to the second riser [m].
STOP_MARGIN = 0.02
#: Contacts within this distance past the riser plane count as riser (or edge) contacts [m].
EDGE_BAND = 0.005
TERRAIN_PREFIX = "jig_"


@dataclass(frozen=True)
class JigResult:
    """Outcome of one :func:`run_jig` (world frame, x forward, z up).

    Attributes:
        cleared: Triggered, the lifted wheel ends on the first tread (centre within the height
            tolerance of ``h + r``, past the edge) and ``max_riser_force`` is within the limit.
        triggered: The contact trigger fired on the instruction's leg.
        trigger_time: When it fired [s] (``None`` if it did not).
        end_reason: ``"settled"`` (instruction end + settle time), ``"second riser"`` (the
            wheel came near the next riser) or ``"time limit"``.
        final_wheel_height: Lifted wheel's bottom (centre z minus r) at the end [m].
        final_wheel_x_past_edge: Its centre x minus the first riser's x at the end [m].
        max_riser_force: Largest |xy| of the force the first riser and its edge exert on it
            after trigger + grace time [N] (contacts within ``EDGE_BAND`` of the riser plane).
        max_horizontal_force: Largest |xy| of its net contact-sensor force after trigger + grace
            time [N]; also counts tread friction, e.g. a wheel landing faster than it spins.
        max_force_before_trigger: Largest xy contact force on it before the trigger [N].
        max_joint_speed: ``{"hip", "knee"}`` largest |speed| of that leg after the trigger
            [rad/s].
        max_torque: ``{"hip", "knee"}`` largest |applied torque| after the trigger [N m].
        min_clearance: Smallest signed wheel-to-step distance of the simulated wheel centre after
            trigger + grace (negative: the tyre sinks in) [m]; ``None`` without a trigger.
        edge_x: World x of the first riser [m].
        step_height: Riser height [m].
        tread: Tread depth [m].
        speed: Base speed [m/s].
        sim_time: Simulated time [s].
        on_tread: The lifted wheel ends over the first tread, resting on it (centre within the
            height tolerance of ``h + r``, past the edge).
        touchdown_speed: Downward speed of the lifted wheel's centre [m/s] in the physics step
            before it first touches the tread (a contact past the riser plane by more than
            ``EDGE_BAND``) after the trigger; ``None`` if it never does.
        touchdown_past_edge: The lifted wheel centre's x minus the first riser's x at that
            first tread touch [m] (> 0: over the tread); ``None`` if it never does.
    """

    cleared: bool
    triggered: bool
    trigger_time: float | None
    end_reason: str
    final_wheel_height: float
    final_wheel_x_past_edge: float
    max_riser_force: float
    max_horizontal_force: float
    max_force_before_trigger: float
    max_joint_speed: dict[str, float]
    max_torque: dict[str, float]
    min_clearance: float | None
    edge_x: float
    step_height: float
    tread: float
    speed: float
    sim_time: float
    on_tread: bool = False
    touchdown_speed: float | None = None
    touchdown_past_edge: float | None = None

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
    """The jig's MuJoCo model (initial state: default pose, base x = 0) and its riser x [m].

    The first riser stands where the wheel, rolling from base x = 0 at ``instruction.speed``,
    touches it after ``approach_time`` [s]: ``x = c_x + v t_a + d_c`` with ``c_x`` the wheel
    centre's x in the base frame and ``d_c`` from :func:`controllers.clearance.contact_offset`.

    Raises:
        InvalidValueError: A non-positive speed or approach time, or an instruction planned for
            another wheel radius or joint set.
    """
    r, step, side = spec.wheel_radius, instruction.step, cast(Side, instruction.leg)
    _check("speed", instruction.speed, instruction.speed > 0, "> 0 m/s (the jig drives the base)")
    _check("approach_time", approach_time, approach_time > 0, "> 0 s")
    if abs(instruction.wheel_radius - r) > 1e-9:
        raise InvalidValueError(
            "wheel_radius",
            instruction.wheel_radius,
            f"the spec's wheel radius {r} m",
            "build the instruction for this robot (or pass the spec it was built for)",
        )
    expected = {kind: names.joint_name(kind, side) for kind in ("hip", "knee")}
    if any(instruction.joints.get(kind) != joint for kind, joint in expected.items()):
        raise InvalidValueError("joints", instruction.joints, f"the spec's joints {expected}")
    q0 = default_joint_angles(spec)
    wheel_x = float(body_poses(robot_tree(spec), q0)[names.link_name("wheel", side)][1][0])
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
    terrain = terrain_elements(stairs, prefix=TERRAIN_PREFIX, include_ground=True)
    xml = build_mjcf(spec, floor=False, world_geoms=terrain.geoms, assets=terrain.assets)
    root = ET.fromstring(xml)
    base = root.find(f"worldbody/body[@name='{names.BASE_LINK}']")
    free = None if base is None else base.find("freejoint")
    if base is None or free is None:
        raise RuntimeError(f"build_mjcf made no free-floating {names.BASE_LINK}")
    base.remove(free)
    slide = {"name": BASE_JOINT, "type": "slide", "axis": "1 0 0"}
    base.insert(0, ET.Element("joint", slide, armature=f"{BASE_ARMATURE:g}"))
    for keyframe in root.findall("keyframe"):  # its qpos is laid out for the free joint
        root.remove(keyframe)
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    for name, angle in q0.items():
        model.qpos0[model.joint(name).qposadr[0]] = angle
    return model, edge_x


def _riser_force_xy(
    model: mujoco.MjModel, data: mujoco.MjData, wheel_geom: int, ground: int, edge_x: float
) -> float:
    """|xy| of the summed force [N] the step boxes exert on the wheel at the first riser or edge.

    Contacts with the ground plane and with treads (further than ``EDGE_BAND`` past the riser
    plane) do not count: friction on a tread at landing is not riser contact.
    """
    total = np.zeros(3)
    wrench = np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        pair = (contact.geom1, contact.geom2)
        if wheel_geom not in pair or ground in pair or contact.pos[0] > edge_x + EDGE_BAND:
            continue
        mujoco.mj_contactForce(model, data, i, wrench)
        # Contact frame rows are the normal and tangents; the force acts on geom2 along +normal.
        force = contact.frame.reshape(3, 3).T @ wrench[:3]
        total += force if contact.geom2 == wheel_geom else -force
    return float(np.hypot(total[0], total[1]))


def _touches_tread(data: mujoco.MjData, wheel_geom: int, ground: int, edge_x: float) -> bool:
    """Whether the wheel touches a step box past the riser plane (the tread, not the edge)."""
    for i in range(data.ncon):
        contact = data.contact[i]
        pair = (contact.geom1, contact.geom2)
        if wheel_geom in pair and ground not in pair and contact.pos[0] > edge_x + EDGE_BAND:
            return True
    return False


def run_jig(
    spec: RobotSpec,
    instruction: Instruction,
    *,
    trigger_threshold: float = JIG_TRIGGER_THRESHOLD,
    trigger_frames: int = 3,
    riser_force_limit: float = 20.0,
    settle_time: float = 0.3,
    grace_time: float = 0.1,
    time_limit: float = 4.0,
    approach_time: float = 0.3,
    height_tolerance: float = 0.005,
    trace: list[tuple[float, float, float]] | None = None,
) -> JigResult:
    """Play ``instruction`` on its leg when its wheel meets the riser; score the landing.

    Args:
        spec: The robot (PD gains, torque limits, default pose).
        instruction: The lift; its step, speed and leg set the experiment.
        trigger_threshold: xy contact force over which a 50 Hz frame counts as contact [N].
            The paper's 30 N is for a free robot whose body presses a blocked wheel on the
            riser; with the jig's kinematic base only the leg's PD spring does, which stays
            near 28 N on Tron1 and fired the trigger 0.26 s after contact at 0.5 m/s (the base
            13 cm further on). 10 N fires it on the third frame of contact, as on the robot.
        trigger_frames: Consecutive contact frames that fire the trigger (paper: 3).
        riser_force_limit: Largest riser force on the lifted wheel after the grace time [N].
            20 N: below the trigger threshold, i.e. less than the trigger would call contact, and
            well above contact noise (rolling on flat ground stays under 5 N here).
        settle_time: How long the run goes on after the instruction ends [s]; it stops earlier
            when the wheel nears the second riser.
        grace_time: Time after the trigger in which the wheel may still push [s].
        time_limit: Longest simulated time [s].
        approach_time: Rolling time from the start to the first contact [s].
        height_tolerance: Allowed |wheel-centre z - (h + r)| at the end [m] (the tyre sinks
            about 1 mm).
        trace: If a list, the lifted wheel centre's ``(t, x, z)`` [s, m, m] (world frame, x
            from the first riser) is appended to it every physics step.

    Returns:
        The measurements; the same inputs give the same result.

    Raises:
        InvalidValueError: An argument out of range (and see :func:`build_jig_model`).
    """
    _check_jig_arguments(trigger_threshold, trigger_frames, settle_time, grace_time, time_limit)
    model, data, ix, edge_x = _started_jig(spec, instruction, approach_time)
    r, v = spec.wheel_radius, instruction.speed
    h, tread = instruction.step.height, instruction.step.tread
    wheel = ix.wheel
    target = ix.default.copy()

    frames_on, t_trigger, end, step = 0, None, time_limit, 0
    seen = _JigMeasures(z_before=float(data.xpos[wheel, 2]))
    x_stop = edge_x + tread - contact_offset(r, h) - STOP_MARGIN
    hip_knee = [ix.hip, ix.knee]
    while data.time < end - 0.5 * model.opt.timestep and data.xpos[wheel, 0] < x_stop:
        force_xy = float(np.hypot(*data.sensordata[ix.sensor : ix.sensor + 2]))
        if step % DECIMATION == 0:
            frames_on = frames_on + 1 if force_xy > trigger_threshold else 0
            if t_trigger is None and frames_on >= trigger_frames:
                t_trigger = data.time
                end = min(time_limit, t_trigger + instruction.duration + settle_time)
            if t_trigger is not None:
                offsets = instruction.targets_at(data.time - t_trigger)
                target[hip_knee] = ix.default[hip_knee] + np.array(offsets)
        _apply_pd(spec, ix, data, target, v / r)
        seen.step(model, data, ix, force_xy, edge_x, t_trigger, grace_time)
        seen.z_before = float(data.xpos[wheel, 2])
        _step_driven(model, data, ix, v)
        step += 1
        if trace is not None:
            trace.append((float(data.time), float(data.xpos[wheel, 0]) - edge_x,
                          float(data.xpos[wheel, 2])))  # fmt: skip
    return _jig_result(
        data, ix, seen, spec, instruction, edge_x, x_stop, (t_trigger, end, time_limit),
        height_tolerance, riser_force_limit,
    )  # fmt: skip


def _started_jig(
    spec: RobotSpec, instruction: Instruction, approach_time: float
) -> tuple[Any, Any, _JigIndices, float]:
    """The jig's model, its data already rolling at the instruction's speed, indices, edge x.

    Rolling from the start: no start-up skid. The edge is the first riser's x [m].
    """
    model, edge_x = build_jig_model(spec, instruction, approach_time)
    data = mujoco.MjData(model)
    ix = _JigIndices.of(model, spec, instruction)
    v = instruction.speed
    data.qvel[ix.base_v], data.qvel[ix.wheel_v] = v, v / spec.wheel_radius
    mujoco.mj_forward(model, data)
    return model, data, ix, edge_x


def _check_jig_arguments(
    trigger_threshold: float,
    trigger_frames: int,
    settle_time: float,
    grace_time: float,
    time_limit: float,
) -> None:
    _check("trigger_threshold", trigger_threshold, trigger_threshold > 0, "> 0 N")
    _check("trigger_frames", trigger_frames, trigger_frames >= 1, "an integer >= 1")
    for name, value in (("settle_time", settle_time), ("grace_time", grace_time)):
        _check(name, value, value >= 0, ">= 0 s")
    _check("time_limit", time_limit, time_limit > 0, "> 0 s")


def _step_driven(model: Any, data: Any, ix: _JigIndices, speed: float) -> None:
    """One physics step with the base driven exactly at ``speed``, sensors of the new state."""
    mujoco.mj_step(model, data)
    data.qpos[ix.base_q], data.qvel[ix.base_v] = speed * data.time, speed
    mujoco.mj_forward(model, data)  # no one-step lag


@dataclass(frozen=True)
class _JigIndices:
    """Where the jig's joints, actuators, sensor and geoms are in its MuJoCo model."""

    leg_q: np.ndarray
    leg_v: np.ndarray
    wheel_v: np.ndarray
    leg_act: np.ndarray
    wheel_act: np.ndarray
    limit: np.ndarray
    base_q: int
    base_v: int
    hip: int
    knee: int
    sensor: int
    wheel: int
    wheel_geom: int
    ground: int
    default: np.ndarray

    @staticmethod
    def of(model: Any, spec: RobotSpec, instruction: Instruction) -> _JigIndices:
        side = cast(Side, instruction.leg)
        layout = spec.layout
        legs, wheels = list(layout.leg_joint_names), list(layout.wheel_joint_names)
        return _JigIndices(
            leg_q=np.array([model.joint(n).qposadr[0] for n in legs]),
            leg_v=np.array([model.joint(n).dofadr[0] for n in legs]),
            wheel_v=np.array([model.joint(n).dofadr[0] for n in wheels]),
            leg_act=np.array([model.actuator(n).id for n in legs]),
            wheel_act=np.array([model.actuator(n).id for n in wheels]),
            limit=model.actuator_ctrlrange[:, 1],
            base_q=model.joint(BASE_JOINT).qposadr[0],
            base_v=model.joint(BASE_JOINT).dofadr[0],
            hip=legs.index(instruction.joints["hip"]),
            knee=legs.index(instruction.joints["knee"]),
            sensor=model.sensor(names.wheel_contact_sensor(side)).adr[0],
            wheel=model.body(names.link_name("wheel", side)).id,
            wheel_geom=model.geom(names.link_name("wheel", side) + "_geom").id,
            ground=model.geom(TERRAIN_PREFIX + "ground").id,
            default=np.array([default_joint_angles(spec)[n] for n in legs]),
        )


def _apply_pd(
    spec: RobotSpec, ix: _JigIndices, data: Any, target: np.ndarray, wheel_speed: float
) -> None:
    """The robot's PD law on the legs' targets and the wheels' speed, clipped to the limits."""
    tau = spec.leg_kp * (target - data.qpos[ix.leg_q]) - spec.leg_kd * data.qvel[ix.leg_v]
    data.ctrl[ix.leg_act] = np.clip(tau, -ix.limit[ix.leg_act], ix.limit[ix.leg_act])
    tau_wheel = spec.wheel_kd * (wheel_speed - data.qvel[ix.wheel_v])
    data.ctrl[ix.wheel_act] = np.clip(tau_wheel, -ix.limit[ix.wheel_act], ix.limit[ix.wheel_act])


@dataclass
class _JigMeasures:
    """What a jig run has seen so far: forces, peak joint speeds and torques, the wheel's path."""

    z_before: float
    before: float = 0.0
    riser: float = 0.0
    horizontal: float = 0.0
    speeds: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    torques: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    path: list[tuple[float, float]] = dataclasses.field(default_factory=list)
    touchdown: float | None = None
    touchdown_x: float | None = None

    def step(
        self,
        model: Any,
        data: Any,
        ix: _JigIndices,
        force_xy: float,
        edge_x: float,
        t_trigger: float | None,
        grace_time: float,
    ) -> None:
        """One physics step: the force before the trigger, :meth:`after_trigger` after it."""
        if t_trigger is None:
            self.before = max(self.before, force_xy)
        else:
            graced = data.time >= t_trigger + grace_time - 1e-9
            self.after_trigger(model, data, ix, force_xy, edge_x, graced)

    def after_trigger(
        self, model: Any, data: Any, ix: _JigIndices, force_xy: float, edge_x: float, graced: bool
    ) -> None:
        """One physics step after the trigger (``graced``: past the grace time)."""
        hk = [ix.hip, ix.knee]
        self.speeds = np.maximum(self.speeds, np.abs(data.qvel[ix.leg_v[hk]]))
        self.torques = np.maximum(self.torques, np.abs(data.ctrl[ix.leg_act[hk]]))
        if graced:
            self.riser = max(
                self.riser, _riser_force_xy(model, data, ix.wheel_geom, ix.ground, edge_x)
            )
            self.horizontal = max(self.horizontal, force_xy)
            self.path.append((data.xpos[ix.wheel, 0], data.xpos[ix.wheel, 2]))
        if self.touchdown is None and _touches_tread(data, ix.wheel_geom, ix.ground, edge_x):
            speed_z = (float(data.xpos[ix.wheel, 2]) - self.z_before) / model.opt.timestep
            self.touchdown = max(0.0, -speed_z)
            self.touchdown_x = float(data.xpos[ix.wheel, 0]) - edge_x


def _jig_result(
    data: Any,
    ix: _JigIndices,
    seen: _JigMeasures,
    spec: RobotSpec,
    instruction: Instruction,
    edge_x: float,
    x_stop: float,
    trigger: tuple[float | None, float, float],
    height_tolerance: float,
    riser_force_limit: float,
) -> JigResult:
    """The run's measurements, scored; ``trigger`` is (trigger time, end, time limit)."""
    t_trigger, end, time_limit = trigger
    r, h, tread = spec.wheel_radius, instruction.step.height, instruction.step.tread
    wheel_x, wheel_z = float(data.xpos[ix.wheel, 0]), float(data.xpos[ix.wheel, 2])
    clearance = None
    if seen.path:
        xs, zs = np.array(seen.path).T
        clearance = float(wheel_step_clearance(xs, zs, r, h, edge_x, tread).min())
    stable = bool(np.all(np.isfinite(data.qpos)))
    on_tread = abs(wheel_z - (h + r)) <= height_tolerance and wheel_x > edge_x
    if not wheel_x < x_stop:
        reason = "second riser"
    else:
        reason = "settled" if t_trigger is not None and end < time_limit else "time limit"
    return JigResult(
        cleared=t_trigger is not None and stable and on_tread and seen.riser <= riser_force_limit,
        triggered=t_trigger is not None,
        trigger_time=t_trigger,
        end_reason=reason,
        final_wheel_height=wheel_z - r,
        final_wheel_x_past_edge=wheel_x - edge_x,
        max_riser_force=seen.riser,
        max_horizontal_force=seen.horizontal,
        max_force_before_trigger=seen.before,
        max_joint_speed={"hip": float(seen.speeds[0]), "knee": float(seen.speeds[1])},
        max_torque={"hip": float(seen.torques[0]), "knee": float(seen.torques[1])},
        min_clearance=clearance,
        edge_x=edge_x,
        step_height=h,
        tread=tread,
        speed=instruction.speed,
        sim_time=float(data.time),
        on_tread=bool(on_tread and stable),
        touchdown_speed=seen.touchdown,
        touchdown_past_edge=seen.touchdown_x,
    )


def at_step(
    instruction: Instruction, step_height: float | None = None, speed: float | None = None
) -> Instruction:
    """The same profile met at another step height [m] and/or base speed [m/s] on the jig.

    The jig builds its staircase from the instruction's step and drives at its speed; a blind
    profile (or any profile, as a what-if) is played unchanged against another riser this way.
    """
    import dataclasses

    from controllers.instruction import StepGeometry

    step = instruction.step
    if step_height is not None:
        _check("step_height", step_height, 0 < step_height <= 2.0, "0 < h <= 2 m")
        step = StepGeometry(float(step_height), step.tread, step.edge_x)
    changes: dict[str, Any] = {"step": step}
    if speed is not None:
        changes["speed"] = float(speed)
    return dataclasses.replace(instruction, **changes)


def highest_cleared_step(
    spec: RobotSpec,
    make_instruction: Callable[[float], Instruction],
    heights: Sequence[float],
    **jig_options: Any,
) -> dict[str, Any]:
    """Run the jig per step height; report every result and the highest height cleared.

    Args:
        spec: The robot.
        make_instruction: Step height [m] -> the instruction to check. A ``CtbcError`` it
            raises (e.g. an infeasible optimized lift) is recorded for that height.
        heights: Step heights to try [m].
        **jig_options: Keyword arguments of :func:`run_jig`.

    Returns:
        JSON-ready ``{"results": [{"height": h, "result": dict} or {"height": h, "error": str}],
        "cleared": [h, ...], "highest_cleared": h or None}`` [m].
    """
    results: list[dict[str, Any]] = []
    cleared: list[float] = []
    for height in map(float, heights):
        try:
            result = run_jig(spec, make_instruction(height), **jig_options)
        except CtbcError as exc:
            results.append({"height": height, "error": str(exc)})
            continue
        results.append({"height": height, "result": result.to_dict()})
        if result.cleared:
            cleared.append(height)
    return {"results": results, "cleared": cleared, "highest_cleared": max(cleared, default=None)}


def sweep_heights(
    spec: RobotSpec,
    instruction: Instruction,
    heights: Sequence[float],
    speeds: Sequence[float] | None = None,
    **jig_options: Any,
) -> dict[str, Any]:
    """Play one profile against every step height (and base speed): a blind profile's table.

    Args:
        spec: The robot.
        instruction: The profile, played unchanged (:func:`at_step`) at each height.
        heights: Riser heights [m].
        speeds: Base speeds [m/s] (default: the instruction's own).
        **jig_options: Keyword arguments of :func:`run_jig`.

    Returns:
        JSON-ready ``{"rows": [{"height", "speed", "cleared", "on_tread", "touchdown_speed",
        "touchdown_past_edge", "max_riser_force", "trigger_delay", "end_reason"}], "cleared":
        count, "runs": count, "planned_trigger_delay": s or None}`` (lengths in m, speeds in
        m/s, forces in N, times in s). ``trigger_delay`` is the time from the first riser
        contact (``approach_time``) to the trigger; a blind profile is planned for a delay of
        its ``pre_trigger_time`` (``planned_trigger_delay``), the trigger's window and the
        actuator delay.
    """
    approach = float(jig_options.get("approach_time", 0.3))
    problem = instruction.params.get("problem", {})
    rows: list[dict[str, Any]] = []
    for speed in [instruction.speed] if speeds is None else [float(v) for v in speeds]:
        for height in map(float, heights):
            result = run_jig(spec, at_step(instruction, height, speed), **jig_options)
            rows.append(
                {
                    "height": height,
                    "speed": speed,
                    "cleared": result.cleared,
                    "on_tread": result.on_tread,
                    "touchdown_speed": result.touchdown_speed,
                    "touchdown_past_edge": result.touchdown_past_edge,
                    "max_riser_force": result.max_riser_force,
                    "trigger_delay": None
                    if result.trigger_time is None
                    else round(result.trigger_time - approach, 4),
                    "end_reason": result.end_reason,
                }
            )
    return {
        "rows": rows,
        "cleared": sum(r["cleared"] for r in rows),
        "runs": len(rows),
        "planned_trigger_delay": problem.get("pre_trigger_time"),
    }


def sweep_markdown(sweep: dict[str, Any]) -> str:
    """The sweep as a Markdown table, one row per height and speed."""

    def number(value: float | None, digits: int = 3) -> str:
        return "-" if value is None else f"{value:.{digits}f}"

    lines = [
        "| height [m] | speed [m/s] | cleared | on tread | touchdown speed [m/s] "
        "| past edge at touchdown [m] | riser force [N] | trigger after contact [s] | end |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sweep["rows"]:
        lines.append(
            f"| {r['height']:g} | {r['speed']:g} | {'yes' if r['cleared'] else 'no'} | "
            f"{'yes' if r['on_tread'] else 'no'} | {number(r['touchdown_speed'], 2)} | "
            f"{number(r['touchdown_past_edge'])} | {r['max_riser_force']:.1f} | "
            f"{number(r.get('trigger_delay'), 2)} | {r['end_reason']} |"
        )
    lines.append(f"\n{sweep['cleared']} of {sweep['runs']} runs cleared.")
    if sweep.get("planned_trigger_delay") is not None:
        lines.append(
            f"The profile was planned for a trigger {sweep['planned_trigger_delay']:g} s after "
            "the first contact."
        )
    return "\n".join(lines) + "\n"


def plot_wheel_paths(
    spec: RobotSpec,
    instruction: Instruction,
    heights: Sequence[float],
    speed: float,
    path: str,
    title: str | None = None,
) -> None:
    """One profile on the jig at several step heights: the lifted wheel centre's paths.

    World frame, x from the first riser [m]; each height's step outline (riser, tread,
    second riser) and wheel path in one colour, from the trigger to the end of the run.
    Needs matplotlib.
    """
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - optional
        raise CtbcError("plotting needs matplotlib: pip install matplotlib") from exc
    fig = Figure(figsize=(7.5, 4.2), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    tread, r = instruction.step.tread, spec.wheel_radius
    for i, height in enumerate(map(float, heights)):
        trace: list[tuple[float, float, float]] = []
        result = run_jig(spec, at_step(instruction, height, speed), trace=trace)
        t, x, z = np.array(trace).T
        after = t >= (result.trigger_time or 0.0) - 0.05
        colour = f"C{i % 10}"
        step_x = [-0.3, 0.0, 0.0, tread, tread, tread + 0.1]
        step_z = [0.0, 0.0, height, height, 2 * height, 2 * height]
        ax.plot(step_x, step_z, color=colour, lw=0.8, alpha=0.6)
        label = f"{100 * height:g} cm: {'clears' if result.cleared else 'fails'}"
        ax.plot(x[after], z[after], color=colour, lw=1.6, label=label)
    ax.set_aspect("equal")
    ax.set_xlabel("wheel centre x from the riser [m]")
    ax.set_ylabel("wheel centre z [m]")
    ax.set_title(title or f"{spec.name}: one profile at {speed:g} m/s, r = {r:g} m")
    ax.legend(fontsize=7, loc="upper left", ncol=2)
    fig.savefig(path, dpi=120)
