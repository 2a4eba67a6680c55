"""Reward weights and parameters (:class:`RewardConfig`), and the weighted total of the terms.

The terms themselves are the table :data:`learning.reward_terms.REWARD_TERMS`, one row per term
(name, numpy definition, parameters; the paper's Table II and one of ours, re-exported here),
with their compiled pass. Every weight field of :class:`RewardConfig` is a row's name and every
other field a parameter (:data:`PARAMETER_FIELDS`). :func:`compute_rewards` weights the terms
and returns the total with the weighted terms, so the logged terms sum to the reward exactly.

Scaling: nothing here multiplies by ``dt``. legged_gym (and LimX's code built on it) multiplies
every weight by the policy step; the env does the same (``ClimbEnv``). Either way the terms'
relative sizes are the same.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections import namedtuple
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from learning.env_state import EnvState
from learning.reward_terms import (
    AIR_TIME_CAP,
    COLLISION_FORCE,
    CONTACT_MISMATCH_PENALTY,
    LIFTING_TERMS,
    REWARD_TERMS,
    SHAPING_TERMS,
    TARGET_POS_SHARPNESS,
    TARGET_POS_SLOPE,
    TRACKING_SHARPNESS,
    UNCLIPPED_TERMS,
    WHEEL_SPIN_MARGIN,
    WHEEL_SPIN_RATIO,
    KernelState,
    RewardTerm,
    weighted_terms,
)
from models.errors import InvalidValueError
from models.names import LEG_TOPOLOGIES, SIDES, side_range

if TYPE_CHECKING:
    from models.robot_spec import RobotSpec

__all__ = [
    "AIR_TIME_CAP",
    "COLLISION_FORCE",
    "CONTACT_MISMATCH_PENALTY",
    "LIFTING_TERMS",
    "PARAMETER_FIELDS",
    "REWARD_TERMS",
    "SHAPING_TERMS",
    "STAGE2_SAME_FOOT_X",
    "TARGET_POS_SHARPNESS",
    "TARGET_POS_SLOPE",
    "TRACKING_SHARPNESS",
    "TRON1_LEG_LOWER",
    "TRON1_LEG_UPPER",
    "UNCLIPPED_TERMS",
    "WHEEL_SPIN_MARGIN",
    "WHEEL_SPIN_RATIO",
    "RewardConfig",
    "RewardTerm",
    "compute_rewards",
    "leg_limits",
    "reference_rewards",
    "tracking_potentials",
]

#: Leg joint counts of the leg topologies (``RewardConfig.leg_lower`` has one of them).
LEG_JOINT_COUNTS = frozenset(2 * (len(kinds) - 1) for kinds in LEG_TOPOLOGIES.values())

#: Weight of "same foot x position" in Stage II (paper, Table II); 0 in Stage I.
STAGE2_SAME_FOOT_X = -2.0


def leg_limits(spec: RobotSpec) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``(lower, upper)`` of the leg joints in the spec's layout order [rad], R mirrored.

    LimX's 6 (abad, hip, knee per side) for the presets; 4 for a hip-knee-wheel robot.
    """
    ranges = [
        side_range(kind, side, getattr(spec, f"{kind}_range"))
        for side in SIDES
        for kind in spec.layout.leg_kinds
    ]
    return tuple(lo for lo, _ in ranges), tuple(hi for _, hi in ranges)


def _tron1_leg_limits() -> tuple[tuple[float, ...], tuple[float, ...]]:
    from models.presets import get_robot

    return leg_limits(get_robot("tron1"))


#: The ``tron1`` preset's leg joint limits in the 6-leg-joint order [rad] (R mirrored as in
#: LimX's URDF): ``RewardConfig``'s defaults.
TRON1_LEG_LOWER, TRON1_LEG_UPPER = _tron1_leg_limits()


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
            not, so the kernel gives almost no gradient toward correcting a yaw error; 4 gives
            exp(-2) = 0.14 there and 0.67 at 0.1 rad/s.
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
        leg_lower: Leg joint lower limits, in the robot's layout order (6 leg joints in LimX
            order; 4 for hip-knee-wheel legs; the env checks the count) [rad] (default: the
            ``tron1`` preset's, :data:`TRON1_LEG_LOWER`; :meth:`for_robot` takes the robot's).
        leg_upper: Leg joint upper limits [rad] (:data:`TRON1_LEG_UPPER`).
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
            if len(getattr(self, name)) not in LEG_JOINT_COUNTS:
                raise InvalidValueError(
                    name,
                    getattr(self, name),
                    "one value per leg joint in the robot's layout order (6 for LimX's legs, "
                    "4 for hip-knee-wheel legs)",
                    "use RewardConfig.for_robot(spec)",
                )
        if len(self.leg_lower) != len(self.leg_upper):
            raise InvalidValueError(
                "leg_upper", self.leg_upper, f"{len(self.leg_lower)} values, as leg_lower"
            )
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
        lower, upper = leg_limits(spec)
        fitted: dict[str, Any] = {
            "base_height_target": base.base_height_target * height,
            "feet_distance_min": base.feet_distance_min * width,
            "feet_distance_max": base.feet_distance_max * width,
            "feet_contact_force_max": base.feet_contact_force_max * mass,
            "feet_contact_forces": base.feet_contact_forces / mass,
            "opposite_wheel_vel": base.opposite_wheel_vel * radius,
            "leg_lower": lower,
            "leg_upper": upper,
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


#: ``RewardConfig``'s fields that are not weights: the formula parameters the compiled terms read
#: by name (with ``dt``), in field order.
PARAMETER_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(RewardConfig) if f.name not in REWARD_TERMS
)
# A namedtuple class built from the fields (numba reads it as a struct, by field name).
_KernelParams = cast(Any, namedtuple)("_KernelParams", [*PARAMETER_FIELDS, "dt"])
_BOOL_FIELDS = frozenset(
    name
    for name, value in vars(EnvState.zeros(1)).items()
    if isinstance(value, np.ndarray) and value.dtype == np.bool_
)
#: The state's index arrays (the joint layout's columns), passed as int64.
_INDEX_FIELDS = frozenset(("leg_index", "wheel_index", "hip_knee_index"))


@functools.lru_cache(maxsize=64)
def _kernel_params(config: RewardConfig, dt: float) -> Any:
    """The parameters by name as :func:`learning.reward_terms.weighted_terms` reads them.

    Built once per config and step (configs are frozen); the pass only reads them.
    """
    values: list[Any] = []
    for name in PARAMETER_FIELDS:
        value = getattr(config, name)
        if isinstance(value, tuple):
            values.append(np.array(value, dtype=float))
        else:
            values.append(np.nan if value is None else float(value))
    return _KernelParams(*values, float(dt))


def _kernel_state(state: EnvState) -> Any:
    """The state's arrays as contiguous float64 / bool, by name."""
    arrays: list[np.ndarray] = []
    for name in KernelState._fields:
        dtype = bool if name in _BOOL_FIELDS else np.int64 if name in _INDEX_FIELDS else float
        arrays.append(np.ascontiguousarray(getattr(state, name), dtype=dtype))
    return KernelState(*arrays)


def _check_potentials(state: EnvState) -> None:
    n = state.num_envs
    for name in ("potential", "potential_prev"):
        if getattr(state, name).shape != (n, 3):
            shape = getattr(state, name).shape
            fix = "fill it with tracking_potentials(state) every step"
            raise InvalidValueError(f"state.{name}", shape, f"shape ({n}, 3)", fix)


@functools.lru_cache(maxsize=64)
def _weights(config: RewardConfig, penalty_scale: float) -> np.ndarray:
    """The weights in table order, penalties (negative weights) scaled (read only)."""
    weights = np.array([getattr(config, name) for name in REWARD_TERMS], dtype=float)
    return np.where(weights < 0, weights * penalty_scale, weights)


def compute_rewards(
    state: EnvState, config: RewardConfig, penalty_scale: float = 1.0
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Weighted reward terms and their sum, not scaled by ``dt``, in one compiled pass.

    Every row of :data:`REWARD_TERMS` through its compiled definition, in one loop over the
    envs (:func:`learning.reward_terms.weighted_terms`); :func:`reference_rewards` is the same
    through the numpy definitions, and the two agree to rounding
    (tests/learning/test_rewards.py).

    Args:
        state: The batch after a policy step, with ``potential``/``potential_prev`` filled
            (:func:`tracking_potentials`).
        config: Weights and formula parameters.
        penalty_scale: Factor on every term with a negative weight (a penalty curriculum,
            Hwangbo et al. 2019's "curriculum factor" on cost terms); 1 is the paper's table.

    Returns:
        ``(total, terms)``: the reward per env, (N,), and ``weight * term`` per name, (N,) each,
        in table order; ``total`` is their sum, left to right.

    Raises:
        InvalidValueError: ``state.potential`` or ``potential_prev`` is not (N, 3).
    """
    _check_potentials(state)
    weighted, total = weighted_terms(
        _kernel_state(state),
        _kernel_params(config, state.dt),
        _weights(config, penalty_scale),
    )
    return total, {name: weighted[:, k] for k, name in enumerate(REWARD_TERMS)}


def reference_rewards(
    state: EnvState, config: RewardConfig, penalty_scale: float = 1.0
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """:func:`compute_rewards` through the numpy definitions of :data:`REWARD_TERMS`."""
    _check_potentials(state)
    weights = _weights(config, penalty_scale)
    terms = {
        name: weight * np.asarray(row(state, config), dtype=float)
        for weight, (name, row) in zip(weights, REWARD_TERMS.items(), strict=True)
    }
    total = sum(terms.values(), np.zeros(state.num_envs))
    return total, terms
