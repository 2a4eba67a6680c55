"""``ctbc compare``: a recipe's arms (ablations, instructions) at an equal budget, evaluated alike.

``ctbc compare ablations --recipe tron1 --seeds 0,1 --out cmp`` trains every arm of the recipe's
``[compare.ablations]`` table per seed as a resumable recipe run (Ray places them when installed),
evaluates each with the paper protocol on evaluation seeds 0 and 1 pooled, and writes
``compare_ablations.{json,md,png}`` into ``--out``; see :mod:`ctbc_hybrid.compare`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ctbc_hybrid.commands.common import check_writable
from ctbc_hybrid.trials import BACKENDS
from ctbc_hybrid.value_lists import parse_heights, parse_seeds
from models.errors import InvalidValueError


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``compare ablations`` and ``compare instructions``."""
    parser = commands.add_parser(
        "compare",
        help="train a recipe's arms (ablations or instructions) per seed at an equal budget, "
        "evaluate, tabulate",
        description="Train every arm of a recipe's [compare.KIND] table per training seed as a "
        "resumable recipe run (trials placed by Ray when installed, else one after another), "
        "evaluate each with the paper protocol, and write compare_KIND.{json,md,png}. "
        "Rerun the same command to resume.",
    )
    kinds = parser.add_subparsers(dest="kind", metavar="KIND", parser_class=type(parser))
    kinds.required = True
    for kind, text in (
        ("ablations", "the paper's ablations: ctbc, no-ff, no-trigger, none"),
        ("instructions", "the recipe's instruction against others (e.g. cosine vs optimized)"),
    ):
        sub = kinds.add_parser(
            kind, help=text, formatter_class=argparse.ArgumentDefaultsHelpFormatter
        )
        _add_arguments(sub)
    parser.set_defaults(handler=run)


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--recipe", default="tron1", help="recipe (ctbc recipe list) or .toml file")
    parser.add_argument("--seeds", required=True, help="training seeds, comma-separated, e.g. 0,1")
    parser.add_argument("--out", type=Path, required=True, help="comparison folder")
    parser.add_argument(
        "--arms", help="only these arms (comma-separated; the recipe itself is always in)"
    )
    parser.add_argument(
        "--use",
        action="append",
        default=[],
        metavar="SEED=RUN",
        help="the recipe's own finished run of SEED as its reference arm (read only), e.g. "
        "0=runs/tron1-s0",
    )
    parser.add_argument(
        "--budget-scale", type=float, default=1.0, metavar="F", help="every trial's budget scale"
    )
    parser.add_argument("--until", metavar="STAGE", help="train every trial up to this stage")
    parser.add_argument(
        "--heights",
        help="evaluated step heights [m] (LO:HI:STEP and/or comma-separated; "
        "default: the paper's 8-22 cm)",
    )
    parser.add_argument("--eval-seeds", default="0,1", help="evaluation seeds, pooled")
    parser.add_argument("--eval-envs", type=int, default=100, help="envs per height and seed")
    parser.add_argument("--backend", default="auto", choices=BACKENDS, help="where trials run")
    parser.add_argument("--cpus-per-trial", type=float, default=2.0, help="Ray CPUs per trial")
    parser.add_argument("--address", help="an existing Ray cluster's address (ray start --head)")
    parser.add_argument(
        "--cfg",
        action="append",
        default=[],
        metavar="ROOT.PATH=VALUE",
        help="a setting of every trial, recorded by each run (e.g. train.update_threads=1)",
    )
    parser.add_argument(
        "--report-only", action="store_true", help="train nothing: report what the folders hold"
    )
    parser.add_argument(
        "--force", action="store_true", help="overwrite another study's report in --out"
    )


def _uses(items: list[str]) -> dict[int, Path]:
    out: dict[int, Path] = {}
    for item in items:
        seed, eq, run = item.partition("=")
        if not eq or not seed.isdigit() or not run:
            raise InvalidValueError("--use", item, "SEED=RUN", "e.g. --use 0=runs/tron1-s0")
        if int(seed) in out:
            raise InvalidValueError("--use", item, "one run per seed")
        out[int(seed)] = Path(run)
    return out


def run(args: argparse.Namespace) -> int:
    """Validate everything, then train what is missing, evaluate, write and print."""
    import dataclasses
    import sys

    from ctbc_hybrid.compare import StudySettings, markdown, output_paths, run_study, write_outputs
    from ctbc_hybrid.files import read_json_object
    from ctbc_hybrid.trials import choose_backend
    from learning.evaluation import PAPER_HEIGHTS
    from learning.recipe import load_recipe, split_assignments

    recipe = load_recipe(args.recipe)
    seeds = parse_seeds("--seeds", args.seeds)
    heights = PAPER_HEIGHTS if args.heights is None else parse_heights("--heights", args.heights)
    split_assignments(args.cfg)
    if args.arms is not None:
        wanted = [a for a in args.arms.split(",") if a]
        for name in wanted:
            arm = recipe.arm(name)
            if arm.kind != args.kind:
                raise InvalidValueError(
                    "--arms", name, f"an arm of {args.kind}", f"it is of {arm.kind}"
                )
        keep = {a.name for a in recipe.arms if a.kind != args.kind or a.is_reference} | set(wanted)
        recipe = dataclasses.replace(recipe, arms=tuple(a for a in recipe.arms if a.name in keep))
    settings = StudySettings(
        recipe=recipe,
        kind=args.kind,
        seeds=seeds,
        budget_scale=args.budget_scale,
        until=args.until,
        heights=tuple(heights),
        eval_seeds=parse_seeds("--eval-seeds", args.eval_seeds),
        eval_envs=args.eval_envs,
        use=_uses(args.use),
        extra=tuple(args.cfg),
    )
    if not args.report_only:
        choose_backend(args.backend, args.address)
    paths = output_paths(args.out, args.kind)
    previous = read_json_object(paths["json"])
    same_study = previous is not None and (
        previous.get("recipe"),
        previous.get("kind"),
        previous.get("seeds"),
    ) == (recipe.name, args.kind, list(seeds))
    if not same_study:
        check_writable(list(paths.values()), args.force)
    report = run_study(
        settings,
        args.out,
        backend=args.backend,
        cpus_per_trial=args.cpus_per_trial,
        address=args.address,
        command="ctbc " + " ".join(getattr(args, "argv", [])),
        log=lambda message: print(message, file=sys.stderr, flush=True),
        train=not args.report_only,
    )
    write_outputs(report, args.out)
    print(markdown(report))
    failed = [name for name, trial in report["trials"].items() if not trial["ok"]]
    for name in failed:
        print(f"trial {name} failed: {report['trials'][name]['error']}", file=sys.stderr)
    return 1 if failed else 0
