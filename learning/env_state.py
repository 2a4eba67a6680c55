"""``EnvState``: the whole-batch quantities a policy step produces, shared by rewards and obs.

The batched env fills one of these after every policy step (physics x decimation) from live
MuJoCo views; rewards (:mod:`learning.rewards`), observations and terminations read it and
nothing else, so they are pure functions of arrays and testable on hand-built states. Every
array has the batch as its first axis, ``N = num_envs``; the ``J`` joints are in the robot's
layout order (``spec.layout``, :class:`models.names.JointLayout`: LimX's 8 for the presets,
abad, hip, knee, wheel of L then R; 6 for a hip-knee-wheel robot), its ``J - 2`` leg joints
likewise, and the state carries the layout's index arrays (``leg_index``, ``wheel_index``,
``hip_knee_index``) so the rewards and observations read its joints by them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from models.names import LIMX_LAYOUT, SIDES, JointLayout


def layout_indices(layout: JointLayout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A layout's leg-joint columns (J - 2,), wheel columns (2,) and hip/knee columns (2, 2).

    ``hip_knee[side, (hip, knee)]``, sides (L, R); int64 arrays of the ``J``-joint order.
    """
    hip_knee = [[layout.index(kind, side) for kind in ("hip", "knee")] for side in SIDES]
    return (
        np.array(layout.leg_index, dtype=np.int64),
        np.array(layout.wheel_index, dtype=np.int64),
        np.array(hip_knee, dtype=np.int64),
    )


#: LimX's indices (the presets'): the 6 leg joints and the 2 wheels in the 8-joint order, and
#: hip and knee pitch of (L, R), shape (2, 2): [side, (hip, knee)].
LEG_INDEX, WHEEL_INDEX, HIP_KNEE_INDEX = layout_indices(LIMX_LAYOUT)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis of size 3 (np.cross is slow on small batches)."""
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def quat_rotate_inverse(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Rotate world vectors into the body frame, ``R(q)^T v``, for (w, x, y, z) quaternions.

    Args:
        quat: (..., 4) unit quaternions, broadcast against ``vec``.
        vec: (..., 3) vectors.

    Returns:
        (..., 3).
    """
    w, u = quat[..., :1], quat[..., 1:]
    t = 2.0 * _cross(u, vec)
    return vec - w * t + _cross(u, t)


@dataclass
class EnvState:
    """Batch state after a policy step. Shapes are stated per field; units SI.

    Attributes:
        dt: Policy step [s].
        base_pos: Base position, world (N, 3) [m].
        base_quat: Base orientation, world, (w, x, y, z) (N, 4).
        base_lin_vel: Base linear velocity in the base frame (N, 3) [m/s].
        base_ang_vel: Base angular velocity in the base frame (N, 3) [rad/s].
        projected_gravity: Unit gravity direction in the base frame (N, 3).
        base_height: Base height above the terrain under it (N,) [m].
        q: Joint positions (N, J) [rad].
        qd: Joint velocities (N, J) [rad/s].
        qdd: Joint accelerations over the last policy step, finite difference (N, J) [rad/s^2].
        tau: Applied joint torques averaged over the last policy step (N, J) [N m].
        default_q: Default joint positions (N, J) [rad] (per env: randomised offsets).
        actions: Fused action this step, a = k_fb a_pi + k_ff a_ff (N, J) [action units].
        last_actions: Fused action of the previous step (N, J).
        last_last_actions: Fused action two steps back (N, J).
        leg_targets: Leg PD position targets (N, J - 2) [rad].
        instruction_targets: Hip/knee targets the instruction asks for, as absolute angles
            (N, 2, 2) [side, (hip, knee)] [rad] (the default pose where no lift is active).
        commands: Commanded (vx, vy, yaw rate) (N, 3) [m/s, m/s, rad/s].
        wheel_pos: Wheel centres, world (N, 2, 3) [m].
        wheel_vel: Wheel-centre velocities, world (N, 2, 3) [m/s].
        wheel_force: Net contact force of the world on each wheel, world (N, 2, 3) [N].
        wheel_contact: A wheel touches something (|force| > 1 N) (N, 2) bool.
        air_time: Time since each wheel last touched (N, 2) [s].
        first_contact: The wheel touched this step after being in the air (N, 2) bool.
        wheel_clearance: Wheel bottom height above the terrain under it (N, 2) [m].
        lifting: The contact trigger (or the periodic schedule) is lifting this leg (N, 2) bool.
        lift_time: Time since that leg's lift started, -1 when not lifting (N, 2) [s].
        lift_active: Some lift is active in the env: gates the paper's lifting rewards (N,) bool.
        penalised_contact: Net contact force norm on each penalised body (the layout's
            ``penalised_bodies``: base, abad, hip, knee of both legs for LimX's) (N, B) [N].
        wheel_radius: Per-env wheel radius (N,) [m].
        k_ff: Current feedforward gain (scalar; annealed by iteration).
        potential: Per-env potentials for the paper's potential-based ("pb") tracking terms,
            ``phi_x, phi_y, phi_w`` this step and last, (N, 3) each.
        potential_prev: The previous step's potentials (N, 3).
        leg_index: Columns of the leg joints in the ``J`` joints (J - 2,) (the layout's).
        wheel_index: Columns of the wheels (2,).
        hip_knee_index: Columns of hip and knee pitch per side (2, 2): [side, (hip, knee)].
    """

    dt: float
    base_pos: np.ndarray
    base_quat: np.ndarray
    base_lin_vel: np.ndarray
    base_ang_vel: np.ndarray
    projected_gravity: np.ndarray
    base_height: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    default_q: np.ndarray
    actions: np.ndarray
    last_actions: np.ndarray
    last_last_actions: np.ndarray
    leg_targets: np.ndarray
    instruction_targets: np.ndarray
    commands: np.ndarray
    wheel_pos: np.ndarray
    wheel_vel: np.ndarray
    wheel_force: np.ndarray
    wheel_contact: np.ndarray
    air_time: np.ndarray
    first_contact: np.ndarray
    wheel_clearance: np.ndarray
    lifting: np.ndarray
    lift_time: np.ndarray
    lift_active: np.ndarray
    penalised_contact: np.ndarray
    wheel_radius: np.ndarray
    k_ff: float = 1.0
    potential: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    potential_prev: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    leg_index: np.ndarray = field(default_factory=lambda: LEG_INDEX.copy())
    wheel_index: np.ndarray = field(default_factory=lambda: WHEEL_INDEX.copy())
    hip_knee_index: np.ndarray = field(default_factory=lambda: HIP_KNEE_INDEX.copy())

    @property
    def num_envs(self) -> int:
        """Batch size N."""
        return int(self.q.shape[0])

    @classmethod
    def zeros(cls, num_envs: int, dt: float = 0.02, layout: JointLayout = LIMX_LAYOUT) -> EnvState:
        """A state of zeros with the right shapes (upright, at rest), for tests and resets.

        ``layout``: the robot's joints (LimX's 8 by default; ``spec.layout``).
        """
        n = num_envs
        nj, nl = layout.num_joints, len(layout.leg_index)
        leg_index, wheel_index, hip_knee_index = layout_indices(layout)
        quat = np.zeros((n, 4))
        quat[:, 0] = 1.0
        gravity = np.zeros((n, 3))
        gravity[:, 2] = -1.0
        return cls(
            dt=dt,
            base_pos=np.zeros((n, 3)),
            base_quat=quat,
            base_lin_vel=np.zeros((n, 3)),
            base_ang_vel=np.zeros((n, 3)),
            projected_gravity=gravity,
            base_height=np.zeros(n),
            q=np.zeros((n, nj)),
            qd=np.zeros((n, nj)),
            qdd=np.zeros((n, nj)),
            tau=np.zeros((n, nj)),
            default_q=np.zeros((n, nj)),
            actions=np.zeros((n, nj)),
            last_actions=np.zeros((n, nj)),
            last_last_actions=np.zeros((n, nj)),
            leg_targets=np.zeros((n, nl)),
            instruction_targets=np.zeros((n, 2, 2)),
            commands=np.zeros((n, 3)),
            wheel_pos=np.zeros((n, 2, 3)),
            wheel_vel=np.zeros((n, 2, 3)),
            wheel_force=np.zeros((n, 2, 3)),
            wheel_contact=np.zeros((n, 2), dtype=bool),
            air_time=np.zeros((n, 2)),
            first_contact=np.zeros((n, 2), dtype=bool),
            wheel_clearance=np.zeros((n, 2)),
            lifting=np.zeros((n, 2), dtype=bool),
            lift_time=-np.ones((n, 2)),
            lift_active=np.zeros(n, dtype=bool),
            penalised_contact=np.zeros((n, len(layout.penalised_bodies))),
            wheel_radius=np.full(n, 0.127),
            potential=np.zeros((n, 3)),
            potential_prev=np.zeros((n, 3)),
            leg_index=leg_index,
            wheel_index=wheel_index,
            hip_knee_index=hip_knee_index,
        )
