"""``ctbc deploy run`` and ``ctbc deploy compare``: the exported controller in plain MuJoCo."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ctbc_hybrid.commands.common import DefaultsHelpFormatter
from ctbc_hybrid.value_lists import parse_heights, parse_values
from models.errors import InvalidValueError

#: The paper's step heights [m] (``learning.evaluation.PAPER_HEIGHTS``).
HEIGHTS = "0.08,0.10,0.12,0.15,0.18,0.20,0.22"


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``deploy run`` and ``deploy compare``."""
    parser = commands.add_parser(
        "deploy", help="run an export in plain MuJoCo; check it vs the env"
    )
    sub = parser.add_subparsers(dest="deploy_command", metavar="SUBCOMMAND")
    sub.required = True
    run = sub.add_parser(
        "run",
        help="run ctbc export's files on a ctbc model export --stairs scene (JSON outcome)",
        formatter_class=DefaultsHelpFormatter,
    )
    run.add_argument("--deploy", type=Path, required=True, help="folder written by ctbc export")
    run.add_argument("--scene", type=Path, required=True, help="scene MJCF (model export --stairs)")
    run.add_argument("--episodes", type=int, default=1, help="trials, one commanded speed each")
    run.add_argument(
        "--vx-range",
        default=None,
        metavar="LO,HI",
        help="commanded forward speeds of the trials, evenly spread [m/s] (default: "
        "deploy.json's commands.vx_mps)",
    )
    run.set_defaults(handler=run_run)
    compare = sub.add_parser(
        "compare",
        help="the runner beside the env, control step by control step, per stair height",
        formatter_class=DefaultsHelpFormatter,
    )
    compare.add_argument("--policy", required=True, help="run directory or shipped policy name")
    compare.add_argument("--heights", default=HEIGHTS, help="stair heights [m]")
    compare.add_argument("--episodes", type=int, default=5, help="trials per height")
    compare.add_argument("--vx-range", default="0.4,0.6", metavar="LO,HI", help="speeds [m/s]")
    compare.add_argument(
        "--free",
        action="store_true",
        help="let env and runner run free (default: each control step starts the runner from "
        "the env's physics state, observation, history and last action; the trigger never)",
    )
    compare.add_argument("--json", type=Path, default=None, help="also write the result here")
    compare.set_defaults(handler=run_compare)


def _vx_range(text: str) -> tuple[float, float]:
    low, high = parse_values(
        "--vx-range", text, what="speeds", unit="m/s", example="0.3,0.7", count=2
    )
    return low, high


def run_run(args: argparse.Namespace) -> int:
    """Run the trials and print their outcomes as JSON; bad input: one line, exit 2."""
    from ctbc_hybrid.deploy.runner import DeployError, run

    if args.episodes < 1:
        raise InvalidValueError("--episodes", args.episodes, ">= 1")
    vx = None if args.vx_range is None else _vx_range(args.vx_range)
    try:
        result = run(args.deploy, args.scene, args.episodes, vx)
    except DeployError as exc:
        print(f"ctbc deploy: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2))
    return 0


def run_compare(args: argparse.Namespace) -> int:
    """Print the per-height table of successes and step-by-step differences."""
    from ctbc_hybrid.deploy.agreement import compare, markdown

    if args.episodes < 1:
        raise InvalidValueError("--episodes", args.episodes, ">= 1")
    heights = parse_heights("--heights", args.heights)
    vx = _vx_range(args.vx_range)
    result = compare(args.policy, heights, args.episodes, vx, sync=not args.free)
    print(markdown(result), end="")
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    return 0
