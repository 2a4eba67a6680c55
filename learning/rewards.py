"""The paper's 30 reward terms (Table II), and one of ours, as a ``{name: function}`` table.

The terms are functions of an ``EnvState``. Ours, ``landing_speed`` (off by default, weight 0),
charges the downward speed of wheels touching down, since a wheel that lands fast bounces
with its sampled restitution (``DomainRandomizer.gate_restitution``).

Every function in :data:`REWARD_TERMS` maps a whole batch to one *unweighted* term per env,
shape ``(N,)``; :func:`compute_rewards` weights them with :class:`RewardConfig` and returns the
total with the weighted terms, so the logged terms sum to the reward exactly.

Scaling: nothing here multiplies by ``dt``. legged_gym (and LimX's code built on it) multiplies
every weight by the policy step; to reproduce that, scale total and terms by ``state.dt`` in the
env. Either way the terms' relative sizes are the same.

Conditioned terms (paper, "Conditioned Reward Formulation"): the four :data:`LIFTING_TERMS` are
multiplied by the per-env ``state.lift_active`` inside their functions. Where a term is per foot,
"swing" means the leg is lifting (``state.lifting``, per leg) and "stance" that it is not.
Feet air time uses the per-env gate only: the touchdown that ends a lift may come on the step
the leg stops lifting.

Frames: foot positions for the foot-pose terms (nominal foot position, feet distance, same foot x)
are wheel centres relative to the base origin, rotated into the base frame.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from learning.env_state import (
    HIP_KNEE_INDEX,
    LEG_INDEX,
    WHEEL_INDEX,
    EnvState,
    quat_rotate_inverse,
)
from models.errors import InvalidValueError
from models.names import LEG_JOINT_KINDS, SIDES, side_range

if TYPE_CHECKING:
    from models.robot_spec import RobotSpec

# Fixed numbers of the paper's formulas (Table II).
TRACKING_SHARPNESS = 20.0  # exp(-20 e^2) velocity kernels, exp(-20 |e|) for yaw
TARGET_POS_SHARPNESS = 2.0  # exp(-2 |e|) - 0.2 |e|
TARGET_POS_SLOPE = 0.2
AIR_TIME_CAP = 0.5  # [s]
CONTACT_MISMATCH_PENALTY = 1.3
WHEEL_SPIN_RATIO = 0.8
WHEEL_SPIN_MARGIN = 0.1  # [m/s]
COLLISION_FORCE = 1.0  # [N]
#: Weight of "same foot x position" in Stage II (paper, Table II); 0 in Stage I.
STAGE2_SAME_FOOT_X = -2.0

_TRON1_LEFT = {"abad": (-0.384, 1.396), "hip": (-1.012, 1.396), "knee": (-0.873, 1.361)}
_TRON1_RANGES = [side_range(k, s, _TRON1_LEFT[k]) for s in SIDES for k in LEG_JOINT_KINDS]
#: Tron1 leg joint limits in the 6-leg-joint order [rad] (FACTS.md; R mirrored as in LimX's URDF).
TRON1_LEG_LOWER: tuple[float, ...] = tuple(lo for lo, _ in _TRON1_RANGES)
TRON1_LEG_UPPER: tuple[float, ...] = tuple(hi for _, hi in _TRON1_RANGES)


@dataclass(frozen=True)
class RewardConfig:
    """Reward weights (paper, Table II) and the formula parameters the paper leaves open.

    Each weight field is named like its term in :data:`REWARD_TERMS` and defaults to the paper's
    coefficient (paper, Table II), except ``same_foot_x_position``: 0 in Stage I, see
    :data:`STAGE2_SAME_FOOT_X` and :meth:`stage2`, and ``landing_speed`` (ours, not in Table
    II): 0, so the default config is the paper's. Weights are per policy step (see the module
    docstring on ``dt``).

    Attributes:
        tracking_sharpness: The 20 of the velocity kernels exp(-20 e^2) and exp(-20 |e|)
            (paper, Table II); legged_gym's exp(-e^2 / 0.25) is 4. A sharp kernel gives a robot
            standing at a 0.65 m/s command exp(-8.5) = 2e-4: no gradient toward driving.
        yaw_tracking_sharpness: The 20 of the yaw-rate kernel exp(-20 |e|) (paper, Table II).
            At 20 a robot yawing at 0.5 rad/s earns exp(-10) = 5e-5 whether it corrects or
            not, so yaw control is never discovered on a CPU budget (measured: 0.5 rad/s mean
            |yaw rate| after 10 min on flat ground); 4 gives 0.14 there and 0.67 at 0.1 rad/s.
        nominal_foot_sigma_z: sigma_z of "nominal foot position" [m]; sqrt(0.005), LimX's
            wheel-foot config (their sigma is sigma^2).
        nominal_foot_sigma_v: sigma_v [command units]; sqrt(0.5), LimX's wheel-foot config.
        nominal_foot_z: z_nom, wheel centre height in the base frame [m]; ``None`` means
            ``-(base_height_target - wheel_radius)``, the wheel under a base at the target height.
        feet_distance_min: d_min of "feet distance", lateral (base y) distance L - R [m]; Tron1's
            wheel centres are 0.297 m apart at the default pose.
        feet_distance_max: d_max [m] (LimX use 0.32..0.35 on the xy norm; lateral only here, so
            fore-aft splits while climbing are left to "same foot x position").
        base_height_target: h_target above the terrain [m] (Tron1 stands at 0.907 m).
        feet_contact_force_max: F_max on the mean vertical wheel force [N]: about Tron1's weight
            (22.3 kg x 9.81 = 219 N), so only impacts above twice the weight are penalised.
        feet_clearance_min: h_min of "feet clearance", wheel bottom above terrain [m].
        feet_clearance_max: h_max [m]; covers the paper's tallest 22 cm steps.
        soft_dof_pos_limit: Fraction of each leg joint range, about its middle, beyond which
            "dof pos limits" counts (0.95, LimX's wheel-foot config).
        leg_lower: Leg joint lower limits, 6 leg joints in LimX order [rad] (Tron1 default).
        leg_upper: Leg joint upper limits [rad].
    """

    # Task
    lin_vel_tracking_x: float = 1.2
    lin_vel_tracking_y: float = 1.0
    lin_vel_tracking_x_pb: float = 1.0
    lin_vel_tracking_y_pb: float = 0.8
    ang_vel_tracking: float = 1.0
    ang_vel_tracking_pb: float = 0.5
    tracking_target_pos: float = 0.8
    feet_air_time: float = 2.0
    feet_contact_number: float = 2.0
    feet_clearance: float = 2.0
    # Style
    nominal_foot_position: float = 1.0
    default_pose: float = -1.0
    feet_distance: float = -10.0
    wheel_zero_velocity: float = 0.5
    same_foot_x_position: float = 0.0
    base_height: float = -20.0
    orientation: float = -12.0
    wheel_spin: float = -5.0
    opposite_base_vel: float = -40.0
    opposite_wheel_vel: float = -2.0
    # Regularisation
    lin_vel_z: float = -0.3
    ang_vel_xy: float = -0.01
    torques: float = -1e-5
    dof_acc: float = -2.5e-7
    dof_vel: float = -1e-5
    action_rate: float = -0.01
    action_smooth: float = -0.005
    collision: float = -50.0
    feet_contact_forces: float = -5.0
    dof_pos_limits: float = -2.0
    # Ours (not in Table II): off unless set
    landing_speed: float = 0.0
    # Formula parameters
    tracking_sharpness: float = TRACKING_SHARPNESS
    yaw_tracking_sharpness: float = TRACKING_SHARPNESS
    nominal_foot_sigma_z: float = math.sqrt(0.005)
    nominal_foot_sigma_v: float = math.sqrt(0.5)
    nominal_foot_z: float | None = None
    feet_distance_min: float = 0.25
    feet_distance_max: float = 0.40
    base_height_target: float = 0.90
    feet_contact_force_max: float = 220.0
    feet_clearance_min: float = 0.02
    feet_clearance_max: float = 0.30
    soft_dof_pos_limit: float = 0.95
    leg_lower: tuple[float, ...] = TRON1_LEG_LOWER
    leg_upper: tuple[float, ...] = TRON1_LEG_UPPER

    def __post_init__(self) -> None:
        object.__setattr__(self, "leg_lower", tuple(float(v) for v in self.leg_lower))
        object.__setattr__(self, "leg_upper", tuple(float(v) for v in self.leg_upper))
        for name in ("nominal_foot_sigma_z", "nominal_foot_sigma_v"):
            if not getattr(self, name) > 0:
                raise InvalidValueError(name, getattr(self, name), "> 0", "use a positive width")
        for stem in ("feet_distance", "feet_clearance"):
            lo, hi = getattr(self, f"{stem}_min"), getattr(self, f"{stem}_max")
            if not lo < hi:
                raise InvalidValueError(f"{stem}_min", lo, f"< {stem}_max = {hi} m", "swap them")
        if not 0 < self.soft_dof_pos_limit <= 1:
            raise InvalidValueError("soft_dof_pos_limit", self.soft_dof_pos_limit, "in (0, 1]")
        for name in ("leg_lower", "leg_upper"):
            if len(getattr(self, name)) != len(LEG_INDEX):
                raise InvalidValueError(name, getattr(self, name), "6 values, LimX leg order")
        if not all(lo < hi for lo, hi in zip(self.leg_lower, self.leg_upper, strict=True)):
            raise InvalidValueError("leg_lower", self.leg_lower, "< leg_upper per joint", "swap")

    @classmethod
    def for_robot(cls, spec: RobotSpec, **changes: Any) -> RewardConfig:
        """Table II's config with its robot-dependent parameters fitted to ``spec``.

        The defaults are Tron1's (see the attributes). For another robot, or Tron1 with other
        links or masses, they scale with it, so the paper's shaping means the same thing:

        - ``base_height_target``: x (standing height / Tron1's standing height);
        - ``feet_distance_min``/``max``: x (lateral wheel spacing at the default pose / Tron1's);
        - ``feet_contact_force_max``: x (total mass / Tron1's), about one weight either way;
        - the ``feet_contact_forces`` weight: / (total mass / Tron1's), since its term is an
          overload in newtons, which grows with the weight (a 65 kg robot's landing otherwise
          costs three times a Tron1's for the same relative overload);
        - the ``opposite_wheel_vel`` weight: x (wheel radius / Tron1's), since its term is a
          wheel speed in rad/s: so it charges the backward rim speed, as for Tron1 (a wheel of
          0.055 m turns 2.3 times as fast as Tron1's for the same drive);
        - ``leg_lower``/``leg_upper``: the spec's joint ranges (right leg mirrored).

        For the ``tron1`` preset every ratio is exactly 1 and the result is the default config.
        ``changes`` (``--reward FIELD=VALUE``) are applied last.
        """
        from models.kinematic_tree import standing_height
        from models.presets import get_robot

        reference = get_robot("tron1")
        height = standing_height(spec) / standing_height(reference)
        width = _wheel_spacing(spec) / _wheel_spacing(reference)
        mass = spec.total_mass / reference.total_mass
        radius = spec.wheel_radius / reference.wheel_radius
        base = cls()
        ranges = [
            side_range(kind, side, getattr(spec, f"{kind}_range"))
            for side in SIDES
            for kind in LEG_JOINT_KINDS
        ]
        fitted: dict[str, Any] = {
            "base_height_target": base.base_height_target * height,
            "feet_distance_min": base.feet_distance_min * width,
            "feet_distance_max": base.feet_distance_max * width,
            "feet_contact_force_max": base.feet_contact_force_max * mass,
            "feet_contact_forces": base.feet_contact_forces / mass,
            "opposite_wheel_vel": base.opposite_wheel_vel * radius,
            "leg_lower": tuple(lo for lo, _ in ranges),
            "leg_upper": tuple(hi for _, hi in ranges),
        }
        return cls(**{**fitted, **changes})

    def potentials(self, state: EnvState) -> np.ndarray:
        """:func:`tracking_potentials` with this config's kernel sharpness."""
        return tracking_potentials(state, self.tracking_sharpness, self.yaw_tracking_sharpness)

    def stage2(self) -> RewardConfig:
        """This config with the "same foot x position" weight of the paper's Stage II."""
        return dataclasses.replace(self, same_foot_x_position=STAGE2_SAME_FOOT_X)


def _wheel_spacing(spec: RobotSpec) -> float:
    """Lateral distance between the wheel centres at the default pose [m]."""
    from models import names
    from models.kinematic_tree import body_poses, default_joint_angles, robot_tree

    poses = body_poses(robot_tree(spec), default_joint_angles(spec))
    left, right = (poses[names.link_name("wheel", side)][1] for side in SIDES)
    return float(left[1] - right[1])


def tracking_potentials(
    state: EnvState,
    sharpness: float = TRACKING_SHARPNESS,
    yaw_sharpness: float = TRACKING_SHARPNESS,
) -> np.ndarray:
    """Potentials ``(phi_x, phi_y, phi_w)`` of the "pb" terms: the tracking kernels, (N, 3).

    ``sharpness`` is the 20 in exp(-20 e^2) and ``yaw_sharpness`` the 20 in exp(-20 |e|)
    (paper, Table II; ``RewardConfig``'s ``tracking_sharpness``, ``yaw_tracking_sharpness``).

    The env stores these in ``state.potential`` every step and the previous step's in
    ``state.potential_prev``; on reset it must set ``potential_prev = potential`` so the pb terms
    are 0 there (LimX mask them with the reset flag for the same reason).
    """
    velocity = np.column_stack([state.base_lin_vel[:, :2], state.base_ang_vel[:, 2]])
    err = state.commands - velocity
    phi_xy = np.exp(-sharpness * err[:, :2] ** 2)
    phi_w = np.exp(-yaw_sharpness * np.abs(err[:, 2]))
    return np.column_stack([phi_xy, phi_w])


#: The potential-based ("pb") terms: weight x (phi_t - phi_{t-1}) / dt, a shaping whose
#: per-step reward (x dt) sums over an episode to weight x (phi_end - phi_start). The env keeps
#: them outside its only-positive clip (``EnvConfig.only_positive_rewards``): inside it, the
#: clip cuts off their negative steps and a policy that shakes its base earns the rectified
#: differences.
SHAPING_TERMS = ("lin_vel_tracking_x_pb", "lin_vel_tracking_y_pb", "ang_vel_tracking_pb")
#: Terms the env adds after the only-positive clip: the shaping terms, and ``landing_speed``,
#: whose one-step charge at a touchdown would otherwise be cut to that step's positive reward
#: (a landing at 0.3 m/s and one at 1 m/s would cost the same).
UNCLIPPED_TERMS = (*SHAPING_TERMS, "landing_speed")


def _pb(state: EnvState, axis: int) -> np.ndarray:
    n = state.num_envs
    for name in ("potential", "potential_prev"):
        if getattr(state, name).shape != (n, 3):
            shape = getattr(state, name).shape
            fix = "fill it with tracking_potentials(state) every step"
            raise InvalidValueError(f"state.{name}", shape, f"shape ({n}, 3)", fix)
    return (state.potential[:, axis] - state.potential_prev[:, axis]) / state.dt


def _wheels_in_base(state: EnvState) -> np.ndarray:
    """Wheel centres relative to the base origin in the base frame, (N, 2, 3) [m]."""
    v = state.wheel_pos - state.base_pos[:, None, :]
    return quat_rotate_inverse(state.base_quat[:, None, :], v)


def _sq_sum(x: np.ndarray) -> np.ndarray:
    return np.sum(x**2, axis=1)


# --- Task -------------------------------------------------------------------------------------
def _tracking_target_pos(s: EnvState, c: RewardConfig) -> np.ndarray:
    """exp(-2 e) - 0.2 e, e = |q - q_target| over the hip/knee of the lifting legs."""
    err = (s.q[:, HIP_KNEE_INDEX] - s.instruction_targets) * s.lifting[:, :, None]
    e = np.sqrt(np.sum(err**2, axis=(1, 2)))
    gate = s.lift_active & s.lifting.any(axis=1)  # no lifting leg: nothing to track
    return gate * (np.exp(-TARGET_POS_SHARPNESS * e) - TARGET_POS_SLOPE * e)


def _feet_air_time(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_i min(t_air_i, 0.5) on first contact; t_air is the air phase just ended."""
    return s.lift_active * np.sum(np.minimum(s.air_time, AIR_TIME_CAP) * s.first_contact, axis=1)


def _feet_contact_number(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_i [contact_i == stance_i] - 1.3 [contact_i != stance_i], stance = not lifting."""
    match = s.wheel_contact == ~s.lifting
    return s.lift_active * np.sum(np.where(match, 1.0, -CONTACT_MISMATCH_PENALTY), axis=1)


def _feet_clearance(s: EnvState, c: RewardConfig) -> np.ndarray:
    """Number of swing (lifting) wheels with h_min < clearance < h_max."""
    h = s.wheel_clearance
    band = (h > c.feet_clearance_min) & (h < c.feet_clearance_max)
    return s.lift_active * np.sum(s.lifting & band, axis=1)


# --- Style ------------------------------------------------------------------------------------
def _nominal_foot_position(s: EnvState, c: RewardConfig) -> np.ndarray:
    """mean_i exp(-((z_i - z_nom)^2 / sigma_z^2 + |cmd|^2 / sigma_v^2)), z in the base frame."""
    default_z = -(c.base_height_target - s.wheel_radius[:, None])
    z_nom = default_z if c.nominal_foot_z is None else c.nominal_foot_z
    dz = _wheels_in_base(s)[:, :, 2] - z_nom
    speed = _sq_sum(s.commands) / c.nominal_foot_sigma_v**2  # all 3 commands, as LimX do
    return np.mean(np.exp(-(dz**2 / c.nominal_foot_sigma_z**2 + speed[:, None])), axis=1)


def _feet_distance(s: EnvState, c: RewardConfig) -> np.ndarray:
    """max(0, d_min - d) + max(0, d - d_max), d = y_L - y_R in the base frame (signed)."""
    feet = _wheels_in_base(s)
    d = feet[:, 0, 1] - feet[:, 1, 1]
    return np.maximum(0.0, c.feet_distance_min - d) + np.maximum(0.0, d - c.feet_distance_max)


def _same_foot_x_position(s: EnvState, c: RewardConfig) -> np.ndarray:
    """|x_L - x_R| in the base frame [m]."""
    feet = _wheels_in_base(s)
    return np.abs(feet[:, 0, 0] - feet[:, 1, 0])


def _wheel_zero_velocity(s: EnvState, c: RewardConfig) -> np.ndarray:
    """exp(-sum_j [swing_j] wheel_speed_j^2): swing wheels should stop spinning."""
    return np.exp(-np.sum(s.lifting * s.qd[:, WHEEL_INDEX] ** 2, axis=1))


def _wheel_spin(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_j max(0, 0.8 |r wheel_speed_j| - |v_wheel_j| - 0.1): rim faster than the wheel moves."""
    rim = np.abs(s.wheel_radius[:, None] * s.qd[:, WHEEL_INDEX])
    slip = WHEEL_SPIN_RATIO * rim - np.linalg.norm(s.wheel_vel, axis=2) - WHEEL_SPIN_MARGIN
    return np.sum(np.maximum(0.0, slip), axis=1)


def _opposite_base_vel(s: EnvState, c: RewardConfig) -> np.ndarray:
    """max(0, -sgn(cmd_x) v_x): 0 for a zero command."""
    return np.maximum(0.0, -np.sign(s.commands[:, 0]) * s.base_lin_vel[:, 0])


def _opposite_wheel_vel(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_j max(0, -sgn(cmd_x) wheel_speed_j); positive wheel speed drives forward."""
    sign = np.sign(s.commands[:, :1])
    return np.sum(np.maximum(0.0, -sign * s.qd[:, WHEEL_INDEX]), axis=1)


# --- Regularisation ---------------------------------------------------------------------------
def _collision(s: EnvState, c: RewardConfig) -> np.ndarray:
    """Number of penalised bodies with a contact force above 1 N."""
    return np.sum(s.penalised_contact > COLLISION_FORCE, axis=1).astype(float)


def _feet_contact_forces(s: EnvState, c: RewardConfig) -> np.ndarray:
    """max(0, mean_i F_z,i - F_max) [N], F_z the world-vertical wheel contact force."""
    return np.maximum(0.0, np.mean(s.wheel_force[:, :, 2], axis=1) - c.feet_contact_force_max)


def _landing_speed(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_i [first contact_i] max(0, -v_z,i) [m/s]: downward speed of wheels touching down.

    Not in Table II: a wheel that lands faster than PhysX's bounce threshold bounces with its
    sampled restitution (docs/EXPERIMENTS.md run 16: with restitution off the shipped policy
    climbs 8 / 10 cm in 92 / 95 % instead of 79 / 85 %), so this term rewards landing softly.
    ``v_z`` is the wheel centre's world velocity over the policy step that ends on the landing.
    """
    return np.sum(s.first_contact * np.maximum(0.0, -s.wheel_vel[:, :, 2]), axis=1)


def _dof_pos_limits(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_j distance of leg joint j outside its soft range [rad] (legged_gym's form)."""
    lower, upper = np.asarray(c.leg_lower), np.asarray(c.leg_upper)
    mid, half = (lower + upper) / 2, (upper - lower) / 2 * c.soft_dof_pos_limit
    q = s.q[:, LEG_INDEX]
    return np.sum(np.maximum(0.0, (mid - half) - q) + np.maximum(0.0, q - (mid + half)), axis=1)


RewardTerm = Callable[[EnvState, RewardConfig], np.ndarray]

#: Table II, in its order, then ours: name -> unweighted term per env, (N,).
REWARD_TERMS: dict[str, RewardTerm] = {
    "lin_vel_tracking_x": lambda s, c: c.potentials(s)[:, 0],
    "lin_vel_tracking_y": lambda s, c: c.potentials(s)[:, 1],
    "lin_vel_tracking_x_pb": lambda s, c: _pb(s, 0),
    "lin_vel_tracking_y_pb": lambda s, c: _pb(s, 1),
    "ang_vel_tracking": lambda s, c: c.potentials(s)[:, 2],
    "ang_vel_tracking_pb": lambda s, c: _pb(s, 2),
    "tracking_target_pos": _tracking_target_pos,
    "feet_air_time": _feet_air_time,
    "feet_contact_number": _feet_contact_number,
    "feet_clearance": _feet_clearance,
    "nominal_foot_position": _nominal_foot_position,
    "default_pose": lambda s, c: np.sum(np.abs(s.q - s.default_q)[:, LEG_INDEX], axis=1),
    "feet_distance": _feet_distance,
    "wheel_zero_velocity": _wheel_zero_velocity,
    "same_foot_x_position": _same_foot_x_position,
    "base_height": lambda s, c: np.abs(s.base_height - c.base_height_target),
    "orientation": lambda s, c: _sq_sum(s.projected_gravity[:, :2]),
    "wheel_spin": _wheel_spin,
    "opposite_base_vel": _opposite_base_vel,
    "opposite_wheel_vel": _opposite_wheel_vel,
    "lin_vel_z": lambda s, c: s.base_lin_vel[:, 2] ** 2,
    "ang_vel_xy": lambda s, c: _sq_sum(s.base_ang_vel[:, :2]),
    "torques": lambda s, c: _sq_sum(s.tau),
    "dof_acc": lambda s, c: _sq_sum(s.qdd),
    "dof_vel": lambda s, c: _sq_sum(s.qd),
    "action_rate": lambda s, c: _sq_sum(s.actions - s.last_actions),
    "action_smooth": lambda s, c: _sq_sum(s.actions - 2 * s.last_actions + s.last_last_actions),
    "collision": _collision,
    "feet_contact_forces": _feet_contact_forces,
    "dof_pos_limits": _dof_pos_limits,
    "landing_speed": _landing_speed,
}
#: The conditioned terms, gated by ``state.lift_active`` (paper, "Conditioned Reward Formulation").
LIFTING_TERMS: tuple[str, ...] = (
    "tracking_target_pos",
    "feet_air_time",
    "feet_contact_number",
    "feet_clearance",
)


def _kernel_constants(
    config: RewardConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(params, leg_lower, leg_upper, weights)`` of :func:`learning.kernels.reward_terms`.

    ``weights`` in :data:`REWARD_TERMS` order, before the penalty scale; built once per config.
    """
    cached = _KERNEL_CONSTANTS.get(config)
    if cached is None:
        from learning.kernels import REWARD_PARAMS

        fixed = {
            "target_pos_sharpness": TARGET_POS_SHARPNESS,
            "target_pos_slope": TARGET_POS_SLOPE,
            "air_time_cap": AIR_TIME_CAP,
            "contact_mismatch_penalty": CONTACT_MISMATCH_PENALTY,
            "wheel_spin_ratio": WHEEL_SPIN_RATIO,
            "wheel_spin_margin": WHEEL_SPIN_MARGIN,
            "collision_force": COLLISION_FORCE,
        }
        values = [fixed[name] if name in fixed else getattr(config, name) for name in REWARD_PARAMS]
        params = np.array([np.nan if v is None else float(v) for v in values])
        weights = np.array([getattr(config, name) for name in REWARD_TERMS], dtype=float)
        cached = (params, np.array(config.leg_lower), np.array(config.leg_upper), weights)
        _KERNEL_CONSTANTS[config] = cached
    return cached


_KERNEL_CONSTANTS: dict[RewardConfig, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}


#: The EnvState fields :func:`learning.kernels.reward_terms` reads, in its argument order.
_KERNEL_FIELDS = (
    "base_pos",
    "base_quat",
    "base_lin_vel",
    "base_ang_vel",
    "projected_gravity",
    "base_height",
    "q",
    "qd",
    "qdd",
    "tau",
    "default_q",
    "actions",
    "last_actions",
    "last_last_actions",
    "instruction_targets",
    "commands",
    "wheel_pos",
    "wheel_vel",
    "wheel_force",
    "wheel_contact",
    "air_time",
    "first_contact",
    "wheel_clearance",
    "lifting",
    "lift_active",
    "penalised_contact",
    "wheel_radius",
    "potential",
    "potential_prev",
)
_BOOL_FIELDS = ("wheel_contact", "first_contact", "lifting", "lift_active")
_FLOAT_FIELDS = tuple(name for name in _KERNEL_FIELDS if name not in _BOOL_FIELDS)


def compute_rewards(
    state: EnvState, config: RewardConfig, penalty_scale: float = 1.0
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Weighted reward terms and their sum, not scaled by ``dt``, in one compiled pass.

    :func:`learning.kernels.reward_terms` computes every term of :data:`REWARD_TERMS` (the
    definition) in one loop over the envs; :func:`reference_rewards` is the same through the
    numpy functions, and the two agree to rounding (tests/learning/test_rewards.py).

    Args:
        state: The batch after a policy step, with ``potential``/``potential_prev`` filled
            (:func:`tracking_potentials`).
        config: Weights and formula parameters.
        penalty_scale: Factor on every term with a negative weight (a penalty curriculum,
            Hwangbo et al. 2019's "curriculum factor" on cost terms); 1 is the paper's table.

    Returns:
        ``(total, terms)``: the reward per env, (N,), and ``weight * term`` per name, (N,) each;
        ``total`` is their sum, left to right.

    Raises:
        InvalidValueError: ``state.potential`` or ``potential_prev`` is not (N, 3).
    """
    from learning.kernels import REWARD_TERM_ORDER, reward_terms

    _pb(state, 0)  # the potentials' shape check
    params, lower, upper, weights = _kernel_constants(config)
    f, b = _FLOAT_FIELDS, _BOOL_FIELDS
    arrays = {name: np.ascontiguousarray(getattr(state, name), dtype=float) for name in f}
    arrays.update({name: np.ascontiguousarray(getattr(state, name), dtype=bool) for name in b})
    weighted, total = reward_terms(
        *(arrays[name] for name in _KERNEL_FIELDS),
        float(state.dt),
        params,
        lower,
        upper,
        float(config.soft_dof_pos_limit),
        np.where(weights < 0, weights * penalty_scale, weights),  # penalties scaled
    )
    return total, {name: weighted[:, k] for k, name in enumerate(REWARD_TERM_ORDER)}


def reference_rewards(
    state: EnvState, config: RewardConfig, penalty_scale: float = 1.0
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """:func:`compute_rewards` through the numpy term functions of :data:`REWARD_TERMS`."""
    terms = {}
    for name, fn in REWARD_TERMS.items():
        weight = getattr(config, name)
        if weight < 0:
            weight *= penalty_scale
        terms[name] = weight * np.asarray(fn(state, config), dtype=float)
    total = sum(terms.values(), np.zeros(state.num_envs))
    return total, terms
