"""The lift-instruction methods by name: one instruction per method, and its summary.

``optimized`` is the CasADi + IPOPT plan (:mod:`controllers.lift_optimizer`), ``cosine`` the
paper's formula and ``projected-cosine`` the cosine projected onto the leg's limits
(:mod:`controllers.instruction_builders`). ``ctbc profile``, ``ctbc jig compare``, the profile
table and the comparisons all make their instructions here.
"""

from __future__ import annotations

from typing import Any

from controllers.defaults import METHODS as METHODS  # every method, in table order
from controllers.instruction import Instruction
from controllers.instruction_builders import (
    cosine_instruction,
    optimized_instruction,
    projected_cosine_instruction,
)
from controllers.lift_optimizer import InfeasibleStepError, LiftPlanner, LiftProblem


def make_instruction(
    method: str,
    planner: LiftPlanner,
    problem: LiftProblem,
    amplitude: float | None = None,
    wheel_radius: float | None = None,
) -> Instruction:
    """One instruction by method for ``problem``'s step, on the planner's leg.

    Args:
        method: One of :data:`METHODS`.
        planner: The leg (and its warm-started solver) that lifts.
        problem: The step, speed and optimizer settings.
        amplitude: Cosine hip amplitude A [rad]; ``None``: 10 cm of lift.
        wheel_radius: Plan for this wheel radius [m] instead of the leg's own.

    Raises:
        InfeasibleStepError: No optimized lift exists for the step (with a wheel radius other
            than the leg's, after a cold retry).
        InvalidValueError: The projection of the cosine onto the limits is infeasible.
    """
    leg = planner.leg
    common: dict[str, Any] = {
        "step_height": problem.step_height,
        "tread": problem.tread,
        "speed": problem.speed,
        "robot": planner.robot,
        "side": planner.side,
        "wheel_radius": wheel_radius,
    }
    if method == "cosine":
        return cosine_instruction(leg, amplitude=amplitude, knots=problem.knots, **common)
    if method == "projected-cosine":
        return projected_cosine_instruction(
            leg,
            amplitude=amplitude,
            knots=problem.knots,
            acceleration_limit=problem.acceleration_limit,
            **common,
        )
    if wheel_radius is not None and wheel_radius != leg.wheel_radius:
        result = planner.solve(problem, wheel_radius)  # retries a failure cold itself
        if not result.success:
            raise InfeasibleStepError(problem.step_height, None, planner.robot, problem.speed)
        return result.instruction
    return optimized_instruction(planner, problem)


def summary(instruction: Instruction) -> dict[str, Any]:
    """The figures a user reads first, JSON-ready."""
    peaks = instruction.peak_velocity()
    return {
        "robot": instruction.robot,
        "method": instruction.method,
        "leg": instruction.leg,
        "wheel_radius_m": instruction.wheel_radius,
        "step_height_m": instruction.step.height,
        "speed_m_s": instruction.speed,
        "duration_s": round(instruction.duration, 4),
        "min_clearance_m": round(instruction.min_clearance, 5),
        "peak_hip_speed_rad_s": round(peaks["hip"], 3),
        "peak_knee_speed_rad_s": round(peaks["knee"], 3),
        "knee_velocity_limit_rad_s": instruction.limits["knee"]["velocity"],
        "solver": instruction.solver.name,
        "solver_status": instruction.solver.status,
        "iterations": instruction.solver.iterations,
        "solve_time_ms": round(1000 * instruction.solver.solve_time_s, 2),
    }
