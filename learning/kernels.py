"""Compiled (numba) loops for the env's per-step hot spots, each checked against its numpy twin.

The env's Python work is a few thousand small numpy calls per policy step; at 256 envs their
call overhead, not their arithmetic, is what sits beside the physics (docs/EXPERIMENTS.md,
``ctbc bench env``). These kernels do the same arithmetic in one call per step. Each computes
exactly what its reference does, operation for operation and without fast-math, so results are
bitwise equal (tests/learning/test_kernels.py); the numpy versions stay as the readable
definition and the reference.

- :func:`terrain_heights`: :meth:`learning.terrain_batch.BatchTerrain.height_at` for the
  base, both wheels and the 77 height-scan points of :func:`learning.observations.scan_points`.

Compiled on first use and cached on disk next to this file (``cache=True``), so a process pays
the compile (a few seconds) once per installation.
"""

from __future__ import annotations

import numba
import numpy as np

# The kind codes of learning.terrain_batch (ALL_KINDS order), repeated here so this module
# imports nothing of the env; test_kernels checks they agree.
STAIRS, SLOPE, DISCRETE, FLAT, OPEN_STAIRS, HOLE = range(6)


@numba.njit(cache=True, nogil=True)
def _clip(v: float, lo: float, hi: float) -> float:
    # np.clip's order: max with lo, then min with hi.
    return min(max(v, lo), hi)


@numba.njit(cache=True, nogil=True)
def _height(
    code: int,
    x: float,
    y: float,
    start: float,
    h: float,
    w: float,
    gap: float,
    grade: float,
    boxes: np.ndarray,
    step_count: int,
    platform_length: float,
    half_width: float,
    ramp_length: float,
) -> float:
    """One point's height, as BatchTerrain's ``_stairs_z`` / ``_slope_z`` / ... compute it."""
    if code == STAIRS:
        end = start + (step_count - 1) * w + platform_length
        level = _clip(np.floor((x - start) / w) + 1.0, 0.0, step_count)
        if x >= start and x <= end and abs(y) <= half_width:
            return level * h
        return 0.0
    if code == OPEN_STAIRS:
        last = step_count - 1
        k = np.floor((x - start) / w)
        kc = _clip(k, 0.0, last)
        back = start + kc * w + (platform_length if kc == last else w - gap)
        if k >= 0 and x <= back and abs(y) <= half_width:
            return (kc + 1.0) * h
        return 0.0
    if code == SLOPE:
        top = ramp_length * grade
        ramp = _clip((x - start) / ramp_length, 0.0, 1.0) * top
        end = start + ramp_length + platform_length
        if x >= start and x <= end and abs(y) <= half_width:
            return ramp
        return 0.0
    if code == DISCRETE or code == HOLE:
        best = -np.inf
        for j in range(boxes.shape[0]):
            hit = x >= boxes[j, 0] and x <= boxes[j, 1] and y >= boxes[j, 2] and y <= boxes[j, 3]
            value = boxes[j, 4] if hit else 0.0
            if value > best:
                best = value
        return best
    return 0.0


@numba.njit(cache=True, nogil=True)
def terrain_heights(
    rows: np.ndarray,
    kind: np.ndarray,
    start: np.ndarray,
    height: np.ndarray,
    tread: np.ndarray,
    gap: np.ndarray,
    grade: np.ndarray,
    boxes: np.ndarray,
    base_xy: np.ndarray,
    wheel_xy: np.ndarray,
    cos_yaw: np.ndarray,
    sin_yaw: np.ndarray,
    grid_x: np.ndarray,
    grid_y: np.ndarray,
    step_count: int,
    platform_length: float,
    width: float,
    ramp_length: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Terrain heights under the base, the wheels and the scan points of envs ``rows``.

    Args:
        rows: (k,) env indices into the per-env terrain arrays.
        kind: (N,) kind codes (``ALL_KINDS`` order).
        start: (N,) first riser / ramp / slab x [m].
        height: (N,) riser or slab rise [m].
        tread: (N,) riser to riser [m].
        gap: (N,) open stairs' gaps [m].
        grade: (N,) ramp grades.
        boxes: (N, B, 5) obstacle boxes as x0, x1, y0, y1, top [m].
        base_xy: (k, 2) base x, y [m].
        wheel_xy: (k, 2, 2) wheel centres' x, y [m].
        cos_yaw: (k,) cosine of the base yaw (the scan grid turns with it).
        sin_yaw: (k,) its sine.
        grid_x: (P,) scan grid x in the yaw frame [m] (``observations.GRID_X``).
        grid_y: (P,) scan grid y [m].
        step_count: Risers per staircase (``TerrainConfig``).
        platform_length: Top platform length [m].
        width: Staircase and ramp width [m].
        ramp_length: Horizontal ramp length [m].

    Returns:
        base (k,), wheels (k, 2), scan (k, P) [m]; the scan points are at
        ``base + R(yaw) (grid_x, grid_y)`` as :func:`learning.observations.scan_points`.
    """
    k, p = rows.shape[0], grid_x.shape[0]
    base = np.empty(k)
    wheels = np.empty((k, 2))
    scan = np.empty((k, p))
    half = width / 2
    for i in range(k):
        e = rows[i]
        code, s0, h, w, g, gr = kind[e], start[e], height[e], tread[e], gap[e], grade[e]
        if code == FLAT:
            base[i] = 0.0
            wheels[i, 0] = 0.0
            wheels[i, 1] = 0.0
            scan[i, :] = 0.0
            continue
        b = boxes[e]
        bx, by = base_xy[i, 0], base_xy[i, 1]
        base[i] = _height(
            code, bx, by, s0, h, w, g, gr, b, step_count, platform_length, half, ramp_length
        )
        for side in range(2):
            wheels[i, side] = _height(
                code,
                wheel_xy[i, side, 0],
                wheel_xy[i, side, 1],
                s0,
                h,
                w,
                g,
                gr,
                b,
                step_count,
                platform_length,
                half,
                ramp_length,
            )
        c, s = cos_yaw[i], sin_yaw[i]
        for j in range(p):
            px = bx + c * grid_x[j] - s * grid_y[j]
            py = by + s * grid_x[j] + c * grid_y[j]
            scan[i, j] = _height(
                code, px, py, s0, h, w, g, gr, b, step_count, platform_length, half, ramp_length
            )
    return base, wheels, scan
