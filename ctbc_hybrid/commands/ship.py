"""``ctbc ship RUN --name NAME``: install a finished recipe run's policy in the package."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``ship``."""
    parser = commands.add_parser(
        "ship",
        help="install a finished recipe run's policy as a shipped policy, with its provenance",
        description="Copy the kept snapshot of a finished `ctbc train --recipe` run into "
        "learning/policies/NAME with the run's provenance (recipe and hash, every stage's "
        "settings, parent checksums, iterations, env steps, wall-clock, machine, version, "
        "selection scores) and the paper protocol at 8-22 cm on evaluation seeds 0 and 1.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("run", type=Path, help="a recipe run folder (ctbc train --recipe --out)")
    parser.add_argument("--name", required=True, help="the shipped policy's name, e.g. tron1")
    parser.add_argument(
        "--eval-envs",
        type=int,
        default=100,
        help="envs per height and seed of the protocol evaluations stored with it (0: none)",
    )
    parser.add_argument(
        "--force", action="store_true", help="replace a shipped policy of that name"
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Ship and print where, with the pooled protocol counts."""
    from learning.recipe_run import ship_run
    from models.errors import InvalidValueError

    if args.eval_envs < 0:
        raise InvalidValueError("--eval-envs", args.eval_envs, ">= 0")
    if not args.name or "/" in args.name or args.name.startswith("."):
        raise InvalidValueError("--name", args.name, "a plain folder name, e.g. tron1")
    target = ship_run(args.run, args.name, force=args.force, envs=args.eval_envs)
    provenance = json.loads((target / "provenance.json").read_text())
    pooled = provenance["evaluations"].get("paper_pooled")
    print(
        json.dumps(
            {
                "shipped": str(target),
                "pooled": None
                if pooled is None
                else {"successes": pooled["successes"], "of": pooled["of"]},
                "env_steps": provenance["env_steps"],
                "wall_clock_s": provenance["wall_clock_s"],
            },
            indent=2,
        )
    )
    return 0
