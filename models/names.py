"""Names and axis conventions shared by every generated model, the env and deploy files.

All presets use LimX Dynamics' joint and link names for the wheel-foot Tron1 (FACTS.md, "LimX
Dynamics Tron1"), so code, checkpoints and deploy files are shared across robots. Nothing else in
the library spells these strings.

Axis convention (LimX's URDF): pitch and abduction axes are mirrored between sides,
``abad_L +x / abad_R -x``, ``hip_L +y / hip_R -y``, ``knee_L -y / knee_R +y``; both wheels spin
about ``+y`` so a positive wheel speed drives forward on both sides.
"""

from __future__ import annotations

from typing import Literal

Side = Literal["L", "R"]
JointKind = Literal["abad", "hip", "knee", "wheel"]

SIDES: tuple[Side, Side] = ("L", "R")
LEG_JOINT_KINDS: tuple[JointKind, JointKind, JointKind] = ("abad", "hip", "knee")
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


#: The 8 actuated joints in LimX's SDK / deploy order (FACTS.md).
JOINT_NAMES: tuple[str, ...] = tuple(joint_name(k, s) for s in SIDES for k in JOINT_KINDS)
#: The 6 position-controlled leg joints, in the same order.
LEG_JOINT_NAMES: tuple[str, ...] = tuple(joint_name(k, s) for s in SIDES for k in LEG_JOINT_KINDS)
#: The 2 velocity-controlled wheel joints.
WHEEL_JOINT_NAMES: tuple[str, ...] = tuple(joint_name("wheel", s) for s in SIDES)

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


#: Bodies whose contacts the env penalises (paper's "Collision" term) and terminates on
#: (LimX: base or abad contact), in this order.
PENALISED_BODIES: tuple[str, ...] = (
    BASE_LINK,
    *(link_name(kind, side) for side in SIDES for kind in LEG_JOINT_KINDS),
)


#: Penalised bodies whose contact ends an episode (LimX: the base and the abad links).
TERMINATION_BODIES: tuple[str, ...] = (BASE_LINK, *(link_name("abad", side) for side in SIDES))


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
