"""``ctbc results``: regenerate ``docs/RESULTS.md`` (every table and figure) in one command.

``ctbc results --force`` re-evaluates the shipped ``tron1`` policy (paper protocol, tracking,
zero-shot on r0), reruns the jig comparison for tron1 and r0, includes ``--compare DIR``
folders, and writes ``docs/RESULTS.md``, ``docs/RESULTS.json`` and ``docs/results/*.png``;
``--reuse docs/RESULTS.json`` takes over the evaluations that file already holds for the same
commands and policies (:mod:`ctbc_hybrid.stored_results`). See :mod:`ctbc_hybrid.results`.
"""

from __future__ import annotations

import argparse
import shlex
import time
from pathlib import Path

from ctbc_hybrid.commands.common import add_force_argument, check_writable
from ctbc_hybrid.value_lists import parse_heights, parse_values
from models.errors import InvalidValueError


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``results``."""
    from ctbc_hybrid import results

    parser = commands.add_parser(
        "results",
        help="regenerate docs/RESULTS.md: every table and figure, with the command, date and "
        "wall-clock of each and the machine",
        description="Evaluate the shipped policy (paper protocol, velocity tracking, zero-shot "
        "on other robots), compare the instructions on the jig, include ctbc compare folders, "
        "and write one Markdown file (never edited by hand), its figures in a folder named "
        "after it and a JSON file with every number. Small options (--envs 2 --heights 0.08 "
        "--speeds 0.5 --jig-heights 0.08) make a quick smoke run.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--policy",
        help=f"run directory or shipped name; none: the shipped {results.DEFAULT_POLICY!r}, and "
        "when none ships the policy sections say 'not available'",
    )
    parser.add_argument(
        "--compare",
        dest="compare_dirs",
        type=Path,
        nargs="+",
        action="extend",
        default=[],
        metavar="DIR",
        help="ctbc compare output folders to include (compare_instructions/ablations.md, .png)",
    )
    parser.add_argument(
        "--recipe-run",
        dest="recipe_runs",
        type=Path,
        nargs="+",
        action="extend",
        default=[],
        metavar="RUN",
        help="recipe run folders whose `ctbc recipe progress` table and curve to include",
    )
    _add_section_arguments(parser)
    parser.add_argument(
        "--out",
        type=Path,
        default=results.DEFAULT_OUT,
        help="Markdown file; OUT.json and the figures folder (docs/results/) go next to it",
    )
    parser.add_argument(
        "--reuse",
        type=Path,
        metavar="RESULTS.json",
        help="take each evaluation's numbers from this earlier RESULTS.json where the same "
        "command ran on the same policy weights and robot (no simulation for those tables; "
        "they keep their dates); the rest is computed",
    )
    add_force_argument(parser)
    parser.set_defaults(handler=run)


def _add_section_arguments(parser: argparse.ArgumentParser) -> None:
    """What each section evaluates: envs, heights, speeds, robots, seeds."""
    from ctbc_hybrid import results

    parser.add_argument("--envs", type=int, default=100, help="envs per height and per speed")
    parser.add_argument(
        "--heights", help="section 1: comma-separated step heights [m]; none: the paper's 8-22 cm"
    )
    parser.add_argument(
        "--sensitivity-heights",
        default=",".join(str(h) for h in results.SENSITIVITY_HEIGHTS),
        help="section 2: comma-separated step heights [m] of the per-row robustness table, "
        "or 'none' to skip it",
    )
    parser.add_argument(
        "--sensitivity-envs",
        type=int,
        default=results.SENSITIVITY_ENVS,
        help="section 2: envs per height and case (26 cases)",
    )
    parser.add_argument(
        "--speeds", help="section 3: comma-separated commands [m/s]; none: 0.3,0.5,0.8,1.0"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of every evaluation")
    parser.add_argument(
        "--transfer-robots",
        default=",".join(results.TRANSFER_ROBOTS),
        help="section 4: comma-separated robot presets the policy is tried on zero-shot",
    )
    parser.add_argument(
        "--transfer-heights",
        default=",".join(str(h) for h in results.TRANSFER_HEIGHTS),
        help="section 4: comma-separated step heights [m]",
    )
    parser.add_argument(
        "--own-policy",
        action="append",
        default=[],
        metavar="ROBOT=POLICY",
        help="section 4: a policy trained on a transfer robot, evaluated beside the zero-shot "
        "row (run directory or shipped name; default: the shipped policy named as the robot)",
    )
    parser.add_argument(
        "--jig-robots",
        default=",".join(results.JIG_ROBOTS),
        help="section 5: comma-separated robot presets of the jig comparison",
    )
    parser.add_argument(
        "--jig-heights",
        default="0.05:0.25:0.025",
        help="section 5: step heights [m], LO:HI:STEP ranges and/or comma-separated (as ctbc "
        "jig compare)",
    )


def _names(text: str) -> tuple[str, ...]:
    return tuple(part.strip() for part in text.split(",") if part.strip())


def _own_policies(items: list[str]) -> tuple[tuple[str, str], ...]:
    """``ROBOT=POLICY`` pairs of ``--own-policy``."""
    pairs = []
    for item in items:
        robot, sep, policy = item.partition("=")
        if not sep or not robot.strip() or not policy.strip():
            raise InvalidValueError(
                "--own-policy", item, "ROBOT=POLICY", "e.g. --own-policy r0=runs/r0-c1-s0"
            )
        pairs.append((robot.strip(), policy.strip()))
    return tuple(pairs)


def run(args: argparse.Namespace) -> int:
    """Validate, refuse existing outputs without --force, compute, write, print a summary."""
    from ctbc_hybrid import results

    settings = results.ResultsSettings(
        policy=args.policy,
        compare_dirs=tuple(args.compare_dirs),
        recipe_runs=tuple(args.recipe_runs),
        envs=args.envs,
        heights=() if args.heights is None else parse_heights("--heights", args.heights),
        sensitivity_heights=()
        if args.sensitivity_heights.strip().lower() == "none"
        else parse_heights("--sensitivity-heights", args.sensitivity_heights),
        sensitivity_envs=args.sensitivity_envs,
        speeds=()
        if args.speeds is None
        else parse_values("--speeds", args.speeds, what="speeds", unit="m/s", example="0.3,0.5"),
        seed=args.seed,
        transfer_robots=_names(args.transfer_robots),
        transfer_heights=parse_heights("--transfer-heights", args.transfer_heights),
        own_policies=_own_policies(args.own_policy),
        jig_robots=_names(args.jig_robots),
        jig_heights=parse_heights("--jig-heights", args.jig_heights),
        out=args.out,
        command="ctbc " + shlex.join(getattr(args, "argv", ["results"])),
        reuse=args.reuse,
    )
    start = time.perf_counter()
    plan = results.plan(settings)
    check_writable(list(plan.outputs.values()), args.force)
    report = results.generate(plan)
    for section in report["sections"].values():
        state = "ok" if section["available"] else f"not available: {section['unavailable']}"
        print(f"{section['title']}: {state} ({section['wall_clock_s']:g} s)")
    print(
        f"wrote {plan.settings.out}, {plan.json_path} and {len(report['figures'])} figures in "
        f"{plan.figures_dir} ({time.perf_counter() - start:.1f} s)"
    )
    return 0
