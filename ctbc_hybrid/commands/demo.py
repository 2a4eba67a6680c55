"""``ctbc demo``: the main job on the embedded default (Tron1), end to end, in about a minute.

What it runs today: builds Tron1 from its spec and checks Pinocchio against MuJoCo; generates the
optimized lift instruction for a 15 cm step (cold and warm solve times) beside the paper's
cosine; runs both on the MuJoCo jig when available; draws the profile and the curriculum grid.
Policy training and evaluation join the demo when a trained policy ships with the package.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path
from typing import Any

from controllers.instruction_builders import cosine_instruction
from controllers.lift_optimizer import LiftPlanner, LiftProblem
from ctbc_hybrid.commands.common import add_force_argument, check_writable
from ctbc_hybrid.commands.profile import summary
from models.checks import compare_models
from models.leg import leg_from_spec
from models.loaders import load_mujoco, load_pinocchio
from models.presets import get_robot

DEMO_STEP = 0.15


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``demo``."""
    parser = commands.add_parser(
        "demo",
        help="run the main job on Tron1: models, optimized instruction, jig, pictures",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--out", type=Path, default=Path("ctbc-demo"), help="output folder")
    add_force_argument(parser)
    parser.set_defaults(handler=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    """Run every stage, print a summary table, write ``OUT/demo.json`` and PNGs."""
    from ctbc_hybrid.profile_plot import plot_instructions
    from ctbc_hybrid.terrain_plot import plot_grid
    from models.terrain_grid import CurriculumGrid

    out: Path = args.out
    files = {
        "report": out / "demo.json",
        "profile": out / "demo_profile.png",
        "grid": out / "demo_curriculum.png",
    }
    check_writable(list(files.values()), args.force)
    start = time.perf_counter()
    report: dict[str, Any] = {}
    spec = get_robot("tron1")
    check = compare_models(load_pinocchio(spec), load_mujoco(spec), samples=100)
    report["model"] = {"robot": spec.name, "total_mass_kg": spec.total_mass, **check}

    leg = leg_from_spec(spec, "L")
    planner = LiftPlanner.for_robot(spec, "L")
    problem = LiftProblem(step_height=DEMO_STEP, speed=0.5)
    cold = planner.solve(problem, warm=False)
    warm = planner.solve(dataclasses.replace(problem, step_height=DEMO_STEP + 0.005))
    optimized = cold.instruction
    cosine = cosine_instruction(leg, step_height=DEMO_STEP, robot=spec.name)
    report["instructions"] = {
        "optimized": {**summary(optimized), "success": cold.success},
        "cosine": summary(cosine),
        "cold_solve_ms": round(1000 * cold.solve_time_s, 1),
        "warm_solve_ms (h + 5 mm)": round(1000 * warm.solve_time_s, 1),
    }
    try:
        from learning.jig import run_jig
    except ImportError:  # the jig lands with the instructions issue
        report["jig"] = "not available in this version"
    else:
        report["jig"] = {
            name: run_jig(spec, ins).to_dict()
            for name, ins in (("optimized", optimized), ("cosine", cosine))
        }
    plot_instructions([cosine, optimized], leg, files["profile"], title="Tron1, 15 cm step")
    plot_grid(CurriculumGrid(), files["grid"])
    report["wall_clock_s"] = round(time.perf_counter() - start, 2)
    files["report"].write_text(json.dumps(report, indent=2, default=str) + "\n")
    _print_summary(report, files)
    return 0


def _print_summary(report: dict[str, Any], files: dict[str, Path]) -> None:
    model = report["model"]
    ins = report["instructions"]
    print("| stage | result |")
    print("|---|---|")
    print(
        f"| Tron1 model | {model['total_mass_kg']:.3f} kg; Pinocchio vs MuJoCo max FK error "
        f"{model['max_fk_error_m']:.1e} m over {model['samples']} configurations |"
    )
    opt, cos = ins["optimized"], ins["cosine"]
    print(
        f"| optimized lift, {100 * DEMO_STEP:.0f} cm step | solved: {opt['success']}, "
        f"cold {ins['cold_solve_ms']} ms, warm {ins['warm_solve_ms (h + 5 mm)']} ms; "
        f"clearance {100 * opt['min_clearance_m']:.1f} cm; peak knee "
        f"{opt['peak_knee_speed_rad_s']} rad/s |"
    )
    print(
        f"| paper cosine (10 cm design) | clearance {100 * cos['min_clearance_m']:.1f} cm "
        f"(negative: the wheel hits the step); peak knee {cos['peak_knee_speed_rad_s']} rad/s |"
    )
    jig = report["jig"]
    if isinstance(jig, dict):
        for name, result in jig.items():
            print(
                f"| jig, {name} | cleared: {result.get('cleared')}, max riser force "
                f"{result.get('max_riser_force', float('nan')):.0f} N |"
            )
    else:
        print(f"| jig | {jig} |")
    print(f"| time | {report['wall_clock_s']} s |")
    print("files: " + ", ".join(str(p) for p in files.values()))
