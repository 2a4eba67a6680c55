"""``ctbc eval``: the success-rate protocol on a trained run directory."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ctbc_hybrid.commands.common import DefaultsHelpFormatter, add_robot_arguments
from ctbc_hybrid.value_lists import parse_heights, parse_values
from models.errors import InvalidValueError

#: ``--terrain`` values (``learning.evaluation.TERRAINS``, kept here so ``--help`` needs no torch).
TERRAINS = ("stairs", "open-stairs", "hole")


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``eval``."""
    parser = commands.add_parser(
        "eval",
        help="success rate by step height under a fixed protocol (paper: 100 envs, DR on)",
        description="Evaluate a trained policy. --protocol paper (the default): success by step "
        "height on the paper's staircase (5 steps, tread 0.30 m, 0.5 m/s, domain randomisation "
        "on, 20 s to pass the top edge by 0.3 m), printed with each rate's 95 %% Wilson "
        "interval; --protocol tracking: held speed per command on flat ground.",
        formatter_class=DefaultsHelpFormatter,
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
    parser.add_argument(
        "--terrain",
        choices=TERRAINS,
        default="stairs",
        help="paper protocol's terrain: stairs; open-stairs (the paper's open-gap stairs: the same "
        "steps as 4 cm slabs with 5 cm open gaps); hole (the paper's hole escape: spawn in a 1 m "
        "square pit, --heights are its depths, pass its far edge by 0.3 m); Tron1's sizes, a "
        "robot that is not a preset gets them scaled (learning.evaluation.Protocol.for_robot)",
    )
    parser.add_argument(
        "--heights",
        help="step heights [m] in (0, 1), comma-separated and/or LO:HI:STEP ranges (default: "
        "8-22 cm, the paper's; a robot that is not a preset: 0.5, 1.0 and 1.5 x its wheel "
        "radius; --terrain hole: pit depths, default 0.10, another robot's x its wheel-radius "
        "ratio)",
    )
    snapshot = parser.add_mutually_exclusive_group()
    snapshot.add_argument(
        "--iteration", type=int, help="a kept snapshot of the run (default: its latest checkpoint)"
    )
    snapshot.add_argument(
        "--snapshots",
        action="store_true",
        help="every kept snapshot and the latest checkpoint: success by iteration and "
        "training wall-clock (when each height first passes 90 %%)",
    )
    parser.add_argument(
        "--dr-rows",
        action="store_true",
        help="paper protocol: success with each Table III row alone and with all rows but it, "
        "beside all and none (2 x 12 + 2 evaluations per height)",
    )
    parser.add_argument(
        "--dr",
        action="append",
        default=[],
        metavar="FIELD=VALUE|off",
        help="paper protocol: change a row of Table III's domain randomisation (a "
        "RandomizationConfig field, e.g. --dr friction_range=0.6,1.3 --dr restitution=false "
        "--dr bounce_threshold=none), or 'off' for none; repeatable",
    )
    parser.add_argument(
        "--k-ff",
        type=float,
        help="feedforward gain k_ff of the fused action (default: the value the run's schedule "
        "had reached at the loaded checkpoint; 0 removes the instruction)",
    )
    parser.add_argument(
        "--envs", type=int, default=100, help="simulations per height (or per speed command)"
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the evaluation's envs (terrain, randomisation draws, commands); "
        "the reports pool seeds 0 and 1",
    )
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
        robot_heights,
    )

    given = None if args.heights is None else parse_heights("--heights", args.heights)
    if args.protocol == "tracking" and args.terrain != "stairs":
        raise InvalidValueError(
            "--terrain",
            args.terrain,
            "stairs (the default) with --protocol tracking",
            "tracking runs on flat ground; drop --terrain or use --protocol paper",
        )
    if args.envs < 1:
        raise InvalidValueError("--envs", args.envs, ">= 1")
    if args.protocol == "tracking" and args.dr:
        raise InvalidValueError(
            "--dr", args.dr, "no --dr with --protocol tracking", "tracking keeps Table III"
        )
    if args.dr_rows and (args.snapshots or args.protocol == "tracking"):
        raise InvalidValueError(
            "--dr-rows", True, "the paper protocol on one checkpoint", "drop --snapshots/tracking"
        )
    if args.k_ff is not None and not (0.0 <= args.k_ff <= 10.0):
        raise InvalidValueError("--k-ff", args.k_ff, "0 <= k_ff <= 10")
    if args.k_ff is not None and args.snapshots:
        raise InvalidValueError("--k-ff", args.k_ff, "one checkpoint", "drop --snapshots")
    policy = load_policy(args.policy, args.iteration)
    if args.k_ff is not None:
        policy = dataclasses.replace(policy, k_ff=float(args.k_ff))
    if args.robot or args.overrides:
        policy = dataclasses.replace(policy, spec=_robot(args, policy.spec))
    # The robot's own heights and protocol (a preset's are the paper's): a file robot is scored
    # at multiples of its wheel radius, on treads and at a speed scaled to its size.
    default_heights = robot_heights(policy.spec, args.terrain)
    heights = default_heights if given is None else given
    if args.protocol == "tracking":
        from learning.evaluation import TRACKING_SPEEDS, evaluate_tracking, tracking_table

        speeds = (
            TRACKING_SPEEDS
            if args.speeds is None
            else parse_values("--speeds", args.speeds, what="speeds", unit="m/s", example="0.3,0.5")
        )
        tracking = evaluate_tracking(policy, speeds, envs=args.envs, seed=args.seed)
        print(tracking_table(tracking))
        _write_json(args.json, tracking)
        return 0
    protocol = dataclasses.replace(
        Protocol().for_robot(policy.spec),
        envs=args.envs,
        terrain=args.terrain,
        **_randomization(args.dr),
    )
    if args.snapshots:
        return _run_snapshots(args, policy, heights, protocol)
    if args.dr_rows:
        from learning.evaluation import randomization_sensitivity, sensitivity_table

        if not protocol.randomization:
            raise InvalidValueError("--dr", args.dr, "no --dr off with --dr-rows")
        sweep = randomization_sensitivity(policy, heights, protocol, args.seed)
        print(sensitivity_table(sweep))
        _write_json(args.json, sweep)
        return 0
    result = evaluate(policy, heights, protocol, args.seed)
    paper = PAPER_CTBC_ROW if heights == PAPER_HEIGHTS and args.terrain == "stairs" else None
    print(with_intervals(markdown_table(result, paper), result))
    _write_json(args.json, result)
    return 0


def with_intervals(table: str, result: dict[str, Any]) -> str:
    """A success table (``learning.evaluation.markdown_table``) with the 95 % interval row.

    The row ``| 95 % interval (Wilson) | 84-100 % | ... |`` follows the policy's row, from
    each row's ``ci95`` (the table as it is when a row has none).
    """
    if not all("ci95" in r for r in result["rows"]):
        return table
    cells = [f"{100 * r['ci95'][0]:.0f}-{100 * r['ci95'][1]:.0f} %" for r in result["rows"]]
    lines = table.split("\n")
    lines.insert(3, "| 95 % interval (Wilson) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _robot(args: argparse.Namespace, trained_on: Any) -> Any:
    """The robot ``--robot``/``--set`` name: a preset, or the policy's own with changes."""
    from models.presets import robot_from_cli
    from models.robot_spec import parse_overrides, validate

    if args.robot:
        spec = robot_from_cli(args.robot, args.overrides)
    else:
        spec = trained_on.replace(**parse_overrides(args.overrides))
    validate(spec)
    return spec


def _randomization(items: list[str]) -> dict[str, Any]:
    """``Protocol`` fields of the ``--dr`` items: ``off`` alone, or ``FIELD=VALUE`` changes."""
    if "off" in items:
        if len(items) > 1:
            raise InvalidValueError("--dr", items, "'off' alone or FIELD=VALUE items")
        return {"randomization": False}
    return {"randomization_overrides": tuple(items)}


def _write_json(path: Path | None, result: dict) -> None:
    if path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(result, indent=1) + "\n")


def _run_snapshots(args: argparse.Namespace, latest: Any, heights: Any, protocol: Any) -> int:
    """Evaluate every kept snapshot of a run and its latest checkpoint; print one table."""
    import dataclasses

    from learning.evaluation import evaluate, kept_snapshots, load_policy

    if latest.run_dir is None or not kept_snapshots(latest.run_dir):
        raise InvalidValueError(
            "--snapshots", args.policy, "a run directory with kept snapshots (RUN/snapshots/)"
        )
    results = []
    iterations = [i for i in kept_snapshots(latest.run_dir) if i != latest.iteration]
    for iteration in [*iterations, None]:
        policy = latest if iteration is None else load_policy(latest.run_dir, iteration)
        policy = dataclasses.replace(policy, spec=latest.spec)
        result = evaluate(policy, heights, protocol, args.seed)
        result["train_seconds"] = policy.train_seconds
        results.append(result)
    head = " | ".join(f"{100 * h:g} cm" for h in heights)
    lines = [f"| iteration | training [min] | {head} |", "|---" * (len(heights) + 2) + "|"]
    for result in results:
        seconds = result["train_seconds"]
        minutes = "-" if seconds is None else f"{seconds / 60:.1f}"
        cells = " | ".join(f"{row['successes']}/{row['envs']}" for row in result["rows"])
        lines.append(f"| {result['iteration']} | {minutes} | {cells} |")
    first = []
    for k, height in enumerate(heights):
        passing = [r for r in results if r["rows"][k]["rate"] >= 0.9]
        when = "not reached"
        if passing:
            r = passing[0]
            when = f"iteration {r['iteration']}"
            if r["train_seconds"] is not None:
                when += f", {r['train_seconds'] / 60:.1f} min"
        first.append(f"{100 * height:g} cm: {when}")
    print("\n".join(lines))
    print("first >= 90 %: " + "; ".join(first))
    _write_json(args.json, {"snapshots": results})
    return 0
