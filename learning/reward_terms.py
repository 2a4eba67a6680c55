"""The reward terms, each declared once: a row of :data:`REWARD_TERMS` per term.

The paper's 30 terms (Table II) and one of ours are the rows of :data:`REWARD_TERMS`, in the
table's order. A row (:class:`RewardTerm`) names the term, which is also the name of its weight
field in :class:`learning.rewards.RewardConfig` and of its logged reward, holds its numpy
definition (a whole batch, ``(N,)``, the readable reference) and names the ``RewardConfig``
parameters the formula reads. The table's order gives the columns of the compiled pass
(:data:`SLOT`), the order of the weights and of the logged terms, so nothing else lists the
terms. The compiled pass (:func:`weighted_terms`) computes the terms of one env at a time in a
few pieces grouped by what they share, each writing its terms by name (``t[SLOT.name]``) and
repeating the numpy definitions operation for operation, without fast-math, so the two agree
to rounding (numba's ``exp`` may differ from numpy's in the last bit). Tests check the two agree
term by term, and that each row's parameters are exactly those that change it.

Every term is *unweighted*; :func:`learning.rewards.compute_rewards` weights and sums them.
Nothing here multiplies by ``dt`` (the env does, see ``ClimbEnv``).

Conditioned terms (paper, "Conditioned Reward Formulation"): the four :data:`LIFTING_TERMS` are
multiplied by the per-env ``state.lift_active`` inside their functions. Where a term is per
foot, "swing" means the leg is lifting (``state.lifting``, per leg) and "stance" that it is not.
Feet air time uses the per-env gate only: the touchdown that ends a lift may come on the step
the leg stops lifting.

Frames: foot positions for the foot-pose terms (nominal foot position, feet distance, same foot
x) are wheel centres relative to the base origin, rotated into the base frame.

The compiled pieces read ``s``, a :data:`KernelState` (the ``EnvState`` arrays by name), and
``p``, the parameters by name (``RewardConfig``'s non-weight fields and ``dt``;
``nominal_foot_z = None`` is NaN). The joints are read through the state's index arrays
(``leg_index``, ``wheel_index``, ``hip_knee_index``: the robot's joint layout), so one compiled
pass serves every layout. Numba's disk cache follows this file: it does not see edits of the
helpers it calls from :mod:`learning.kernels` (``rotate_inverse``), which the tests would then
report as a disagreement.
"""

from __future__ import annotations

import dataclasses
from collections import namedtuple
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numba
import numpy as np

from learning.env_state import EnvState, quat_rotate_inverse
from learning.kernels import rotate_inverse

if TYPE_CHECKING:
    from learning.rewards import RewardConfig

# Fixed numbers of the paper's formulas (Table II).
TRACKING_SHARPNESS = 20.0  # exp(-20 e^2) velocity kernels, exp(-20 |e|) for yaw
TARGET_POS_SHARPNESS = 2.0  # exp(-2 |e|) - 0.2 |e|
TARGET_POS_SLOPE = 0.2
AIR_TIME_CAP = 0.5  # [s]
CONTACT_MISMATCH_PENALTY = 1.3
WHEEL_SPIN_RATIO = 0.8
WHEEL_SPIN_MARGIN = 0.1  # [m/s]
COLLISION_FORCE = 1.0  # [N]

#: The ``EnvState`` arrays by name, as the compiled pass reads them (all of them).
KernelState = cast(Any, namedtuple)(
    "KernelState",
    [f.name for f in dataclasses.fields(EnvState) if f.name not in ("dt", "k_ff")],
)

_jit = numba.njit(cache=True, nogil=True)


@dataclass(frozen=True)
class RewardTerm:
    """One reward term: a row of :data:`REWARD_TERMS`.

    Attributes:
        name: The term, its weight field in ``RewardConfig`` and its logged name.
        reference: Numpy definition: ``(EnvState, RewardConfig) -> (N,)``, unweighted.
        params: The ``RewardConfig`` parameters (non-weight fields) the formula reads.
    """

    name: str
    reference: Callable[[EnvState, RewardConfig], np.ndarray]
    params: tuple[str, ...] = ()

    def __call__(self, state: EnvState, config: RewardConfig) -> np.ndarray:
        """The numpy definition on a batch, (N,)."""
        return self.reference(state, config)


def _pb(state: EnvState, axis: int) -> np.ndarray:
    return (state.potential[:, axis] - state.potential_prev[:, axis]) / state.dt


def _wheels_in_base(state: EnvState) -> np.ndarray:
    """Wheel centres relative to the base origin in the base frame, (N, 2, 3) [m]."""
    v = state.wheel_pos - state.base_pos[:, None, :]
    return quat_rotate_inverse(state.base_quat[:, None, :], v)


def _sq_sum(x: np.ndarray) -> np.ndarray:
    return np.sum(x**2, axis=1)


# --- Task -------------------------------------------------------------------------------------
def _lin_vel_tracking_x(s: EnvState, c: RewardConfig) -> np.ndarray:
    """exp(-sharpness (cmd_x - v_x)^2), the potential phi_x."""
    return c.potentials(s)[:, 0]


def _lin_vel_tracking_y(s: EnvState, c: RewardConfig) -> np.ndarray:
    """exp(-sharpness (cmd_y - v_y)^2), the potential phi_y."""
    return c.potentials(s)[:, 1]


def _ang_vel_tracking(s: EnvState, c: RewardConfig) -> np.ndarray:
    """exp(-yaw_sharpness |cmd_yaw - w_z|), the potential phi_w."""
    return c.potentials(s)[:, 2]


def _lin_vel_tracking_x_pb(s: EnvState, c: RewardConfig) -> np.ndarray:
    """(phi_x - phi_x,prev) / dt."""
    return _pb(s, 0)


def _lin_vel_tracking_y_pb(s: EnvState, c: RewardConfig) -> np.ndarray:
    """(phi_y - phi_y,prev) / dt."""
    return _pb(s, 1)


def _ang_vel_tracking_pb(s: EnvState, c: RewardConfig) -> np.ndarray:
    """(phi_w - phi_w,prev) / dt."""
    return _pb(s, 2)


def _tracking_target_pos(s: EnvState, c: RewardConfig) -> np.ndarray:
    """exp(-2 e) - 0.2 e, e = |q - q_target| over the hip/knee of the lifting legs."""
    err = (s.q[:, s.hip_knee_index] - s.instruction_targets) * s.lifting[:, :, None]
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


def _default_pose(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_j |q_j - q_default,j| over the leg joints [rad]."""
    return np.sum(np.abs(s.q - s.default_q)[:, s.leg_index], axis=1)


def _feet_distance(s: EnvState, c: RewardConfig) -> np.ndarray:
    """max(0, d_min - d) + max(0, d - d_max), d = y_L - y_R in the base frame (signed)."""
    feet = _wheels_in_base(s)
    d = feet[:, 0, 1] - feet[:, 1, 1]
    return np.maximum(0.0, c.feet_distance_min - d) + np.maximum(0.0, d - c.feet_distance_max)


def _wheel_zero_velocity(s: EnvState, c: RewardConfig) -> np.ndarray:
    """exp(-sum_j [swing_j] wheel_speed_j^2): swing wheels should stop spinning."""
    return np.exp(-np.sum(s.lifting * s.qd[:, s.wheel_index] ** 2, axis=1))


def _same_foot_x_position(s: EnvState, c: RewardConfig) -> np.ndarray:
    """|x_L - x_R| in the base frame [m]."""
    feet = _wheels_in_base(s)
    return np.abs(feet[:, 0, 0] - feet[:, 1, 0])


def _base_height(s: EnvState, c: RewardConfig) -> np.ndarray:
    """|h - h_target| above the terrain [m]."""
    return np.abs(s.base_height - c.base_height_target)


def _orientation(s: EnvState, c: RewardConfig) -> np.ndarray:
    """g_x^2 + g_y^2 of the projected gravity."""
    return _sq_sum(s.projected_gravity[:, :2])


def _wheel_spin(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_j max(0, 0.8 |r wheel_speed_j| - |v_wheel_j| - 0.1): rim faster than the wheel moves."""
    rim = np.abs(s.wheel_radius[:, None] * s.qd[:, s.wheel_index])
    slip = WHEEL_SPIN_RATIO * rim - np.linalg.norm(s.wheel_vel, axis=2) - WHEEL_SPIN_MARGIN
    return np.sum(np.maximum(0.0, slip), axis=1)


def _opposite_base_vel(s: EnvState, c: RewardConfig) -> np.ndarray:
    """max(0, -sgn(cmd_x) v_x): 0 for a zero command."""
    return np.maximum(0.0, -np.sign(s.commands[:, 0]) * s.base_lin_vel[:, 0])


def _opposite_wheel_vel(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_j max(0, -sgn(cmd_x) wheel_speed_j); positive wheel speed drives forward."""
    sign = np.sign(s.commands[:, :1])
    return np.sum(np.maximum(0.0, -sign * s.qd[:, s.wheel_index]), axis=1)


# --- Regularisation ---------------------------------------------------------------------------
def _lin_vel_z(s: EnvState, c: RewardConfig) -> np.ndarray:
    """v_z^2 in the base frame."""
    return s.base_lin_vel[:, 2] ** 2


def _ang_vel_xy(s: EnvState, c: RewardConfig) -> np.ndarray:
    """w_x^2 + w_y^2 in the base frame."""
    return _sq_sum(s.base_ang_vel[:, :2])


def _torques(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_j tau_j^2 [N^2 m^2]."""
    return _sq_sum(s.tau)


def _dof_acc(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_j qdd_j^2."""
    return _sq_sum(s.qdd)


def _dof_vel(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_j qd_j^2."""
    return _sq_sum(s.qd)


def _action_rate(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_j (a_j - a_j,prev)^2."""
    return _sq_sum(s.actions - s.last_actions)


def _action_smooth(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_j (a_j - 2 a_j,prev + a_j,prev2)^2."""
    return _sq_sum(s.actions - 2 * s.last_actions + s.last_last_actions)


def _collision(s: EnvState, c: RewardConfig) -> np.ndarray:
    """Number of penalised bodies with a contact force above 1 N."""
    return np.sum(s.penalised_contact > COLLISION_FORCE, axis=1).astype(float)


def _feet_contact_forces(s: EnvState, c: RewardConfig) -> np.ndarray:
    """max(0, mean_i F_z,i - F_max) [N], F_z the world-vertical wheel contact force."""
    return np.maximum(0.0, np.mean(s.wheel_force[:, :, 2], axis=1) - c.feet_contact_force_max)


def _dof_pos_limits(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_j distance of leg joint j outside its soft range [rad] (legged_gym's form)."""
    lower, upper = np.asarray(c.leg_lower), np.asarray(c.leg_upper)
    mid, half = (lower + upper) / 2, (upper - lower) / 2 * c.soft_dof_pos_limit
    q = s.q[:, s.leg_index]
    return np.sum(np.maximum(0.0, (mid - half) - q) + np.maximum(0.0, q - (mid + half)), axis=1)


def _landing_speed(s: EnvState, c: RewardConfig) -> np.ndarray:
    """sum_i [first contact_i] max(0, -v_z,i) [m/s]: downward speed of wheels touching down.

    Not in Table II: a wheel that lands faster than PhysX's bounce threshold bounces with its
    sampled restitution (``DomainRandomizer.gate_restitution``; docs/EXPERIMENTS.md run 16
    measures what restitution costs the shipped policy), so this term rewards landing softly.
    ``v_z`` is the wheel centre's world velocity over the policy step that ends on the landing.
    """
    return np.sum(s.first_contact * np.maximum(0.0, -s.wheel_vel[:, :, 2]), axis=1)


def _table(*rows: RewardTerm) -> dict[str, RewardTerm]:
    return {row.name: row for row in rows}


_T = RewardTerm
#: Table II, in its order, then ours: one row per term (name, numpy definition, parameters).
REWARD_TERMS: dict[str, RewardTerm] = _table(
    # Task
    _T("lin_vel_tracking_x", _lin_vel_tracking_x, ("tracking_sharpness",)),
    _T("lin_vel_tracking_y", _lin_vel_tracking_y, ("tracking_sharpness",)),
    _T("lin_vel_tracking_x_pb", _lin_vel_tracking_x_pb),
    _T("lin_vel_tracking_y_pb", _lin_vel_tracking_y_pb),
    _T("ang_vel_tracking", _ang_vel_tracking, ("yaw_tracking_sharpness",)),
    _T("ang_vel_tracking_pb", _ang_vel_tracking_pb),
    _T("tracking_target_pos", _tracking_target_pos),
    _T("feet_air_time", _feet_air_time),
    _T("feet_contact_number", _feet_contact_number),
    _T("feet_clearance", _feet_clearance, ("feet_clearance_min", "feet_clearance_max")),
    # Style
    _T(
        "nominal_foot_position",
        _nominal_foot_position,
        ("nominal_foot_sigma_z", "nominal_foot_sigma_v", "nominal_foot_z", "base_height_target"),
    ),
    _T("default_pose", _default_pose),
    _T("feet_distance", _feet_distance, ("feet_distance_min", "feet_distance_max")),
    _T("wheel_zero_velocity", _wheel_zero_velocity),
    _T("same_foot_x_position", _same_foot_x_position),
    _T("base_height", _base_height, ("base_height_target",)),
    _T("orientation", _orientation),
    _T("wheel_spin", _wheel_spin),
    _T("opposite_base_vel", _opposite_base_vel),
    _T("opposite_wheel_vel", _opposite_wheel_vel),
    # Regularisation
    _T("lin_vel_z", _lin_vel_z),
    _T("ang_vel_xy", _ang_vel_xy),
    _T("torques", _torques),
    _T("dof_acc", _dof_acc),
    _T("dof_vel", _dof_vel),
    _T("action_rate", _action_rate),
    _T("action_smooth", _action_smooth),
    _T("collision", _collision),
    _T("feet_contact_forces", _feet_contact_forces, ("feet_contact_force_max",)),
    _T("dof_pos_limits", _dof_pos_limits, ("soft_dof_pos_limit", "leg_lower", "leg_upper")),
    # Ours (not in Table II)
    _T("landing_speed", _landing_speed),
)
del _T

#: The conditioned terms, gated by ``state.lift_active`` (paper, "Conditioned Reward Formulation").
LIFTING_TERMS: tuple[str, ...] = (
    "tracking_target_pos",
    "feet_air_time",
    "feet_contact_number",
    "feet_clearance",
)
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

#: Each term's column in the compiled pass, by name, in table order (a namedtuple numba reads
#: as constants: ``SLOT.feet_clearance``).
SLOT = cast(Any, namedtuple)("Slots", list(REWARD_TERMS))(*range(len(REWARD_TERMS)))
_NUM_TERMS = len(REWARD_TERMS)


# --- The compiled pass ------------------------------------------------------------------------
@_jit
def _sign(v: float) -> float:
    if v > 0:
        return 1.0
    if v < 0:
        return -1.0
    return v  # 0 (and NaN) as np.sign


# Each piece writes its terms into each env's row ``t`` by name (``out[i, SLOT.name]``), repeating
# the numpy definitions above operation for operation. The pieces are grouped by what they
# share (the base, the lift, the wheels, the feet in the base frame, the joints).
@_jit
def _base_terms(s: Any, p: Any, out: np.ndarray) -> None:
    """Velocity tracking and its shaping, base height, orientation and velocities, collision."""
    for i in range(out.shape[0]):
        ex = s.commands[i, 0] - s.base_lin_vel[i, 0]
        ey = s.commands[i, 1] - s.base_lin_vel[i, 1]
        ew = s.commands[i, 2] - s.base_ang_vel[i, 2]
        out[i, SLOT.lin_vel_tracking_x] = np.exp(-p.tracking_sharpness * ex**2)
        out[i, SLOT.lin_vel_tracking_y] = np.exp(-p.tracking_sharpness * ey**2)
        out[i, SLOT.ang_vel_tracking] = np.exp(-p.yaw_tracking_sharpness * abs(ew))
        out[i, SLOT.lin_vel_tracking_x_pb] = (s.potential[i, 0] - s.potential_prev[i, 0]) / p.dt
        out[i, SLOT.lin_vel_tracking_y_pb] = (s.potential[i, 1] - s.potential_prev[i, 1]) / p.dt
        out[i, SLOT.ang_vel_tracking_pb] = (s.potential[i, 2] - s.potential_prev[i, 2]) / p.dt
        out[i, SLOT.base_height] = abs(s.base_height[i] - p.base_height_target)
        out[i, SLOT.orientation] = s.projected_gravity[i, 0] ** 2 + s.projected_gravity[i, 1] ** 2
        out[i, SLOT.opposite_base_vel] = max(0.0, -_sign(s.commands[i, 0]) * s.base_lin_vel[i, 0])
        out[i, SLOT.lin_vel_z] = s.base_lin_vel[i, 2] ** 2
        out[i, SLOT.ang_vel_xy] = s.base_ang_vel[i, 0] ** 2 + s.base_ang_vel[i, 1] ** 2
        collisions = 0.0
        for b in range(s.penalised_contact.shape[1]):
            if s.penalised_contact[i, b] > COLLISION_FORCE:
                collisions += 1.0
        out[i, SLOT.collision] = collisions


@_jit
def _lift_terms(s: Any, p: Any, out: np.ndarray) -> None:
    """The conditioned terms (:data:`LIFTING_TERMS`)."""
    for i in range(out.shape[0]):
        active = 1.0 if s.lift_active[i] else 0.0
        sq = 0.0
        any_lift = False
        for side in range(2):
            lift = 1.0 if s.lifting[i, side] else 0.0
            any_lift = any_lift or s.lifting[i, side]
            for j in range(2):
                hk = s.hip_knee_index[side, j]
                err = (s.q[i, hk] - s.instruction_targets[i, side, j]) * lift
                sq += err**2
        e = np.sqrt(sq)
        gate = 1.0 if (s.lift_active[i] and any_lift) else 0.0
        out[i, SLOT.tracking_target_pos] = gate * (
            np.exp(-TARGET_POS_SHARPNESS * e) - TARGET_POS_SLOPE * e
        )
        air = 0.0
        number = 0.0
        clear = 0.0
        for w in range(2):
            air += min(s.air_time[i, w], AIR_TIME_CAP) * (1.0 if s.first_contact[i, w] else 0.0)
            match = s.wheel_contact[i, w] == (not s.lifting[i, w])
            number += 1.0 if match else -CONTACT_MISMATCH_PENALTY
            h = s.wheel_clearance[i, w]
            if s.lifting[i, w] and h > p.feet_clearance_min and h < p.feet_clearance_max:
                clear += 1.0
        out[i, SLOT.feet_air_time] = active * air
        out[i, SLOT.feet_contact_number] = active * number
        out[i, SLOT.feet_clearance] = active * clear


@_jit
def _wheel_terms(s: Any, p: Any, out: np.ndarray) -> None:
    """The per-wheel terms: zero velocity, spin, opposite velocity, contact forces, landing."""
    for i in range(out.shape[0]):
        zero_vel = 0.0
        spin = 0.0
        opposite = 0.0
        fz = 0.0
        landing = 0.0
        cmd_sign = _sign(s.commands[i, 0])
        for w in range(2):
            speed = s.qd[i, s.wheel_index[w]]
            zero_vel += (1.0 if s.lifting[i, w] else 0.0) * speed**2
            rim = abs(s.wheel_radius[i] * speed)
            vx, vy, vz = s.wheel_vel[i, w, 0], s.wheel_vel[i, w, 1], s.wheel_vel[i, w, 2]
            slip = WHEEL_SPIN_RATIO * rim - np.sqrt(vx * vx + vy * vy + vz * vz) - WHEEL_SPIN_MARGIN
            spin += max(0.0, slip)
            opposite += max(0.0, -cmd_sign * speed)
            fz += s.wheel_force[i, w, 2]
            if s.first_contact[i, w]:
                landing += max(0.0, -s.wheel_vel[i, w, 2])
        out[i, SLOT.wheel_zero_velocity] = np.exp(-zero_vel)
        out[i, SLOT.wheel_spin] = spin
        out[i, SLOT.opposite_wheel_vel] = opposite
        out[i, SLOT.feet_contact_forces] = max(0.0, fz / 2 - p.feet_contact_force_max)
        out[i, SLOT.landing_speed] = landing


@_jit
def _feet_pose_terms(s: Any, p: Any, out: np.ndarray) -> None:
    """Nominal foot position, feet distance and same foot x: wheels in the base frame."""
    feet = np.empty((2, 3))
    for i in range(out.shape[0]):
        q, pos, base = s.base_quat, s.wheel_pos, s.base_pos
        for w in range(2):
            feet[w, 0], feet[w, 1], feet[w, 2] = rotate_inverse(
                q[i, 0],
                q[i, 1],
                q[i, 2],
                q[i, 3],
                pos[i, w, 0] - base[i, 0],
                pos[i, w, 1] - base[i, 1],
                pos[i, w, 2] - base[i, 2],
            )
        foot_z = p.nominal_foot_z
        z_nom = -(p.base_height_target - s.wheel_radius[i]) if np.isnan(foot_z) else foot_z
        cmd = s.commands
        speed = (cmd[i, 0] ** 2 + cmd[i, 1] ** 2 + cmd[i, 2] ** 2) / p.nominal_foot_sigma_v**2
        nominal = 0.0
        for w in range(2):
            dz = feet[w, 2] - z_nom
            nominal += np.exp(-(dz**2 / p.nominal_foot_sigma_z**2 + speed))
        out[i, SLOT.nominal_foot_position] = nominal / 2
        d = feet[0, 1] - feet[1, 1]
        out[i, SLOT.feet_distance] = max(0.0, p.feet_distance_min - d) + max(
            0.0, d - p.feet_distance_max
        )
        out[i, SLOT.same_foot_x_position] = abs(feet[0, 0] - feet[1, 0])


@_jit
def _joint_terms(s: Any, p: Any, out: np.ndarray) -> None:
    """Default pose, joint limits, torques, accelerations, velocities, action rate, smoothness."""
    for i in range(out.shape[0]):
        pose = 0.0
        limits = 0.0
        for k in range(s.leg_index.shape[0]):
            j = s.leg_index[k]
            pose += abs(s.q[i, j] - s.default_q[i, j])
            lower, upper = p.leg_lower[k], p.leg_upper[k]
            mid = (lower + upper) / 2
            half = (upper - lower) / 2 * p.soft_dof_pos_limit
            limits += max(0.0, (mid - half) - s.q[i, j]) + max(0.0, s.q[i, j] - (mid + half))
        out[i, SLOT.default_pose] = pose
        out[i, SLOT.dof_pos_limits] = limits
        torques = 0.0
        acc = 0.0
        vel = 0.0
        rate = 0.0
        smooth = 0.0
        a, last, last_last = s.actions, s.last_actions, s.last_last_actions
        for j in range(s.q.shape[1]):
            torques += s.tau[i, j] ** 2
            acc += s.qdd[i, j] ** 2
            vel += s.qd[i, j] ** 2
            rate += (a[i, j] - last[i, j]) ** 2
            smooth += (a[i, j] - 2 * last[i, j] + last_last[i, j]) ** 2
        out[i, SLOT.torques] = torques
        out[i, SLOT.dof_acc] = acc
        out[i, SLOT.dof_vel] = vel
        out[i, SLOT.action_rate] = rate
        out[i, SLOT.action_smooth] = smooth


@_jit
def _weighted_terms(s: Any, p: Any, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = s.q.shape[0]
    out = np.full((n, _NUM_TERMS), np.nan)  # a term no piece writes stays NaN (tests fail)
    total = np.empty(n)
    _base_terms(s, p, out)
    _lift_terms(s, p, out)
    _wheel_terms(s, p, out)
    _feet_pose_terms(s, p, out)
    _joint_terms(s, p, out)
    for i in range(n):
        t = out[i]
        acc = 0.0
        for k in range(_NUM_TERMS):
            t[k] = weights[k] * t[k]
            acc += t[k]
        total[i] = acc
    return out, total


def weighted_terms(state: Any, params: Any, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every term of :data:`REWARD_TERMS`, compiled, weighted, and their total, in one pass.

    Args:
        state: A :data:`KernelState` of contiguous float64 / bool arrays.
        params: The parameters by name (see the module docstring).
        weights: (T,) the weights in table order.

    Returns:
        ``(weighted, total)``: (N, T) weight x term in table order, and (N,) their sum taken
        left to right (as ``sum(terms.values())``).
    """
    return _weighted_terms(state, params, weights)
