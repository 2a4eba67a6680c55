"""The robot as a neutral tree of bodies, built once from a spec's fields (``RobotFields``).

Both writers (:mod:`models.urdf` for Pinocchio, :mod:`models.mjcf` for MuJoCo) serialise this
tree and nothing else, so the two models cannot drift apart. Frames: every body frame sits at its
joint's origin, parallel to the base frame at the zero configuration (no rotated joint origins),
so a body is placed by a translation ``pos`` in its parent's frame.

Collision shapes per leg: a capsule over the abad link (where the leg has one), a capsule over
the thigh, a capsule over the shank that stops inside the wheel circle (at ``wheel_radius -
leg_link_radius`` from the wheel centre, so it never touches a step edge the wheel rolls over)
and the wheel cylinder.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from models import names
from models.names import Side
from models.robot_fields import RobotFields, Vec3


@dataclass(frozen=True)
class Inertial:
    """Mass properties of a body.

    Mass [kg], CoM in the body frame [m], principal inertia aligned with the body frame [kg m^2].
    """

    mass: float
    com: Vec3
    inertia: Vec3


@dataclass(frozen=True)
class Geom:
    """A collision (and visual) shape in its body's frame.

    ``box``: ``centre`` and full ``size`` [m]. ``capsule``: segment ``start``-``end`` [m] and
    ``radius`` [m]. ``cylinder``: ``centre``, ``radius`` and full ``length`` along body y [m].
    """

    name: str
    kind: Literal["box", "capsule", "cylinder"]
    centre: Vec3 = (0.0, 0.0, 0.0)
    size: Vec3 = (0.0, 0.0, 0.0)
    start: Vec3 = (0.0, 0.0, 0.0)
    end: Vec3 = (0.0, 0.0, 0.0)
    radius: float = 0.0
    length: float = 0.0
    is_wheel: bool = False


@dataclass(frozen=True)
class Joint:
    """A 1-DoF revolute joint: ``axis`` (unit, parent frame), limits, actuator data."""

    name: str
    axis: Vec3
    range: tuple[float, float] | None
    velocity_limit: float
    torque_limit: float
    armature: float


@dataclass(frozen=True)
class Body:
    """A rigid body attached to ``parent`` by ``joint`` at ``pos`` in the parent's frame [m]."""

    name: str
    parent: str | None
    pos: Vec3
    joint: Joint | None
    inertial: Inertial
    geoms: tuple[Geom, ...]


def _scaled(v: Vec3, s: float) -> Vec3:
    return (v[0] * s, v[1] * s, v[2] * s)


def _mirror(v: Vec3, side: Side) -> Vec3:
    return v if side == "L" else (v[0], -v[1], v[2])


def _leg_joint(spec: RobotFields, kind: names.JointKind, side: Side) -> Joint:
    """One leg joint's name, axis, range (none for the wheel), limits and armature."""
    if kind == "wheel":
        return Joint(
            names.joint_name(kind, side),
            names.JOINT_AXES[kind][side],
            None,
            spec.wheel_velocity_limit,
            spec.wheel_torque_limit,
            spec.wheel_armature,
        )
    return Joint(
        names.joint_name(kind, side),
        names.JOINT_AXES[kind][side],
        names.side_range(kind, side, getattr(spec, f"{kind}_range")),
        getattr(spec, f"{kind}_velocity_limit"),
        getattr(spec, f"{kind}_torque_limit"),
        spec.leg_armature,
    )


def _leg_inertial(spec: RobotFields, kind: str, side: Side) -> Inertial:
    """A leg link's mass, centre of mass (mirrored for the right leg) and inertia."""
    return Inertial(
        getattr(spec, f"{kind}_mass"),
        _mirror(getattr(spec, f"{kind}_com"), side),
        getattr(spec, f"{kind}_inertia"),
    )


def leg_bodies(spec: RobotFields, side: Side) -> tuple[Body, ...]:
    """The bodies of one leg, base to wheel, mirrored for ``side == "R"``.

    The abad, hip, knee and wheel bodies; without abad (``leg_topology="hip-knee-wheel"``) the
    hip body hangs from the base at ``base_to_abad``.
    """
    r = spec.leg_link_radius

    def joint(kind: names.JointKind) -> Joint:
        return _leg_joint(spec, kind, side)

    def inertial(kind: str) -> Inertial:
        return _leg_inertial(spec, kind, side)

    shank = np.asarray(spec.knee_to_wheel)
    shank_len = float(np.linalg.norm(shank))
    keep = max(0.0, 1.0 - (spec.wheel_radius - r) / shank_len)
    abad, hip, knee, wheel = (names.link_name(k, side) for k in names.JOINT_KINDS)
    has_abad = spec.layout.has_abad
    upper: tuple[Body, ...] = ()
    if has_abad:
        upper = (
            Body(
                abad,
                names.BASE_LINK,
                _mirror(spec.base_to_abad, side),
                joint("abad"),
                inertial("abad"),
                (Geom(f"{abad}_geom", "capsule", end=_mirror(spec.abad_to_hip, side), radius=r),),
            ),
        )
    return (
        *upper,
        Body(
            hip,
            abad if has_abad else names.BASE_LINK,
            _mirror(spec.abad_to_hip if has_abad else spec.base_to_abad, side),
            joint("hip"),
            inertial("hip"),
            (Geom(f"{hip}_geom", "capsule", end=_mirror(spec.hip_to_knee, side), radius=r),),
        ),
        Body(
            knee,
            hip,
            _mirror(spec.hip_to_knee, side),
            joint("knee"),
            inertial("knee"),
            (
                Geom(
                    f"{knee}_geom",
                    "capsule",
                    end=_mirror(_scaled(spec.knee_to_wheel, keep), side),
                    radius=r,
                ),
            )
            if keep > 0
            else (),
        ),
        Body(
            wheel,
            knee,
            _mirror(spec.knee_to_wheel, side),
            joint("wheel"),
            Inertial(
                spec.wheel_mass,
                (0.0, 0.0, 0.0),
                (spec.wheel_inertia_radial, spec.wheel_inertia_axial, spec.wheel_inertia_radial),
            ),
            (
                Geom(
                    f"{wheel}_geom",
                    "cylinder",
                    radius=spec.wheel_radius,
                    length=spec.wheel_width,
                    is_wheel=True,
                ),
            ),
        ),
    )


def robot_tree(spec: RobotFields) -> tuple[Body, ...]:
    """Every body of the robot, parents before children: base, left leg, right leg."""
    base = Body(
        names.BASE_LINK,
        None,
        (0.0, 0.0, 0.0),
        None,
        Inertial(spec.base_mass, spec.base_com, spec.base_inertia),
        (Geom(f"{names.BASE_LINK}_geom", "box", centre=spec.base_box_centre, size=spec.base_size),),
    )
    return (base, *leg_bodies(spec, "L"), *leg_bodies(spec, "R"))


def default_joint_angles(spec: RobotFields) -> dict[str, float]:
    """Joint name -> default angle [rad] for both legs (wheels 0), mirrored per side."""
    q = {}
    for side in names.SIDES:
        for kind in spec.layout.leg_kinds:
            left = getattr(spec, f"default_{kind}")
            q[names.joint_name(kind, side)] = names.side_value(kind, side, left)
        q[names.joint_name("wheel", side)] = 0.0
    return q


def _axis_rotation(axis: Vec3, angle: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def body_poses(
    tree: tuple[Body, ...], q: dict[str, float]
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Body name -> (rotation (3, 3), position (3,)) in the base frame for joint angles ``q``."""
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for body in tree:
        if body.parent is None:
            poses[body.name] = (np.eye(3), np.zeros(3))
            continue
        rot_p, pos_p = poses[body.parent]
        pos = pos_p + rot_p @ np.asarray(body.pos)
        rot = rot_p
        if body.joint is not None:
            rot = rot_p @ _axis_rotation(body.joint.axis, q.get(body.joint.name, 0.0))
        poses[body.name] = (rot, pos)
    return poses


def _geom_lowest_z(geom: Geom, rot: np.ndarray, pos: np.ndarray) -> float:
    if geom.kind == "box":
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * (
            np.asarray(geom.size) / 2
        )
        world = (rot @ (np.asarray(geom.centre) + corners).T).T + pos
        return float(world[:, 2].min())
    if geom.kind == "capsule":
        ends = [rot @ np.asarray(p) + pos for p in (geom.start, geom.end)]
        return float(min(e[2] for e in ends) - geom.radius)
    axis = rot @ np.array([0.0, 1.0, 0.0])
    centre = rot @ np.asarray(geom.centre) + pos
    az = abs(float(axis[2]))
    return float(centre[2] - geom.length / 2 * az - geom.radius * np.sqrt(max(0.0, 1.0 - az * az)))


def lowest_points_at_default_pose(spec: RobotFields) -> dict[str, float]:
    """Lowest z [m] in the base frame at the default pose of each collision shape.

    Keyed by geom name, with both wheels together under ``"wheel"``.
    """
    tree = robot_tree(spec)
    poses = body_poses(tree, default_joint_angles(spec))
    lowest: dict[str, float] = {}
    wheel = np.inf
    for body in tree:
        rot, pos = poses[body.name]
        for geom in body.geoms:
            z = _geom_lowest_z(geom, rot, pos)
            if geom.is_wheel:
                wheel = min(wheel, z)
            else:
                lowest[geom.name] = z
    lowest["wheel"] = float(wheel)
    return lowest


def standing_height(spec: RobotFields) -> float:
    """Base-origin height above flat ground with both wheels touching, default pose [m]."""
    return -lowest_points_at_default_pose(spec)["wheel"]
