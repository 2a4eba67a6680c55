"""``ctbc profile``: generate a lift instruction, or sweep a table of them.

``ctbc profile --robot tron1 --step-height 0.15 --out lift.json --plot lift.png`` writes one
``Instruction``; ``ctbc profile table --robot tron1 --heights 0.05:0.25:0.025 --out DIR`` sweeps
heights (and wheel radii) for every method with warm-started solves.

``ctbc profile --robot tron1 --method blind [--height-range 0,0.22] [--speed-range 0.45,0.55]
--out blind.json`` plans one profile for every height and speed of the ranges
(:mod:`controllers.blind_lift`) and writes it only when its independent check passes;
``ctbc profile table --method blind --wheel-radii 0.08,0.127`` gives, per wheel radius, the
highest top such a profile reaches.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from controllers.cosine import PAPER_PERIOD
from controllers.defaults import (
    BLIND,
    BLIND_DESCENT_SPEED_LIMIT,
    BLIND_LIFT_KNOTS,
    BLIND_PRE_TRIGGER_TIME,
    BLIND_SCENARIO_HEIGHTS,
    BLIND_SCENARIO_SPEEDS,
    BLIND_SPEED_HALF_BAND,
    DEFAULT_ACCELERATION_LIMIT,
    DEFAULT_SPEED_RANGE,
    LIFT_KNOTS,
    LIFT_MARGIN,
    METHODS,
    PROTOCOL_SPEED,
    PROTOCOL_TREAD,
)
from ctbc_hybrid.commands.common import (
    add_force_argument,
    add_robot_arguments,
    check_writable,
    robot_from_args,
)
from ctbc_hybrid.value_lists import parse_heights, parse_values
from models.errors import InvalidValueError

if TYPE_CHECKING:  # CasADi and Pinocchio load in the handlers, not for --help
    from controllers.blind_lift import BlindLiftPlanner, BlindLiftProblem
    from controllers.lift_optimizer import LiftPlanner, LiftProblem


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``profile`` (one instruction) and ``profile table`` (a sweep)."""
    parser = commands.add_parser(
        "profile",
        help="lift instructions: `profile ... --out FILE.json`, or `profile table ... --out DIR`",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="Generate a feedforward lift instruction for a robot and a step, or (with "
        "`table`) sweep step heights and wheel radii for every method.",
    )
    parser.add_argument(
        "mode", nargs="?", choices=["table"], help="`table`: sweep instead of one profile"
    )
    add_robot_arguments(parser)
    parser.add_argument("--leg", choices=["L", "R"], default="L", help="which leg lifts")
    _add_external_leg_arguments(parser.add_argument_group("external leg (instead of --robot)"))
    _add_step_arguments(parser)
    blind = parser.add_argument_group("blind profile (--method blind)")
    _add_blind_envelope_arguments(blind)
    _add_blind_limit_arguments(blind)
    _add_blind_grid_arguments(blind)
    _add_shape_arguments(parser)
    parser.add_argument("--out", type=Path, required=True, help="FILE.json (or DIR for table)")
    parser.add_argument("--plot", type=Path, help="PNG: this profile beside the cosine")
    add_force_argument(parser)
    parser.set_defaults(handler=run_profile)


def _add_external_leg_arguments(urdf: argparse._ArgumentGroup) -> None:
    """A leg from any URDF instead of a preset: the file, its joints, wheel and PD gains."""
    urdf.add_argument("--urdf", type=Path, help="URDF file of your robot")
    urdf.add_argument("--hip", help="hip-pitch joint name")
    urdf.add_argument("--knee", help="knee-pitch joint name")
    urdf.add_argument("--wheel", help="wheel joint name")
    urdf.add_argument("--wheel-radius", type=float, help="wheel radius [m]")
    urdf.add_argument("--kp", type=float, help="leg PD stiffness [N m/rad] the lift is played with")
    urdf.add_argument("--kd", type=float, default=0.0, help="leg PD damping [N m s/rad]")
    urdf.add_argument(
        "--hold",
        action="append",
        default=[],
        metavar="JOINT=VALUE",
        help="hold another joint at a value [rad] (default 0)",
    )


def _add_step_arguments(parser: argparse.ArgumentParser) -> None:
    """The step (one height, or a table's heights and radii), the approach and the method."""
    parser.add_argument("--step-height", type=float, help="riser height [m]")
    parser.add_argument(
        "--heights", help="table: step heights [m], LO:HI:STEP ranges and/or comma-separated"
    )
    parser.add_argument(
        "--wheel-radii", help="table: wheel radii [m], LO:HI:STEP ranges and/or comma-separated"
    )
    parser.add_argument(
        "--tread",
        type=float,
        help=f"tread depth [m] (default: {PROTOCOL_TREAD:.2f} for a preset; another robot's "
        "scaled by its standing height, learning.robot_settings.lift_settings)",
    )
    parser.add_argument(
        "--speed",
        type=float,
        help=f"forward base speed [m/s] (default: {PROTOCOL_SPEED:g} for a preset; another "
        "robot's scaled by its speed ratio)",
    )
    parser.add_argument(
        "--margin",
        type=float,
        help=f"clearance from the step [m] (default: {LIFT_MARGIN:g} for a preset, another "
        "robot's scaled by its standing height; --method blind: the robot's corner margin, "
        "0.02 for tron1)",
    )
    parser.add_argument(
        "--method",
        choices=(*METHODS, BLIND),
        default="optimized",
        help="`blind`: one profile for every height of --height-range (no --step-height)",
    )


def _add_blind_envelope_arguments(blind: argparse._ArgumentGroup) -> None:
    """What a blind profile must cover: heights and speeds, the touchdown speed, the timings."""
    blind.add_argument(
        "--height-range",
        metavar="LO,HI",
        help="step heights it must clear [m] (default: tron1 0,0.22; r0 0,0.10; other robots "
        "0 to twice the wheel radius)",
    )
    blind.add_argument(
        "--speed-range",
        metavar="LO,HI",
        help=f"base speeds at the trigger [m/s]: the protocol's {PROTOCOL_SPEED:g} m/s "
        f"+- {BLIND_SPEED_HALF_BAND:g} by default "
        f"({','.join(f'{v:g}' for v in DEFAULT_SPEED_RANGE)}; another robot's x its speed "
        "ratio); a band much wider does not fit the landing window (the summary prints how "
        "wide fits)",
    )
    blind.add_argument(
        "--descent-speed-limit",
        type=float,
        default=BLIND_DESCENT_SPEED_LIMIT,
        help="largest downward wheel speed while it comes down, hence at touchdown [m/s]",
    )
    blind.add_argument(
        "--pre-trigger-time",
        type=float,
        default=BLIND_PRE_TRIGGER_TIME,
        help="time from the first riser contact to the lift acting [s]: the trigger's window "
        "and the actuator delay (the jig table's `trigger after contact` column measures it)",
    )
    blind.add_argument(
        "--release-time",
        type=float,
        help="time over which the leg's deflection against the riser (built up during "
        "--pre-trigger-time) is given back to the wheel [s]: a gentler lift keeps the wheel "
        "at the riser longer (default: the robot's)",
    )


def _add_blind_limit_arguments(blind: argparse._ArgumentGroup) -> None:
    """A blind profile's PD-target limits (lead, step, rate, reach) and its apex weight."""
    blind.add_argument(
        "--hip-lead-limit",
        type=float,
        metavar="RAD",
        help="largest |PD target - planned hip angle| [rad]: the lead (tau + kd qd) / kp the "
        "targets add to the plan, i.e. the extra hip torque asked of the PD (it pitches the "
        "base) over kp (default: the robot's, see controllers.blind_lift.ROBOT_SETTINGS)",
    )
    blind.add_argument(
        "--knee-lead-limit",
        type=float,
        metavar="RAD",
        help="the same for the knee [rad] (default: the robot's)",
    )
    blind.add_argument(
        "--target-step-limit",
        type=float,
        metavar="RAD",
        help="largest PD target offset at the trigger, per joint [rad]: the step added at once "
        "to the policy's own targets (default: the robot's)",
    )
    blind.add_argument(
        "--target-rate-limit",
        type=float,
        metavar="RAD_S",
        help="largest speed of the PD target offsets, per joint [rad/s] (default: the robot's)",
    )
    blind.add_argument(
        "--hip-target-limit",
        type=float,
        metavar="RAD",
        help="largest PD target offset of the hip at any time [rad]: how far the instruction "
        "moves the policy's hip target in all, the plan plus its lead (default: the robot's)",
    )
    blind.add_argument(
        "--knee-target-limit",
        type=float,
        metavar="RAD",
        help="the same for the knee [rad] (default: the robot's)",
    )
    blind.add_argument(
        "--apex-weight",
        type=float,
        help="cost weight of the wheel's highest rise [1/m]: higher gives the lowest peak that "
        "still clears the top of --height-range (default: the robot's)",
    )


def _add_blind_grid_arguments(blind: argparse._ArgumentGroup) -> None:
    """The blind program's scenario grid and knots, and the table's bisection tolerance."""
    blind.add_argument(
        "--scenario-heights",
        type=int,
        default=BLIND_SCENARIO_HEIGHTS,
        help="heights planned against (the check uses a finer grid)",
    )
    blind.add_argument(
        "--scenario-speeds",
        type=int,
        default=BLIND_SCENARIO_SPEEDS,
        help="speeds planned against",
    )
    blind.add_argument(
        "--lift-knots", type=int, default=BLIND_LIFT_KNOTS, help="intervals of the rise"
    )
    blind.add_argument(
        "--tolerance",
        type=float,
        default=0.01,
        help="table: the bisection of the highest top stops at this bracket [m] (the search's "
        "ceiling is --height-range's top, 0.4 m if not given)",
    )


def _add_shape_arguments(parser: argparse.ArgumentParser) -> None:
    """The cosine's amplitude and the optimized lift's duration, cost, knots and bound."""
    parser.add_argument(
        "--amplitude", type=float, help="cosine hip amplitude A [rad] (default: 10 cm of lift)"
    )
    parser.add_argument(
        "--duration",
        default=f"{PAPER_PERIOD:g}",
        help="optimized lift duration [s], or `free` (minimum time)",
    )
    parser.add_argument(
        "--cost",
        choices=["effort", "jerk"],
        default="effort",
        help="the optimized lift's cost: joint accelerations squared, or their rate (jerk)",
    )
    parser.add_argument(
        "--knots", type=int, default=LIFT_KNOTS, help="time intervals of the profile"
    )
    parser.add_argument(
        "--acceleration-limit",
        type=float,
        default=DEFAULT_ACCELERATION_LIMIT,
        help="joint acceleration bound [rad/s^2]",
    )


def planner_from_args(args: argparse.Namespace) -> LiftPlanner:
    """A lift planner for ``--robot/--set/--leg`` or ``--urdf/--hip/...`` (with ``--kp/--kd``)."""
    from controllers.lift_optimizer import LiftPlanner
    from models.leg import leg_from_urdf

    if args.urdf is None:
        return LiftPlanner.for_robot(robot_from_args(args), args.leg)
    for option in ("hip", "knee", "wheel", "wheel_radius"):
        if getattr(args, option) is None:
            flag = "--" + option.replace("_", "-")
            raise InvalidValueError(flag, None, "a value", f"--urdf needs {flag}")
    held = {}
    for item in args.hold:
        if "=" not in item:
            raise InvalidValueError("--hold", item, "JOINT=VALUE")
        name, value = item.split("=", 1)
        try:
            held[name.strip()] = float(value)
        except ValueError:
            raise InvalidValueError(f"--hold {name}", value, "a number [rad]") from None
    leg = leg_from_urdf(args.urdf, args.hip, args.knee, args.wheel, args.wheel_radius, held)
    return LiftPlanner(leg, args.urdf.stem, args.leg, kp=args.kp, kd=args.kd)


def _duration(text: str) -> float | None:
    if text == "free":
        return None
    try:
        return float(text)
    except ValueError:
        raise InvalidValueError("--duration", text, "seconds or `free`") from None


def settings_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The tread, speed and margin used, each given or the robot's default, and from where.

    The defaults are the robot's :func:`learning.robot_settings.lift_settings` (a preset's
    0.30 m, 0.5 m/s and 0.04 m, another robot's scaled to its size); an ``--urdf`` leg, with
    no robot to scale from, gets those of ``LiftProblem`` (Tron1's). With ``--method blind``
    the speed is ``--speed-range`` (default the protocol's 0.45-0.55 m/s, x the speed ratio)
    and the margin the robot's corner margin (``controllers.blind_lift.robot_settings``, x
    the standing-height ratio as :func:`learning.robot_settings.lift_margin_for_robot`).
    Sets each of ``args.tread``, ``args.speed``, ``args.margin`` and ``args.speed_range`` not
    given; returns what the command prints.
    """
    from controllers.blind_lift import robot_settings
    from controllers.lift_optimizer import LiftProblem
    from learning.robot_settings import lift_margin_for_robot, lift_settings

    if args.urdf is None:
        spec = robot_from_args(args)
        defaults = lift_settings(spec)
        tread, speed, margin = defaults.tread, defaults.speed, defaults.margin
        source = defaults.describe()
        if args.method == BLIND:
            margin = lift_margin_for_robot(spec, robot_settings(spec.name)["margin"])
            k = defaults.ratios.speed
            low, high = DEFAULT_SPEED_RANGE if k == 1.0 else (v * k for v in DEFAULT_SPEED_RANGE)
            speed_range = f"{low:.6g},{high:.6g}"
    else:  # --method blind refuses --urdf (blind_planner_from_args)
        tread, speed, margin = LiftProblem.tread, LiftProblem.speed, LiftProblem.margin
        source = (
            "LiftProblem's (Tron1's): --urdf gives no robot to scale from; import it with "
            "`ctbc model import` and use --robot FILE.json for its own"
        )
    given = [
        f"--{name}" for name in ("tread", "speed", "margin") if getattr(args, name) is not None
    ]
    args.tread = tread if args.tread is None else args.tread
    args.speed = speed if args.speed is None else args.speed
    args.margin = margin if args.margin is None else args.margin
    used: dict[str, Any] = {"tread_m": args.tread, "margin_m": args.margin}
    if args.method == BLIND:
        if args.speed_range is None:
            args.speed_range = speed_range
        else:
            given.append("--speed-range")
        used["speed_range_m_s"] = args.speed_range
    else:
        used["speed_m_s"] = args.speed
    return {**used, "given": given, "defaults": source}


def problem_from_args(args: argparse.Namespace, step_height: float) -> LiftProblem:
    """The optimizer inputs given on the command line (:func:`settings_from_args` first)."""
    from controllers.lift_optimizer import LiftProblem

    return LiftProblem(
        step_height=step_height,
        tread=args.tread,
        speed=args.speed,
        margin=LiftProblem.margin if args.margin is None else args.margin,
        duration=_duration(args.duration),
        knots=args.knots,
        cost=args.cost,
        acceleration_limit=args.acceleration_limit,
    )


def run_profile(args: argparse.Namespace) -> int:
    """Dispatch to one profile or the table."""
    if args.method == BLIND:
        return run_blind_table(args) if args.mode == "table" else run_blind(args)
    if args.mode == "table":
        return run_table(args)
    if args.step_height is None:
        raise InvalidValueError("--step-height", None, "a riser height [m]", "e.g. 0.15")
    from ctbc_hybrid.lift_methods import make_instruction, summary

    planner = planner_from_args(args)
    outputs = [args.out] + ([args.plot] if args.plot else [])
    check_writable(outputs, args.force)
    settings = settings_from_args(args)
    problem = problem_from_args(args, args.step_height)
    instruction = make_instruction(args.method, planner, problem, args.amplitude)
    instruction.save(args.out)
    result = summary(instruction)
    result["settings"] = settings
    result["out"] = str(args.out)
    if args.plot:
        from ctbc_hybrid.profile_plot import plot_instructions

        shown = [instruction]
        if args.method != "cosine":
            shown.insert(0, make_instruction("cosine", planner, problem, args.amplitude))
        title = f"{planner.robot}: lift instructions"
        plot_instructions(shown, planner.leg, args.plot, title=title)
        result["plot"] = str(args.plot)
    print(json.dumps(result, indent=2))
    return 0


def run_table(args: argparse.Namespace) -> int:
    """Sweep ``--heights`` x ``--wheel-radii`` into ``DIR`` and print the highest feasible steps.

    Writes ``DIR/profile_table.{json,csv,md}`` and ``DIR/feasible_region.png``.
    """
    from ctbc_hybrid.profile_table import TABLE_FILES, highest_feasible, sweep, write_table

    if args.heights is None:
        raise InvalidValueError(
            "--heights",
            None,
            "LO:HI:STEP or comma-separated step heights [m]",
            "e.g. --heights 0.05:0.25:0.025",
        )
    heights = parse_heights("--heights", args.heights)
    planner = planner_from_args(args)
    radii: tuple[float, ...] = (planner.leg.wheel_radius,)
    if args.wheel_radii is not None:
        radii = parse_values(
            "--wheel-radii",
            args.wheel_radii,
            low=0.0,
            high=1.0,
            what="wheel radii",
            unit="m",
            example="0.10:0.127:0.027",
        )
    check_writable([args.out / n for n in TABLE_FILES], args.force)
    settings = settings_from_args(args)
    command = "ctbc " + " ".join(getattr(args, "argv", []))
    table = sweep(
        planner, problem_from_args(args, heights[0]), heights, radii, args.amplitude, command
    )
    paths = write_table(table, args.out)
    best = highest_feasible(table)
    print(paths[2].read_text().split("Highest feasible step")[1].split("\n", 2)[2])
    print(
        json.dumps(
            {
                "highest_feasible_step_m": best,
                "settings": settings,
                "files": [str(p) for p in paths],
                "wall_clock_s": table["wall_clock_s"],
            },
            indent=1,
        )
    )
    return 0


def blind_planner_from_args(args: argparse.Namespace) -> BlindLiftPlanner:
    """The blind planner of ``--robot/--set/--leg`` (a blind profile needs a robot preset)."""
    from controllers.blind_lift import BlindLiftPlanner

    if args.urdf is not None:
        raise InvalidValueError(
            "--urdf", str(args.urdf), "--robot NAME with --method blind", "drop --urdf"
        )
    return BlindLiftPlanner.for_robot(robot_from_args(args), args.leg)


def blind_problem_from_args(
    args: argparse.Namespace, planner: BlindLiftPlanner
) -> BlindLiftProblem:
    """The blind problem given on the command line (the robot's default height range).

    The tread, speed range and margin not given are the robot's (:func:`settings_from_args`,
    called here unless the command did).
    """
    from controllers.blind_lift import (
        ROBOT_FIELDS,
        BlindLiftProblem,
        default_height_range,
        robot_settings,
    )

    if args.tread is None or args.speed_range is None:
        settings_from_args(args)
    if args.height_range is None:
        heights = default_height_range(planner.robot, planner.leg.wheel_radius)
    else:
        lo, hi = parse_values(
            "--height-range", args.height_range, what="heights", unit="m", example="0,0.22",
            count=2,
        )  # fmt: skip
        heights = (lo, hi)
    v_lo, v_hi = parse_values(
        "--speed-range", args.speed_range, what="speeds", unit="m/s", example="0.45,0.55", count=2
    )
    settings: dict[str, Any] = dict(robot_settings(planner.robot))
    for name in ROBOT_FIELDS:
        if getattr(args, name, None) is not None:
            settings[name] = getattr(args, name)
    problem = BlindLiftProblem(
        height_range=heights,
        speed_range=(v_lo, v_hi),
        scenario_speeds=1 if v_lo == v_hi else args.scenario_speeds,
        scenario_heights=args.scenario_heights,
        lift_knots=args.lift_knots,
        tread=args.tread,
        descent_speed_limit=args.descent_speed_limit,
        pre_trigger_time=args.pre_trigger_time,
    )
    return dataclasses.replace(problem, **settings)


def run_blind(args: argparse.Namespace) -> int:
    """Plan one blind profile, check it, write it only if the check passed, print a summary."""
    from controllers.blind_lift import blind_summary, plan_blind_lift, summary_text

    if args.step_height is not None:
        raise InvalidValueError(
            "--step-height", args.step_height, "absent with --method blind", "use --height-range"
        )
    planner = blind_planner_from_args(args)
    settings = settings_from_args(args)
    problem = blind_problem_from_args(args, planner)
    outputs = [args.out] + ([args.plot] if args.plot else [])
    check_writable(outputs, args.force)
    result = plan_blind_lift(planner, problem)  # BlindRangeError names the highest top
    if (
        not result.check.ok
    ):  # plan_blind_lift returns checked plans only; never write one that fails
        raise InvalidValueError("check", sorted(result.check.violations), "a passing check")
    result.instruction.save(args.out)
    print(summary_text(blind_summary(result, planner.leg)))
    print(f"  settings     {_settings_line(settings)}")
    print(f"  wrote        {args.out}")
    if args.plot:
        from ctbc_hybrid.profile_plot import plot_instructions

        lo, hi = problem.height_range
        title = f"{planner.robot}: blind lift, {lo:g}-{hi:g} m"
        plot_instructions([result.instruction], planner.leg, args.plot, title=title)
        print(f"  plot         {args.plot}")
    return 0


#: Files ``ctbc profile table --method blind`` writes into its ``--out`` folder.
BLIND_TABLE_FILES = ("blind_table.json", "blind_table.md")
#: Ceiling of the table's search when no --height-range is given [m].
BLIND_TABLE_CEILING = 0.40


def run_blind_table(args: argparse.Namespace) -> int:
    """Per ``--wheel-radii``: the highest top one blind profile reaches; Markdown and files."""
    from ctbc_hybrid.profile_table import blind_markdown, blind_table

    planner = blind_planner_from_args(args)
    if args.height_range is None:
        args.height_range = f"0,{BLIND_TABLE_CEILING:g}"
    settings = settings_from_args(args)
    problem = blind_problem_from_args(args, planner)
    radii: tuple[float, ...] = (planner.leg.wheel_radius,)
    if args.wheel_radii is not None:
        radii = parse_values(
            "--wheel-radii",
            args.wheel_radii,
            low=0.0,
            high=1.0,
            what="wheel radii",
            unit="m",
            example="0.08,0.10,0.127",
        )
    paths = [args.out / name for name in BLIND_TABLE_FILES]
    check_writable(paths, args.force)
    command = "ctbc " + " ".join(getattr(args, "argv", []))
    table = blind_table(planner, problem, radii, args.tolerance, command)
    text = blind_markdown(table)
    paths[0].write_text(json.dumps(table, indent=1) + "\n")
    paths[1].write_text(text)
    print(text)
    print(f"settings: {_settings_line(settings)}")
    print(f"wrote {paths[0]} and {paths[1]} ({table['wall_clock_s']} s)")
    return 0


def _settings_line(settings: dict[str, Any]) -> str:
    """:func:`settings_from_args`'s result as one line of text."""
    speed = settings.get("speed_range_m_s", settings.get("speed_m_s"))
    given = f"; given: {', '.join(settings['given'])}" if settings["given"] else ""
    return (
        f"tread {settings['tread_m']:.4g} m, speed {speed} m/s, margin "
        f"{settings['margin_m']:.4g} m{given}; defaults: {settings['defaults']}"
    )
