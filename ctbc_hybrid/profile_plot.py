"""Pictures of lift instructions: the leg over the step at several instants, and joint curves.

Each instruction gets a column: on top the sagittal view (world frame, base pitch zero) with the
step boxes, the planned wheel-centre path and the leg (hip-knee-wheel) with its wheel circle at a
few instants; below the hip and knee offsets [rad] and speeds [rad/s] against time, with the
speed limits dashed. Draws on its own Agg canvas (no pyplot state).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from controllers.instruction import Instruction
from models.leg import Leg

SNAPSHOTS = 6


def _step_patches(ax, instruction: Instruction, x_max: float) -> None:
    step = instruction.step
    tread = step.tread if math.isfinite(step.tread) else x_max - step.edge_x
    ax.add_patch(Rectangle((step.edge_x, -0.05), tread, step.height + 0.05, color="0.75"))
    if math.isfinite(step.tread):
        start = step.edge_x + step.tread
        ax.add_patch(
            Rectangle(
                (start, -0.05), max(x_max - start, 0.05), 2 * step.height + 0.05, color="0.75"
            )
        )
    ax.axhline(0.0, color="0.4", lw=0.8)


def _draw_leg(ax, leg: Leg, instruction: Instruction, index: int, colour) -> None:
    poses = leg.placements(float(instruction.q_hip[index]), float(instruction.q_knee[index]))
    base = np.array([instruction.base_x[index], instruction.base_z[index]])
    points = [
        base + poses[name].translation[[0, 2]]
        for name in (leg.hip_joint, leg.knee_joint, leg.wheel_joint)
    ]
    xs, zs = zip(*points, strict=True)
    ax.plot(xs, zs, "-o", color=colour, lw=1.5, ms=3)
    ax.add_patch(Circle(points[-1], instruction.wheel_radius, fill=False, color=colour, lw=1.2))


def plot_instructions(
    instructions: Sequence[Instruction], leg: Leg, path: str | Path, title: str = ""
) -> Path:
    """Write a PNG comparing instructions side by side (e.g. cosine beside optimized).

    Args:
        instructions: One or more instructions for the same leg.
        leg: The leg they were made for (draws thigh and shank).
        path: Output file; parent folders are created.
        title: Figure title.

    Returns:
        The path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = len(instructions)
    fig = Figure(figsize=(5.0 * cols, 8.0), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, cols, squeeze=False, gridspec_kw={"height_ratios": [2.2, 1, 1]})
    for col, ins in enumerate(instructions):
        ax = axes[0, col]
        x_max = float(max(ins.wheel_x.max(), ins.base_x.max()) + 0.3)
        x_min = float(min(ins.wheel_x.min(), ins.base_x.min()) - 0.3)
        _step_patches(ax, ins, x_max)
        ax.plot(ins.wheel_x, ins.wheel_z, color="tab:blue", lw=1, label="wheel centre")
        ax.plot(ins.base_x, ins.base_z, color="0.3", lw=1, ls="--", label="base")
        colours = [
            (0.1 + 0.8 * i / (SNAPSHOTS - 1), 0.2, 0.9 - 0.8 * i / (SNAPSHOTS - 1))
            for i in range(SNAPSHOTS)
        ]
        for colour, index in zip(
            colours, np.linspace(0, len(ins.t) - 1, SNAPSHOTS).astype(int), strict=True
        ):
            _draw_leg(ax, leg, ins, int(index), colour)
        ax.set_xlim(x_min, x_max)
        ax.set_ylim(-0.05, float(ins.base_z.max()) + 0.1)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
        ax.set_title(
            f"{ins.method}: h = {100 * ins.step.height:.1f} cm, v = {ins.speed} m/s\n"
            f"min clearance {100 * ins.min_clearance:.1f} cm, {ins.solver.name} "
            f"{1000 * ins.solver.solve_time_s:.1f} ms",
            fontsize=9,
        )
        ax.legend(fontsize=7, loc="upper left")
        axes[1, col].plot(ins.t, ins.hip, label="hip offset")
        axes[1, col].plot(ins.t, ins.knee, label="knee offset")
        axes[1, col].set_ylabel("offset [rad]")
        axes[1, col].legend(fontsize=7)
        for name, line_colour in (("hip", "tab:blue"), ("knee", "tab:orange")):
            speed = np.gradient(getattr(ins, name), ins.t)
            axes[2, col].plot(ins.t, speed, color=line_colour, label=f"{name} speed")
            limit = float(ins.limits[name]["velocity"])
            if limit < 20:
                for sign in (1, -1):
                    axes[2, col].axhline(sign * limit, color=line_colour, ls="--", lw=0.8)
        axes[2, col].set_xlabel("time since trigger [s]")
        axes[2, col].set_ylabel("speed [rad/s]")
        axes[2, col].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
    return path
