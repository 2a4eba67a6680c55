"""``ctbc compare``: instructions or ablations at an equal training budget, evaluated alike.

``ctbc compare instructions --robot tron1 --seeds 1,2 --minutes 15 --out cmp`` trains cosine and
optimized runs (variant ctbc) per seed; ``ctbc compare ablations ...`` the paper's four variants.
Both write ``compare_<kind>.{json,md,png}`` into ``--out`` and print the Markdown; see
:mod:`ctbc_hybrid.compare` for the layout and the reuse of finished runs.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ctbc_hybrid.commands.common import (
    add_force_argument,
    add_override_arguments,
    add_robot_arguments,
    check_writable,
    robot_from_args,
)
from ctbc_hybrid.value_lists import parse_heights
from models.errors import InvalidValueError

DEFAULT_TERRAIN = "stairs=0.6,slope=0.15,discrete=0.15,flat=0.1"


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``compare instructions`` and ``compare ablations``."""
    parser = commands.add_parser(
        "compare",
        help="train and evaluate instructions or ablations at an equal budget, with tables "
        "and a terrain-level figure",
        description="Train one run per instruction (or variant) and seed with the same budget, "
        "evaluate each with the paper protocol, and write compare_<kind>.{json,md,png}. "
        "Finished runs in --out/runs are reused; interrupted ones are resumed.",
    )
    kinds = parser.add_subparsers(dest="kind", metavar="KIND", parser_class=type(parser))
    kinds.required = True
    instructions = kinds.add_parser(
        "instructions",
        help="cosine vs optimized instruction (variant ctbc)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    ablations = kinds.add_parser(
        "ablations",
        help="ctbc, no-ff, no-trigger, none (the paper's ablations)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    for sub in (instructions, ablations):
        _add_common_arguments(sub)
    ablations.add_argument(
        "--instruction",
        choices=["optimized", "cosine"],
        default="optimized",
        help="the instruction of the variants that play one",
    )
    parser.set_defaults(handler=run)


def _add_common_arguments(parser: argparse.ArgumentParser) -> None:
    add_robot_arguments(parser)
    parser.add_argument("--seeds", required=True, help="comma-separated training seeds, e.g. 1,2,3")
    budget = parser.add_mutually_exclusive_group(required=True)
    budget.add_argument("--iterations", type=int, help="PPO iterations per run")
    budget.add_argument("--minutes", type=float, help="wall-clock budget per run [min]")
    parser.add_argument("--out", type=Path, required=True, help="comparison folder")
    parser.add_argument("--envs", type=int, default=512, help="training simulations per run")
    parser.add_argument(
        "--heights",
        help="evaluated step heights [m], comma-separated and/or LO:HI:STEP ranges; none: the "
        "paper's 8-22 cm",
    )
    parser.add_argument("--eval-envs", type=int, default=100, help="protocol envs per height")
    parser.add_argument("--eval-seed", type=int, default=0, help="seed of every evaluation")
    parser.add_argument(
        "--design-step",
        type=float,
        default=0.15,
        help="step height the instructions are planned for [m]",
    )
    parser.add_argument(
        "--k-ff",
        dest="k_ff",
        default="linear",
        choices=["linear", "constant", "cosine", "exponential"],
        help="k_ff schedule (linear: the paper's annealing)",
    )
    parser.add_argument("--anneal-iterations", type=int, default=2000, help="N_ann [iterations]")
    parser.add_argument(
        "--terrain", default=DEFAULT_TERRAIN, help="training terrain mix (as ctbc train)"
    )
    parser.add_argument(
        "--init-from",
        help="start every run from this run directory's weights (e.g. a flat-ground stage, "
        "as ctbc train --init-from)",
    )
    add_override_arguments(parser, " (every run)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_force_argument(parser)


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"1,2,3"`` -> ``(1, 2, 3)``.

    Raises:
        InvalidValueError: Not comma-separated integers >= 0, or a seed given twice.
    """
    try:
        seeds = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise InvalidValueError(
            "--seeds", text, "comma-separated integers", "e.g. --seeds 1,2,3"
        ) from None
    if any(s < 0 for s in seeds):
        raise InvalidValueError("--seeds", text, "seeds >= 0")
    if len(set(seeds)) != len(seeds):
        raise InvalidValueError("--seeds", text, "distinct seeds")
    return seeds


def run(args: argparse.Namespace) -> int:
    """Validate, refuse existing outputs without --force, compare, write and print."""
    from ctbc_hybrid.commands.train import reward_config, terrain_weights
    from ctbc_hybrid.compare import (
        Budget,
        CompareSettings,
        output_paths,
        run_comparison,
        write_outputs,
    )
    from ctbc_hybrid.compare import markdown as compare_markdown
    from learning.evaluation import PAPER_HEIGHTS
    from learning.train import CHECKPOINT

    seeds = parse_seeds(args.seeds)
    heights = PAPER_HEIGHTS if args.heights is None else parse_heights("--heights", args.heights)
    for flag, value in (("--envs", args.envs), ("--eval-envs", args.eval_envs)):
        if value < 1:
            raise InvalidValueError(flag, value, "an integer >= 1")
    if not (args.design_step > 0 and math.isfinite(args.design_step)):
        raise InvalidValueError("--design-step", args.design_step, "> 0 m")
    if args.anneal_iterations < 1:
        raise InvalidValueError("--anneal-iterations", args.anneal_iterations, ">= 1")
    budget = Budget(args.iterations, args.minutes)
    if args.init_from is not None and not (Path(args.init_from) / CHECKPOINT).is_file():
        raise InvalidValueError(
            "--init-from",
            args.init_from,
            f"a run directory with a {CHECKPOINT}",
            "e.g. checkpoints/tron1-f2-s0 (the flat-ground stage)",
        )
    spec = robot_from_args(args)
    settings = CompareSettings(
        spec=spec,
        seeds=seeds,
        budget=budget,
        envs=args.envs,
        heights=heights,
        eval_envs=args.eval_envs,
        eval_seed=args.eval_seed,
        design_step_height=args.design_step,
        k_ff_schedule=args.k_ff,
        anneal_iterations=args.anneal_iterations,
        terrain_weights=terrain_weights(args.terrain),
        progress=not args.no_progress,
        init_from=args.init_from,
        rewards=reward_config(list(args.reward), spec),
        reward_overrides=tuple(args.reward),
        env_overrides=tuple(args.env_overrides),
    )
    if settings.env_overrides or settings.reward_overrides:
        from ctbc_hybrid.compare import new_run_configs, plans_for

        new_run_configs(plans_for(args.kind, seeds)[0], settings)  # bad overrides fail here, early
    check_writable(list(output_paths(args.out, args.kind).values()), args.force)
    report = run_comparison(
        args.kind,
        settings,
        args.out,
        instruction=getattr(args, "instruction", "optimized"),
        command="ctbc " + " ".join(getattr(args, "argv", [])),
    )
    write_outputs(report, args.out)
    print(compare_markdown(report))
    return 0
