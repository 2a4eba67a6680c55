"""PNG plots of terrains and of the curriculum grid (matplotlib's Agg canvas, headless).

Figures are drawn on their own Agg canvas, not through pyplot, so importing this module leaves the
caller's matplotlib backend alone.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from models.terrain import Terrain
from models.terrain_grid import CurriculumGrid


def _save(fig: Figure, path: str | Path, dpi: int) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(out, dpi=dpi, format="png")
    return out


def _axis(lo: float, hi: float, step: float, max_points: int) -> np.ndarray:
    count = int(min(max_points, max(2, round((hi - lo) / step) + 1)))
    return np.linspace(lo, hi, count)


def plot_terrain(
    terrain: Terrain,
    path: str | Path,
    resolution: float = 0.01,
    bounds: tuple[float, float, float, float] | None = None,
) -> Path:
    """Plot a terrain: a top-down height map and a side profile along y = 0.

    Args:
        terrain: Any terrain description.
        path: Output PNG file; parent folders are created.
        resolution: Grid spacing of the height map [m] (at most 1000 samples per axis).
        bounds: Plotted region ``(x_min, x_max, y_min, y_max)`` [m]; the terrain's own by default.

    Returns:
        The path written.
    """
    x0, x1, y0, y1 = terrain.bounds if bounds is None else bounds
    xs, ys = _axis(x0, x1, resolution, 1000), _axis(y0, y1, resolution, 1000)
    z = terrain.height(xs[None, :], ys[:, None])
    fig = Figure(figsize=(8.0, 7.0), layout="constrained")
    top, side = fig.subplots(2, 1, gridspec_kw={"height_ratios": [2.0, 1.0]})
    image = top.imshow(z, origin="lower", extent=(x0, x1, y0, y1), cmap="terrain", aspect="equal")
    fig.colorbar(image, ax=top, label="height [m]")
    top.set(xlabel="x [m]", ylabel="y [m]", title=f"{terrain.kind}: height map")
    profile_x = np.linspace(x0, x1, 8001)
    side.plot(profile_x, terrain.height(profile_x, 0.0), color="k", linewidth=1.0)
    side.set(xlabel="x [m]", ylabel="z [m]", title="profile along y = 0")
    side.grid(True, alpha=0.3)
    return _save(fig, path, 110)


def _kind_range(kind: str) -> str:
    """What a grid column's difficulty changes, from d = 0 to d = 1, in cm or degrees."""
    from models.terrain_grid import obstacle_heights_at, rough_noise_at, slope_angle_at, stairs_at

    if kind == "stairs":
        (h0, t0), (h1, t1) = stairs_at(0.0), stairs_at(1.0)
        return f"riser {100 * h0:.0f}-{100 * h1:.0f} cm, tread {100 * t0:.0f}-{100 * t1:.0f} cm"
    if kind in ("slope", "rough-slope"):
        text = f"{math.degrees(slope_angle_at(0.0)):.0f}-{math.degrees(slope_angle_at(1.0)):.0f}°"
        if kind == "rough-slope":
            text += f", bumps {100 * rough_noise_at(0.0):.0f}-{100 * rough_noise_at(1.0):.0f} cm"
        return text
    if kind == "discrete":
        low, high = obstacle_heights_at(0.0)[1], obstacle_heights_at(1.0)[1]
        return f"boxes up to {100 * low:.0f}-{100 * high:.0f} cm high"
    return kind


def plot_grid(grid: CurriculumGrid, path: str | Path, resolution: float = 0.05) -> Path:
    """Plot the height map of the whole curriculum grid, world x to the right as in every plot.

    Difficulty levels run along world x (the robots drive +x, from the easy to the hard end of
    a level), terrain kinds along world y. The grid's own names follow legged_gym, where a
    "row" is a difficulty level and a "column" a terrain kind: in this picture a grid row is a
    vertical band and a grid column a horizontal one, and the axes are labelled by what they
    show (level, kind), the grid's names in brackets. Each level's tick gives its difficulty d
    and the stairs' riser height at d in cm; the caption says what d changes on each kind.

    Args:
        grid: The curriculum grid.
        path: Output PNG file; parent folders are created.
        resolution: Grid spacing of the height map [m] (at most 2000 samples per axis).

    Returns:
        The path written.
    """
    from models.terrain_grid import stairs_at

    x0, x1, y0, y1 = grid.bounds
    xs, ys = _axis(x0, x1, resolution, 2000), _axis(y0, y1, resolution, 2000)
    z = grid.height(xs[None, :], ys[:, None])
    fig = Figure(figsize=(10.0, 9.0), layout="constrained")
    ax = fig.subplots()
    image = ax.imshow(z, origin="lower", extent=(x0, x1, y0, y1), cmap="terrain", aspect="equal")
    fig.colorbar(image, ax=ax, label="height [m]", shrink=0.8)
    s = grid.tile_size
    ax.set_yticks(
        [(c + 0.5) * s for c in range(grid.num_cols)],
        [f"{c}: {k}" for c, k in enumerate(grid.columns)],
    )
    levels = range(grid.num_rows)
    ax.set_xticks(
        [(r + 0.5) * s for r in levels],
        [
            f"{r}\nd={grid.difficulty(r):.2f}\n{100 * stairs_at(grid.difficulty(r))[0]:.1f} cm"
            for r in levels
        ],
        fontsize=9,
    )
    for edge in np.arange(1, grid.num_rows) * s:
        ax.axvline(edge, color="w", linewidth=0.5)
    for edge in np.arange(1, grid.num_cols) * s:
        ax.axhline(edge, color="w", linewidth=0.5)
    ax.set(
        xlabel=f"difficulty level (the grid's rows), world x, {s:g} m each, robots drive +x:\n"
        "level, its difficulty d in [0, 1], the stairs' riser height at d",
        ylabel=f"terrain kind (the grid's columns), world y, {s:g} m each",
    )
    ax.set_title(
        f"curriculum grid: {grid.num_rows} x {grid.num_cols} tiles of {s:g} m "
        f"({grid.num_rows} difficulty levels x {grid.num_cols} terrain columns)"
    )
    kinds = "; ".join(f"{k} {_kind_range(k)}" for k in dict.fromkeys(grid.columns))
    fig.text(
        0.5, 0.005, f"from level 0 to {grid.num_rows - 1}: {kinds}", ha="center", va="bottom",
        fontsize=8,
    )  # fmt: skip
    return _save(fig, path, 100)
