"""Terrain shapes built from boxes: flat ground, slope, stairs, open stairs, hole.

Every terrain is a frozen dataclass in its own frame: the robot drives along +x, the ground is
z = 0 unless stated, and a terrain of finite ``width`` spans ``|y| <= width / 2``.
``height(x, y)`` returns the top surface seen from above, vectorised with numpy broadcasting. On a
vertical edge (a riser, the side of a box) the query returns the higher side. The validation
helpers here are shared by the other terrain modules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.errors import InvalidValueError

FloatArray = NDArray[np.float64]


def check_finite(field: str, value: float) -> float:
    """Return ``value`` as a float, or raise ``InvalidValueError`` naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidValueError(field, value, "a finite number", f"pass a number for {field}")
    if not math.isfinite(value):
        raise InvalidValueError(field, value, "a finite number", f"pass a number for {field}")
    return float(value)


def check_positive(field: str, value: float, unit: str = "m") -> None:
    """Raise ``InvalidValueError`` naming ``field`` unless ``value`` is a finite number > 0."""
    if check_finite(field, value) <= 0.0:
        raise InvalidValueError(field, value, f"> 0 {unit}", f"pass a positive {field}")


def check_integer(field: str, value: int, minimum: int) -> None:
    """Raise ``InvalidValueError`` naming ``field`` unless ``value`` is an integer >= minimum."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InvalidValueError(
            field, value, f"an integer >= {minimum}", f"pass {field}>={minimum}"
        )


def broadcast_xy(x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Query points as two float64 arrays of their broadcast shape [m]."""
    xa, ya = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    return xa, ya


def in_width(y: FloatArray, width: float) -> NDArray[np.bool_]:
    """Whether ``|y| <= width / 2``."""
    return np.abs(y) <= 0.5 * width


def feature_bounds(start_x: float, end_x: float, width: float) -> tuple[float, float, float, float]:
    """Plot region of a feature along +x from ``start_x`` to ``end_x``, ``width`` wide [m]."""
    return (start_x - 1.0, end_x + 1.0, -0.5 * width - 0.5, 0.5 * width + 0.5)


@dataclass(frozen=True)
class Flat:
    """Flat ground at z = 0 everywhere."""

    kind: ClassVar[str] = "flat"

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Region worth plotting, ``(x_min, x_max, y_min, y_max)`` [m]."""
        return (-1.0, 5.0, -2.0, 2.0)

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Surface height [m] at points ``(x, y)`` [m], broadcast together."""
        xa, _ = broadcast_xy(x, y)
        return np.zeros_like(xa)


@dataclass(frozen=True)
class Slope:
    """A smooth ramp rising along +x, then a flat top platform, then back to the ground.

    The ramp surface is ``z = (x - start_x) tan(angle)`` for ``start_x <= x <= start_x + length``;
    the platform stays at ``top_height`` until ``end_x``.
    """

    kind: ClassVar[str] = "slope"
    angle: float = 0.2
    """Ramp inclination [rad]; in [0, 1.4]."""
    start_x: float = 1.0
    """x where the ramp leaves the ground [m]."""
    length: float = 3.0
    """Horizontal length of the ramp [m]; > 0."""
    width: float = 4.0
    """Extent along y, centred on y = 0 [m]; > 0."""
    platform_length: float = 2.0
    """Length of the top platform along x [m]; > 0."""

    def __post_init__(self) -> None:
        if not 0.0 <= check_finite("angle", self.angle) <= 1.4:
            raise InvalidValueError(
                "angle", self.angle, "[0, 1.4] rad", "a grade of 0.4 is 0.38 rad"
            )
        check_finite("start_x", self.start_x)
        check_positive("length", self.length)
        check_positive("width", self.width)
        check_positive("platform_length", self.platform_length)

    @property
    def top_x(self) -> float:
        """Position x of the ramp's top edge, where the platform starts [m]."""
        return self.start_x + self.length

    @property
    def top_height(self) -> float:
        """Height of the top platform [m]."""
        return self.length * math.tan(self.angle)

    @property
    def end_x(self) -> float:
        """Position x where the platform ends and the ground resumes [m]."""
        return self.top_x + self.platform_length

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Region worth plotting, ``(x_min, x_max, y_min, y_max)`` [m]."""
        return feature_bounds(self.start_x, self.end_x, self.width)

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Surface height [m] at points ``(x, y)`` [m], broadcast together."""
        xa, ya = broadcast_xy(x, y)
        ramp = (xa - self.start_x) * math.tan(self.angle)
        z = np.where(xa <= self.top_x, np.maximum(ramp, 0.0), self.top_height)
        return np.where(in_width(ya, self.width) & (xa <= self.end_x), z, 0.0)


@dataclass(frozen=True)
class Stairs:
    """A straight staircase up along +x: ``count`` risers, then a top platform.

    Riser ``k`` (k = 0 .. count-1) stands at ``start_x + k * tread`` and lifts the surface to
    ``(k + 1) * step_height``; the last riser is the top edge, where the platform of
    ``platform_length`` starts. After the platform the ground resumes at z = 0.
    """

    kind: ClassVar[str] = "stairs"
    step_height: float = 0.10
    """Riser height [m]; > 0."""
    tread: float = 0.30
    """Horizontal depth of each step, riser to riser [m]; > 0."""
    count: int = 5
    """Number of risers (the top platform is the last level); >= 1."""
    start_x: float = 1.0
    """x of the first riser [m]."""
    width: float = 4.0
    """Extent along y, centred on y = 0 [m]; > 0."""
    platform_length: float = 2.0
    """Length of the top platform along x [m]; > 0."""

    def __post_init__(self) -> None:
        check_positive("step_height", self.step_height)
        check_positive("tread", self.tread)
        check_integer("count", self.count, 1)
        check_finite("start_x", self.start_x)
        check_positive("width", self.width)
        check_positive("platform_length", self.platform_length)

    @property
    def riser_x(self) -> tuple[float, ...]:
        """Position x of every riser, first to last (the top edge) [m]."""
        return tuple(self.start_x + k * self.tread for k in range(self.count))

    @property
    def top_x(self) -> float:
        """Position x of the top edge (last riser) [m]."""
        return self.riser_x[-1]

    @property
    def top_height(self) -> float:
        """Height of the top platform [m]."""
        return self.count * self.step_height

    @property
    def end_x(self) -> float:
        """Position x where the platform ends and the ground resumes [m]."""
        return self.top_x + self.platform_length

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Region worth plotting, ``(x_min, x_max, y_min, y_max)`` [m]."""
        return feature_bounds(self.start_x, self.end_x, self.width)

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Surface height [m] at points ``(x, y)`` [m], broadcast together."""
        xa, ya = broadcast_xy(x, y)
        level = np.searchsorted(np.asarray(self.riser_x), xa, side="right")
        z = level * self.step_height
        return np.where(in_width(ya, self.width) & (xa <= self.end_x), z, 0.0)


@dataclass(frozen=True)
class OpenStairs:
    """Open-gap (riserless) stairs: thin slabs with empty space beneath and between them.

    Slab ``k`` (k = 0 .. count-1) has its top at ``(k + 1) * step_height`` and its front edge at
    ``start_x + k * going``; it is ``tread_depth`` deep, except the last one, the top landing,
    which is ``platform_length`` deep. Seen from above, the gaps show the floor at z = 0.
    """

    kind: ClassVar[str] = "open-stairs"
    step_height: float = 0.20
    """Rise from one slab top to the next [m]; > 0."""
    going: float = 0.30
    """Horizontal distance between the front edges of successive slabs [m]; > 0."""
    tread_depth: float = 0.25
    """Depth of each slab along x [m]; in (0, going]."""
    thickness: float = 0.04
    """Slab thickness [m]; in (0, step_height]."""
    count: int = 5
    """Number of slabs, the top landing included; >= 1."""
    start_x: float = 1.0
    """x of the first slab's front edge [m]."""
    width: float = 4.0
    """Extent along y, centred on y = 0 [m]; > 0."""
    platform_length: float = 1.0
    """Depth of the top landing along x [m]; > 0."""

    def __post_init__(self) -> None:
        check_positive("step_height", self.step_height)
        check_positive("going", self.going)
        check_positive("tread_depth", self.tread_depth)
        if self.tread_depth > self.going:
            raise InvalidValueError("tread_depth", self.tread_depth, f"<= going ({self.going} m)")
        check_positive("thickness", self.thickness)
        if self.thickness > self.step_height:
            raise InvalidValueError(
                "thickness", self.thickness, f"<= step_height ({self.step_height} m)"
            )
        check_integer("count", self.count, 1)
        check_finite("start_x", self.start_x)
        check_positive("width", self.width)
        check_positive("platform_length", self.platform_length)

    @property
    def slabs(self) -> tuple[tuple[float, float, float], ...]:
        """Every slab as ``(x_front, x_back, z_top)`` [m], bottom to top."""
        out = []
        for k in range(self.count):
            front = self.start_x + k * self.going
            depth = self.platform_length if k == self.count - 1 else self.tread_depth
            out.append((front, front + depth, (k + 1) * self.step_height))
        return tuple(out)

    @property
    def end_x(self) -> float:
        """Position x where the top landing ends [m]."""
        return self.slabs[-1][1]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Region worth plotting, ``(x_min, x_max, y_min, y_max)`` [m]."""
        return feature_bounds(self.start_x, self.end_x, self.width)

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Surface height [m] at points ``(x, y)`` [m], broadcast together."""
        xa, ya = broadcast_xy(x, y)
        front, back, top = (np.asarray(v) for v in zip(*self.slabs, strict=True))
        k = np.searchsorted(front, xa, side="right") - 1
        kc = np.clip(k, 0, self.count - 1)
        on_slab = (k >= 0) & (xa <= back[kc]) & in_width(ya, self.width)
        return np.where(on_slab, top[kc], 0.0)


@dataclass(frozen=True)
class Hole:
    """A square pit centred at the origin in flat ground (the robot starts inside it).

    The ground at z = 0 is a square of side ``outer_width`` around the pit; the pit floor, at
    ``-depth``, is an infinite plane, so beyond the outer square the surface is ``-depth`` too.
    """

    kind: ClassVar[str] = "hole"
    depth: float = 0.10
    """Pit depth [m]; > 0 (paper: a 10 cm deep hole)."""
    width: float = 1.0
    """Side of the square pit [m]; > 0."""
    outer_width: float = 20.0
    """Side of the square of ground around the pit [m]; > width."""

    def __post_init__(self) -> None:
        check_positive("depth", self.depth)
        check_positive("width", self.width)
        if check_finite("outer_width", self.outer_width) <= self.width:
            raise InvalidValueError("outer_width", self.outer_width, f"> width ({self.width} m)")

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Region worth plotting, ``(x_min, x_max, y_min, y_max)`` [m]."""
        r = 0.5 * self.width + 1.0
        return (-r, r, -r, r)

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Surface height [m] at points ``(x, y)`` [m], broadcast together."""
        xa, ya = broadcast_xy(x, y)
        a, big = 0.5 * self.width, 0.5 * self.outer_width
        pit = (np.abs(xa) < a) & (np.abs(ya) < a)
        ground = (np.abs(xa) <= big) & (np.abs(ya) <= big) & ~pit
        return np.where(ground, 0.0, -self.depth)
