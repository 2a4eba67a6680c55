"""``ctbc eval``: the success-rate protocol on a trained run directory."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from models.errors import InvalidValueError


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``eval``."""
    parser = commands.add_parser(
        "eval",
        help="success rate by step height under a fixed protocol (paper: 100 envs, DR on)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--policy", type=Path, required=True, help="run directory (ctbc train)")
    parser.add_argument("--protocol", choices=["paper"], default="paper")
    parser.add_argument("--heights", help="comma-separated step heights [m] (default: 8-22 cm)")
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

    heights: tuple[float, ...] = PAPER_HEIGHTS
    if args.heights:
        try:
            heights = tuple(float(h) for h in args.heights.split(","))
        except ValueError:
            raise InvalidValueError("--heights", args.heights, "comma-separated metres") from None
    if args.envs < 1:
        raise InvalidValueError("--envs", args.envs, ">= 1")
    policy = load_policy(args.policy)
    result = evaluate(policy, heights, dataclasses.replace(Protocol(), envs=args.envs), args.seed)
    paper = PAPER_CTBC_ROW if heights == PAPER_HEIGHTS else None
    print(markdown_table(result, paper))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    return 0
