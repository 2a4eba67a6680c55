"""Build ``Instruction`` artefacts by method: the paper's cosine, its OSQP projection, optimized.

All three share the planning model of :mod:`controllers.lift_optimizer` (base at constant speed
from the trigger, pitch zero, the leg at its default pose at contact), so their planned wheel
paths and clearances are comparable. ``cosine`` is the paper's formula as is;
``projected-cosine`` is the closest profile (least squares, OSQP) within the leg's position,
velocity and acceleration limits, on a horizon stretched so a slow joint (R0's 2 rad/s knee) can
follow it; ``optimized`` is the CasADi + IPOPT lift.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from controllers.clearance import contact_offset, edge_clearance
from controllers.cosine import PAPER_HIP_KNEE_RATIO, PAPER_PERIOD, cosine_hip_knee
from controllers.defaults import PAPER_LIFT_HEIGHT, PROTOCOL_SPEED, PROTOCOL_TREAD
from controllers.instruction import Instruction, SolverInfo, StepGeometry
from controllers.lift_optimizer import (
    DEFAULT_ACCELERATION_LIMIT,
    InfeasibleStepError,
    LiftPlanner,
    LiftProblem,
    leg_limits,
    standing_base_height,
)
from controllers.limit_projection import LimitProjector, ProjectionResult
from models.errors import InvalidValueError
from models.leg import Leg


def wheel_paths(
    leg: Leg, q_hip: np.ndarray, q_knee: np.ndarray, t: np.ndarray, speed: float, radius: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Planned ``base_x, base_z, wheel_x, wheel_z`` [m] (world, base pitch zero), each ``(N,)``."""
    base_z = standing_base_height(leg, radius)
    centre = np.array(
        [leg.wheel_centre_in_root(float(a), float(b)) for a, b in zip(q_hip, q_knee, strict=True)]
    )
    base_x = speed * t
    return base_x, np.full_like(t, base_z), base_x + centre[:, 0], base_z + centre[:, 2]


def contact_edge_x(leg: Leg, radius: float, step_height: float) -> float:
    """World x of the riser when the wheel, at the default pose and base x = 0, touches it [m]."""
    centre = leg.wheel_centre_in_root(leg.q_hip_reference, leg.q_knee_reference)
    return float(centre[0] + contact_offset(radius, step_height))


def lift_height(leg: Leg, amplitude: float, ratio: float = PAPER_HIP_KNEE_RATIO) -> float:
    """Peak wheel rise [m] of the cosine with hip amplitude ``amplitude`` [rad] (at t = T/2)."""
    sh, sk = leg.lift_signs()
    q0h, q0k = leg.q_hip_reference, leg.q_knee_reference
    low = leg.wheel_centre_in_root(q0h, q0k)[2]
    high = leg.wheel_centre_in_root(q0h + 2 * sh * amplitude, q0k + 2 * ratio * sk * amplitude)[2]
    return float(high - low)


def default_amplitude(leg: Leg, lift: float = PAPER_LIFT_HEIGHT) -> float:
    """Hip amplitude A [rad] whose cosine lifts this leg's wheel by ``lift`` [m] at its peak.

    The paper sized its cosine for "about 10 cm" on Tron1 but gives no A; this makes the same
    lift on any leg. Raises ``InvalidValueError`` if the leg cannot lift that high.
    """
    lo, hi = 0.0, 0.8
    if lift_height(leg, hi) < lift:
        raise InvalidValueError("lift", lift, f"<= {lift_height(leg, hi):.3f} m for this leg")
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if lift_height(leg, mid) < lift else (lo, mid)
    return 0.5 * (lo + hi)


def _instruction(
    leg: Leg,
    *,
    robot: str,
    side: str,
    method: str,
    t: np.ndarray,
    hip: np.ndarray,
    knee: np.ndarray,
    step_height: float,
    tread: float,
    speed: float,
    radius: float,
    acceleration_limit: float,
    solver: SolverInfo,
    params: dict,
) -> Instruction:
    q_hip, q_knee = leg.q_hip_reference + hip, leg.q_knee_reference + knee
    base_x, base_z, wheel_x, wheel_z = wheel_paths(leg, q_hip, q_knee, t, speed, radius)
    edge = contact_edge_x(leg, radius, step_height)
    return Instruction(
        robot=robot,
        method=method,
        wheel_radius=radius,
        leg=side,
        joints={"hip": leg.hip_joint, "knee": leg.knee_joint, "wheel": leg.wheel_joint},
        step=StepGeometry(step_height, tread, edge),
        speed=speed,
        t=t,
        hip=hip,
        knee=knee,
        q_hip=q_hip,
        q_knee=q_knee,
        base_x=base_x,
        base_z=base_z,
        wheel_x=wheel_x,
        wheel_z=wheel_z,
        min_clearance=edge_clearance(t, wheel_x, wheel_z, radius, step_height, edge, tread),
        limits=leg_limits(leg, acceleration_limit),
        solver=solver,
        params=params,
    )


def project_onto_leg(
    reference: np.ndarray,
    dt: float,
    leg: Leg,
    acceleration_limit: float,
    projector: LimitProjector | None = None,
) -> ProjectionResult:
    """Closest hip/knee profile ``(N, 2)`` [rad] within the leg's limits, ends held in place.

    Position, velocity and acceleration limits of the leg; start and end at the reference's
    first and last knots, at rest.
    """
    return (projector or LimitProjector()).project(
        reference,
        dt,
        position_lower=[leg.hip_range[0], leg.knee_range[0]],
        position_upper=[leg.hip_range[1], leg.knee_range[1]],
        velocity_limit=[leg.hip_velocity_limit, leg.knee_velocity_limit],
        acceleration_limit=[acceleration_limit, acceleration_limit],
        start=reference[0],
        end=reference[-1],
    )


def cosine_instruction(
    leg: Leg,
    *,
    step_height: float,
    tread: float = PROTOCOL_TREAD,
    speed: float = PROTOCOL_SPEED,
    amplitude: float | None = None,
    period: float = PAPER_PERIOD,
    knots: int = 30,
    robot: str = "robot",
    side: str = "L",
    wheel_radius: float | None = None,
) -> Instruction:
    """The paper's cosine a_ff = A (1 - cos(2 pi t / T)) on hip and knee at 1:2 (Sec. III-D).

    ``amplitude`` defaults to :func:`default_amplitude` (10 cm of lift on this leg); the signs
    come from :meth:`models.leg.Leg.lift_signs`.
    """
    radius = leg.wheel_radius if wheel_radius is None else wheel_radius
    amp = default_amplitude(leg) if amplitude is None else amplitude
    sh, sk = leg.lift_signs()
    t = np.linspace(0.0, period, knots + 1)
    start = time.perf_counter()
    offsets = cosine_hip_knee(t, amp, period, hip_sign=sh, knee_sign=sk)
    return _instruction(
        leg,
        robot=robot,
        side=side,
        method="cosine",
        t=t,
        hip=np.asarray(offsets.hip),
        knee=np.asarray(offsets.knee),
        step_height=step_height,
        tread=tread,
        speed=speed,
        radius=radius,
        acceleration_limit=math.inf,
        solver=SolverInfo("closed-form", "ok", 0, time.perf_counter() - start),
        params={"amplitude": amp, "period": period, "ratio": PAPER_HIP_KNEE_RATIO},
    )


def projected_cosine_instruction(
    leg: Leg,
    *,
    step_height: float,
    tread: float = PROTOCOL_TREAD,
    speed: float = PROTOCOL_SPEED,
    amplitude: float | None = None,
    period: float = PAPER_PERIOD,
    knots: int = 30,
    horizon_factor: float = 1.5,
    acceleration_limit: float = DEFAULT_ACCELERATION_LIMIT,
    robot: str = "robot",
    side: str = "L",
    wheel_radius: float | None = None,
    projector: LimitProjector | None = None,
) -> Instruction:
    """The cosine projected onto the leg's limits (OSQP least squares).

    The profile starts and ends at rest at the default pose, over ``horizon_factor * period`` so
    a slow joint has time to follow.

    Raises:
        InvalidValueError, SolverError: As :meth:`LimitProjector.project`.
    """
    if not horizon_factor >= 1.0:
        raise InvalidValueError("horizon_factor", horizon_factor, ">= 1")
    radius = leg.wheel_radius if wheel_radius is None else wheel_radius
    amp = default_amplitude(leg) if amplitude is None else amplitude
    sh, sk = leg.lift_signs()
    dt = period / knots
    n = math.ceil(horizon_factor * knots) + 2  # one knot of rest before, the rest after
    t = np.arange(n) * dt
    offsets = cosine_hip_knee(t - dt, amp, period, hip_sign=sh, knee_sign=sk)
    q0 = np.array([leg.q_hip_reference, leg.q_knee_reference])
    reference = q0 + np.column_stack([offsets.hip, offsets.knee])
    result = project_onto_leg(reference, dt, leg, acceleration_limit, projector)
    q = result.positions
    return _instruction(
        leg,
        robot=robot,
        side=side,
        method="projected-cosine",
        t=t,
        hip=q[:, 0] - q0[0],
        knee=q[:, 1] - q0[1],
        step_height=step_height,
        tread=tread,
        speed=speed,
        radius=radius,
        acceleration_limit=acceleration_limit,
        solver=SolverInfo("osqp", result.status, result.iterations, result.solve_time_s),
        params={
            "amplitude": amp,
            "period": period,
            "horizon_factor": horizon_factor,
            "max_change_rad": float(result.max_change),
        },
    )


def highest_step(
    ok: Callable[[float], bool], low: float, high: float, tolerance: float
) -> float | None:
    """Bisection of the highest step height in ``[low, high]`` [m] that ``ok`` accepts.

    The result is a height ``ok`` accepted (or ``None`` if it rejects ``low``), within
    ``tolerance`` of a height it rejected; where ``ok`` is not monotonic (an IPOPT solve may
    fail below a height it planned), one such height, not necessarily the highest.
    """
    if not ok(low):
        return None
    lo, hi = low, high
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def highest_feasible_step(
    planner: LiftPlanner, problem: LiftProblem, *, low: float = 0.01, tolerance: float = 0.005
) -> float | None:
    """Highest step height [m] up to ``problem.step_height`` the optimizer can plan.

    Bisection (:func:`highest_step`) with warm starts and :meth:`LiftPlanner.solve`'s retries
    from other initial points (without them IPOPT's local failures made feasibility non-monotone
    in height: the hobby biped's 2 and 3 cm failed cold between heights it planned); ``None`` if
    not even ``low`` is feasible.
    """
    import dataclasses

    def ok(h: float) -> bool:
        # solve() retries a failure from other initial points (cold, cosine, continuation).
        return planner.solve(dataclasses.replace(problem, step_height=h)).success

    return highest_step(ok, low, problem.step_height, tolerance)


def optimized_instruction(planner: LiftPlanner, problem: LiftProblem) -> Instruction:
    """Solve one lift (with its retries); on failure raise with the highest feasible step.

    :meth:`LiftPlanner.solve` starts warm and retries a failure cold, from the cosine and by
    continuation in height.

    Raises:
        InfeasibleStepError: No lift exists (its message names the highest feasible height).
    """
    result = planner.solve(problem)
    if result.success:
        return result.instruction
    highest = highest_feasible_step(planner, problem)
    raise InfeasibleStepError(problem.step_height, highest, planner.robot, problem.speed)


def safety_project(
    instruction: Instruction,
    leg: Leg,
    *,
    acceleration_limit: float = DEFAULT_ACCELERATION_LIMIT,
    projector: LimitProjector | None = None,
) -> tuple[Instruction, float]:
    """Project any instruction onto the leg's limits (the OSQP safety pass).

    The profile is resampled on a uniform grid of its own knot count, projected (least squares)
    onto position, velocity and acceleration limits with its start and end held at rest, and its
    planned paths and clearance recomputed. Returns the projected instruction and the largest
    change [rad] (0 when it already respected the limits).

    Raises:
        InvalidValueError, SolverError: As :meth:`LimitProjector.project`.
    """
    n = len(instruction.t)
    t = np.linspace(0.0, instruction.duration, n)
    dt = float(t[1] - t[0])
    q = np.column_stack(
        [
            np.interp(t, instruction.t, instruction.q_hip),
            np.interp(t, instruction.t, instruction.q_knee),
        ]
    )
    # Rest at the ends in the projection's forward-difference sense: pad one knot each side.
    reference = np.vstack([q[:1], q, q[-1:]])
    result = project_onto_leg(reference, dt, leg, acceleration_limit, projector)
    projected = result.positions
    times = np.arange(n + 2) * dt
    step = instruction.step
    rebuilt = _instruction(
        leg,
        robot=instruction.robot,
        side=instruction.leg,
        method=instruction.method,
        t=times,
        hip=projected[:, 0] - leg.q_hip_reference,
        knee=projected[:, 1] - leg.q_knee_reference,
        step_height=step.height,
        tread=step.tread,
        speed=instruction.speed,
        radius=instruction.wheel_radius,
        acceleration_limit=acceleration_limit,
        solver=instruction.solver,
        params={**instruction.params, "safety_projection_max_change_rad": float(result.max_change)},
    )
    return rebuilt, float(result.max_change)
