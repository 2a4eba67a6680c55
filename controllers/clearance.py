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


#: Time after the trigger from which the edge clearance is scored [s] (the wheel starts touching
#: the riser or corner, so the first instants say nothing about how well the lift clears it).
CLEARANCE_SCORED_AFTER = 0.15


def edge_clearance(
    t: ArrayLike,
    wheel_x: ArrayLike,
    wheel_z: ArrayLike,
    wheel_radius: float,
    step_height: float,
    edge_x: float,
    tread: float = math.inf,
    after: float = CLEARANCE_SCORED_AFTER,
) -> float:
    """How well a wheel path clears a step: the ``min_clearance`` of an instruction [m].

    If the wheel circle penetrates the floor or a step box anywhere after ``t = 0``, the most
    negative penetration; otherwise the smallest gap between the circle and the edge corner
    ``(edge_x, step_height)`` from ``t >= after`` on (resting on the tread or touching the riser
    is allowed; only the corner is scored).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(wheel_x, dtype=float)
    z = np.asarray(wheel_z, dtype=float)
    moving = t > 0
    penetration = wheel_step_clearance(
        x[moving], z[moving], wheel_radius, step_height, edge_x, tread
    ).min(initial=0.0)
    if penetration < -1e-6:
        return float(penetration)
    scored = t >= min(after, float(t[-1]))
    corner = np.hypot(x[scored] - edge_x, z[scored] - step_height) - wheel_radius
    return float(corner.min())


def reaches_tread(
    wheel_x: ArrayLike,
    wheel_z: ArrayLike,
    wheel_radius: float,
    step_height: float,
    edge_x: float,
    tread: float = math.inf,
) -> bool:
    """Whether a planned wheel path gets onto the tread.

    True when some knot has the wheel centre past the edge with its bottom at or above the tread,
    and the circle never penetrated the step before it.

    This scores any instruction in the kinematic planning model, including the paper's cosine,
    which returns to the default pose (the base climbing after that is not modelled).
    """
    x = np.asarray(wheel_x, dtype=float)
    z = np.asarray(wheel_z, dtype=float)
    over = (x >= edge_x) & (z - wheel_radius >= step_height - 1e-6)
    if not over.any():
        return False
    first = int(np.argmax(over))
    before = wheel_step_clearance(
        x[1 : first + 1], z[1 : first + 1], wheel_radius, step_height, edge_x, tread
    )
    return bool(before.min(initial=0.0) >= -1e-6)
