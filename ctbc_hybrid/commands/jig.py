"""``ctbc jig``: play instructions on the MuJoCo jig (base driven, one leg lifts at the step).

``ctbc jig --robot tron1 --instruction lift.json`` scores one instruction;
``ctbc jig compare --robot tron1 --heights 0.05:0.25:0.025`` gives, per method, the highest step
each one clears and its peak joint speeds.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from controllers.instruction import Instruction
from controllers.lift_optimizer import LiftPlanner, LiftProblem
from ctbc_hybrid.commands.common import (
    add_force_argument,
    add_robot_arguments,
    check_writable,
    robot_from_args,
)
from ctbc_hybrid.commands.profile import METHODS, make_instruction, parse_range
from learning.jig import JIG_TRIGGER_THRESHOLD, at_step, highest_cleared_step, run_jig


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``jig`` and ``jig compare``."""
    parser = commands.add_parser(
        "jig",
        help="MuJoCo jig: does an instruction alone lift the wheel onto the step?",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("mode", nargs="?", choices=["compare"], help="compare methods by height")
    add_robot_arguments(parser)
    parser.add_argument("--leg", choices=["L", "R"], default="L")
    parser.add_argument("--instruction", type=Path, help="instruction JSON (ctbc profile)")
    parser.add_argument(
        "--step-height",
        type=float,
        help="play the instruction against this riser height [m] instead of its own step",
    )
    parser.add_argument(
        "--at-speed", type=float, help="drive the base at this speed [m/s] instead of its own"
    )
    parser.add_argument("--heights", help="compare: step heights LO:HI:STEP [m]")
    parser.add_argument("--tread", type=float, default=0.30, help="compare: tread [m]")
    parser.add_argument("--speed", type=float, default=0.5, help="compare: base speed [m/s]")
    parser.add_argument("--margin", type=float, default=0.04, help="compare: optimizer margin [m]")
    parser.add_argument(
        "--threshold",
        type=float,
        default=JIG_TRIGGER_THRESHOLD,
        help="trigger threshold [N] (see learning/jig.py for why not the paper's 30 N)",
    )
    parser.add_argument("--out", type=Path, help="compare: folder for jig_compare.{json,md}")
    add_force_argument(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """One instruction, or the comparison."""
    spec = robot_from_args(args)
    if args.mode != "compare":
        if args.instruction is None:
            from models.errors import InvalidValueError

            raise InvalidValueError("--instruction", None, "an instruction JSON file")
        instruction = at_step(Instruction.load(args.instruction), args.step_height, args.at_speed)
        result = run_jig(spec, instruction, trigger_threshold=args.threshold)
        print(json.dumps(result.to_dict(), indent=2))
        return 0
    heights = parse_range("--heights", args.heights)
    paths = []
    if args.out is not None:
        paths = [args.out / "jig_compare.json", args.out / "jig_compare.md"]
        check_writable(paths, args.force)
    report = compare(spec, heights, args)
    text = markdown(report)
    print(text)
    if paths:
        paths[0].write_text(json.dumps(report, indent=1, default=str) + "\n")
        paths[1].write_text(text)
    return 0


def compare(spec: Any, heights: list[float], args: argparse.Namespace) -> dict[str, Any]:
    """Per method: jig results per height, the highest cleared, the peak joint speeds."""
    start = time.perf_counter()
    planner = LiftPlanner.for_robot(spec, args.leg)
    methods: dict[str, Any] = {}
    for method in METHODS:
        peaks: dict[float, dict[str, float]] = {}

        def make(height: float, method: str = method, peaks: dict = peaks) -> Instruction:
            problem = LiftProblem(
                step_height=height, tread=args.tread, speed=args.speed, margin=args.margin
            )
            ins = make_instruction(method, planner, problem)
            peaks[height] = ins.peak_velocity()
            return ins

        report = highest_cleared_step(spec, make, heights, trigger_threshold=args.threshold)
        cleared = report["highest_cleared"]
        report["peak_knee_speed_rad_s"] = (
            round(peaks[cleared]["knee"], 3) if cleared is not None else None
        )
        report["max_peak_knee_speed_rad_s"] = round(
            max((p["knee"] for p in peaks.values()), default=float("nan")), 3
        )
        methods[method] = report
    return {
        "robot": spec.name,
        "leg": args.leg,
        "speed_m_s": args.speed,
        "tread_m": args.tread,
        "margin_m": args.margin,
        "trigger_threshold_n": args.threshold,
        "wheel_radius_m": spec.wheel_radius,
        "knee_velocity_limit_rad_s": spec.knee_velocity_limit,
        "heights_m": heights,
        "methods": methods,
        "wall_clock_s": round(time.perf_counter() - start, 2),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": platform.machine(),
        "command": "ctbc " + " ".join(getattr(args, "argv", [])),
    }


def markdown(report: dict[str, Any]) -> str:
    """Table: per method the heights cleared, the highest, the peak knee speed."""
    lines = [
        f"Jig, `{report['robot']}` (r = {report['wheel_radius_m']} m, knee limit "
        f"{report['knee_velocity_limit_rad_s']} rad/s), {report['speed_m_s']} m/s, tread "
        f"{report['tread_m']} m; {report['date']}, {report['wall_clock_s']} s.",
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
