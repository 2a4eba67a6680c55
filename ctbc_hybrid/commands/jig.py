"""``ctbc jig``: play instructions on the MuJoCo jig (base driven, one leg lifts at the step).

``ctbc jig --robot tron1 --instruction lift.json`` scores one instruction; with ``--heights``
(and ``--speeds``) it plays that one profile against every height, as a blind profile must be
checked, and ``--plot`` draws its wheel paths; ``ctbc jig compare --robot tron1 --heights
0.05:0.25:0.025`` gives, per method, the highest step each one clears and its peak joint speeds.
``ctbc jig free --instruction FILE --method cosine --heights 0.04,0.08,0.15`` plays instructions
on the free robot, balanced by a policy (the shipped flat-driving one by default), and reports
per height base pitch excursion, falls and whether the wheel got onto the tread
(:mod:`learning.free_jig`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from controllers.defaults import JIG_TRIGGER_THRESHOLD, LIFT_MARGIN, PROTOCOL_SPEED, PROTOCOL_TREAD
from controllers.instruction import Instruction
from ctbc_hybrid.commands.common import (
    add_force_argument,
    add_robot_arguments,
    check_writable,
    robot_from_args,
)
from ctbc_hybrid.value_lists import parse_heights, parse_values
from models.errors import InvalidValueError


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``jig`` and ``jig compare``."""
    parser = commands.add_parser(
        "jig",
        help="MuJoCo jig: does an instruction alone lift the wheel onto the step?",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "mode",
        nargs="?",
        choices=["compare", "free"],
        help="`compare`: methods by height; `free`: instructions on the free robot",
    )
    add_robot_arguments(parser)
    parser.add_argument("--leg", choices=["L", "R"], default="L", help="which leg lifts")
    parser.add_argument(
        "--instruction",
        type=Path,
        action="append",
        help="instruction JSON (ctbc profile); `jig free` takes several (repeat the flag)",
    )
    parser.add_argument(
        "--step-height",
        type=float,
        help="play the instruction against this riser height [m] instead of its own step",
    )
    parser.add_argument(
        "--at-speed", type=float, help="drive the base at this speed [m/s] instead of its own"
    )
    parser.add_argument(
        "--heights",
        help="step heights [m], LO:HI:STEP ranges and/or comma-separated: compare, or play "
        "--instruction against each",
    )
    parser.add_argument(
        "--speeds",
        help="with --instruction and --heights: base speeds [m/s], comma-separated or "
        "LO:HI:STEP (default: the instruction's own)",
    )
    parser.add_argument(
        "--plot", type=Path, help="with --instruction and --heights: PNG of the wheel paths"
    )
    parser.add_argument(
        "--tread",
        type=float,
        help=f"compare, free: tread [m] (default: {PROTOCOL_TREAD:.2f} for a preset, another "
        "robot's scaled by its standing height; learning.robot_settings.lift_settings)",
    )
    parser.add_argument(
        "--speed",
        type=float,
        help=f"compare, free: base speed [m/s] (default: {PROTOCOL_SPEED:g} for a preset, "
        "another robot's scaled by its speed ratio)",
    )
    parser.add_argument(
        "--margin",
        type=float,
        help=f"compare: optimizer margin [m] (default: {LIFT_MARGIN:g} for a preset, another "
        "robot's scaled by its standing height)",
    )
    parser.add_argument(
        "--threshold",
        type=float,
        help=f"trigger threshold [N] (default: {JIG_TRIGGER_THRESHOLD:g} for a preset, another "
        "robot's scaled by its mass; see learning/jig.py for why not the paper's 30 N)",
    )
    parser.add_argument(
        "--out", type=Path, help="folder for jig_compare.{json,md} or jig_sweep.{json,md}"
    )
    free = parser.add_argument_group("free-base jig (`jig free`)")
    free.add_argument(
        "--method",
        action="append",
        choices=FREE_METHODS,
        default=[],
        help="also play this instruction (repeatable): `cosine`, the paper's, as the env builds "
        "it; `policy`, the policy's own",
    )
    free.add_argument(
        "--policy",
        action="append",
        help=f"balancing policy: run directory or shipped name; repeat for one table per "
        f"policy, same heights, seeds and instructions (default: {FREE_POLICY})",
    )
    free.add_argument("--envs", type=int, default=16, help="simulations per height")
    free.add_argument("--seconds", type=float, default=3.5, help="simulated time per run [s]")
    free.add_argument("--seed", type=int, default=0, help="seed of the domain randomisation")
    free.add_argument(
        "--no-dr", action="store_true", help="domain randomisation off (every env the same run)"
    )
    add_force_argument(parser)
    parser.set_defaults(handler=run)


#: Named instructions ``jig free --method`` plays.
FREE_METHODS = ("cosine", "policy")
#: The balancing policy of the free-base jig: the shipped flat-driving one.
FREE_POLICY = "tron1-flat"


def run(args: argparse.Namespace) -> int:
    """One instruction, the comparison, or the free-base jig."""
    if args.mode == "free":
        return _free(args)
    # MuJoCo, CasADi and Pinocchio load here, not for --help
    from ctbc_hybrid.jig_compare import compare_methods, markdown
    from learning.jig import at_step, run_jig
    from learning.robot_settings import lift_settings

    spec = robot_from_args(args)
    defaults = lift_settings(spec)
    if args.threshold is None:
        args.threshold = defaults.trigger_threshold
    if args.mode != "compare":
        if not args.instruction:
            raise InvalidValueError("--instruction", None, "an instruction JSON file")
        if len(args.instruction) > 1:
            raise InvalidValueError(
                "--instruction", [str(p) for p in args.instruction], "one file", "only `jig free` "
                "takes several",
            )  # fmt: skip
        (path,) = args.instruction
        if args.heights is not None:
            return _sweep(spec, Instruction.load(path), args)
        instruction = at_step(Instruction.load(path), args.step_height, args.at_speed)
        result = run_jig(spec, instruction, trigger_threshold=args.threshold)
        shown = {
            **result.to_dict(),
            "trigger_threshold_n": args.threshold,
            "defaults": defaults.describe(),
        }
        print(json.dumps(shown, indent=2))  # JSON only: scripts read it
        return 0
    if args.heights is None:
        raise InvalidValueError(
            "--heights", None, "step heights [m]", "e.g. --heights 0.05:0.25:0.025"
        )
    heights = parse_heights("--heights", args.heights)
    paths = []
    if args.out is not None:
        paths = [args.out / "jig_compare.json", args.out / "jig_compare.md"]
        check_writable(paths, args.force)
    tread = defaults.tread if args.tread is None else args.tread
    speed = defaults.speed if args.speed is None else args.speed
    margin = defaults.margin if args.margin is None else args.margin
    report = compare_methods(
        spec,
        heights,
        leg=args.leg,
        tread=tread,
        speed=speed,
        margin=margin,
        threshold=args.threshold,
        command="ctbc " + " ".join(getattr(args, "argv", [])),
    )
    report["settings"] = {
        "tread_m": tread,
        "speed_m_s": speed,
        "margin_m": margin,
        "trigger_threshold_n": args.threshold,
        "defaults": defaults.describe(),
    }
    text = markdown(report)
    print(text)
    print(
        f"tread {tread:.4g} m, speed {speed:.4g} m/s, margin {margin:.4g} m, trigger "
        f"{args.threshold:.4g} N; defaults: {defaults.describe()}"
    )
    if paths:
        paths[0].write_text(json.dumps(report, indent=1, default=str) + "\n")
        paths[1].write_text(text)
    return 0


def _sweep(spec: Any, instruction: Instruction, args: argparse.Namespace) -> int:
    """One instruction against every ``--heights`` (x ``--speeds``): table, files, plot."""
    from learning.jig import plot_wheel_paths, sweep_heights, sweep_markdown
    from learning.robot_settings import lift_settings

    heights = parse_heights("--heights", args.heights)
    speeds = None
    if args.speeds is not None:
        speeds = parse_values(
            "--speeds", args.speeds, low=0.0, high=5.0, what="base speeds", unit="m/s"
        )
    paths = [] if args.out is None else [args.out / "jig_sweep.json", args.out / "jig_sweep.md"]
    check_writable(paths + ([args.plot] if args.plot else []), args.force)
    sweep = sweep_heights(spec, instruction, heights, speeds, trigger_threshold=args.threshold)
    text = sweep_markdown(sweep)
    print(text)
    print(f"trigger threshold {args.threshold:.4g} N; defaults: {lift_settings(spec).describe()}")
    if paths:
        paths[0].write_text(json.dumps(sweep, indent=1) + "\n")
        paths[1].write_text(text)
    if args.plot:
        speed = instruction.speed if speeds is None else speeds[len(speeds) // 2]
        plot_wheel_paths(spec, instruction, heights, speed, str(args.plot))
    return 0


def _free(args: argparse.Namespace) -> int:
    """``jig free``: each instruction on the free robot at every height, one table per policy.

    With ``--out DIR``: ``DIR/free_jig.json`` (every row, the command) and ``DIR/free_jig.md``
    (what made it: command, date, machine, commit, wall and CPU time; then the tables).
    """
    import dataclasses
    import time

    from learning.evaluation import load_policy
    from learning.free_jig import FreeJigConfig, compare_instructions, free_instructions
    from learning.free_jig import markdown as free_markdown
    from models.presets import get_robot

    if args.heights is None:
        raise InvalidValueError("--heights", None, "step heights [m]", "e.g. --heights 0.04,0.15")
    if not args.instruction and not args.method:
        raise InvalidValueError(
            "--instruction", None, "an instruction file and/or --method cosine|policy"
        )
    heights = parse_heights("--heights", args.heights)

    def config_for(spec: Any) -> FreeJigConfig:
        """The jig's settings for ``spec``: its own (``FreeJigConfig.for_robot``) if not given."""
        own = FreeJigConfig().for_robot(spec)
        return dataclasses.replace(
            own,
            envs_per_height=args.envs,
            speed=own.speed if args.speed is None else args.speed,
            seconds=args.seconds,
            tread=own.tread if args.tread is None else args.tread,
            randomization=not args.no_dr,
            seed=args.seed,
        )

    config_for(get_robot("tron1"))  # a bad value fails here, before any policy loads
    paths = [] if args.out is None else [args.out / "free_jig.json", args.out / "free_jig.md"]
    check_writable(paths, args.force)
    files = list(args.instruction or [])
    stems = [Path(f).stem for f in files]
    if len(set(stems)) != len(stems):
        raise InvalidValueError(
            "--instruction", [str(f) for f in files], "files with different names",
            "the tables name each instruction by its file name",
        )  # fmt: skip
    command = "ctbc " + " ".join(getattr(args, "argv", []))
    wall, cpu = time.perf_counter(), time.process_time()
    tables, report_rows = [], {}
    for name in args.policy or [FREE_POLICY]:
        policy = load_policy(name)
        config = config_for(policy.spec)
        instructions = free_instructions(policy, files, args.method)
        results = compare_instructions(policy, instructions, heights, config)
        heading = (
            f"free-base jig: {name} (k_ff {policy.k_ff:g}) balancing, "
            f"{config.envs_per_height} envs per height, DR {'off' if args.no_dr else 'on'}, "
            f"seed {config.seed}, {config.speed:.4g} m/s on {config.tread:.4g} m treads"
        )
        text = free_markdown(results)
        print(heading)
        print(text)
        tables.append(f"## {heading}\n\n{text}")
        report_rows[name] = {
            "k_ff": policy.k_ff,
            "speed_m_s": config.speed,
            "tread_m": config.tread,
            "results": results,
        }
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    if paths:
        (name,) = report_rows if len(report_rows) == 1 else (None,)
        report: dict[str, Any] = {
            "command": command,
            "date_utc": _utc_now(),
            "machine": _machine(),
            "commit": _commit(),
            "wall_s": round(wall, 1),
            "cpu_s": round(cpu, 1),
            "policies": report_rows,
        }
        if name is not None:  # one policy: its results at the top level, as before
            report.update(policy=name, results=report_rows[name]["results"])
        paths[0].write_text(json.dumps(report, indent=1) + "\n")
        paths[1].write_text(_free_header(report) + "\n" + "\n".join(tables))
    return 0


def _utc_now() -> str:
    import datetime

    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")


def _machine() -> str:
    from ctbc_hybrid.results import machine_info, machine_line

    return machine_line(machine_info()).removeprefix("Machine: ").rstrip(".")


def _commit() -> str:
    """The repository's HEAD commit, short ("unknown" outside git)."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True, text=True, check=True, timeout=30,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head or "unknown"


def _free_header(report: dict[str, Any]) -> str:
    """What made a free-jig table: command, date, machine, commit, times, what the columns mean."""
    return (
        "# Free-base jig\n\n"
        f"Written by `{report['command']}` on {report['date_utc']} at commit {report['commit']} "
        f"(its working tree), on {report['machine']}; wall {report['wall_s']:g} s, CPU "
        f"{report['cpu_s']:g} s.\n\n"
        "Per height and instruction: envs whose trigger fired, envs that fell after it, envs "
        "whose lifted wheel rested on the first tread within 1.2 s of it, the base pitch "
        "excursion from the first trigger on (mean / max) [rad], its roll excursion (mean) "
        "[rad], the median time from the trigger to a fall [s] and the median time the "
        "lifted wheel stayed off every surface [s] (`learning/free_jig.py`). Below each "
        "table: what each instruction asks of the leg (planned peak rise of the wheel, largest "
        "PD-target offset, the offset at the trigger, the largest lead over the plan).\n"
    )
