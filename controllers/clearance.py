"""Distance between a wheel circle and a staircase in the sagittal (x-z) plane.

The obstacle of one lift is the step the wheel touched and the next one: box 1 is
``[edge_x, edge_x + tread] x (-inf, height]``, box 2 is
``[edge_x + tread, inf) x (-inf, 2 height]``, and the floor before the step is the half-plane
``z <= 0``. Pure numpy, vectorised.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

#: How far past the last tread edge a box extends when the tread is endless [m].
FAR = 10.0


def _box_distance(x: np.ndarray, z: np.ndarray, x0: float, x1: float, top: float) -> np.ndarray:
    """Euclidean distance from points to the box ``[x0, x1] x (-inf, top]`` (0 inside)."""
    dx = np.maximum(np.maximum(x0 - x, 0.0), x - x1)
    dz = np.maximum(z - top, 0.0)
    return np.hypot(dx, dz)


def _box_depth(x: np.ndarray, z: np.ndarray, x0: float, x1: float, top: float) -> np.ndarray:
    """Penetration depth (>= 0) of points inside the box, 0 outside."""
    inside = (x >= x0) & (x <= x1) & (z <= top)
    depth = np.minimum(np.minimum(x - x0, x1 - x), top - z)
    return np.where(inside, depth, 0.0)


def wheel_step_clearance(
    wheel_x: ArrayLike,
    wheel_z: ArrayLike,
    wheel_radius: float,
    step_height: float,
    edge_x: float,
    tread: float = math.inf,
) -> np.ndarray:
    """Signed clearance between the wheel circle and the floor, step 1 and step 2 [m].

    Positive: the gap to the nearest surface; zero: touching; negative: penetration depth.

    Args:
        wheel_x: Wheel-centre x, world frame [m], any shape.
        wheel_z: Wheel-centre z [m], same shape.
        wheel_radius: [m].
        step_height: Riser height [m].
        edge_x: x of the first riser face [m].
        tread: Tread depth [m] (``inf``: a single step).

    Returns:
        Clearance, the shape of ``wheel_x``.
    """
    x = np.asarray(wheel_x, dtype=float)
    z = np.asarray(wheel_z, dtype=float)
    end = edge_x + (tread if math.isfinite(tread) else FAR)
    signed = []
    for x0, x1, top in ((edge_x, end, step_height), (end, end + FAR, 2 * step_height)):
        if not math.isfinite(tread) and x0 == end:
            continue
        signed.append(_box_distance(x, z, x0, x1, top) - _box_depth(x, z, x0, x1, top))
    signed.append(z.copy())  # the floor (z <= 0), everywhere: x < edge_x is where it matters
    return np.min(np.stack(signed), axis=0) - wheel_radius


def contact_offset(wheel_radius: float, step_height: float) -> float:
    """Horizontal wheel-centre-to-riser distance when a wheel on the floor first touches a step.

    ``r`` for ``h >= r`` (touching the riser face), else the distance at which the circle reaches
    the edge corner, ``sqrt(r^2 - (r - h)^2)`` [m].
    """
    r, h = wheel_radius, min(step_height, wheel_radius)
    return math.sqrt(r * r - (r - h) ** 2)
