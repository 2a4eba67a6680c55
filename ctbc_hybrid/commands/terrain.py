"""``ctbc terrain``: draw a terrain, or the paper's curriculum grid, to a PNG."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ctbc_hybrid.commands.common import add_force_argument, check_writable
from models.fields import parse_assignments
from models.terrain import TERRAIN_KINDS, terrain_from_name
from models.terrain_grid import CurriculumGrid


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``terrain plot``."""
    parser = commands.add_parser("terrain", help="terrains: plot one, or the curriculum grid")
    sub = parser.add_subparsers(dest="terrain_command", metavar="SUBCOMMAND")
    sub.required = True
    plot = sub.add_parser(
        "plot",
        help="draw a terrain (height map and side profile) or the 10x10 curriculum grid",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    what = plot.add_mutually_exclusive_group(required=True)
    what.add_argument("--kind", choices=sorted(TERRAIN_KINDS), help="terrain to draw")
    what.add_argument("--grid", action="store_true", help="the paper's curriculum grid")
    plot.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="terrain parameter, e.g. --param step_height=0.15 --param tread=0.28 [m]",
    )
    plot.add_argument("--out", type=Path, required=True, help="PNG file to write")
    add_force_argument(plot)
    plot.set_defaults(handler=run_plot)


def run_plot(args: argparse.Namespace) -> int:
    """Draw and print what was drawn as JSON."""
    from ctbc_hybrid.terrain_plot import plot_grid, plot_terrain

    check_writable([args.out], args.force)
    if args.grid:
        grid = CurriculumGrid()
        plot_grid(grid, args.out)
        print(json.dumps({"grid": "paper curriculum 10x10", "out": str(args.out)}))
        return 0
    params = parse_assignments(
        TERRAIN_KINDS[args.kind],
        args.param,
        what=f"{args.kind} terrain parameter",
        option="--param",
    )
    terrain = terrain_from_name(args.kind, **params)
    plot_terrain(terrain, args.out)
    print(json.dumps({"terrain": args.kind, "params": params, "out": str(args.out)}))
    return 0
