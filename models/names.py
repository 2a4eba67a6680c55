"""Names and axis conventions shared by every generated model, the env and deploy files.

All presets use LimX Dynamics' joint and link names for the wheel-foot Tron1 (FACTS.md, "LimX
Dynamics Tron1"), so code, checkpoints and deploy files are shared across robots. Nothing else in
the library spells these strings.

Which joints a robot has is its :class:`JointLayout` (``RobotSpec.layout``, from its leg
topology): LimX's 8 (abad, hip, knee, wheel per leg; :data:`LIMX_LAYOUT`, the module constants
:data:`JOINT_NAMES`, :data:`LEG_JOINT_NAMES`, ...) or, for a leg without abduction, 6 (hip,
knee, wheel per leg). The env, its observations and rewards and the deploy files take their
sizes and indices from the layout.

Axis convention (LimX's URDF): pitch and abduction axes are mirrored between sides,
``abad_L +x / abad_R -x``, ``hip_L +y / hip_R -y``, ``knee_L -y / knee_R +y``; both wheels spin
about ``+y`` so a positive wheel speed drives forward on both sides.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Side = Literal["L", "R"]
JointKind = Literal["abad", "hip", "knee", "wheel"]

SIDES: tuple[Side, Side] = ("L", "R")
#: LimX's leg joint kinds (a robot's own: ``spec.layout.leg_kinds``).
LEG_JOINT_KINDS: tuple[JointKind, JointKind, JointKind] = ("abad", "hip", "knee")
#: Every joint kind, base to wheel.
JOINT_KINDS: tuple[JointKind, ...] = ("abad", "hip", "knee", "wheel")

BASE_LINK = "base_Link"
FREE_JOINT = "floating_base"
IMU_SITE = "imu"
FLOOR_GEOM = "floor"


def joint_name(kind: JointKind, side: Side) -> str:
    """LimX joint name, e.g. ``joint_name("hip", "L") == "hip_L_Joint"``."""
    return f"{kind}_{side}_Joint"


def link_name(kind: JointKind, side: Side) -> str:
    """LimX link name (the child link of the joint), e.g. ``"knee_R_Link"``."""
    return f"{kind}_{side}_Link"


#: Leg topologies a spec describes (``RobotFields.leg_topology``): the joints of one leg, base to
#: wheel. LimX's robots have an abduction joint; many hobby bipeds do not.
LEG_TOPOLOGIES: dict[str, tuple[JointKind, ...]] = {
    "abad-hip-knee-wheel": ("abad", "hip", "knee", "wheel"),
    "hip-knee-wheel": ("hip", "knee", "wheel"),
}
#: The topology of LimX's Tron1 and of every preset.
LIMX_TOPOLOGY = "abad-hip-knee-wheel"


@dataclass(frozen=True)
class JointLayout:
    """A robot's actuated joints, in deploy / action order: one leg's kinds for L, then for R.

    Built from the leg topology (:func:`joint_layout`, ``RobotSpec.layout``); every consumer
    (models, env, observations, rewards, deploy files) takes its sizes and indices from it.

    Attributes:
        topology: A key of :data:`LEG_TOPOLOGIES`.
        kinds: One leg's joint kinds, base to wheel (the wheel last).
        joint_names: Every actuated joint, L leg then R leg, each base to wheel.
        leg_joint_names: The position-controlled (non-wheel) joints, in the same order.
        wheel_joint_names: The velocity-controlled wheel joints (L, R).
        leg_index: Columns of ``joint_names`` that are leg joints.
        wheel_index: Columns that are wheels.
        penalised_bodies: Bodies whose contacts the env penalises (the base, then every leg link
            but the wheels, L then R); :func:`body_contact_sensor` names their sensors.
        termination_bodies: Penalised bodies whose contact ends an episode: the base and the
            abad links where the legs have them (LimX's rule).
    """

    topology: str
    kinds: tuple[JointKind, ...]
    joint_names: tuple[str, ...]
    leg_joint_names: tuple[str, ...]
    wheel_joint_names: tuple[str, ...]
    leg_index: tuple[int, ...]
    wheel_index: tuple[int, ...]
    penalised_bodies: tuple[str, ...]
    termination_bodies: tuple[str, ...]

    @property
    def num_joints(self) -> int:
        """Actuated joints (= actions)."""
        return len(self.joint_names)

    @property
    def leg_kinds(self) -> tuple[JointKind, ...]:
        """One leg's position-controlled kinds, base first (``kinds`` without the wheel)."""
        return self.kinds[:-1]

    @property
    def has_abad(self) -> bool:
        """Whether the legs have an abduction joint."""
        return "abad" in self.kinds

    def index(self, kind: JointKind, side: Side) -> int:
        """Column of one joint in ``joint_names`` (e.g. ``index("knee", "R")``)."""
        return self.joint_names.index(joint_name(kind, side))


def joint_layout(topology: str = LIMX_TOPOLOGY) -> JointLayout:
    """The joint layout of a leg topology (a key of :data:`LEG_TOPOLOGIES`).

    Raises:
        UnknownNameError: An unknown topology.
    """
    if topology not in LEG_TOPOLOGIES:
        from models.errors import UnknownNameError

        raise UnknownNameError("leg_topology", topology, LEG_TOPOLOGIES)
    return _LAYOUTS[topology]


def _layout(topology: str) -> JointLayout:
    kinds = LEG_TOPOLOGIES[topology]
    joints = tuple(joint_name(k, s) for s in SIDES for k in kinds)
    legs = tuple(joint_name(k, s) for s in SIDES for k in kinds if k != "wheel")
    wheels = tuple(joint_name("wheel", s) for s in SIDES)
    penalised = (BASE_LINK, *(link_name(k, s) for s in SIDES for k in kinds if k != "wheel"))
    ends = (BASE_LINK, *(link_name("abad", s) for s in SIDES if "abad" in kinds))
    return JointLayout(
        topology,
        kinds,
        joints,
        legs,
        wheels,
        tuple(joints.index(j) for j in legs),
        tuple(joints.index(j) for j in wheels),
        penalised,
        ends,
    )


_LAYOUTS = {topology: _layout(topology) for topology in LEG_TOPOLOGIES}
#: LimX's layout (abad, hip, knee, wheel per leg): the presets'.
LIMX_LAYOUT = _LAYOUTS[LIMX_TOPOLOGY]

#: The 8 actuated joints in LimX's SDK / deploy order (FACTS.md) (:data:`LIMX_LAYOUT`; a spec's
#: own are ``spec.layout.joint_names``).
JOINT_NAMES: tuple[str, ...] = LIMX_LAYOUT.joint_names
#: LimX's 6 position-controlled leg joints, in the same order.
LEG_JOINT_NAMES: tuple[str, ...] = LIMX_LAYOUT.leg_joint_names
#: The 2 velocity-controlled wheel joints.
WHEEL_JOINT_NAMES: tuple[str, ...] = LIMX_LAYOUT.wheel_joint_names

#: Joint axis in its parent link frame, per kind and side (LimX convention, see module docstring).
JOINT_AXES: dict[JointKind, dict[Side, tuple[float, float, float]]] = {
    "abad": {"L": (1.0, 0.0, 0.0), "R": (-1.0, 0.0, 0.0)},
    "hip": {"L": (0.0, 1.0, 0.0), "R": (0.0, -1.0, 0.0)},
    "knee": {"L": (0.0, -1.0, 0.0), "R": (0.0, 1.0, 0.0)},
    "wheel": {"L": (0.0, 1.0, 0.0), "R": (0.0, 1.0, 0.0)},
}

#: ``q_R = MIRROR_SIGN[kind] * q_L`` gives the physical mirror image of a left-leg angle.
#: Mirroring the sagittal plane preserves pitch rotations and flips roll ones, so with the axes
#: above abduction keeps its sign (positive is outward on both sides) and hip/knee flip.
MIRROR_SIGN: dict[JointKind, float] = {"abad": 1.0, "hip": -1.0, "knee": -1.0, "wheel": 1.0}


def side_value(kind: JointKind, side: Side, left_value: float) -> float:
    """Joint angle on ``side`` that mirrors ``left_value`` given for the left leg [rad]."""
    return left_value if side == "L" else MIRROR_SIGN[kind] * left_value


def side_range(kind: JointKind, side: Side, left_range: tuple[float, float]) -> tuple[float, float]:
    """Joint range on ``side`` mirroring the left leg's ``(lower, upper)`` range [rad]."""
    lo, hi = left_range
    if side == "L" or MIRROR_SIGN[kind] > 0:
        return (lo, hi)
    return (-hi, -lo)


def sensor_name(quantity: str, joint_or_body: str = "") -> str:
    """Name of an MJCF sensor, e.g. ``sensor_name("jointpos", "hip_L_Joint")``."""
    return f"{quantity}_{joint_or_body}" if joint_or_body else quantity


GYRO_SENSOR = sensor_name("gyro")
ORIENTATION_SENSOR = sensor_name("orientation")
ACCELEROMETER_SENSOR = sensor_name("accelerometer")
BASE_LINVEL_SENSOR = sensor_name("base_linvel")


#: LimX's penalised bodies (paper's "Collision" term) and those that end an episode (the base
#: and the abad links), in this order (:class:`JointLayout`).
PENALISED_BODIES: tuple[str, ...] = LIMX_LAYOUT.penalised_bodies
TERMINATION_BODIES: tuple[str, ...] = LIMX_LAYOUT.termination_bodies


def body_contact_sensor(body: str) -> str:
    """Name of the net contact-force sensor of a penalised body (3 values, world frame) [N]."""
    return sensor_name("contact_force", body)


#: Contacts per wheel reported by :func:`wheel_normal_sensor` (largest forces first).
WHEEL_NORMAL_CONTACTS = 4


def wheel_normal_sensor(side: Side) -> str:
    """Name of a wheel's per-contact sensor (6 values per contact).

    For the ``WHEEL_NORMAL_CONTACTS`` largest contacts: the force in the contact frame (normal
    first) and the contact normal (world).
    """
    return sensor_name("contact_normals", link_name("wheel", side))


def wheel_contact_sensor(side: Side) -> str:
    """Name of the net contact-force sensor of one wheel (3 values, world frame) [N]."""
    return sensor_name("contact_force", link_name("wheel", side))
