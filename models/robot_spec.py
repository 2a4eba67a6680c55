"""``RobotSpec``: one description of a wheeled biped, the single source of every model.

A spec describes the left leg; the right leg is its mirror image (``y -> -y``) with LimX's mirrored
joint axes (:mod:`models.names`). A leg has an abduction joint or not (``leg_topology``); the
spec's joint names and indices are ``spec.layout`` (:class:`models.names.JointLayout`). URDF
(Pinocchio) and MJCF (MuJoCo) are both generated from it (:mod:`models.kinematic_tree`), so the
two simulators see exactly the same robot.

Every field states its unit (:class:`models.robot_fields.RobotFields` declares them). Vectors are
``(x, y, z)`` in the parent link's frame, x forward, z up, at the zero joint configuration.
Inertias are principal moments about the link's centre of mass, aligned with the link frame.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from models.errors import InvalidValueError, LegCannotReachGroundError, UnknownNameError
from models.fields import coerce, parse_assignments
from models.kinematic_tree import lowest_points_at_default_pose
from models.robot_fields import Range, RobotFields, Vec3

TYRES = ("pneumatic", "solid")

#: Fields with a default, left out of :meth:`RobotSpec.to_dict` at it (spec files and run records
#: of the presets stay as they were) and optional in :meth:`RobotSpec.from_dict`.
OPTIONAL_FIELDS = ("joint_map", "leg_topology")

#: The fields of the abad joint and link, and their value on a leg without one
#: (``leg_topology="hip-knee-wheel"``): left out of its spec file and filled in on loading.
NO_ABAD_FIELDS: dict[str, Any] = {
    "abad_to_hip": (0.0, 0.0, 0.0),
    "abad_mass": 0.0,
    "abad_com": (0.0, 0.0, 0.0),
    "abad_inertia": (0.0, 0.0, 0.0),
    "abad_range": (0.0, 0.0),
    "abad_velocity_limit": 0.0,
    "abad_torque_limit": 0.0,
    "default_abad": 0.0,
}

#: Clearance [m] by which the wheel's lowest point must be below every other collision shape of
#: the robot at its default pose; less than this and the body would touch flat ground first.
GROUND_CLEARANCE_MARGIN = 0.01


@dataclass(frozen=True)
class RobotSpec(RobotFields):
    """A wheeled biped (the fields of :class:`~models.robot_fields.RobotFields`), validated.

    Construction, :meth:`replace` and :meth:`from_dict` run :func:`validate`.
    """

    def __post_init__(self) -> None:
        validate(self)

    def replace(self, **changes: Any) -> RobotSpec:
        """A copy with some fields changed, validated (e.g. ``spec.replace(wheel_radius=0.10)``)."""
        unknown = set(changes) - set(field_names())
        if unknown:
            raise UnknownNameError("RobotSpec field", sorted(unknown)[0], field_names())
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of every field (tuples become lists).

        Left out: an optional field at its default (an empty ``joint_map``, LimX's leg
        topology), and the ``abad_*`` fields of a leg without abad (:data:`NO_ABAD_FIELDS`).
        """
        no_abad = not self.layout.has_abad
        return {
            f.name: _jsonable(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if not (f.name in OPTIONAL_FIELDS and getattr(self, f.name) == f.default)
            and not (no_abad and f.name in NO_ABAD_FIELDS)
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RobotSpec:
        """Inverse of :meth:`to_dict`; unknown or missing keys raise a typed error."""
        names = field_names()
        for key in data:
            if key not in names:
                raise UnknownNameError("RobotSpec field", str(key), names)
        if data.get("leg_topology") == "hip-knee-wheel":
            data = {**NO_ABAD_FIELDS, **data}
        missing = [n for n in names if n not in data and n not in OPTIONAL_FIELDS]
        if missing:
            raise InvalidValueError(
                missing[0], None, "a value", "the spec file is incomplete; export it again"
            )
        return cls(**{n: _coerce(n, data[n]) for n in names if n in data})

    def without_abad(self) -> RobotSpec:
        """This robot with hip-knee-wheel legs: the hip-pitch joint where the abad put it.

        The hip joint sits at ``base_to_abad + abad_to_hip`` on the base; the abad joints and
        links (their mass too) are dropped. A spec already without abad is returned as it is.
        """
        if not self.layout.has_abad:
            return self
        hip = tuple(a + b for a, b in zip(self.base_to_abad, self.abad_to_hip, strict=True))
        return self.replace(base_to_abad=hip, leg_topology="hip-knee-wheel", **NO_ABAD_FIELDS)

    @property
    def total_mass(self) -> float:
        """Mass of the whole robot [kg]."""
        leg = self.abad_mass + self.hip_mass + self.knee_mass + self.wheel_mass
        return self.base_mass + 2.0 * leg

    @property
    def thigh_length(self) -> float:
        """Hip-to-knee distance [m]."""
        return _norm(self.hip_to_knee)

    @property
    def shank_length(self) -> float:
        """Knee-to-wheel-centre distance [m]."""
        return _norm(self.knee_to_wheel)


def field_names() -> tuple[str, ...]:
    """Names of every ``RobotSpec`` field, in declaration order."""
    return tuple(f.name for f in dataclasses.fields(RobotSpec))


def field_docs() -> dict[str, str]:
    """Field name -> its docstring (with unit), read from the body of ``RobotFields``."""
    import ast
    import inspect
    import textwrap

    tree = ast.parse(textwrap.dedent(inspect.getsource(RobotFields)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, nxt in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(nxt, ast.Expr)
            and isinstance(nxt.value, ast.Constant)
            and isinstance(nxt.value.value, str)
        ):
            docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


def _jsonable(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _norm(v: Vec3) -> float:
    return math.sqrt(sum(c * c for c in v))


def _coerce(name: str, value: Any) -> Any:
    return coerce(RobotSpec, name, value)


def parse_overrides(assignments: list[str] | tuple[str, ...]) -> dict[str, Any]:
    """Parse ``["wheel_radius=0.10", "base_com=0.05,0,-0.16"]`` into typed field values.

    Raises:
        InvalidValueError: An assignment without ``=`` or a value of the wrong type.
        UnknownNameError: A name that is not a ``RobotSpec`` field.
    """
    return parse_assignments(RobotSpec, assignments, what="RobotSpec field", option="--set")


def _positive(spec: RobotSpec, name: str, unit: str) -> None:
    value = getattr(spec, name)
    values = value if isinstance(value, tuple) else (value,)
    for v in values:
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InvalidValueError(name, value, f"> 0 {unit}".rstrip(), f"set a positive {name}")


def _finite(spec: RobotSpec, name: str) -> None:
    value = getattr(spec, name)
    values = value if isinstance(value, tuple) else (value,)
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
        raise InvalidValueError(name, value, "finite numbers")


def _inertia_valid(spec: RobotSpec, name: str, moments: Vec3) -> None:
    a, b, c = moments
    if min(a + b - c, a + c - b, b + c - a) < -1e-12:
        raise InvalidValueError(
            name,
            moments,
            "principal moments satisfying the triangle inequality (a + b >= c for every order)",
            "a physical body cannot have these moments; check the numbers",
        )


def validate(spec: RobotSpec) -> None:
    """Check every field; raise a typed error naming the first bad field.

    Raises:
        InvalidValueError: A value outside its valid range.
        LegCannotReachGroundError: The wheel is not the lowest point at the default pose.
    """
    types = typing.get_type_hints(RobotSpec)
    for f in dataclasses.fields(spec):
        hint = types[f.name]
        value = getattr(spec, f.name)
        if hint is float:
            _finite(spec, f.name)
        elif hint is not str:
            if not isinstance(value, tuple) or len(value) != len(typing.get_args(hint)):
                n = len(typing.get_args(hint))
                raise InvalidValueError(f.name, value, f"a tuple of {n} numbers")
            _finite(spec, f.name)
    if not spec.name or not spec.name.replace("-", "_").isidentifier():
        raise InvalidValueError(
            "name", spec.name, "a non-empty identifier (letters, digits, _ or -)"
        )
    layout = spec.layout  # an unknown leg_topology raises here
    if not layout.has_abad:
        _check_no_abad(spec)
    links = ("base", *layout.leg_kinds)
    for name in (*(f"{k}_mass" for k in links), "wheel_mass"):
        _positive(spec, name, "kg")
    for name in (f"{k}_inertia" for k in links):
        _positive(spec, name, "kg m^2")
        _inertia_valid(spec, name, getattr(spec, name))
    for name in ("wheel_inertia_axial", "wheel_inertia_radial"):
        _positive(spec, name, "kg m^2")
    _inertia_valid(
        spec,
        "wheel_inertia_axial",
        (spec.wheel_inertia_radial, spec.wheel_inertia_axial, spec.wheel_inertia_radial),
    )
    for name in ("base_size", "leg_link_radius", "wheel_radius", "wheel_width"):
        _positive(spec, name, "m")
    if spec.tyre not in TYRES:
        raise UnknownNameError("tyre", spec.tyre, TYRES)
    _positive(spec, "tyre_timeconst", "s")
    _positive(spec, "tyre_dampratio", "")
    _positive(spec, "tyre_friction", "")
    for kind in layout.leg_kinds:
        rng: Range = getattr(spec, f"{kind}_range")
        default = getattr(spec, f"default_{kind}")
        if not rng[0] < rng[1]:
            raise InvalidValueError(
                f"{kind}_range", rng, "lower < upper [rad]", "swap or widen the limits"
            )
        if not rng[0] <= default <= rng[1]:
            raise InvalidValueError(
                f"default_{kind}", default, f"within {kind}_range [{rng[0]}, {rng[1]}] rad"
            )
        _positive(spec, f"{kind}_velocity_limit", "rad/s")
        _positive(spec, f"{kind}_torque_limit", "N m")
    _positive(spec, "wheel_velocity_limit", "rad/s")
    _positive(spec, "wheel_torque_limit", "N m")
    for name in ("leg_armature", "wheel_armature", "leg_kd"):
        if getattr(spec, name) < 0:
            raise InvalidValueError(name, getattr(spec, name), ">= 0")
    for name in ("leg_kp", "wheel_kd", "leg_action_scale", "wheel_action_scale"):
        _positive(spec, name, "")
    if spec.wheel_radius <= spec.leg_link_radius:
        raise InvalidValueError(
            "wheel_radius",
            spec.wheel_radius,
            f"> leg_link_radius = {spec.leg_link_radius} m",
            "the shank capsule would stick out of the wheel; reduce leg_link_radius",
        )
    robot_joint_names(spec)
    _check_reaches_ground(spec)


def _check_no_abad(spec: RobotSpec) -> None:
    """A leg without abad has its ``abad_*`` fields at :data:`NO_ABAD_FIELDS`'s values."""
    for name, value in NO_ABAD_FIELDS.items():
        if getattr(spec, name) != value:
            raise InvalidValueError(
                name,
                getattr(spec, name),
                f"{value} for a leg without an abad joint (leg_topology = {spec.leg_topology})",
                f"drop {name}, or set leg_topology=abad-hip-knee-wheel",
            )


def robot_joint_names(spec: RobotSpec) -> dict[str, tuple[str, float]]:
    """Spec joint name -> (the robot's own name, sign) of ``spec.joint_map``, every joint.

    An empty map names every joint as the spec does, with sign +1.

    Raises:
        InvalidValueError: A map that is not ``SPEC=[+|-]ROBOT`` for each of the robot's joints
            (``spec.layout.joint_names``) once, with distinct robot names.
    """
    joint_names = spec.layout.joint_names
    if not spec.joint_map:
        return {name: (name, 1.0) for name in joint_names}
    mapped: dict[str, tuple[str, float]] = {}
    for item in spec.joint_map.split(","):
        key, sep, value = (part.strip() for part in item.partition("="))
        sign = -1.0 if value.startswith("-") else 1.0
        robot = value.lstrip("+-").strip()
        if not sep or key not in joint_names or key in mapped or not robot:
            raise InvalidValueError(
                "joint_map",
                spec.joint_map,
                f"SPEC=[+|-]ROBOT for each of {', '.join(joint_names)} once",
                f"fix {item.strip()!r}",
            )
        mapped[key] = (robot, sign)
    robots = [robot for robot, _ in mapped.values()]
    if len(mapped) != len(joint_names) or len(set(robots)) != len(robots):
        raise InvalidValueError(
            "joint_map",
            spec.joint_map,
            f"all {len(joint_names)} joints, each with its own robot name",
            "name every joint once",
        )
    return {name: mapped[name] for name in joint_names}


def _check_reaches_ground(spec: RobotSpec) -> None:
    """The wheel must be the lowest collision shape at the default pose."""
    lowest = lowest_points_at_default_pose(spec)
    wheel_bottom = lowest.pop("wheel")
    other_name, other_z = min(lowest.items(), key=lambda kv: kv[1])
    if wheel_bottom > other_z - GROUND_CLEARANCE_MARGIN:
        raise LegCannotReachGroundError(
            "knee_to_wheel",
            spec.knee_to_wheel,
            f"a leg whose wheel bottom (z = {wheel_bottom:.3f} m in the base frame) lies at least "
            f"{GROUND_CLEARANCE_MARGIN} m below the {other_name} (z = {other_z:.3f} m)",
            "lengthen the leg, enlarge wheel_radius or change the default pose",
        )
