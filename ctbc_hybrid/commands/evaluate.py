"""``ctbc eval``: the success-rate protocol on a trained run directory."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ctbc_hybrid.commands.common import add_robot_arguments
from models.errors import InvalidValueError


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``eval``."""
    parser = commands.add_parser(
        "eval",
        help="success rate by step height under a fixed protocol (paper: 100 envs, DR on)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--policy", required=True, help="run directory (ctbc train) or shipped name (tron1)"
    )
    parser.add_argument(
        "--protocol",
        choices=["paper", "tracking"],
        default="paper",
        help="paper: success by step height; tracking: held speed per command on flat ground",
    )
    parser.add_argument("--speeds", help="tracking: comma-separated commands [m/s]")
    add_robot_arguments(
        parser, default=None, what="evaluate on another robot (zero-shot; default: the policy's)"
    )
    parser.add_argument("--heights", help="comma-separated step heights [m] (default: 8-22 cm)")
    parser.add_argument(
        "--iteration", type=int, help="a kept snapshot of the run (default: its latest checkpoint)"
    )
    parser.add_argument("--envs", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, help="write the result here")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Evaluate and print the Markdown table (and JSON to --json)."""
    import dataclasses

    from learning.evaluation import (
        PAPER_CTBC_ROW,
        PAPER_HEIGHTS,
        Protocol,
        evaluate,
        load_policy,
        markdown_table,
    )

    heights = _floats(args.heights, "--heights", "metres") if args.heights else PAPER_HEIGHTS
    if args.envs < 1:
        raise InvalidValueError("--envs", args.envs, ">= 1")
    policy = load_policy(args.policy, args.iteration)
    if args.robot or args.overrides:
        from models.presets import robot_from_cli
        from models.robot_spec import parse_overrides, validate

        spec = (
            robot_from_cli(args.robot, args.overrides)
            if args.robot
            else policy.spec.replace(**parse_overrides(args.overrides))
        )
        validate(spec)
        policy = dataclasses.replace(policy, spec=spec)
    if args.protocol == "tracking":
        from learning.evaluation import TRACKING_SPEEDS, evaluate_tracking, tracking_table

        speeds = _floats(args.speeds, "--speeds", "m/s") if args.speeds else TRACKING_SPEEDS
        tracking = evaluate_tracking(policy, speeds, envs=args.envs, seed=args.seed)
        print(tracking_table(tracking))
        _write_json(args.json, tracking)
        return 0
    result = evaluate(policy, heights, dataclasses.replace(Protocol(), envs=args.envs), args.seed)
    paper = PAPER_CTBC_ROW if heights == PAPER_HEIGHTS else None
    print(markdown_table(result, paper))
    _write_json(args.json, result)
    return 0


def _floats(text: str, option: str, unit: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InvalidValueError(option, text, f"comma-separated {unit}") from None


def _write_json(path: Path | None, result: dict) -> None:
    if path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(result, indent=1) + "\n")
