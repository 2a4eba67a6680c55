"""Which step each lift method clears on the MuJoCo jig, planned per height.

For every method (:data:`ctbc_hybrid.lift_methods.METHODS`, or a subset) an instruction is
planned for each step height and played on the jig (:func:`learning.jig.highest_cleared_step`:
the base driven at the planned speed, the leg lifting when its wheel's contact trigger fires).
``ctbc jig compare``, ``ctbc compare instructions`` and ``ctbc results`` report it.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Sequence
from datetime import UTC, datetime
from typing import Any

from controllers.defaults import LIFT_MARGIN, PROTOCOL_SPEED, PROTOCOL_TREAD
from controllers.instruction import Instruction
from controllers.lift_optimizer import LiftPlanner, LiftProblem
from ctbc_hybrid.lift_methods import METHODS, make_instruction
from learning.jig import JIG_TRIGGER_THRESHOLD, highest_cleared_step
from models.robot_spec import RobotSpec


def compare_methods(
    spec: RobotSpec,
    heights: Sequence[float],
    *,
    methods: Sequence[str] = METHODS,
    leg: str = "L",
    tread: float = PROTOCOL_TREAD,
    speed: float = PROTOCOL_SPEED,
    margin: float = LIFT_MARGIN,
    threshold: float = JIG_TRIGGER_THRESHOLD,
    command: str = "",
) -> dict[str, Any]:
    """Per method: jig results per height, the highest cleared, the peak knee speeds.

    Args:
        spec: The robot.
        heights: Step heights [m], each planned for and played against.
        methods: The methods compared, in the report's order.
        leg: The leg that lifts, ``"L"`` or ``"R"``.
        tread: Tread depth [m].
        speed: Base speed [m/s] (planned and driven).
        margin: The optimizer's clearance from the step's edge [m].
        threshold: Contact-trigger force threshold [N].
        command: The command line, recorded in the report.

    Returns:
        JSON-ready report; ``methods[m]`` is :func:`learning.jig.highest_cleared_step`'s report
        with ``peak_knee_speed_rad_s`` (at the highest cleared step) and
        ``max_peak_knee_speed_rad_s`` added.
    """
    start = time.perf_counter()
    planner = LiftPlanner.for_robot(spec, leg)
    reports: dict[str, Any] = {}
    for method in methods:
        peaks: dict[float, dict[str, float]] = {}

        def make(height: float, method: str = method, peaks: dict = peaks) -> Instruction:
            problem = LiftProblem(step_height=height, tread=tread, speed=speed, margin=margin)
            ins = make_instruction(method, planner, problem)
            peaks[height] = ins.peak_velocity()
            return ins

        report = highest_cleared_step(spec, make, heights, trigger_threshold=threshold)
        cleared = report["highest_cleared"]
        report["peak_knee_speed_rad_s"] = (
            round(peaks[cleared]["knee"], 3) if cleared is not None else None
        )
        report["max_peak_knee_speed_rad_s"] = round(
            max((p["knee"] for p in peaks.values()), default=float("nan")), 3
        )
        reports[method] = report
    return {
        "robot": spec.name,
        "leg": leg,
        "speed_m_s": speed,
        "tread_m": tread,
        "margin_m": margin,
        "trigger_threshold_n": threshold,
        "wheel_radius_m": spec.wheel_radius,
        "knee_velocity_limit_rad_s": spec.knee_velocity_limit,
        "heights_m": list(heights),
        "methods": reports,
        "wall_clock_s": round(time.perf_counter() - start, 2),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": platform.machine(),
        "command": command,
    }


def markdown(report: dict[str, Any]) -> str:
    """Table: per method the heights cleared, the highest, the peak knee speed."""
    lines = [
        f"Jig, `{report['robot']}` (r = {report['wheel_radius_m']:g} m, knee limit "
        f"{report['knee_velocity_limit_rad_s']:g} rad/s), {report['speed_m_s']:g} m/s, tread "
        f"{report['tread_m']:g} m; {report['date']}, {report['wall_clock_s']} s.",
        "",
        "| method | cleared heights [m] | highest cleared [m] | peak knee speed there [rad/s] "
        "| largest peak knee speed [rad/s] |",
        "|---|---|---|---|---|",
    ]
    for method, r in report["methods"].items():
        cleared = ", ".join(f"{h:g}" for h in r["cleared"]) or "none"
        highest = "-" if r["highest_cleared"] is None else f"{r['highest_cleared']:g}"
        lines.append(
            f"| {method} | {cleared} | {highest} | {r['peak_knee_speed_rad_s'] or '-'} | "
            f"{r['max_peak_knee_speed_rad_s']} |"
        )
    return "\n".join(lines) + "\n"
