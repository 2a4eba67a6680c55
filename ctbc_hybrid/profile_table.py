"""The profile table: which steps each method can lift a wheel onto, per wheel radius.

For every wheel radius and step height the three methods are scored in the planning model:
``optimized`` is feasible when IPOPT's solution passes the independent check; ``cosine`` and
``projected-cosine`` when their wheel path gets onto the tread without penetrating the step
(:func:`controllers.clearance.reaches_tread`) and, for the cosine, within the joint speed limits.
Optimized solves are warm-started along the sweep (heights ascending, radius by radius).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import platform
import time
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from controllers.blind_lift import (
    SOLVED,
    BlindLiftPlanner,
    BlindLiftProblem,
    BlindLiftResult,
    blind_summary,
    highest_reachable_top,
)
from controllers.clearance import reaches_tread
from controllers.lift_optimizer import LiftPlanner, LiftProblem
from ctbc_hybrid.lift_methods import METHODS, make_instruction
from models.errors import InvalidValueError

#: The files :func:`write_table` writes into its folder, in this order.
TABLE_FILES = ("profile_table.json", "profile_table.csv", "profile_table.md", "feasible_region.png")


def sweep(
    planner: LiftPlanner,
    problem: LiftProblem,
    heights: Sequence[float],
    radii: Sequence[float],
    amplitude: float | None = None,
    command: str = "",
) -> dict[str, Any]:
    """Score every method at every (wheel radius, step height); returns rows and metadata.

    Args:
        planner: The leg that lifts (its optimized solves are warm-started along the sweep).
        problem: The step and optimizer settings; its ``step_height`` is replaced by each of
            ``heights``.
        heights: Step heights [m], > 0, swept in this order for each radius.
        radii: Wheel radii [m], > 0.
        amplitude: Cosine hip amplitude A [rad]; ``None``: 10 cm of lift.
        command: The command line, recorded in the table.

    Raises:
        InvalidValueError: A height or radius <= 0.
    """
    leg, robot = planner.leg, planner.robot
    for name, values in (("heights", heights), ("wheel_radii", radii)):
        if not values or min(values) <= 0:
            raise InvalidValueError(name, min(values, default=None), "> 0 m")
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()
    for radius in radii:
        for height in heights:
            at_height = dataclasses.replace(problem, step_height=height)
            rows += [_score(m, planner, at_height, radius, amplitude) for m in METHODS]
    return {
        "robot": robot,
        "leg": planner.side,
        "speed_m_s": problem.speed,
        "tread_m": problem.tread,
        "margin_m": problem.margin,
        "duration": "free" if problem.duration is None else problem.duration,
        "knee_velocity_limit_rad_s": leg.knee_velocity_limit,
        "heights_m": list(heights),
        "wheel_radii_m": list(radii),
        "rows": rows,
        "wall_clock_s": round(time.perf_counter() - start, 2),
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": command,
    }


def _score(
    method: str,
    planner: LiftPlanner,
    problem: LiftProblem,
    radius: float,
    amplitude: float | None,
) -> dict[str, Any]:
    """One row of the table: is ``method``'s lift onto ``problem``'s step feasible at ``radius``."""
    leg = planner.leg
    row: dict[str, Any] = {
        "wheel_radius_m": radius,
        "step_height_m": problem.step_height,
        "method": method,
    }
    try:
        if method == "optimized":
            result = planner.solve(problem, radius)  # retries a failure cold itself
            ins = result.instruction
            feasible = result.success
            row["warm_started"] = result.warm_started
        else:
            ins = make_instruction(method, planner, problem, amplitude, wheel_radius=radius)
            step = ins.step
            feasible = reaches_tread(
                ins.wheel_x, ins.wheel_z, radius, step.height, step.edge_x, step.tread
            )
            peaks = ins.peak_velocity()
            within = (
                peaks["hip"] <= leg.hip_velocity_limit + 1e-6
                and peaks["knee"] <= leg.knee_velocity_limit + 1e-6
            )
            row["within_speed_limits"] = within
            feasible = feasible and within
    except InvalidValueError as exc:  # e.g. projection infeasible
        row.update(feasible=False, error=str(exc))
        return row
    peaks = ins.peak_velocity()
    row.update(
        feasible=bool(feasible),
        min_clearance_m=round(ins.min_clearance, 5),
        peak_hip_speed_rad_s=round(peaks["hip"], 3),
        peak_knee_speed_rad_s=round(peaks["knee"], 3),
        solve_time_ms=round(1000 * ins.solver.solve_time_s, 2),
        iterations=ins.solver.iterations,
    )
    return row


def highest_feasible(table: dict[str, Any]) -> dict[str, dict[str, float | None]]:
    """Method -> wheel radius -> highest feasible step height [m] (None if none)."""
    best: dict[str, dict[str, float | None]] = {m: {} for m in METHODS}
    for radius in table["wheel_radii_m"]:
        for method in METHODS:
            ok = [
                r["step_height_m"]
                for r in table["rows"]
                if r["method"] == method and r["wheel_radius_m"] == radius and r["feasible"]
            ]
            best[method][f"{radius:g}"] = max(ok) if ok else None
    return best


def markdown(table: dict[str, Any]) -> str:
    """A Markdown table of the sweep plus the highest feasible step per method and radius."""
    lines = [
        f"Lift instructions for `{table['robot']}` (leg {table['leg']}), speed "
        f"{table['speed_m_s']:g} m/s, tread {table['tread_m']:g} m, margin "
        f"{table['margin_m']:g} m; "
        f"{table['date']} on {table['machine']}, {table['wall_clock_s']} s.",
        "",
        "| r [m] | h [m] | method | feasible | min clearance [m] | peak hip [rad/s] "
        "| peak knee [rad/s] | solve [ms] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in table["rows"]:
        lines.append(
            f"| {r['wheel_radius_m']:g} | {r['step_height_m']:g} | {r['method']} | "
            f"{'yes' if r['feasible'] else 'no'} | {r.get('min_clearance_m', '')} | "
            f"{r.get('peak_hip_speed_rad_s', '')} | {r.get('peak_knee_speed_rad_s', '')} | "
            f"{r.get('solve_time_ms', '')} |"
        )
    lines += ["", "Highest feasible step [m] per wheel radius:", ""]
    best = highest_feasible(table)
    radii = [f"{r:g}" for r in table["wheel_radii_m"]]
    lines.append("| method | " + " | ".join(f"r = {r}" for r in radii) + " |")
    lines.append("|---" * (len(radii) + 1) + "|")
    for method in METHODS:
        cells = ["-" if best[method][r] is None else f"{best[method][r]:g}" for r in radii]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_region(table: dict[str, Any], path: Path) -> None:
    """Feasible (wheel radius, step height) cells per method."""
    heights, radii = table["heights_m"], table["wheel_radii_m"]
    fig = Figure(figsize=(4.0 * len(METHODS), 3.6), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(METHODS), squeeze=False)[0]
    for ax, method in zip(axes, METHODS, strict=True):
        grid = np.zeros((len(heights), len(radii)))
        for r in table["rows"]:
            if r["method"] == method and r["feasible"]:
                grid[heights.index(r["step_height_m"]), radii.index(r["wheel_radius_m"])] = 1
        dr = (radii[1] - radii[0]) / 2 if len(radii) > 1 else 0.005
        dh = (heights[1] - heights[0]) / 2 if len(heights) > 1 else 0.005
        ax.imshow(
            grid,
            origin="lower",
            aspect="auto",
            cmap="Greens",
            vmin=0,
            vmax=1.3,
            extent=(radii[0] - dr, radii[-1] + dr, heights[0] - dh, heights[-1] + dh),
        )
        ax.plot(radii, radii, "k--", lw=0.8, label="h = r")
        ax.set_title(method)
        ax.set_xlabel("wheel radius [m]")
        ax.set_ylabel("step height [m]")
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{table['robot']}: feasible steps at {table['speed_m_s']:g} m/s (green)")
    fig.savefig(path, dpi=110)


def write_table(table: dict[str, Any], out: Path) -> list[Path]:
    """Write ``out/`` :data:`TABLE_FILES` (JSON, CSV, Markdown, the region figure); their paths."""
    paths = [Path(out) / n for n in TABLE_FILES]
    paths[0].write_text(json.dumps(table, indent=1) + "\n")
    keys = sorted({k for r in table["rows"] for k in r})
    with paths[1].open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=keys)
        writer.writeheader()
        writer.writerows(table["rows"])
    paths[2].write_text(markdown(table))
    plot_region(table, paths[3])
    return paths


def blind_table(
    planner: BlindLiftPlanner,
    problem: BlindLiftProblem,
    radii: Sequence[float],
    tolerance: float = 0.01,
    command: str = "",
) -> dict[str, Any]:
    """Per wheel radius, the highest top of the height range one blind profile covers.

    For each radius (in the given order) :func:`controllers.blind_lift.highest_reachable_top`
    bisects the top of ``problem.height_range`` (the bottom and every other setting stay)
    down to ``tolerance``, its first try at the previous radius's answer; each try is a
    full plan and independent check, warm-started from the last success of the layout.

    Args:
        planner: The leg that lifts (its wheel radius is replaced by each of ``radii``).
        problem: The blind problem; the top of its height range is the search's ceiling.
        radii: Wheel radii [m], > 0.
        tolerance: Bracket width at which the bisection stops [m].
        command: The command line, recorded in the table.

    Returns:
        JSON-ready ``{"rows": [per radius: highest top, its profile's duration, peak joint
        speeds, touchdown speed, support moment change, the tries, wall time], ...}``.

    Raises:
        InvalidValueError: No radius, a radius <= 0, or a tolerance outside (0, 0.1] m.
    """
    if not radii or min(radii) <= 0:
        raise InvalidValueError("wheel_radii", min(radii, default=None), "> 0 m")
    if not 0 < tolerance <= 0.1:
        raise InvalidValueError("tolerance", tolerance, "in (0, 0.1] m")
    start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    previous: float | None = None
    for radius in radii:
        began = time.perf_counter()
        tries: list[dict[str, Any]] = []
        top, result = highest_reachable_top(
            planner, problem, radius, tolerance, first=previous, tries=tries
        )
        row = _blind_row(planner, radius, top, result, tries)
        row["wall_s"] = round(time.perf_counter() - began, 1)
        rows.append(row)
        previous = top if top is not None else previous
    return {
        "robot": planner.robot,
        "leg": planner.side,
        "method": "blind",
        "height_range_m": list(problem.height_range),
        "speed_range_m_s": list(problem.speed_range),
        "tread_m": problem.tread,
        "tolerance_m": tolerance,
        "knee_velocity_limit_rad_s": planner.leg.knee_velocity_limit,
        "problem": {k: v for k, v in dataclasses.asdict(problem).items()},
        "rows": rows,
        "wall_clock_s": round(time.perf_counter() - start, 1),
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": command,
    }


def _blind_row(
    planner: BlindLiftPlanner,
    radius: float,
    top: float | None,
    result: BlindLiftResult | None,
    tries: list[dict[str, Any]],
) -> dict[str, Any]:
    """One wheel radius's row of :func:`blind_table` (its wall time added by the caller).

    The highest top and, where a profile reached it, that profile's duration, peak joint speeds,
    touchdown speed and support moment change; what stopped the search (the lowest failed top's
    failed checks, its IPOPT status when the solve did not converge, or the ceiling); the tries.
    """
    row: dict[str, Any] = {"wheel_radius_m": radius, "highest_top_m": top}
    if result is not None:
        s = blind_summary(result, planner.leg)
        row.update(
            duration_s=s["motion_end_s"],
            peak_hip_speed_rad_s=s["peak_speed_rad_s"]["hip"],
            peak_knee_speed_rad_s=s["peak_speed_rad_s"]["knee"],
            touchdown_speed_max_m_s=s["touchdown_speed_max_m_s"],
            support_moment_change_max_nm=s["support_moment_change_max_nm"],
        )
    failed = [t for t in tries if not t["passed"]]
    above = min(failed, key=lambda t: t["top"]) if failed else None
    # A solve that did not converge has no check worth naming: its IPOPT status instead.
    row["limited_by"] = (
        "the ceiling"
        if above is None
        else above["status"]
        if above["status"] not in SOLVED
        else ", ".join(above["failed"]) or above["status"]
    )
    row["tries"] = [
        {"top": round(t["top"], 4), "passed": t["passed"], "failed": t["failed"]} for t in tries
    ]
    return row


def blind_markdown(table: dict[str, Any]) -> str:
    """The blind table as Markdown: one row per wheel radius."""
    (h_lo, h_hi), (v_lo, v_hi) = table["height_range_m"], table["speed_range_m_s"]
    lines = [
        f"Blind lift for `{table['robot']}` (leg {table['leg']}): the highest top of a "
        f"{h_lo:g}-HI m range one profile clears at {v_lo:g}-{v_hi:g} m/s (searched up to "
        f"{h_hi:g} m, to {table['tolerance_m']:g} m), tread {table['tread_m']:g} m, knee "
        f"limit {table['knee_velocity_limit_rad_s']:g} rad/s; {table['date']} on "
        f"{table['machine']}, {table['wall_clock_s']} s.",
        "",
        "| r [m] | heights cleared [m] | duration [s] | peak hip / knee [rad/s] "
        "| touchdown <= [m/s] | support moment change <= [N m] | next try failed on "
        "| tries | wall [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table["rows"]:
        top = r["highest_top_m"]
        cleared = "none" if top is None else f"{h_lo:g}-{top:.3f}"
        speeds = (
            "-"
            if top is None
            else f"{r['peak_hip_speed_rad_s']:.2f} / {r['peak_knee_speed_rad_s']:.2f}"
        )
        lines.append(
            f"| {r['wheel_radius_m']:g} | {cleared} | {r.get('duration_s', '-')} | {speeds} | "
            f"{r.get('touchdown_speed_max_m_s', '-')} | "
            f"{r.get('support_moment_change_max_nm', '-')} | {r['limited_by']} | "
            f"{len(r['tries'])} | {r['wall_s']} |"
        )
    return "\n".join(lines) + "\n"
