"""``RobotFields``: the numbers that describe a wheeled biped, each with its unit.

The fields of :class:`models.robot_spec.RobotSpec` without its checks, so the code that builds
the robot from them (:mod:`models.kinematic_tree`) does not depend on the module that checks a
spec with that code. Use :class:`~models.robot_spec.RobotSpec`: it is these fields, validated
on construction.

A spec describes the left leg; the right leg is its mirror image (``y -> -y``). Vectors are
``(x, y, z)`` in the parent link's frame, x forward, z up, at the zero joint configuration.
Inertias are principal moments about the link's centre of mass, aligned with the link frame.
"""

from __future__ import annotations

from dataclasses import dataclass

from models.names import LIMX_TOPOLOGY, JointLayout, joint_layout

Vec3 = tuple[float, float, float]
Range = tuple[float, float]


@dataclass(frozen=True)
class RobotFields:
    """Every field of a wheeled biped with (abad), hip-pitch, knee-pitch, wheel joints per leg."""

    name: str
    """Robot name, used for file names and model names."""

    # --- base -----------------------------------------------------------------------------
    base_mass: float
    """Base (trunk) mass including payload [kg]."""
    base_com: Vec3
    """Base centre of mass in the base frame [m]."""
    base_inertia: Vec3
    """Base principal moments of inertia (ixx, iyy, izz) about its CoM [kg m^2]."""
    base_size: Vec3
    """Full size of the base collision box (x, y, z) [m]."""
    base_box_centre: Vec3
    """Centre of the base collision box in the base frame [m]."""

    # --- leg geometry (left leg; right = mirror) --------------------------------------------
    base_to_abad: Vec3
    """Origin of the abad joint in the base frame (of the hip-pitch joint for a leg without
    abad) [m]."""
    abad_to_hip: Vec3
    """Origin of the hip-pitch joint in the abad link frame [m]."""
    hip_to_knee: Vec3
    """Origin of the knee-pitch joint in the hip (thigh) link frame [m]."""
    knee_to_wheel: Vec3
    """Wheel centre (wheel joint origin) in the knee (shank) link frame [m]."""
    leg_link_radius: float
    """Radius of the thigh and shank collision capsules [m]."""

    # --- link inertials ----------------------------------------------------------------------
    abad_mass: float
    """Abad link mass [kg]."""
    abad_com: Vec3
    """Abad link CoM in its frame [m]."""
    abad_inertia: Vec3
    """Abad link principal inertia [kg m^2]."""
    hip_mass: float
    """Hip (thigh) link mass [kg]."""
    hip_com: Vec3
    """Thigh CoM in its frame [m]."""
    hip_inertia: Vec3
    """Thigh principal inertia [kg m^2]."""
    knee_mass: float
    """Knee (shank) link mass [kg]."""
    knee_com: Vec3
    """Shank CoM in its frame [m]."""
    knee_inertia: Vec3
    """Shank principal inertia [kg m^2]."""
    wheel_mass: float
    """Wheel mass (tyre and hub) [kg]."""
    wheel_inertia_axial: float
    """Wheel moment of inertia about its spin axis (y) [kg m^2]."""
    wheel_inertia_radial: float
    """Wheel moment of inertia about a diameter (x and z) [kg m^2]."""

    # --- wheel and tyre ----------------------------------------------------------------------
    wheel_radius: float
    """Wheel (tyre) radius [m]."""
    wheel_width: float
    """Wheel (tyre) width along its axis [m]."""
    tyre: str
    """Tyre type: ``"pneumatic"`` or ``"solid"``."""
    tyre_timeconst: float
    """Contact softness: MuJoCo ``solref`` time constant of the tyre contact [s] (softer = larger;
    keep >= 2 physics steps)."""
    tyre_dampratio: float
    """MuJoCo ``solref`` damping ratio of the tyre contact [-] (1 = critical)."""
    tyre_friction: float
    """Sliding friction coefficient of the tyre [-]."""

    # --- joint limits (left leg; right leg mirrored) ----------------------------------------
    abad_range: Range
    """Abad position limits (lower, upper) [rad]."""
    hip_range: Range
    """Hip-pitch position limits [rad]."""
    knee_range: Range
    """Knee-pitch position limits [rad]."""
    abad_velocity_limit: float
    """Abad speed limit [rad/s]."""
    hip_velocity_limit: float
    """Hip-pitch speed limit [rad/s]."""
    knee_velocity_limit: float
    """Knee-pitch speed limit [rad/s]."""
    wheel_velocity_limit: float
    """Wheel speed limit [rad/s]."""
    abad_torque_limit: float
    """Abad torque limit [N m]."""
    hip_torque_limit: float
    """Hip-pitch torque limit [N m]."""
    knee_torque_limit: float
    """Knee-pitch torque limit [N m]."""
    wheel_torque_limit: float
    """Wheel torque limit [N m]."""
    leg_armature: float
    """Reflected rotor inertia of each leg joint (MJCF ``armature``) [kg m^2]."""
    wheel_armature: float
    """Reflected rotor inertia of each wheel joint [kg m^2]."""

    # --- control ----------------------------------------------------------------------------
    leg_kp: float
    """Leg joint PD stiffness [N m/rad]."""
    leg_kd: float
    """Leg joint PD damping [N m s/rad]."""
    wheel_kd: float
    """Wheel velocity gain: tau = wheel_kd (qd_target - qd) [N m s/rad]."""
    leg_action_scale: float
    """Leg position target per unit action, around the default pose [rad]."""
    wheel_action_scale: float
    """Wheel velocity target per unit action [rad/s]."""
    default_abad: float
    """Default (standing) abad angle of the left leg [rad]."""
    default_hip: float
    """Default hip-pitch angle of the left leg [rad]."""
    default_knee: float
    """Default knee-pitch angle of the left leg [rad]."""

    # --- the robot's own joint names (optional) -------------------------------------------
    joint_map: str = ""
    """The robot's own names of its joints (``layout``), ``SPEC=[+|-]ROBOT,...`` (e.g.
    ``hip_L_Joint=-left_hip_pitch``): the robot's angle is sign x the spec's, for the deploy
    contract's motor drivers (``ctbc model import`` writes the URDF's). Empty: the robot's names
    are the spec's (LimX's), every sign +1; an empty map is left out of the spec file."""

    # --- leg topology (optional) --------------------------------------------------------------
    leg_topology: str = LIMX_TOPOLOGY
    """The joints of a leg, base to wheel: ``"abad-hip-knee-wheel"`` (LimX's, the default; left
    out of the spec file) or ``"hip-knee-wheel"`` (no abduction joint: the hip-pitch joint sits
    at ``base_to_abad`` on the base, and the ``abad_*`` fields are zero and left out of the spec
    file) [-]."""

    @property
    def layout(self) -> JointLayout:
        """The robot's actuated joints, names and indices (:class:`models.names.JointLayout`)."""
        return joint_layout(self.leg_topology)
