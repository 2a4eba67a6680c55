"""Pictures of lift instructions: the leg over the step at several instants, and joint curves.

Each instruction gets a column: on top the sagittal view (world frame, base pitch zero) with the
step boxes, the planned wheel-centre and base-frame paths and the leg (hip-knee-wheel) with its
wheel circle at a few instants, coloured by time since the trigger (the colour bar); below the
hip and knee offsets from the default pose [rad] (what the instruction adds to the joint
targets) and their speeds [rad/s] against time, with the joint speed limits dashed. Draws on its
own Agg canvas (no pyplot state).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LinearSegmentedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from controllers.instruction import Instruction
from models.leg import Leg

SNAPSHOTS = 6
#: Colours of the leg snapshots, from the trigger (blue) to the end of the lift (red).
TIME_COLOURS = LinearSegmentedColormap.from_list("time", [(0.1, 0.2, 0.9), (0.9, 0.2, 0.1)])


def wheel_rise(instruction: Instruction) -> float:
    """How far the planned wheel centre rises above where it starts [m].

    A cosine is not planned for a step: its rise is set by its amplitude whatever step it is
    drawn on; an optimized lift's rise follows its step.
    """
    return float(instruction.wheel_z.max() - instruction.wheel_z[0])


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
    # The base frame origin to the hip (the abad link and offsets, thin), then thigh and shank.
    ax.plot([base[0], xs[0]], [base[1], zs[0]], "-", color=colour, lw=0.6, alpha=0.6)
    ax.plot(xs, zs, "-o", color=colour, lw=1.5, ms=3)
    ax.add_patch(Circle(points[-1], instruction.wheel_radius, fill=False, color=colour, lw=1.2))


def draw_sagittal(ax, instruction: Instruction, leg: Leg) -> None:
    """The sagittal view of one instruction on ``ax``, with its time colour bar.

    The step boxes, the planned wheel-centre path, the base frame origin's path (dashed) and
    the leg at :data:`SNAPSHOTS` instants (a thin line from the base frame origin to the hip,
    then thigh and shank), coloured by time since the trigger. The legend sits below the axes,
    where it hides no path.
    """
    ins = instruction
    x_max = float(max(ins.wheel_x.max(), ins.base_x.max()) + 0.3)
    x_min = float(min(ins.wheel_x.min(), ins.base_x.min()) - 0.3)
    _step_patches(ax, ins, x_max)
    ax.plot(ins.wheel_x, ins.wheel_z, color="tab:blue", lw=1, label="wheel centre (planned)")
    ax.plot(ins.base_x, ins.base_z, color="0.3", lw=1, ls="--", label="base frame origin")
    indices = np.linspace(0, len(ins.t) - 1, SNAPSHOTS).astype(int)
    norm = Normalize(float(ins.t[0]), float(ins.t[-1]))
    for index in indices:
        _draw_leg(ax, leg, ins, int(index), TIME_COLOURS(norm(float(ins.t[index]))))
    ax.set_xlim(x_min, x_max)
    ax.set_ylim(-0.05, float(ins.base_z.max()) + 0.1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncols=2)
    bar = ax.figure.colorbar(
        ScalarMappable(norm=norm, cmap=TIME_COLOURS), ax=ax, shrink=0.7, pad=0.02
    )
    bar.set_ticks([float(ins.t[i]) for i in indices])
    bar.ax.tick_params(labelsize=7)
    bar.set_label("leg drawn at time since trigger [s]", fontsize=8)


def _draw_speeds(ax, instruction: Instruction) -> None:
    """Hip and knee speeds against time, with their speed limits dashed (one pair when equal)."""
    ins = instruction
    colours = {"hip": "tab:blue", "knee": "tab:orange"}
    for name, colour in colours.items():
        ax.plot(ins.t, np.gradient(getattr(ins, name), ins.t), color=colour, label=f"{name} speed")
    limits = {name: float(ins.limits[name]["velocity"]) for name in colours}
    if limits["hip"] == limits["knee"]:
        shown = {"hip and knee": (limits["hip"], "0.4")}
    else:
        shown = {name: (limit, colours[name]) for name, limit in limits.items()}
    for name, (limit, colour) in shown.items():
        if limit < 20:  # a faster limit would squash the curves; it is not drawn
            ax.axhline(limit, color=colour, ls="--", lw=0.8, label=f"{name} limit ±{limit:g} rad/s")
            ax.axhline(-limit, color=colour, ls="--", lw=0.8)
    ax.set_xlabel("time since trigger [s]")
    ax.set_ylabel("speed [rad/s]")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, 0.93), ncols=3)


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
    fig = Figure(figsize=(5.4 * cols, 8.6), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, cols, squeeze=False, gridspec_kw={"height_ratios": [2.2, 1, 1]})
    for col, ins in enumerate(instructions):
        ax = axes[0, col]
        draw_sagittal(ax, ins, leg)
        ax.set_title(
            f"{ins.method}: step h = {100 * ins.step.height:.1f} cm, v = {ins.speed:g} m/s, "
            f"wheel rises {100 * wheel_rise(ins):.1f} cm\n"
            f"min clearance {100 * ins.min_clearance:.1f} cm, {ins.solver.name} "
            f"{1000 * ins.solver.solve_time_s:.1f} ms",
            fontsize=9,
        )
        axes[1, col].plot(ins.t, ins.hip, label="hip offset")
        axes[1, col].plot(ins.t, ins.knee, label="knee offset")
        axes[1, col].set_ylabel("offset from default pose [rad]", fontsize=8)
        axes[1, col].legend(fontsize=7)
        _draw_speeds(axes[2, col], ins)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
    return path
