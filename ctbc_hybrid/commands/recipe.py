"""``ctbc recipe list`` and ``ctbc recipe show NAME``: the declared training recipes."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``recipe`` with ``list`` and ``show``."""
    parser = commands.add_parser(
        "recipe",
        help="the declared training recipes (ctbc train --recipe NAME runs one)",
        description="Training recipes: named stages with their parents, settings, budgets in "
        "iterations and how each stage's kept snapshot is chosen (learning/recipes/*.toml).",
    )
    actions = parser.add_subparsers(dest="action", metavar="ACTION", parser_class=type(parser))
    actions.required = True
    listing = actions.add_parser("list", help="the shipped recipes, one line each")
    listing.set_defaults(handler=run_list)
    show = actions.add_parser(
        "show",
        help="a recipe's stages, resolved settings and total budget",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    show.add_argument("name", help="a recipe name (ctbc recipe list) or a .toml file")
    show.add_argument("--seed", type=int, default=0, help="seed the configs are resolved with")
    show.add_argument(
        "--robot",
        default=None,
        metavar="NAME|FILE.json",
        help="the robot an any-robot recipe (generic) is resolved for: a preset or a spec file "
        "(ctbc model import); a recipe for one robot takes only its own (default: the recipe's)",
    )
    show.add_argument(
        "--cfg",
        action="append",
        default=[],
        metavar="ROOT.PATH=VALUE",
        help="extra settings applied to every stage, as ctbc train --recipe takes them",
    )
    show.add_argument(
        "--full",
        action="store_true",
        help="print every stage's whole resolved config as JSON (robot, env, train, instruction)",
    )
    show.set_defaults(handler=run_show)
    prog = actions.add_parser(
        "progress",
        help="a recipe run's paper-protocol table at successive cumulative budgets, its curve",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    prog.add_argument("run", type=Path, help="a recipe run folder (finished or in progress)")
    prog.add_argument(
        "--every", type=float, default=25.0, help="budget spacing [million env steps]"
    )
    prog.add_argument("--seeds", default="0,1", help="evaluation seeds, pooled")
    prog.add_argument("--envs", type=int, default=100, help="envs per height and seed")
    prog.add_argument(
        "--baseline",
        default="auto",
        help="a policy evaluated on the same draws ('auto': the shipped policy of the run's "
        "robot; '' for none)",
    )
    prog.add_argument(
        "--heights",
        help="step heights [m], comma-separated (default: the paper's 8-22 cm for tron1, the "
        "recipe's last selection heights for another robot)",
    )
    prog.set_defaults(handler=run_progress)
    pack = actions.add_parser(
        "pack",
        help="copy what --resume and progress need of a recipe run (to commit or move it)",
        description="Copy a recipe run's records, every stage's settings and curves, the kept "
        "snapshots later stages start from, and the latest checkpoint of a stage in progress "
        "with the snapshots its selection will score; no console logs or other snapshots.",
    )
    pack.add_argument("run", type=Path, help="a recipe run folder")
    pack.add_argument("--out", type=Path, required=True, help="a new folder")
    pack.add_argument(
        "--records-only",
        action="store_true",
        help="only the records, the progress report and each stage's settings and selection "
        "(a finished run's record for docs/ once shipped: it cannot resume)",
    )
    pack.set_defaults(handler=run_pack)


def run_list(args: argparse.Namespace) -> int:
    """One line per shipped recipe: name, robot, stages, total env steps."""
    from learning.recipe import load_recipe, recipe_names

    for name in recipe_names():
        recipe = load_recipe(name)
        steps = sum(_steps(recipe, s) for s in recipe.stages)
        stages = " -> ".join(s.name for s in recipe.stages)
        print(f"{name}: robot {recipe.robot}, {steps / 1e6:.1f}M env steps; {stages}")
    return 0


def _steps(recipe: Any, stage: Any, seed: int = 0, extra: tuple[str, ...] = ()) -> int:
    return int(stage.iterations * recipe.resolve(stage, seed, extra).samples_per_iteration)


def run_show(args: argparse.Namespace) -> int:
    """The recipe's stages (parent, why, budget, settings, selection) and the total budget."""
    from learning.recipe import load_recipe

    recipe = load_recipe(args.name, robot=args.robot)
    extra = tuple(args.cfg)
    if args.full:
        out = {}
        for stage in recipe.stages:
            setup = recipe.resolve(stage, args.seed, extra)
            out[stage.name] = {
                "robot": setup.spec.to_dict(),
                "env": dataclasses.asdict(setup.env),
                "train": dataclasses.asdict(setup.train),
                "instruction": dataclasses.asdict(setup.instruction),
            }
        print(json.dumps(out, indent=1, default=list))
        return 0
    print(f"recipe {recipe.name} ({recipe.path}, sha256 {recipe.sha256[:12]})")
    print(f"robot {recipe.robot}: {recipe.about}")
    if recipe.cfg:
        print("every stage: " + " ".join(recipe.cfg))
    total = 0
    for stage in recipe.stages:
        setup = recipe.resolve(stage, args.seed, extra)
        steps = stage.iterations * setup.samples_per_iteration
        total += steps
        parent = stage.parent or (
            f"the shipped policy {stage.init_from}'s weights"
            if stage.init_from
            else "nothing (new networks)"
        )
        levels = ", at its terrain levels" if stage.init_levels else ""
        print(f"\nstage {stage.name}: from {parent}{levels}")
        print(f"  why: {stage.why}")
        print(
            f"  budget: {stage.iterations} iterations x {setup.env.num_envs} envs x "
            f"{setup.train.num_steps_per_env} steps = {steps / 1e6:.2f}M env steps"
        )
        if stage.cfg:
            print("  its settings: " + " ".join(stage.cfg))
        own = {i.partition("=")[0] for i in stage.cfg}
        effective = {i.partition("=")[0]: i for i in recipe.lineage_cfg(stage)}  # last wins
        inherited = [i for path, i in effective.items() if path not in own]
        if inherited:
            print("  inherited: " + " ".join(inherited))
        select = stage.select
        if select.rule == "last":
            print("  kept: the last checkpoint")
        else:
            heights = ", ".join(f"{h * 100:g}" for h in select.heights)
            print(
                f"  kept: the best snapshot every {select.every} iterations and the last, by "
                f"successes at {heights} cm on validation seeds "
                f"{', '.join(map(str, select.seeds))} ({select.envs} envs each, paper protocol)"
            )
        print(
            f"  resolved: terrain {setup.env.terrain.weights} (stairs, slope, discrete, flat), "
            f"{setup.env.terrain.num_levels} levels from {setup.env.terrain.easiest}, "
            f"instruction {setup.instruction.source}, k_ff {setup.train.k_ff_schedule}, "
            f"desired_kl {setup.train.desired_kl:g}, entropy {setup.train.entropy_coef:g}, "
            f"friction {setup.env.randomization.friction_range}"
        )
    print(f"\ntotal: {total / 1e6:.2f}M env steps ({len(recipe.stages)} stages)")
    for stage in recipe.stages:
        if stage.init_from:
            borrowed = _shipped_env_steps(stage.init_from)
            print(
                f"  plus {stage.init_from}'s own training ({borrowed / 1e6:.2f}M env steps, its "
                f"provenance.json): {(total + borrowed) / 1e6:.2f}M env steps in all"
            )
    return 0


def _shipped_env_steps(name: str) -> int:
    """Env steps a shipped policy was trained with, from its ``provenance.json``."""
    from ctbc_hybrid.files import read_json_object
    from learning.policies import POLICY_ROOT

    provenance = read_json_object(POLICY_ROOT / name / "provenance.json") or {}
    return int(provenance.get("env_steps", 0))


def run_progress(args: argparse.Namespace) -> int:
    """Evaluate (cached) and print the progress table; write RUN/progress.md and .png."""
    from ctbc_hybrid.recipe_report import markdown, plot, progress
    from ctbc_hybrid.value_lists import parse_heights, parse_seeds

    seeds = parse_seeds("--seeds", args.seeds)
    heights = parse_heights("--heights", args.heights) if args.heights else None
    report = progress(
        args.run,
        every=args.every * 1e6,
        seeds=seeds,
        envs=args.envs,
        baseline=args.baseline or None,
        log=lambda m: print(m, flush=True),
        heights=heights,
    )
    text = markdown(report)
    at = ",".join(f"{h:g}" for h in report["heights_m"])
    report["command"] = (
        f"ctbc recipe progress {args.run} --every {args.every:g} --seeds {args.seeds} "
        f"--envs {args.envs} --heights {at}"
    )
    (args.run / "progress.md").write_text(
        f"# Progress of {args.run}\n\n`{report['command']}`, {report['date']}\n\n{text}"
    )
    plot(args.run, args.run / "progress.png")
    (args.run / "progress_report.json").write_text(json.dumps(report, indent=1) + "\n")
    print(text)
    return 0


def run_pack(args: argparse.Namespace) -> int:
    """Copy the resumable part of a recipe run; print the files and their size."""
    from learning.recipe_run import pack, recorded_recipe

    written = pack(args.run, args.out, recorded_recipe(args.run), records_only=args.records_only)
    size = sum(p.stat().st_size for p in written)
    print(f"{len(written)} files, {size / 1e6:.1f} MB in {args.out}")
    return 0
