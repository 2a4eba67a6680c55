"""``ctbc demo``: the main job on the embedded default (Tron1), end to end.

Each stage's line is printed as it finishes, with its time (kept in ``demo.json`` too). Stages:
builds Tron1 from its spec and checks Pinocchio against MuJoCo; generates the optimized lift
instruction for a 15 cm step (cold and warm solve times) beside the paper's cosine; runs both on
the MuJoCo jig; draws the instructions and the curriculum grid. With a trained policy (the shipped
``tron1``, or ``--policy NAME|RUN_DIR``) it then evaluates it on the paper protocol over a reduced
sweep (:data:`DEMO_HEIGHTS`, ``--eval-envs`` per height instead of the protocol's 100), prints the
success table beside the paper's row, writes ``demo_summary.png`` (the instruction the policy
plays, from its ``instructions/L.json``; success vs height with Wilson 95 % intervals and the
paper's row) and, where an OpenGL backend works, ``demo_climb.mp4`` of one 15 cm climb. Without a
policy those stages are skipped with one printed line. ``demo.json`` records every result and the
wall-clock of every stage.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from controllers.defaults import PROTOCOL_SPEED, PROTOCOL_TREAD
from ctbc_hybrid.commands.common import DefaultsHelpFormatter, add_force_argument, check_writable
from models.errors import InvalidValueError

if TYPE_CHECKING:
    from learning.evaluation import LoadedPolicy

DEMO_STEP = 0.15
#: Step heights of the demo's reduced evaluation sweep [m] (a subset of the paper's table).
DEMO_HEIGHTS = (0.08, 0.12, 0.15)
#: Envs per height of the reduced sweep (the paper protocol uses 100).
DEMO_EVAL_ENVS = 20
#: Longest simulated climb in the demo video [s] (a good climb takes about 7 s).
DEMO_VIDEO_S = 10.0
#: Shipped policy the demo evaluates when no --policy is given.
DEMO_POLICY = "tron1"
#: The stages in order, as the printed lines name them (``demo.json``'s ``stages_s`` keys).
STAGES = {
    "model": "model check",
    "instruction": "instruction",
    "jig": "jig",
    "pictures": "pictures",
    "policy_load": "policy",
    "evaluation": "evaluation",
    "summary_png": "summary picture",
    "video": "video",
}
#: The stages that need a policy.
POLICY_STAGES = ("policy_load", "evaluation", "summary_png", "video")


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``demo``."""
    parser = commands.add_parser(
        "demo",
        help="run the main job on Tron1: models, optimized instruction, jig, pictures, and the "
        "shipped policy's success and climb",
        description="The main job on the embedded default robot (Tron1), end to end, each stage "
        "printed with its time as it finishes: Pinocchio checked against MuJoCo; the optimized "
        "lift instruction for a 15 cm step beside the paper's cosine; both on the MuJoCo jig; "
        "pictures of the instructions and the curriculum grid; then, with a trained policy, "
        "its success on a reduced paper-protocol sweep (8, 12, 15 cm) beside the paper's row "
        "and a video of one 15 cm climb. Writes OUT/demo.json (every result and stage time) "
        "and the pictures.",
        formatter_class=DefaultsHelpFormatter,
    )
    parser.add_argument("--out", type=Path, default=Path("ctbc-demo"), help="output folder")
    parser.add_argument(
        "--policy",
        help=f"policy to evaluate: run directory or shipped name (default: the shipped "
        f"{DEMO_POLICY!r}, skipped when none ships)",
    )
    parser.add_argument(
        "--eval-envs",
        type=int,
        default=DEMO_EVAL_ENVS,
        help="envs per height of the reduced evaluation sweep (paper protocol: 100)",
    )
    parser.add_argument("--no-video", action="store_true", help="skip demo_climb.mp4")
    add_force_argument(parser)
    parser.set_defaults(handler=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    """Run every stage, print a summary table, write ``OUT/demo.json``, PNGs and the MP4.

    The output files are checked and a first line printed before anything heavy (torch,
    MuJoCo, CasADi) is imported: an existing demo folder is refused at once.
    """
    from learning.policies import policy_dir

    if args.eval_envs < 1:
        raise InvalidValueError("--eval-envs", args.eval_envs, ">= 1")
    with_policy = args.policy is not None or policy_dir(DEMO_POLICY) is not None
    out: Path = args.out
    files = {
        "report": out / "demo.json",
        "profile": out / "demo_profile.png",
        "grid": out / "demo_curriculum.png",
    }
    if with_policy:
        files["summary"] = out / "demo_summary.png"
        if not args.no_video:
            files["video"] = out / "demo_climb.mp4"
    check_writable(list(files.values()), args.force)
    names = [k for k in STAGES if with_policy or k not in POLICY_STAGES]
    if with_policy and args.no_video:
        names.remove("video")
    clock = _Clock(names)
    print(
        f"ctbc demo: Tron1 end to end into {out}/, {len(names)} stages, each printed as it "
        f"finishes: {', '.join(STAGES[k] for k in names)}",
        flush=True,
    )
    report: dict[str, Any] = {}
    run_dir = _policy_dir(args.policy) if with_policy else None
    _model_stages(report, files, clock)
    if run_dir is None:
        report["policy"] = f"no shipped policy {DEMO_POLICY!r}: evaluation and video skipped"
    else:
        _policy_stages(report, run_dir, args, files, clock)
    report["stages_s"] = clock.stages
    report["wall_clock_s"] = round(time.perf_counter() - clock.start, 2)
    files["report"].write_text(json.dumps(report, indent=2, default=str) + "\n")
    print()
    _print_summary(report, files)
    return 0


class _Clock:
    """Wall-clock per stage into ``stages`` [s]; prints each stage's line as it finishes."""

    def __init__(self, names: list[str]) -> None:
        self.names = names
        self.stages: dict[str, float] = {}
        self.start = self.last = time.perf_counter()

    def lap(self, name: str, detail: str) -> None:
        """Record stage ``name`` as finished now and print its line."""
        now = time.perf_counter()
        self.stages[name] = round(now - self.last, 2)
        self.last = now
        number = self.names.index(name) + 1
        print(
            f"[{number}/{len(self.names)}] {STAGES[name]} ({self.stages[name]:.1f} s): {detail}",
            flush=True,
        )
        sys.stdout.flush()


def _policy_dir(name: str | None) -> Path | None:
    """The run directory to evaluate: ``--policy`` (must resolve), else the shipped default."""
    from learning.policies import policy_dir

    if name is not None:
        from learning.evaluation import resolve_policy  # torch: only for a policy named

        return resolve_policy(name)
    return policy_dir(DEMO_POLICY)


def _model_stages(report: dict[str, Any], files: dict[str, Path], clock: _Clock) -> None:
    """Model check, instructions, jig and the two pictures."""
    from controllers.instruction_builders import cosine_instruction
    from controllers.lift_optimizer import LiftPlanner, LiftProblem
    from ctbc_hybrid.lift_methods import summary
    from ctbc_hybrid.profile_plot import plot_instructions
    from ctbc_hybrid.terrain_plot import plot_grid
    from learning.jig import run_jig
    from models.checks import compare_models
    from models.leg import leg_from_spec
    from models.loaders import load_mujoco, load_pinocchio
    from models.presets import get_robot
    from models.terrain_grid import CurriculumGrid

    spec = get_robot("tron1")
    check = compare_models(load_pinocchio(spec), load_mujoco(spec), samples=100)
    report["model"] = {"robot": spec.name, "total_mass_kg": spec.total_mass, **check}
    clock.lap(
        "model",
        f"Tron1 {spec.total_mass:.3f} kg; Pinocchio vs MuJoCo max FK error "
        f"{check['max_fk_error_m']:.1e} m over {check['samples']} configurations",
    )
    leg = leg_from_spec(spec, "L")
    planner = LiftPlanner.for_robot(spec, "L")
    problem = LiftProblem(step_height=DEMO_STEP)  # the protocol's tread and speed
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
    clock.lap(
        "instruction",
        f"optimized lift for a {100 * DEMO_STEP:.0f} cm step solved: {cold.success} (cold "
        f"{1000 * cold.solve_time_s:.0f} ms, warm {1000 * warm.solve_time_s:.0f} ms), clearance "
        f"{100 * optimized.min_clearance:.1f} cm; the paper's cosine: clearance "
        f"{100 * cosine.min_clearance:.1f} cm",
    )
    report["jig"] = {
        name: run_jig(spec, ins).to_dict()
        for name, ins in (("optimized", optimized), ("cosine", cosine))
    }
    clock.lap(
        "jig",
        ", ".join(
            f"{name} {'lands on the tread' if r['cleared'] else 'blocked'}"
            for name, r in report["jig"].items()
        ),
    )
    plot_instructions([cosine, optimized], leg, files["profile"], title="Tron1, 15 cm step")
    plot_grid(CurriculumGrid(), files["grid"])
    clock.lap("pictures", f"{files['profile']}, {files['grid']}")


def _policy_stages(
    report: dict[str, Any],
    run_dir: Path,
    args: argparse.Namespace,
    files: dict[str, Path],
    clock: _Clock,
) -> None:
    """Load, evaluate on the reduced sweep, draw the summary, render the climb."""
    from learning.evaluation import PAPER_CTBC_ROW, PAPER_HEIGHTS, Protocol, evaluate, load_policy

    policy = load_policy(run_dir)
    played = policy.instructions["L"]
    report["policy"] = {
        "run_dir": str(run_dir),
        "robot": policy.spec.name,
        "variant": policy.train_config.variant,
        "iteration": policy.iteration,
        "k_ff": policy.k_ff,
        "instruction": played.method,
    }
    clock.lap(
        "policy_load",
        f"{run_dir}: {policy.train_config.variant}, iteration {policy.iteration}, plays the "
        f"{played.method} instruction with k_ff {policy.k_ff:.3g}",
    )
    protocol = dataclasses.replace(Protocol(), envs=args.eval_envs)
    result = evaluate(policy, DEMO_HEIGHTS, protocol)
    result["reduced_sweep"] = (
        f"{args.eval_envs} envs per height at {len(DEMO_HEIGHTS)} heights (the paper protocol: "
        f"100 envs at {len(PAPER_HEIGHTS)} heights)"
    )
    paper = {h: v for h, v in zip(PAPER_HEIGHTS, PAPER_CTBC_ROW, strict=True)}
    result["paper_ctbc_percent"] = {f"{h:g}": paper.get(h) for h in DEMO_HEIGHTS}
    report["evaluation"] = result
    clock.lap(
        "evaluation",
        ", ".join(
            f"{100 * r['height_m']:g} cm {r['successes']}/{r['envs']}" for r in result["rows"]
        )
        + " climbed (paper protocol, DR on)",
    )
    _plot_summary(files["summary"], policy, result, paper)
    clock.lap("summary_png", str(files["summary"]))
    if "video" not in files:
        report["video"] = {"skipped": "--no-video"}
        return
    from ctbc_hybrid.video import render_climb

    try:
        video = render_climb(policy, files["video"], DEMO_STEP, seconds=DEMO_VIDEO_S)
    except Exception as exc:  # a broken GL driver or ffmpeg must not cost the demo's results
        report["video"] = {"skipped": f"rendering failed: {type(exc).__name__}: {exc}"}
    else:
        report["video"] = video.to_dict() if video.path else {"skipped": video.reason}
    shown = report["video"]
    clock.lap(
        "video",
        f"skipped: {shown['skipped']}"
        if "skipped" in shown
        else f"{files['video']}, {shown['frames']} frames, climb {shown['outcome']}",
    )


def _plot_summary(
    path: Path, policy: LoadedPolicy, result: dict[str, Any], paper: dict[float, int]
) -> None:
    """Left: the instruction the policy plays, over its step; right: success beside the paper."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ctbc_hybrid.profile_plot import draw_sagittal, wheel_rise
    from models.leg import leg_from_spec

    fig = Figure(figsize=(11.0, 4.8), constrained_layout=True)
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.2, 1]})
    ins = policy.instructions["L"]
    draw_sagittal(left, ins, leg_from_spec(policy.spec, "L"))
    # A cosine is not planned for a step: say what it is drawn on and how far it lifts.
    drawn = "drawn on its file's" if ins.method == "cosine" else "planned for a"
    title = (
        f"the instruction this policy plays (its instructions/L.json): {ins.method}, "
        f"k_ff {policy.k_ff:.3g}\n{drawn} {100 * ins.step.height:.0f} cm step at "
        f"{ins.speed:g} m/s: the wheel centre rises {100 * wheel_rise(ins):.1f} cm, "
        f"clearance {100 * ins.min_clearance:.1f} cm"
    )
    if ins.min_clearance < 0:
        title += (
            "\n(negative: alone it runs the wheel into the riser; the policy's action adds "
            "the rest)"
        )
    left.set_title(title, fontsize=9)
    rows = result["rows"]
    heights = np.array([100 * r["height_m"] for r in rows])
    rate = np.array([100 * r["rate"] for r in rows])
    lo = np.array([100 * r["ci95"][0] for r in rows])
    hi = np.array([100 * r["ci95"][1] for r in rows])
    n = rows[0]["envs"] if rows else 0
    right.errorbar(
        heights,
        rate,
        yerr=[rate - lo, hi - rate],
        fmt="o-",
        capsize=4,
        color="tab:blue",
        label=f"this policy ({result['variant']}, it {result['iteration']}), "
        f"{n} envs/height, Wilson 95 %",
    )
    known = [(100 * r["height_m"], paper[r["height_m"]]) for r in rows if r["height_m"] in paper]
    if known:
        px, py = zip(*known, strict=True)
        right.plot(px, py, "s--", color="tab:red", label="paper, CTBC (100 envs)")
    right.set_xlabel("step height [cm]")
    right.set_ylabel("success [%]")
    right.set_ylim(-5, 105)
    right.set_xticks(heights)
    right.grid(alpha=0.3)
    right.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncols=1)
    right.set_title("success vs step height (paper protocol, DR on, reduced sweep)", fontsize=9)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, format="png")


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
    for name, result in report["jig"].items():
        print(
            f"| jig, {name} | cleared: {result.get('cleared')}, max riser force "
            f"{result.get('max_riser_force', float('nan')):.0f} N |"
        )
    policy = report["policy"]
    if isinstance(policy, str):
        print(f"| policy | {policy} |")
    else:
        result = report["evaluation"]
        rates = ", ".join(
            f"{100 * r['height_m']:g} cm {r['successes']}/{r['envs']}" for r in result["rows"]
        )
        print(
            f"| policy {policy['run_dir']} | {policy['variant']}, iteration "
            f"{policy['iteration']}, plays the {policy['instruction']} instruction with k_ff "
            f"{policy['k_ff']:.3g}; success {rates} |"
        )
        video = report["video"]
        if "skipped" in video:
            print(f"| video | skipped: {video['skipped']} |")
        else:
            print(
                f"| video, {100 * video['step_height']:g} cm | {video['frames']} frames at "
                f"{video['fps']:g} fps ({video['backend']}), climb {video['outcome']} |"
            )
    stages = ", ".join(f"{name} {seconds} s" for name, seconds in report["stages_s"].items())
    print(f"| time | {report['wall_clock_s']} s ({stages}) |")
    if not isinstance(policy, str):
        from ctbc_hybrid.commands.evaluate import with_intervals
        from learning.evaluation import markdown_table

        result = report["evaluation"]
        paper = tuple(result["paper_ctbc_percent"].values())
        print()
        print(
            f"Success by step height, paper protocol (DR on, {PROTOCOL_SPEED:g} m/s, 5 steps, "
            f"tread {PROTOCOL_TREAD:.2f} m), "
            f"reduced sweep: {result['reduced_sweep']}:"
        )
        table = markdown_table(result, paper if None not in paper else None)
        print(with_intervals(table, result), end="")
    written = [p for name, p in files.items() if name != "video" or "path" in report["video"]]
    print("files: " + ", ".join(str(p) for p in written))
