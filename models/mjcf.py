"""MJCF of a ``RobotSpec`` (for MuJoCo), serialised from :func:`models.kinematic_tree.robot_tree`.

What the env needs is in the model: a free-floating base with an IMU site (gyro, orientation
quaternion, accelerometer, local linear velocity), joint position and velocity sensors for the
robot's joints in its layout's order (``spec.layout``; LimX's 8 for the presets), one net
contact-force sensor per wheel (the force the world exerts on the wheel, world frame), torque
motors with the spec's effort limits as control ranges (the PD law lives in the env), and a
``home`` keyframe standing on flat ground at the default pose.

Contact settings: robot geoms use ``contype=2, conaffinity=1`` (no self-collision, they collide
with terrain geoms that keep MuJoCo's defaults); wheel cylinders have priority 1 so the tyre's
friction and softness (``solref = (tyre_timeconst, tyre_dampratio)``) decide a wheel contact
whatever the ground; ``multiccd`` gives a flat-lying cylinder several contact points on a box
tread instead of one that wanders across its width.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence

from models import names
from models.kinematic_tree import default_joint_angles, robot_tree, standing_height
from models.robot_spec import RobotSpec

#: Physics step of the generated models [s]: 200 Hz, as LimX's config (FACTS.md).
DEFAULT_TIMESTEP = 0.005
ROBOT_CLASS = "robot"
WHEEL_CLASS = "wheel"


def _fmt(values: Sequence[float]) -> str:
    return " ".join(f"{float(v):.12g}" for v in values)


def _defaults(root: ET.Element, spec: RobotSpec) -> None:
    default = ET.SubElement(root, "default")
    robot = ET.SubElement(default, "default", {"class": ROBOT_CLASS})
    ET.SubElement(
        robot, "geom", contype="2", conaffinity="1", condim="3", group="1", rgba="0.6 0.6 0.65 1"
    )
    ET.SubElement(robot, "joint", damping="0", frictionloss="0")
    wheel = ET.SubElement(robot, "default", {"class": WHEEL_CLASS})
    ET.SubElement(
        wheel,
        "geom",
        priority="1",
        friction=_fmt((spec.tyre_friction, 0.005, 0.0001)),
        solref=_fmt((spec.tyre_timeconst, spec.tyre_dampratio)),
        solimp="0.9 0.95 0.001",
        rgba="0.15 0.15 0.15 1",
    )


def _geom(parent: ET.Element, geom: object) -> None:
    from models.kinematic_tree import Geom

    assert isinstance(geom, Geom)
    if geom.kind == "box":
        ET.SubElement(
            parent,
            "geom",
            name=geom.name,
            type="box",
            pos=_fmt(geom.centre),
            size=_fmt([s / 2 for s in geom.size]),
        )
    elif geom.kind == "capsule":
        ET.SubElement(
            parent,
            "geom",
            name=geom.name,
            type="capsule",
            fromto=_fmt((*geom.start, *geom.end)),
            size=f"{geom.radius:.12g}",
        )
    else:
        ET.SubElement(
            parent,
            "geom",
            {"class": WHEEL_CLASS},
            name=geom.name,
            type="cylinder",
            pos=_fmt(geom.centre),
            zaxis="0 1 0",
            size=_fmt((geom.radius, geom.length / 2)),
        )


def _robot_body(worldbody: ET.Element, spec: RobotSpec, base_height: float) -> None:
    elements: dict[str, ET.Element] = {}
    for body in robot_tree(spec):
        if body.parent is None:
            el = ET.SubElement(
                worldbody,
                "body",
                {"childclass": ROBOT_CLASS},
                name=body.name,
                pos=_fmt((0.0, 0.0, base_height)),
            )
            ET.SubElement(el, "freejoint", name=names.FREE_JOINT)
            ET.SubElement(el, "site", name=names.IMU_SITE, pos="0 0 0", size="0.01")
        else:
            el = ET.SubElement(elements[body.parent], "body", name=body.name, pos=_fmt(body.pos))
        elements[body.name] = el
        ET.SubElement(
            el,
            "inertial",
            pos=_fmt(body.inertial.com),
            mass=f"{body.inertial.mass:.12g}",
            diaginertia=_fmt(body.inertial.inertia),
        )
        if body.joint is not None:
            attrs = {
                "name": body.joint.name,
                "axis": _fmt(body.joint.axis),
                "armature": f"{body.joint.armature:.12g}",
            }
            if body.joint.range is not None:
                attrs["range"] = _fmt(body.joint.range)
            ET.SubElement(el, "joint", attrs)
        for geom in body.geoms:
            _geom(el, geom)


def _actuators_and_sensors(root: ET.Element, spec: RobotSpec, actuators: str, history: int) -> None:
    tree = {b.joint.name: b.joint for b in robot_tree(spec) if b.joint is not None}
    layout = spec.layout
    actuator = ET.SubElement(root, "actuator")
    for name in layout.joint_names:
        limit = _fmt((-tree[name].torque_limit, tree[name].torque_limit))
        if actuators == "motor":
            ET.SubElement(actuator, "motor", name=name, joint=name, ctrlrange=limit)
            continue
        attrs = {"name": name, "joint": name, "forcerange": limit}
        if history:
            attrs["nsample"] = str(history)
        if name in layout.wheel_joint_names:
            attrs.update(kv=f"{spec.wheel_kd:.12g}")
            ET.SubElement(actuator, "velocity", attrs)
        else:
            attrs.update(kp=f"{spec.leg_kp:.12g}", kv=f"{spec.leg_kd:.12g}")
            ET.SubElement(actuator, "position", attrs)
    sensor = ET.SubElement(root, "sensor")
    ET.SubElement(sensor, "gyro", name=names.GYRO_SENSOR, site=names.IMU_SITE)
    ET.SubElement(
        sensor, "framequat", name=names.ORIENTATION_SENSOR, objtype="site", objname=names.IMU_SITE
    )
    ET.SubElement(sensor, "accelerometer", name=names.ACCELEROMETER_SENSOR, site=names.IMU_SITE)
    ET.SubElement(sensor, "velocimeter", name=names.BASE_LINVEL_SENSOR, site=names.IMU_SITE)
    for name in layout.joint_names:
        ET.SubElement(sensor, "jointpos", name=names.sensor_name("jointpos", name), joint=name)
    for name in layout.joint_names:
        ET.SubElement(sensor, "jointvel", name=names.sensor_name("jointvel", name), joint=name)

    def contact(name: str, body: str, **attrs: str) -> None:
        ET.SubElement(sensor, "contact", {"name": name, "body2": body, **attrs})

    for body in layout.penalised_bodies:
        contact(names.body_contact_sensor(body), body, data="force", reduce="netforce")
    wheels = [(side, names.link_name("wheel", side)) for side in names.SIDES]
    for side, wheel in wheels:
        contact(names.wheel_contact_sensor(side), wheel, data="force", reduce="netforce")
    for side, wheel in wheels:
        contact(
            names.wheel_normal_sensor(side),
            wheel,
            data="force normal",
            reduce="maxforce",
            num=str(names.WHEEL_NORMAL_CONTACTS),
        )


def _floor(root: ET.Element, worldbody: ET.Element) -> None:
    asset = root.find("asset")
    if asset is None:
        asset = ET.SubElement(root, "asset")
    ET.SubElement(
        asset,
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        width="512",
        height="512",
        rgb1="0.25 0.28 0.32",
        rgb2="0.35 0.38 0.42",
    )
    ET.SubElement(
        asset, "material", name="grid", texture="grid", texrepeat="8 8", reflectance="0.1"
    )
    ET.SubElement(
        worldbody, "geom", name=names.FLOOR_GEOM, type="plane", size="0 0 0.05", material="grid"
    )


def build_mjcf(
    spec: RobotSpec,
    *,
    floor: bool = True,
    timestep: float = DEFAULT_TIMESTEP,
    world_geoms: Sequence[ET.Element] = (),
    assets: Sequence[ET.Element] = (),
    base_height_offset: float = 0.0,
    actuators: str = "motor",
    max_delay: float = 0.0,
) -> str:
    """The robot's MJCF as a string.

    Args:
        spec: The robot.
        floor: Add an infinite ground plane at z = 0.
        timestep: Physics step [s].
        world_geoms: Extra ``<geom>`` (or ``<body>``) elements for the worldbody, e.g. terrain.
        assets: Extra ``<asset>`` children (e.g. terrain height fields).
        base_height_offset: Added to the standing height of the initial base position [m].
        actuators: ``"motor"``: torque motors (ctrl = torque, clipped to the limits; the caller
            runs the PD law). ``"pd"``: the spec's PD law inside MuJoCo, at every physics step:
            position servos on the legs (``kp``, ``kv`` = leg_kd; ctrl = target angle) and
            velocity servos on the wheels (``kv`` = wheel_kd; ctrl = target speed), forces
            clamped to the torque limits.
        max_delay: Longest per-simulation actuator delay the model must hold history for [s]
            (``"pd"`` only; the delay itself is set per simulation, ``actuator_delay``).
    """
    if actuators not in ("motor", "pd"):
        from models.errors import InvalidValueError

        raise InvalidValueError("actuators", actuators, '"motor" or "pd"')
    root = ET.Element("mujoco", model=spec.name)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    option = ET.SubElement(root, "option", timestep=f"{timestep:.12g}", integrator="implicitfast")
    ET.SubElement(option, "flag", multiccd="enable")
    ET.SubElement(root, "visual").append(ET.Element("headlight", diffuse="0.7 0.7 0.7"))
    _defaults(root, spec)
    asset = ET.SubElement(root, "asset")
    for a in assets:
        asset.append(a)
    worldbody = ET.SubElement(root, "worldbody")
    ET.SubElement(worldbody, "light", pos="0 0 4", dir="0 0 -1", directional="true")
    if floor:
        _floor(root, worldbody)
    for g in world_geoms:
        worldbody.append(g)
    height = standing_height(spec) + base_height_offset
    _robot_body(worldbody, spec, height)
    history = math.ceil(max_delay / timestep) + 2 if actuators == "pd" and max_delay > 0 else 0
    _actuators_and_sensors(root, spec, actuators, history)
    q = default_joint_angles(spec)
    keyframe = ET.SubElement(root, "keyframe")
    qpos = [0.0, 0.0, height, 1.0, 0.0, 0.0, 0.0] + [q[n] for n in _joint_order_in_tree(spec)]
    ET.SubElement(keyframe, "key", name="home", qpos=_fmt(qpos))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _joint_order_in_tree(spec: RobotSpec) -> list[str]:
    """Joint names in MuJoCo's qpos order (depth-first body order of the tree)."""
    return [b.joint.name for b in robot_tree(spec) if b.joint is not None]
