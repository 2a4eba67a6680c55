"""Import a wheeled biped's URDF as a :class:`~models.robot_spec.RobotSpec` (``ctbc model import``).

Pinocchio parses the kinematics and inertias (``pin.buildModelFromXML``, so fixed links are
merged into their parent bodies as the field does); the collision shapes, joint axes and
transmissions are read from the XML, since Pinocchio's geometry parser would need the mesh files.

What the spec can describe, and therefore what the import maps the URDF onto:

- per leg, a serial chain abad (about x), hip pitch (about y), knee pitch (about y) and a
  continuous wheel joint (about y) from the base link, or without the abad joint (a
  hip-knee-wheel leg: ``leg_topology="hip-knee-wheel"``, 6 joints in all, no phantom abad);
  the base frame is REP 103's (x forward, z up), and the leg with the wheel at +y is the left
  one;
- the right leg the mirror image of the left (``y -> -y``); joint origins must mirror to
  :data:`MIRROR_TOLERANCE` (or a stated tolerance), masses may differ by
  :data:`MAX_MASS_ASYMMETRY` (the spec takes the mean of the two sides, and the mass-weighted
  mean centre of mass);
- link frames parallel to the base frame at the zero configuration: the URDF's rotated joint
  origins are composed away (each offset, centre of mass and inertia is expressed in base axes),
  and a joint whose axis points the other way than LimX's convention (:mod:`models.names`) gets
  a sign: ``q_spec = sign * q_urdf`` (:attr:`UrdfImport.signs`);
- principal inertias aligned with those frames: the diagonal of each body's inertia in base
  axes (exact about the joint axis; the rest of the error is reported and bounded by
  :data:`MAX_INERTIA_ERROR`);
- collision shapes: the base box is the bounding box of the base's boxes, cylinders and spheres;
  the leg links' capsules have one radius, the length-weighted mean radius of the leg links'
  cylinders (boxes: the radius of equal cross-section; spheres: their radius); the wheel is the
  wheel link's collision cylinder (axis along the wheel joint; its centre, moved along the axis,
  is the spec's wheel centre); a wheel without one needs its radius stated, is centred at its
  centre of mass and is as wide as the uniform disc of its moments. Meshes are dropped.

Movable joints outside the legs are locked at 0 (their bodies merged into their parents);
transmissions and ``<gazebo>`` tags are dropped. The fields no URDF carries (PD gains, action
scales, armature, tyre contact) are Tron1's scaled to the robot (:func:`assumed_fields`);
``overrides`` (``--set``) change any field last.

Before a spec is returned it is checked against the URDF itself (:func:`models.checks.
compare_with_urdf`): wheel centres and joint anchors over random configurations inside the limits,
total mass, centre of mass at the default pose, and the spec's own Pinocchio/MuJoCo agreement.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from models import names
from models.errors import InvalidValueError, UnknownNameError
from models.names import JointKind, Side, joint_layout
from models.robot_spec import NO_ABAD_FIELDS, TYRES, RobotSpec, field_names
from models.urdf_import_limits import (  # declared there for ctbc model import's parser
    AXIS_TOLERANCE,
    COM_TOLERANCE,
    FK_TOLERANCE,
    MASS_TOLERANCE,
    MAX_INERTIA_ERROR,
    MAX_MASS_ASYMMETRY,
    MAX_VOLUME_CHANGE,
    MIRROR_TOLERANCE,
    NAME_PATTERNS,
    WHEEL_CENTRE_TOLERANCE,
    WHEEL_CYLINDER_AXIS_TOLERANCE,
    WHEEL_RADIUS_TOLERANCE,
)

#: Spec fields no URDF carries, set by :func:`assumed_fields` (or ``--set``).
ASSUMED_FIELDS = (
    "tyre",
    "tyre_timeconst",
    "tyre_dampratio",
    "tyre_friction",
    "leg_armature",
    "wheel_armature",
    "leg_kp",
    "leg_kd",
    "wheel_kd",
    "leg_action_scale",
    "wheel_action_scale",
    "default_abad",
    "default_hip",
    "default_knee",
)


#: Spec axis of each kind for the left leg, in the base frame.
_LEFT_AXES = {kind: np.asarray(names.JOINT_AXES[kind]["L"]) for kind in names.JOINT_KINDS}
_MIRROR = np.diag([1.0, -1.0, 1.0])


@dataclass(frozen=True)
class LegJoints:
    """The URDF joint names of one leg, base to wheel (``abad`` None: a hip-knee-wheel leg)."""

    abad: str | None
    hip: str
    knee: str
    wheel: str

    def by_kind(self) -> dict[JointKind, str]:
        """Kind -> joint name, base to wheel (no abad entry for a leg without one)."""
        kinds: dict[JointKind, str] = {} if self.abad is None else {"abad": self.abad}
        return {**kinds, "hip": self.hip, "knee": self.knee, "wheel": self.wheel}

    @property
    def topology(self) -> str:
        """The spec's ``leg_topology`` of this leg."""
        return next(t for t, k in names.LEG_TOPOLOGIES.items() if k == tuple(self.by_kind()))


@dataclass(frozen=True)
class UrdfImport:
    """An imported robot.

    Attributes:
        spec: The spec (checked against the URDF).
        joints: Side -> the URDF's joint names of that leg.
        signs: URDF joint name -> ``+1`` or ``-1``: ``q_spec = sign * q_urdf``.
        wheel_offsets: URDF wheel joint name -> wheel centre in that joint's frame [m] (the
            collision cylinder's centre on the axis; zero when it sits at the joint origin).
        report: What was approximated or dropped, and the agreement figures (JSON-ready).
        urdf_text: The URDF as read.
    """

    spec: RobotSpec
    joints: dict[Side, LegJoints]
    signs: dict[str, float]
    wheel_offsets: dict[str, tuple[float, float, float]]
    report: dict[str, Any]
    urdf_text: str


@dataclass(frozen=True)
class _Shape:
    kind: str  # box, cylinder, sphere
    rot: np.ndarray  # in the base frame at q = 0
    pos: np.ndarray
    size: tuple[float, ...]  # box (x, y, z); cylinder (radius, length); sphere (radius,)
    link: str

    @property
    def volume(self) -> float:
        if self.kind == "box":
            return float(np.prod(self.size))
        if self.kind == "cylinder":
            return math.pi * self.size[0] ** 2 * self.size[1]
        return 4.0 / 3.0 * math.pi * self.size[0] ** 3

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        if self.kind == "box":
            half = np.abs(self.rot) @ (np.asarray(self.size) / 2)
        elif self.kind == "cylinder":
            axis = self.rot[:, 2]
            r, length = self.size
            half = np.abs(axis) * length / 2 + r * np.sqrt(np.clip(1 - axis**2, 0, None))
        else:
            half = np.full(3, self.size[0])
        return self.pos - half, self.pos + half


def _floats(text: str | None, n: int, default: tuple[float, ...], where: str) -> np.ndarray:
    if text is None:
        return np.asarray(default, dtype=float)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        values = []
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise InvalidValueError(where, text, f"{n} finite numbers")
    return np.asarray(values)


def _origin(element: ET.Element | None, where: str) -> tuple[np.ndarray, np.ndarray]:
    origin = element.find("origin") if element is not None else None
    xyz = _floats(origin.get("xyz") if origin is not None else None, 3, (0, 0, 0), where)
    rpy = _floats(origin.get("rpy") if origin is not None else None, 3, (0, 0, 0), where)
    return pin.rpy.rpyToMatrix(*rpy), xyz


def _attr(element: ET.Element, name: str, where: str) -> float:
    text = element.get(name)
    try:
        value = float(text) if text is not None else math.nan
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise InvalidValueError(f"{where} {name}", text, "a finite number")
    return value


@dataclass(frozen=True)
class _XmlJoint:
    name: str
    type: str
    parent: str
    child: str
    axis: np.ndarray


def _parse_xml(text: str, source: str) -> tuple[ET.Element, dict[str, _XmlJoint]]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InvalidValueError(
            "urdf", source, "a URDF file that parses as XML", str(exc)
        ) from None
    if root.tag != "robot":
        raise InvalidValueError("urdf", source, "a <robot> root element", f"found <{root.tag}>")
    joints: dict[str, _XmlJoint] = {}
    for el in root.findall("joint"):
        name = el.get("name", "")
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None:
            raise InvalidValueError(f"joint {name}", None, "a <parent> and a <child> link")
        axis_el = el.find("axis")
        axis = _floats(
            axis_el.get("xyz") if axis_el is not None else None, 3, (1, 0, 0), f"joint {name} axis"
        )
        if el.get("type") in ("revolute", "continuous", "prismatic"):
            norm = float(np.linalg.norm(axis))
            if norm < 1e-9:
                raise InvalidValueError(f"joint {name} axis", axis.tolist(), "a non-zero vector")
            axis = axis / norm
        joints[name] = _XmlJoint(
            name, el.get("type", ""), parent.get("link", ""), child.get("link", ""), axis
        )
    return root, joints


def _check_inertials(root: ET.Element) -> None:
    """Every link's mass > 0 and inertia positive definite (where the link gives one)."""
    for link in root.findall("link"):
        name = link.get("name", "")
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass_el, inertia_el = inertial.find("mass"), inertial.find("inertia")
        mass = _attr(mass_el, "value", f"link {name} mass") if mass_el is not None else 0.0
        if mass <= 0:
            raise InvalidValueError(
                f"link {name} mass",
                mass,
                "> 0 kg",
                "a link with an <inertial> must have a positive mass (drop the <inertial> of a "
                "massless frame link)",
            )
        if inertia_el is None:
            raise InvalidValueError(f"link {name} inertia", None, "an <inertia> element")
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        ixx, ixy, ixz, iyy, iyz, izz = (_attr(inertia_el, k, f"link {name}") for k in keys)
        tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        smallest = float(np.linalg.eigvalsh(tensor).min())
        if smallest <= 0:
            raise InvalidValueError(
                f"link {name} inertia",
                [ixx, ixy, ixz, iyy, iyz, izz],
                "a positive-definite tensor (every principal moment > 0 kg m^2)",
                f"its smallest principal moment is {smallest:.3g}; check the CAD export",
            )


def _movable(joint: _XmlJoint) -> bool:
    return joint.type not in ("fixed", "")


def _chain(joints: Mapping[str, _XmlJoint], wheel: str) -> list[str]:
    """Movable joints from the root link down to ``wheel`` (included), in order."""
    by_child = {j.child: j for j in joints.values()}
    chain: list[str] = []
    link = joints[wheel].parent
    seen = {joints[wheel].child}
    chain.append(wheel)
    while link in by_child:
        if link in seen:
            raise InvalidValueError(f"joint {wheel}", None, "a tree (the URDF has a loop)")
        seen.add(link)
        joint = by_child[link]
        if _movable(joint):
            chain.append(joint.name)
        link = joint.parent
    return chain[::-1]


def _descendant_joints(joints: Mapping[str, _XmlJoint], link: str) -> list[str]:
    by_parent: dict[str, list[_XmlJoint]] = {}
    for j in joints.values():
        by_parent.setdefault(j.parent, []).append(j)
    out, stack = [], [link]
    while stack:
        for j in by_parent.get(stack.pop(), []):
            out.append(j.name)
            stack.append(j.child)
    return out


def _matches(name: str, kind: JointKind) -> bool:
    lowered = name.lower()
    return any(p in lowered for p in NAME_PATTERNS[kind])


def _leg_chain(joints: Mapping[str, _XmlJoint], wheel: str) -> LegJoints:
    """The leg of the continuous joint ``wheel``: (abad,) hip, knee and wheel from the base.

    Raises:
        InvalidValueError: ``wheel`` is not continuous, or its leg is not an abad-hip-knee-wheel
            or hip-knee-wheel serial chain of revolute joints from the base with nothing
            movable branching off.
    """
    if joints[wheel].type != "continuous":
        raise InvalidValueError(
            f"joint {wheel} type",
            joints[wheel].type,
            "continuous (a wheel turns without limits)",
            "make the wheel joint continuous or name another with --wheel",
        )
    chain = _chain(joints, wheel)
    if len(chain) not in (3, 4):
        raise InvalidValueError(
            f"leg of joint {wheel}",
            chain,
            "a serial chain of 4 movable joints from the base (abad, hip, knee, wheel) or of 3 "
            "(hip, knee, wheel)",
            "lock the extra joints (make them fixed) or name the leg's joints",
        )
    for name in chain[:-1]:
        if joints[name].type != "revolute":
            raise InvalidValueError(
                f"joint {name} type", joints[name].type, "revolute (with position limits)"
            )
    for name in _descendant_joints(joints, joints[chain[0]].child):
        if name not in chain and _movable(joints[name]):
            raise InvalidValueError(
                f"joint {name}",
                joints[name].type,
                f"no movable joint branching off the leg of {wheel} (a leg is a serial "
                "chain from the base)",
                "make it fixed",
            )
    return LegJoints(*chain) if len(chain) == 4 else LegJoints(None, *chain)


def find_leg_joints(
    joints: Mapping[str, _XmlJoint], given: Mapping[JointKind, tuple[str, str]] | None = None
) -> list[LegJoints]:
    """The two legs' joints: wheels by name (``NAME_PATTERNS``) or given, then their chains.

    ``given``: kind -> (one leg's joint, the other's), as ``--wheel A,B``; sides are decided by
    the wheel centres later, so the order within a pair does not matter.

    Raises:
        UnknownNameError: A given joint that is not in the URDF.
        InvalidValueError: No (or not two) wheel joints, a wheel joint that is not continuous,
            a leg that is not an abad-hip-knee-wheel or hip-knee-wheel serial chain from the
            base, legs of different joints, or given joints that are not on them.
    """
    given = dict(given or {})
    for kind, pair in given.items():
        for name in pair:
            if name not in joints:
                raise UnknownNameError(f"{kind} joint", name, joints)
    movable = [j.name for j in joints.values() if _movable(j)]
    if "wheel" in given:
        wheels = list(given["wheel"])
    else:
        wheels = [n for n in movable if _matches(n, "wheel")]
        if len(wheels) != 2:
            wheels = [n for n in movable if joints[n].type == "continuous"]
    if len(wheels) != 2:
        raise InvalidValueError(
            "wheel joint",
            wheels,
            "two wheel joints (a name with 'wheel', or the only two continuous joints)",
            "name them with --wheel LEFT,RIGHT",
        )
    legs = [_leg_chain(joints, wheel) for wheel in wheels]
    if legs[0].topology != legs[1].topology:
        raise InvalidValueError(
            f"leg of joint {legs[1].wheel}",
            list(legs[1].by_kind().values()),
            f"the same joints as the leg of {legs[0].wheel} ("
            + ", ".join(legs[0].by_kind().values())
            + "): one leg has an abduction joint, the other not",
            "RobotSpec describes mirror-symmetric legs; make the extra joint fixed",
        )
    for kind, pair in given.items():
        found = [getattr(leg, kind) for leg in legs]
        for name in pair:
            if name not in found:
                raise InvalidValueError(
                    f"--{kind}",
                    name,
                    f"the {kind} joint of a leg: the legs' movable joints from the base are "
                    + "; ".join(", ".join(leg.by_kind().values()) for leg in legs),
                    "name the joints of the wheels' chains",
                )
    return legs


def _body_inertia(model: pin.Model, jid: int) -> tuple[float, np.ndarray, np.ndarray]:
    inertia = model.inertias[jid]
    return float(inertia.mass), np.array(inertia.lever), np.array(inertia.inertia)


def _inertia_error(full: np.ndarray, approx: np.ndarray) -> float:
    scale = float(np.linalg.eigvalsh(full).max())
    return float(np.linalg.norm(full - approx, 2) / scale) if scale > 0 else 0.0


def _shapes(
    root: ET.Element, model: pin.Model, data: pin.Data
) -> tuple[dict[int, list[_Shape]], list[str]]:
    """Collision primitives per Pinocchio joint (body) in the base frame at q = 0; meshes."""
    frame_of = {f.name: i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY}
    shapes: dict[int, list[_Shape]] = {}
    meshes: list[str] = []
    for link in root.findall("link"):
        lname = link.get("name", "")
        for tag in ("collision", "visual"):
            for el in link.findall(tag):
                geometry = el.find("geometry")
                if geometry is None or len(geometry) == 0:
                    continue
                shape_el = geometry[0]
                if shape_el.tag == "mesh" or tag == "visual":
                    if shape_el.tag == "mesh":
                        meshes.append(f"{lname} {tag} mesh {shape_el.get('filename', '')}")
                    continue
                if lname not in frame_of:
                    continue
                placement = data.oMf[frame_of[lname]]
                rot, pos = _origin(el, f"link {lname} {tag} origin")
                where = f"link {lname} {tag} {shape_el.tag}"
                if shape_el.tag == "box":
                    size = tuple(_floats(shape_el.get("size"), 3, (0, 0, 0), where))
                elif shape_el.tag in ("cylinder", "capsule"):
                    size = (_attr(shape_el, "radius", where), _attr(shape_el, "length", where))
                elif shape_el.tag == "sphere":
                    size = (_attr(shape_el, "radius", where),)
                else:
                    meshes.append(f"{lname} {tag} {shape_el.tag}")
                    continue
                if min(size) <= 0:
                    raise InvalidValueError(where, list(size), "positive dimensions [m]")
                kind = "cylinder" if shape_el.tag == "capsule" else shape_el.tag
                world_rot = placement.rotation @ rot
                world_pos = placement.rotation @ pos + placement.translation
                jid = model.frames[frame_of[lname]].parentJoint
                shapes.setdefault(jid, []).append(_Shape(kind, world_rot, world_pos, size, lname))
    return shapes, meshes


def _limits(model: pin.Model, jid: int, sign: float, name: str) -> dict[str, Any]:
    joint = model.joints[jid]
    iq, iv = joint.idx_q, joint.idx_v
    velocity, effort = float(model.velocityLimit[iv]), float(model.effortLimit[iv])
    for what, value in (("velocity", velocity), ("effort", effort)):
        if not (math.isfinite(value) and value > 0):
            raise InvalidValueError(
                f"joint {name} {what} limit", value, "> 0", f"give <limit {what}=...> in the URDF"
            )
    out: dict[str, Any] = {"velocity": velocity, "effort": effort}
    if joint.nq == 1:
        lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InvalidValueError(
                f"joint {name} limit", [lo, hi], "finite lower < upper [rad]", "fix its <limit>"
            )
        out["range"] = tuple(sorted((sign * lo, sign * hi)))
    return out


def assumed_fields(
    total_mass: float, leg_length: float, wheel_radius: float, wheel_axial: float, tyre: str
) -> dict[str, Any]:
    """The fields no URDF carries: Tron1's, scaled to the robot (stated assumptions).

    With ``M`` the total mass, ``L`` thigh + shank length and ``r`` the wheel radius, against
    the ``tron1`` preset's values: ``leg_kp`` x ``M L`` (the same sag under the robot's weight),
    ``leg_kd`` x ``M L^1.5`` (the same damping ratio of a leg of inertia ``M L^2``),
    ``leg_armature`` x ``M L^2``, ``wheel_kd`` x ``M r``, ``wheel_armature`` x the wheel's axial
    inertia, ``wheel_action_scale`` x ``sqrt(L) / r`` (the same rim speed per unit action in
    units of ``sqrt(g L)``, a pendulum's speed: a robot of a third of Tron1's leg balances
    with 0.6 of Tron1's rim speed per radian of pitch; with Tron1's rim speed per unit action
    the 2.8 kg hobby biped's flat-drive episodes stayed at 21-30 policy steps for 100-150 PPO
    iterations, from tron1-flat's weights or from new networks, and with this scale they grew
    to 950 in 150 from tron1-flat's, docs/EXPERIMENTS.md run 32), ``leg_action_scale`` as
    Tron1's. Tyre contact: the ``tron1`` preset's for ``pneumatic``, the
    ``r0`` preset's for ``solid``. The default pose is the zero configuration (clipped into the
    ranges by the caller).
    """
    from models.presets import r0, tron1

    if tyre not in TYRES:
        raise UnknownNameError("tyre", tyre, TYRES)
    ref = tron1()
    ref_len = ref.thigh_length + ref.shank_length
    ml = total_mass * leg_length / (ref.total_mass * ref_len)
    tyre_ref = ref if tyre == "pneumatic" else r0()
    return {
        "tyre": tyre,
        "tyre_timeconst": tyre_ref.tyre_timeconst,
        "tyre_dampratio": tyre_ref.tyre_dampratio,
        "tyre_friction": tyre_ref.tyre_friction,
        "leg_kp": ref.leg_kp * ml,
        "leg_kd": ref.leg_kd * ml * math.sqrt(leg_length / ref_len),
        "leg_armature": ref.leg_armature * ml * leg_length / ref_len,
        "wheel_kd": ref.wheel_kd * total_mass * wheel_radius / (ref.total_mass * ref.wheel_radius),
        "wheel_armature": ref.wheel_armature * wheel_axial / ref.wheel_inertia_axial,
        "leg_action_scale": ref.leg_action_scale,
        "wheel_action_scale": ref.wheel_action_scale
        * (ref.wheel_radius / wheel_radius)
        * math.sqrt(leg_length / ref_len),
    }


def _axis_sign(axis_base: np.ndarray, kind: JointKind, side: Side, joint: str) -> float:
    expected = np.asarray(names.JOINT_AXES[kind][side], dtype=float)
    dot = float(axis_base @ expected)
    if np.linalg.norm(np.cross(axis_base, expected)) > AXIS_TOLERANCE:
        along = "x" if kind == "abad" else "y"
        raise InvalidValueError(
            f"joint {joint} axis",
            [round(float(v), 6) for v in axis_base],
            f"+-{along} in the base frame at the zero configuration (RobotSpec's {kind} turns "
            f"about {along}; base frame x forward, z up)",
            "check the joint's axis and origin rpy, or name the joints with --abad/--hip/--knee",
        )
    return 1.0 if dot > 0 else -1.0


def _read(path_or_text: str | Path) -> tuple[str, str]:
    if isinstance(path_or_text, Path) or not str(path_or_text).lstrip().startswith("<"):
        path = Path(path_or_text)
        if not path.is_file():
            raise InvalidValueError("--urdf", str(path), "an existing URDF file")
        return path.read_text(), str(path)
    return str(path_or_text), "<string>"


@dataclass(frozen=True)
class _Parsed:
    """A URDF read: its XML, Pinocchio's models (full; extra joints locked), the two legs."""

    text: str
    source: str
    root: ET.Element
    joints: dict[str, _XmlJoint]
    model: pin.Model  # every joint, free-flyer root
    reduced: pin.Model  # the legs' joints only (the others locked at 0)
    data: pin.Data  # of ``reduced`` at the zero configuration
    sides: dict[Side, LegJoints]
    locked: list[str]
    notes: list[str]


#: Name of the root link :func:`_rotated_base` adds.
ROTATED_BASE_LINK = "ctbc_base"


def _rotated_base(text: str, source: str, rpy: tuple[float, float, float]) -> str:
    """The URDF with a new root link, in which the old root's frame has orientation ``rpy``.

    For a URDF whose base frame is not REP 103's (x forward, y left, z up): e.g. forward +y and
    left -x is ``rpy = (0, 0, -pi/2)``. Nothing else changes (a fixed joint, merged by Pinocchio).
    """
    root, joints = _parse_xml(text, source)
    old = _root_link(root, joints)
    link = ET.Element("link", name=ROTATED_BASE_LINK)
    joint = ET.Element("joint", name=f"{ROTATED_BASE_LINK}_to_{old}", type="fixed")
    ET.SubElement(joint, "origin", xyz="0 0 0", rpy=" ".join(f"{v:.17g}" for v in rpy))
    ET.SubElement(joint, "parent", link=ROTATED_BASE_LINK)
    ET.SubElement(joint, "child", link=old)
    root.insert(0, joint)
    root.insert(0, link)
    return ET.tostring(root, encoding="unicode")


def _parse(
    urdf: str | Path,
    given: Mapping[JointKind, tuple[str, str]] | None,
    base_rpy: tuple[float, float, float] | None = None,
) -> _Parsed:
    text, source = _read(urdf)
    if base_rpy is not None:
        text = _rotated_base(text, source, base_rpy)
    root, xml_joints = _parse_xml(text, source)
    _check_inertials(root)
    legs = find_leg_joints(xml_joints, given)
    try:
        model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    except (RuntimeError, ValueError) as exc:
        raise InvalidValueError("urdf", source, "a URDF Pinocchio can parse", str(exc)) from None
    chain = {n for leg in legs for n in leg.by_kind().values()}
    locked = [model.names[j] for j in range(2, model.njoints) if model.names[j] not in chain]
    reduced = model
    if locked:
        ids = [model.getJointId(n) for n in locked]
        reduced = pin.buildReducedModel(model, ids, pin.neutral(model))
    data = reduced.createData()
    pin.forwardKinematics(reduced, data, pin.neutral(reduced))
    pin.updateFramePlacements(reduced, data)

    def wheel_y(leg: LegJoints) -> float:
        return float(data.oMi[reduced.getJointId(leg.wheel)].translation[1])

    left, right = sorted(legs, key=wheel_y, reverse=True)
    if wheel_y(left) <= 0 or wheel_y(right) >= 0:
        raise InvalidValueError(
            "wheel joints",
            [left.wheel, right.wheel],
            "one wheel at +y and one at -y in the base frame (x forward, z up)",
            "check the base frame's orientation",
        )
    notes = [
        f"{kind} joint {name}: found by its place on the leg (its name matches none of "
        f"{', '.join(NAME_PATTERNS[kind])}); confirm it or name it with --{kind}"
        for leg in (left, right)
        for kind, name in leg.by_kind().items()
        if kind not in (given or {}) and not _matches(name, kind)
    ]
    return _Parsed(
        text, source, root, xml_joints, model, reduced, data, {"L": left, "R": right}, locked, notes
    )


def _leg_bodies(p: _Parsed) -> tuple[dict[Side, dict[str, Any]], dict[str, float]]:
    """Per side and kind: joint id, origin, rotation, mass, CoM and inertia in base axes, limits."""
    signs: dict[str, float] = {}
    per_side: dict[Side, dict[str, Any]] = {}
    for side, leg in p.sides.items():
        info: dict[str, Any] = {}
        for kind, jname in leg.by_kind().items():
            jid = p.reduced.getJointId(jname)
            rot = np.array(p.data.oMi[jid].rotation)
            sign = _axis_sign(rot @ p.joints[jname].axis, kind, side, jname)
            signs[jname] = sign
            mass, lever, inertia = _body_inertia(p.reduced, jid)
            info[kind] = {
                "jid": jid,
                "pos": np.array(p.data.oMi[jid].translation),
                "rot": rot,
                "mass": mass,
                "com": rot @ lever,  # from the joint origin, base axes
                "inertia": rot @ inertia @ rot.T,
                "limits": _limits(p.reduced, jid, sign, jname),
            }
        per_side[side] = info
    return per_side, signs


def _wheel_cylinder(
    wheel: dict[str, Any], shapes: list[_Shape], joint: str
) -> tuple[np.ndarray, float | None, float | None]:
    """The wheel centre's offset from the joint origin (base axes), radius, width (or None).

    The centre is the collision cylinder's, on the axis; without a cylinder, the point of the
    axis nearest the wheel's centre of mass.
    """
    axis = np.array([0.0, 1.0, 0.0])
    cylinders = [s for s in shapes if s.kind == "cylinder"]
    if not cylinders:
        return float(wheel["com"] @ axis) * axis, None, None
    cyl = max(cylinders, key=lambda s: s.size[0])
    where = f"link {cyl.link} collision cylinder"
    if np.linalg.norm(np.cross(cyl.rot[:, 2], axis)) > WHEEL_CYLINDER_AXIS_TOLERANCE:
        raise InvalidValueError(
            f"{where} axis",
            [round(float(v), 6) for v in cyl.rot[:, 2]],
            f"along the wheel joint {joint}'s axis (+-y in the base frame)",
            "a cylinder's axis is its origin's z; set its rpy",
        )
    rel = cyl.pos - wheel["pos"]
    along = float(rel @ axis)
    off = float(np.linalg.norm(rel - along * axis))
    if off > WHEEL_CENTRE_TOLERANCE:
        raise InvalidValueError(
            f"{where} centre",
            round(off, 6),
            f"on the wheel axis of {joint} to {WHEEL_CENTRE_TOLERANCE} m",
            "an eccentric wheel cannot be described",
        )
    return along * axis, cyl.size[0], cyl.size[1]


def _chosen_radius(stated: float | None, cylinder: float | None, joint: str) -> float:
    if cylinder is None and stated is None:
        raise InvalidValueError(
            "--wheel-radius",
            None,
            f"a radius [m]: the wheel link of {joint} has no collision cylinder",
            "pass --wheel-radius R or add the wheel's collision cylinder",
        )
    if cylinder is not None and stated is not None:
        if abs(cylinder - stated) > WHEEL_RADIUS_TOLERANCE:
            raise InvalidValueError(
                "--wheel-radius",
                stated,
                f"within {WHEEL_RADIUS_TOLERANCE} m of the collision cylinder of {joint}'s link "
                f"(radius {cylinder:g} m)",
                "drop --wheel-radius or fix the URDF",
            )
    return float(stated if stated is not None else cylinder)  # type: ignore[arg-type]


def _offsets(
    sides: dict[Side, LegJoints],
    centres: dict[Side, dict[str, np.ndarray]],
    tolerance: float = MIRROR_TOLERANCE,
) -> tuple[dict[str, np.ndarray], float]:
    """The spec's link offsets: the mean of the left leg and the mirrored right one.

    The right leg must mirror the left to ``tolerance`` [m]; returns the offsets and the
    largest gap found.
    """
    largest = 0.0
    kinds = tuple(sides["L"].by_kind())
    for kind in kinds:
        gap = float(np.abs(_MIRROR @ centres["R"][kind] - centres["L"][kind]).max())
        largest = max(largest, gap)
        if gap > tolerance:
            raise InvalidValueError(
                f"joint {sides['R'].by_kind()[kind]} origin",
                [round(float(v), 9) for v in centres["R"][kind]],
                f"the mirror image (y -> -y) of {sides['L'].by_kind()[kind]}'s to "
                f"{tolerance:g} m (it is {gap:.3g} m off)",
                "RobotSpec describes mirror-symmetric legs; --mirror-tolerance M takes the mean "
                "of both legs where they differ by at most M",
            )
    c = {k: (centres["L"][k] + _MIRROR @ centres["R"][k]) / 2 for k in kinds}
    offsets = {
        "base_to_abad": c[kinds[0]],  # the hip's origin for a leg without abad
        "abad_to_hip": c["hip"] - c["abad"] if "abad" in c else np.zeros(3),
        "hip_to_knee": c["knee"] - c["hip"],
        "knee_to_wheel": c["wheel"] - c["knee"],
    }
    return offsets, largest


def fk_bound(mirror_gap: float) -> float:
    """Bound of the URDF check on wheel centres and joint anchors [m].

    :data:`FK_TOLERANCE` plus 4 x the largest left/right mirror gap the spec averaged away:
    each of a leg's (at most) 4 offsets is off by at most that gap, whatever the joint angles.
    """
    return FK_TOLERANCE + 4.0 * mirror_gap


def _checked_inertia(tensor: np.ndarray, diag: np.ndarray, what: str) -> float:
    err = _inertia_error(tensor, diag)
    if err > MAX_INERTIA_ERROR:
        raise InvalidValueError(
            f"{what} inertia",
            [round(float(v), 9) for v in tensor.flatten()],
            f"an inertia within {MAX_INERTIA_ERROR} (relative) of its diagonal in base axes "
            f"(this one is {err:.3g} off)",
            "RobotSpec describes inertias aligned with the base axes at the zero pose",
        )
    return err


def _leg_inertials(
    sides: dict[Side, LegJoints],
    per_side: dict[Side, dict[str, Any]],
    wheel_offsets: dict[Side, np.ndarray],
    wheel_half_width: float = 0.0,
) -> tuple[dict[str, Any], dict[str, float], dict[str, float], float]:
    """Leg masses, CoMs and inertias: left and mirrored right averaged (mass-weighted CoM).

    The wheel's CoM must be on its axis (:data:`WHEEL_CENTRE_TOLERANCE`) and within the tyre
    along it (``wheel_half_width``): the spec puts it at the wheel centre.

    Returns the fields, the inertia error per body (named by its joint), the mass asymmetry per
    kind, and the wheel CoM's distance from the wheel centre that the spec drops.
    """
    fields: dict[str, Any] = {}
    errors: dict[str, float] = {}
    asymmetry: dict[str, float] = {}
    wheel_com = 0.0
    for kind in sides["L"].by_kind():
        left, right = per_side["L"][kind], per_side["R"][kind]
        m_l, m_r = left["mass"], right["mass"]
        joint_l, joint_r = sides["L"].by_kind()[kind], sides["R"].by_kind()[kind]
        if min(m_l, m_r) <= 0:
            raise InvalidValueError(
                f"body of joint {joint_l if m_l <= 0 else joint_r} mass", min(m_l, m_r), "> 0 kg"
            )
        asymmetry[kind] = abs(m_l - m_r) / max(m_l, m_r)
        if asymmetry[kind] > MAX_MASS_ASYMMETRY:
            raise InvalidValueError(
                f"body of joint {joint_r} mass",
                m_r,
                f"within {MAX_MASS_ASYMMETRY:.0%} of its left mirror {joint_l}'s {m_l:g} kg",
                "RobotSpec describes mirror-symmetric legs",
            )
        shift_l = wheel_offsets["L"] if kind == "wheel" else np.zeros(3)
        shift_r = wheel_offsets["R"] if kind == "wheel" else np.zeros(3)
        com = (m_l * (left["com"] - shift_l) + m_r * _MIRROR @ (right["com"] - shift_r)) / (
            m_l + m_r
        )
        tensor = (left["inertia"] + _MIRROR @ right["inertia"] @ _MIRROR) / 2
        if kind == "wheel":
            radial = (tensor[0, 0] + tensor[2, 2]) / 2
            diag = np.diag([radial, tensor[1, 1], radial])
            wheel_com = float(np.linalg.norm(com))
            along = abs(float(com[1]))
            off_axis = float(np.hypot(com[0], com[2]))
            if off_axis > WHEEL_CENTRE_TOLERANCE or along > max(
                WHEEL_CENTRE_TOLERANCE, wheel_half_width
            ):
                raise InvalidValueError(
                    f"link of joint {joint_l} centre of mass",
                    [round(float(v), 6) for v in com],
                    f"within {WHEEL_CENTRE_TOLERANCE} m of the wheel axis and within the tyre "
                    f"along it ({max(WHEEL_CENTRE_TOLERANCE, wheel_half_width):g} m; RobotSpec "
                    "puts it at the wheel centre)",
                    "an unbalanced wheel cannot be described",
                )
            fields["wheel_mass"] = (m_l + m_r) / 2
            fields["wheel_inertia_axial"] = float(tensor[1, 1])
            fields["wheel_inertia_radial"] = float(radial)
        else:
            diag = np.diag(np.diag(tensor))
            fields[f"{kind}_mass"] = (m_l + m_r) / 2
            fields[f"{kind}_com"] = com
            fields[f"{kind}_inertia"] = np.diag(diag)
        errors[joint_l] = _checked_inertia(tensor, diag, f"body of joint {joint_l}")
    return fields, errors, asymmetry, wheel_com


def _limit_fields(
    sides: dict[Side, LegJoints], per_side: dict[Side, dict[str, Any]]
) -> tuple[dict[str, Any], list[str]]:
    """Ranges (the left's and the mirrored right's intersection), speed and torque limits."""
    fields: dict[str, Any] = {}
    narrowed: list[str] = []
    for kind in tuple(sides["L"].by_kind())[:-1]:
        lim_l, lim_r = per_side["L"][kind]["limits"], per_side["R"][kind]["limits"]
        lo_r, hi_r = lim_r["range"]
        mirrored = (lo_r, hi_r) if names.MIRROR_SIGN[kind] > 0 else (-hi_r, -lo_r)
        lo, hi = max(lim_l["range"][0], mirrored[0]), min(lim_l["range"][1], mirrored[1])
        if not lo < hi:
            raise InvalidValueError(
                f"joint {sides['R'].by_kind()[kind]} limit",
                lim_r["range"],
                f"a range overlapping the mirror of {sides['L'].by_kind()[kind]}'s",
            )
        if (lo, hi) != lim_l["range"] or (lo, hi) != mirrored:
            narrowed.append(f"{kind}: left {lim_l['range']}, right mirrored {mirrored}")
        fields[f"{kind}_range"] = (lo, hi)
        fields[f"{kind}_velocity_limit"] = min(lim_l["velocity"], lim_r["velocity"])
        fields[f"{kind}_torque_limit"] = min(lim_l["effort"], lim_r["effort"])
    wl, wr = per_side["L"]["wheel"]["limits"], per_side["R"]["wheel"]["limits"]
    fields["wheel_velocity_limit"] = min(wl["velocity"], wr["velocity"])
    fields["wheel_torque_limit"] = min(wl["effort"], wr["effort"])
    return fields, narrowed


def _base_box(
    shapes: list[_Shape], mass: float, com: np.ndarray, inertia: np.ndarray
) -> tuple[dict[str, Any], str, float]:
    """The base box: bounding box of the base's primitives, or the uniform box of its inertia."""
    if shapes:
        lows, highs = zip(*(s.aabb() for s in shapes), strict=True)
        low, high = np.min(lows, axis=0), np.max(highs, axis=0)
        fields = {"base_size": high - low, "base_box_centre": (high + low) / 2}
        return fields, f"bounding box of {len(shapes)} primitive(s)", sum(s.volume for s in shapes)
    a, b, c = np.diag(inertia)
    # A uniform box of sides x, y, z has ixx = m (y^2 + z^2) / 12, ...
    squares = [6.0 * v / mass for v in (b + c - a, a + c - b, a + b - c)]
    size = np.sqrt(np.maximum(squares, 1e-12))
    fields = {"base_size": size, "base_box_centre": com}
    return fields, "no primitive: the uniform box of the base's inertia", math.nan


def _leg_link_radius(shapes: list[_Shape]) -> float | None:
    """Length-weighted mean radius of the leg links' primitives (None: there are none)."""
    weighted = []
    for s in shapes:
        if s.kind == "cylinder":
            weighted.append((s.size[0], s.size[1]))
        elif s.kind == "sphere":
            weighted.append((s.size[0], 2 * s.size[0]))
        else:
            small = sorted(s.size)[:2]
            weighted.append((math.sqrt(small[0] * small[1] / math.pi), max(s.size)))
    if not weighted:
        return None
    return sum(r * w for r, w in weighted) / sum(w for _, w in weighted)


def _volumes(
    spec: RobotSpec, base_urdf: float, leg: list[_Shape], wheel: list[_Shape]
) -> dict[str, dict[str, float]]:
    """Collision volume per group, the URDF's primitives vs the spec's shapes; bounded."""
    r = spec.leg_link_radius

    def capsule(length: float) -> float:
        return math.pi * r**2 * length + 4.0 / 3.0 * math.pi * r**3

    shank = spec.shank_length
    keep = max(0.0, 1.0 - (spec.wheel_radius - r) / shank)
    spec_leg = capsule(spec.thigh_length)
    if spec.layout.has_abad:
        spec_leg += capsule(float(np.linalg.norm(spec.abad_to_hip)))
    spec_leg += capsule(shank * keep) if keep > 0 else 0.0
    volumes = {
        "base": {"urdf_m3": base_urdf, "spec_m3": float(np.prod(spec.base_size))},
        "leg_links": {
            "urdf_m3": sum(s.volume for s in leg) if leg else math.nan,
            "spec_m3": spec_leg,
        },
        "wheel": {
            "urdf_m3": sum(s.volume for s in wheel) if wheel else math.nan,
            "spec_m3": math.pi * spec.wheel_radius**2 * spec.wheel_width,
        },
    }
    for group, v in volumes.items():
        change = (v["spec_m3"] - v["urdf_m3"]) / v["urdf_m3"] if v["urdf_m3"] > 0 else math.nan
        v["change"] = change
        if math.isfinite(change) and abs(change) > MAX_VOLUME_CHANGE:
            raise InvalidValueError(
                f"{group} collision volume",
                round(v["urdf_m3"], 9),
                f"a shape the spec's fits within {MAX_VOLUME_CHANGE:.0%} of its volume "
                f"(the fit is {change:+.0%})",
                "simplify the URDF's collision shapes, or state --leg-link-radius",
            )
    return volumes


def import_urdf(
    urdf: str | Path,
    name: str,
    *,
    joints: Mapping[JointKind, tuple[str, str]] | None = None,
    wheel_radius: float | None = None,
    leg_link_radius: float | None = None,
    tyre: str = "solid",
    overrides: Mapping[str, Any] | None = None,
    samples: int = 100,
    base_rpy: tuple[float, float, float] | None = None,
    mirror_tolerance: float = MIRROR_TOLERANCE,
) -> UrdfImport:
    """Import ``urdf`` (a path, or the XML text) as the spec ``name``; see the module docstring.

    Args:
        urdf: The URDF file, or its XML text.
        name: The spec's name (``RobotSpec.name``: file and model names).
        joints: Kind -> the two legs' joint names, for kinds not to find by ``NAME_PATTERNS``.
        wheel_radius: Stated wheel radius [m]; must agree with the collision cylinder to
            :data:`WHEEL_RADIUS_TOLERANCE` where there is one, and is needed where there is none.
        leg_link_radius: Stated capsule radius of the leg links [m] (default: fitted).
        tyre: ``"solid"`` or ``"pneumatic"`` (:func:`assumed_fields`).
        overrides: Spec fields to set last (``--set``), e.g. ``{"leg_kp": 5.0}``.
        samples: Random configurations of the agreement check.
        base_rpy: Orientation (roll, pitch, yaw [rad]) of the URDF's root link frame in the
            spec's base frame (x forward, y left, z up), for a URDF with another convention;
            the spec's base frame is then a new root link :data:`ROTATED_BASE_LINK` and the
            check compares with the URDF so rotated (the same robot, turned as a whole).
        mirror_tolerance: How far the right leg's joint origins may be from the mirror image of
            the left's [m]; the spec takes the mean of both, and the check's bound on wheel
            centres grows by 4 x the largest gap (:func:`fk_bound`).

    Raises:
        InvalidValueError: Bad input (see ``ctbc model import --help``), an approximation beyond
            its bound, or a spec that does not agree with the URDF.
        UnknownNameError: A named joint that is not in the URDF, or an unknown override.
    """
    from models.checks import compare_with_urdf

    for key in overrides or {}:
        if key not in field_names():
            raise UnknownNameError("RobotSpec field", key, field_names())
    p = _parse(urdf, joints, base_rpy)
    sides = p.sides
    shapes, meshes = _shapes(p.root, p.reduced, p.data)
    per_side, signs = _leg_bodies(p)
    w = _wheels(sides, per_side, shapes, wheel_radius)
    offsets, mirror_gap = _offsets(sides, w.centres, mirror_tolerance)
    fields: dict[str, Any] = {"name": name, **offsets}
    leg_fields, inertia_errors, asymmetry, wheel_com = _leg_inertials(
        sides, per_side, w.offsets, (w.cylinder_width or 0.0) / 2
    )
    fields.update(leg_fields)
    base_link = _root_link(p.root, p.joints)
    base_fields, inertia_errors[base_link], base_inertia = _base_inertial(p.reduced, base_link)
    fields.update(base_fields)
    limit_fields, narrowed = _limit_fields(sides, per_side)
    fields.update(limit_fields)
    collision, base_volume, leg_shapes = _collision_fields(
        fields, shapes, per_side, base_inertia, w, leg_link_radius, sides["L"].wheel
    )
    spec = _spec({**fields, "joint_map": _joint_map(sides, signs)}, tyre, overrides)
    wheel_shapes = shapes.get(per_side["L"]["wheel"]["jid"], [])
    collision["volumes"] = _volumes(spec, base_volume, leg_shapes, wheel_shapes)
    result = UrdfImport(spec, sides, signs, _in_joint_frames(sides, per_side, w), {}, p.text)
    agreement = compare_with_urdf(result, p.model, samples=samples)
    approximated = {
        "inertia_error": inertia_errors,
        "mass_asymmetry": asymmetry,
        "mirror_gap_m": mirror_gap,
        "limits_narrowed": narrowed,
        "collision": collision,
        "approximated": {"wheel_com_dropped_m": wheel_com},
    }
    report = {"robot": name, **_report(p, result, w, base_rpy, approximated, meshes, overrides)}
    report.update(agreement=agreement, bounds=_bounds(mirror_gap, mirror_tolerance))
    _refuse_disagreement(agreement, fk_bound(mirror_gap))
    return dataclasses.replace(result, report=report)


@dataclass(frozen=True)
class _Wheels:
    """Both wheels as the import reads them (:func:`_wheels`).

    Attributes:
        offsets: Side -> the wheel centre's offset from its joint origin, base axes [m].
        centres: Side -> kind -> the joint origin (the wheel's: its centre), base frame [m].
        cylinder_radius: The left wheel's collision cylinder's radius [m] (None: none).
        cylinder_width: Its length [m] (None: none).
        radius: The spec's wheel radius [m] (stated or the cylinder's).
        stated: The stated radius [m] (None: none).
    """

    offsets: dict[Side, np.ndarray]
    centres: dict[Side, dict[str, np.ndarray]]
    cylinder_radius: float | None
    cylinder_width: float | None
    radius: float
    stated: float | None


def _wheels(
    sides: Mapping[Side, LegJoints],
    per_side: Mapping[Side, dict[str, Any]],
    shapes: Mapping[int, list[_Shape]],
    wheel_radius: float | None,
) -> _Wheels:
    """The wheels' centres (the collision cylinder's centre on the axis, or the joint origin)."""
    cylinders = {
        side: _wheel_cylinder(
            per_side[side]["wheel"], shapes.get(per_side[side]["wheel"]["jid"], []), leg.wheel
        )
        for side, leg in sides.items()
    }
    offsets = {side: cyl[0] for side, cyl in cylinders.items()}
    _, cyl_radius, cyl_width = cylinders["L"]
    centres: dict[Side, dict[str, np.ndarray]] = {
        side: {
            **{k: per_side[side][k]["pos"] for k in tuple(sides[side].by_kind())[:-1]},
            "wheel": per_side[side]["wheel"]["pos"] + offsets[side],
        }
        for side in names.SIDES
    }
    radius = _chosen_radius(wheel_radius, cyl_radius, sides["L"].wheel)
    return _Wheels(offsets, centres, cyl_radius, cyl_width, radius, wheel_radius)


def _in_joint_frames(
    sides: Mapping[Side, LegJoints], per_side: Mapping[Side, dict[str, Any]], wheels: _Wheels
) -> dict[str, tuple[float, float, float]]:
    """URDF wheel joint name -> the wheel centre in that joint's frame [m]."""
    return {
        sides[s].wheel: tuple(float(v) for v in per_side[s]["wheel"]["rot"].T @ wheels.offsets[s])  # type: ignore[misc]
        for s in names.SIDES
    }


def _base_inertial(reduced: pin.Model, base_link: str) -> tuple[dict[str, Any], float, np.ndarray]:
    """The base's mass, CoM and principal moments (fields), its inertia error and tensor.

    Raises:
        InvalidValueError: A non-positive base mass, or an inertia error beyond its bound.
    """
    base_mass, base_lever, base_inertia = _body_inertia(reduced, 1)
    if base_mass <= 0:
        raise InvalidValueError(f"link {base_link} mass", base_mass, "> 0 kg")
    base_diag = np.diag(np.diag(base_inertia))
    error = _checked_inertia(base_inertia, base_diag, f"link {base_link}")
    fields = {"base_mass": base_mass, "base_com": base_lever, "base_inertia": np.diag(base_diag)}
    return fields, error, base_inertia


def _collision_fields(
    fields: dict[str, Any],
    shapes: Mapping[int, list[_Shape]],
    per_side: Mapping[Side, dict[str, Any]],
    base_inertia: np.ndarray,
    wheels: _Wheels,
    leg_link_radius: float | None,
    wheel_joint: str,
) -> tuple[dict[str, Any], float, list[_Shape]]:
    """Set the base box, leg capsule radius and wheel size in ``fields``; report them.

    Returns the report's ``collision`` entry (without volumes), the base's collision volume and
    the left leg links' shapes.

    Raises:
        InvalidValueError: No leg-link radius to fit or take, or no wheel width to take.
    """
    base_fields, base_method, base_volume = _base_box(
        shapes.get(1, []), fields["base_mass"], fields["base_com"], base_inertia
    )
    fields.update(base_fields)
    leg_shapes = [
        s for k in per_side["L"] if k != "wheel" for s in shapes.get(per_side["L"][k]["jid"], [])
    ]
    fitted_radius = _leg_link_radius(leg_shapes)
    link_r = leg_link_radius if leg_link_radius is not None else fitted_radius
    if link_r is None:
        raise InvalidValueError(
            "--leg-link-radius",
            None,
            "a radius [m]: the leg links have no box, cylinder or sphere collision (meshes are "
            "dropped)",
            "pass --leg-link-radius R",
        )
    fields["leg_link_radius"] = link_r
    radius, width = wheels.radius, wheels.cylinder_width
    if width is None:  # the width of a uniform disc of the wheel's moments
        w2 = 12.0 * fields["wheel_inertia_radial"] / fields["wheel_mass"] - 3.0 * radius**2
        if not 0 < w2 < (2 * radius) ** 2:
            raise InvalidValueError(
                f"link of joint {wheel_joint}",
                None,
                "a collision cylinder (for the wheel's width)",
                "add the wheel's collision cylinder",
            )
        width = math.sqrt(w2)
    fields.update(wheel_radius=radius, wheel_width=float(width))
    collision = {
        "base": base_method,
        "leg_link_radius_m": {"fitted": fitted_radius, "used": link_r},
        "wheel_radius_m": {
            "cylinder": wheels.cylinder_radius,
            "stated": wheels.stated,
            "used": radius,
        },
    }
    return collision, base_volume, leg_shapes


def _spec(fields: dict[str, Any], tyre: str, overrides: Mapping[str, Any] | None) -> RobotSpec:
    """The spec of the URDF's ``fields``, the assumed ones, the default pose and ``overrides``."""
    leg_length = float(
        np.linalg.norm(fields["hip_to_knee"]) + np.linalg.norm(fields["knee_to_wheel"])
    )
    if "abad_mass" not in fields:  # a hip-knee-wheel leg
        fields.update(NO_ABAD_FIELDS, leg_topology="hip-knee-wheel")
    kinds = joint_layout(fields.get("leg_topology", names.LIMX_TOPOLOGY)).leg_kinds
    total = fields["base_mass"] + 2 * (
        sum(fields[f"{k}_mass"] for k in kinds) + fields["wheel_mass"]
    )
    radius, axial = fields["wheel_radius"], fields["wheel_inertia_axial"]
    fields.update(assumed_fields(total, leg_length, radius, axial, tyre))
    for kind in kinds:
        lo, hi = fields[f"{kind}_range"]
        fields[f"default_{kind}"] = min(max(0.0, lo), hi)
    clean = {k: _rounded(v) for k, v in fields.items()}
    clean.update(overrides or {})
    return RobotSpec(**{n: clean[n] for n in field_names() if n in clean})


def _report(
    p: _Parsed,
    result: UrdfImport,
    wheels: _Wheels,
    base_rpy: tuple[float, float, float] | None,
    approximated: dict[str, Any],
    meshes: list[str],
    overrides: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """The import's report up to its agreement: source, joints, masses, approximations, drops."""
    spec = result.spec
    return {
        "source": p.source,
        "base_rpy": list(base_rpy) if base_rpy is not None else None,
        **_joint_report(result.joints, result.signs, wheels.offsets),
        "notes": p.notes,
        "total_mass_kg": {"urdf": float(pin.computeTotalMass(p.model)), "spec": spec.total_mass},
        **approximated,
        "assumed": {
            k: getattr(spec, k)
            for k in ASSUMED_FIELDS
            if spec.layout.has_abad or k not in NO_ABAD_FIELDS
        },
        "overrides": dict(overrides or {}),
        "dropped": {
            "meshes": meshes,
            "locked_joints": p.locked,
            "transmissions": [t.get("name", "") for t in p.root.findall("transmission")],
            "gazebo_tags": len(p.root.findall("gazebo")),
        },
    }


def _joint_map(sides: Mapping[Side, LegJoints], signs: Mapping[str, float]) -> str:
    """``RobotSpec.joint_map`` of the URDF's joints (empty where they are the spec's, all +1)."""
    pairs = [
        (names.joint_name(kind, side), urdf_name, signs[urdf_name])
        for side, leg in sides.items()
        for kind, urdf_name in leg.by_kind().items()
    ]
    if all(spec == urdf and sign > 0 for spec, urdf, sign in pairs):
        return ""
    order = {name: i for i, name in enumerate(names.JOINT_NAMES)}
    pairs.sort(key=lambda pair: order[pair[0]])
    return ",".join(f"{spec}={'+' if sign > 0 else '-'}{urdf}" for spec, urdf, sign in pairs)


def _joint_report(
    sides: Mapping[Side, LegJoints], signs: Mapping[str, float], offsets: Mapping[Side, np.ndarray]
) -> dict[str, Any]:
    """The report's joints, signs, joint map and wheel-centre offsets."""
    return {
        "joints": {s: dict(leg.by_kind()) for s, leg in sides.items()},
        "signs": {k: int(v) for k, v in signs.items()},
        # The spec's (and deploy contract's) joint names: angle = sign x the URDF joint's.
        "joint_map": {
            names.joint_name(kind, side): {"urdf": urdf_name, "sign": int(signs[urdf_name])}
            for side, leg in sides.items()
            for kind, urdf_name in leg.by_kind().items()
        },
        "wheel_centre_offset_m": {
            leg.wheel: float(np.linalg.norm(offsets[side])) for side, leg in sides.items()
        },
    }


def _bounds(mirror_gap: float, mirror_tolerance: float) -> dict[str, float]:
    """The bounds the import holds the spec to (the report's ``bounds``)."""
    return {
        "fk_m": fk_bound(mirror_gap),
        "mirror_m": mirror_tolerance,
        "mass_relative": MASS_TOLERANCE,
        "com_m": COM_TOLERANCE,
        "inertia_error": MAX_INERTIA_ERROR,
        "volume_change": MAX_VOLUME_CHANGE,
        "mass_asymmetry": MAX_MASS_ASYMMETRY,
        "wheel_radius_m": WHEEL_RADIUS_TOLERANCE,
    }


def _rounded(value: Any) -> Any:
    """Floats to 12 significant digits (as the generated URDF writes them), arrays to tuples.

    Round-off below 1e-12 (of rotated frames: no length, mass or inertia of a robot is that
    small) becomes 0.
    """
    if isinstance(value, np.ndarray):
        return tuple(_rounded(float(v)) for v in value)
    if isinstance(value, float):
        return 0.0 if abs(value) < 1e-12 else float(f"{value:.12g}")
    return value


def _root_link(root: ET.Element, joints: Mapping[str, _XmlJoint]) -> str:
    children = {j.child for j in joints.values()}
    roots = [el.get("name", "") for el in root.findall("link") if el.get("name") not in children]
    return roots[0] if roots else ""


def _refuse_disagreement(agreement: Mapping[str, Any], bound: float = FK_TOLERANCE) -> None:
    """Refuse a spec that does not agree with its URDF (or whose two models disagree)."""
    checks = (
        ("max_wheel_centre_error_m", bound, "m"),
        ("max_joint_anchor_error_m", bound, "m"),
        ("total_mass_relative_error", MASS_TOLERANCE, ""),
        ("default_pose_com_error_m", COM_TOLERANCE, "m"),
        ("spec_pinocchio_mujoco_fk_error_m", FK_TOLERANCE, "m"),
        ("spec_pinocchio_mujoco_com_error_m", FK_TOLERANCE, "m"),
    )
    for key, bound, unit in checks:
        if not agreement[key] <= bound:
            raise InvalidValueError(
                key,
                agreement[key],
                f"<= {bound:g} {unit}".rstrip(),
                "the imported spec does not reproduce the URDF; report the URDF",
            )
    if not agreement["spec_joint_limits_equal"]:
        raise InvalidValueError("spec_joint_limits_equal", False, "True")
