"""Random terrains: a rough slope (MuJoCo heightfield) and discrete obstacles (boxes).

Same conventions as :mod:`models.terrain_shapes`; each is reproducible from its ``seed``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.errors import InvalidValueError
from models.terrain_shapes import (
    FloatArray,
    Slope,
    broadcast_xy,
    check_finite,
    check_integer,
    check_positive,
    feature_bounds,
)


@dataclass(frozen=True)
class RoughSlope:
    """A ramp plus random bumps, as a MuJoCo heightfield over the ramp and its platform.

    The heightfield covers ``start_x <= x <= end_x`` and ``|y| <= width / 2`` with a vertex grid of
    spacing at most ``cell``. Vertex heights are the slope of :class:`Slope` plus a uniform bump in
    ``[0, noise_amplitude]`` (zero on the border vertices, so the edges meet the ground), stored as
    MuJoCo does (float32, normalised to [0, 1]). Between vertices the height is linear on MuJoCo's
    two triangles per cell, split along the diagonal from (x0, y0) to (x1, y1), exactly what
    ``mj_ray`` and collisions see.
    """

    kind: ClassVar[str] = "rough-slope"
    angle: float = 0.2
    """Ramp inclination [rad]; in [0, 1.4]."""
    noise_amplitude: float = 0.03
    """Largest bump height above the slope [m]; > 0."""
    cell: float = 0.2
    """Largest horizontal vertex spacing [m]; > 0 (the actual spacing divides the extent evenly)."""
    seed: int = 0
    """Seed of the bump generator; >= 0."""
    start_x: float = 1.0
    """x where the ramp (and the heightfield) starts [m]."""
    length: float = 3.0
    """Horizontal length of the ramp [m]; > 0."""
    width: float = 4.0
    """Extent along y, centred on y = 0 [m]; > 0."""
    platform_length: float = 2.0
    """Length of the top platform along x [m]; > 0."""

    def __post_init__(self) -> None:
        Slope(self.angle, self.start_x, self.length, self.width, self.platform_length)
        check_positive("noise_amplitude", self.noise_amplitude)
        check_positive("cell", self.cell)
        check_integer("seed", self.seed, 0)
        for field, extent in (
            ("length", self.length + self.platform_length),
            ("width", self.width),
        ):
            if extent < 2.0 * self.cell:
                raise InvalidValueError(
                    field, extent, f">= 2 cells ({2.0 * self.cell} m)", "shrink cell"
                )

    @property
    def end_x(self) -> float:
        """Position x where the platform ends and the ground resumes [m]."""
        return self.start_x + self.length + self.platform_length

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Region worth plotting, ``(x_min, x_max, y_min, y_max)`` [m]."""
        return feature_bounds(self.start_x, self.end_x, self.width)

    @cached_property
    def grid_shape(self) -> tuple[int, int]:
        """Vertex count ``(nrow, ncol)``: rows along y, columns along x."""
        ncol = math.ceil((self.end_x - self.start_x) / self.cell - 1e-9) + 1
        nrow = math.ceil(self.width / self.cell - 1e-9) + 1
        return nrow, ncol

    @cached_property
    def elevation_scale(self) -> float:
        """Height of a normalised elevation of 1 [m] (MuJoCo's hfield ``size[2]``)."""
        return float(self._raw_heights.max()) or 1.0

    @cached_property
    def elevation(self) -> NDArray[np.float32]:
        """Normalised vertex heights, shape ``(nrow, ncol)``; row 0 at y = -width/2 [-]."""
        return (self._raw_heights / self.elevation_scale).astype(np.float32)

    @cached_property
    def vertex_heights(self) -> FloatArray:
        """Vertex heights as MuJoCo stores them [m], shape ``(nrow, ncol)``, row 0 at lowest y."""
        return self.elevation.astype(np.float64) * self.elevation_scale

    @cached_property
    def _raw_heights(self) -> FloatArray:
        nrow, ncol = self.grid_shape
        run = np.linspace(0.0, self.end_x - self.start_x, ncol)
        slope = np.minimum(run, self.length) * math.tan(self.angle)
        bumps = np.random.default_rng(self.seed).uniform(0.0, self.noise_amplitude, (nrow, ncol))
        bumps[[0, -1], :] = 0.0
        bumps[:, [0, -1]] = 0.0
        return slope[None, :] + bumps

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Surface height [m] at points ``(x, y)`` [m], broadcast together."""
        xa, ya = broadcast_xy(x, y)
        nrow, ncol = self.grid_shape
        half_x, half_y = 0.5 * (self.end_x - self.start_x), 0.5 * self.width
        # MuJoCo's arithmetic in the geom frame: vertex c is at c * 2 half_x / (ncol - 1) - half_x.
        centre_x = self.start_x + half_x
        u = (xa - centre_x + half_x) / (2.0 * half_x / (ncol - 1))
        v = (ya + half_y) / (2.0 * half_y / (nrow - 1))
        inside = (u >= 0.0) & (u <= ncol - 1) & (v >= 0.0) & (v <= nrow - 1)
        c = np.clip(np.floor(u), 0, ncol - 2).astype(np.intp)
        r = np.clip(np.floor(v), 0, nrow - 2).astype(np.intp)
        fu, fv = np.clip(u - c, 0.0, 1.0), np.clip(v - r, 0.0, 1.0)
        zg = self.vertex_heights
        z00, z01, z10, z11 = zg[r, c], zg[r, c + 1], zg[r + 1, c], zg[r + 1, c + 1]
        lower = z00 + fu * (z01 - z00) + fv * (z11 - z01)
        upper = z00 + fv * (z10 - z00) + fu * (z11 - z10)
        return np.where(inside, np.where(fu >= fv, lower, upper), 0.0)


@dataclass(frozen=True)
class DiscreteObstacles:
    """Random axis-aligned boxes on flat ground (legged_gym's discrete obstacles, boxes only).

    Each box has independent uniform x and y sizes in ``[min_size, max_size]``, a uniform height in
    ``[min_height, max_height]``, and lies entirely inside ``area``. Boxes may overlap; the surface
    is the highest box.
    """

    kind: ClassVar[str] = "discrete"
    count: int = 20
    """Number of boxes; >= 1."""
    min_height: float = 0.05
    """Lowest box top [m]; > 0."""
    max_height: float = 0.15
    """Highest box top [m]; >= min_height."""
    min_size: float = 1.0
    """Smallest box side [m]; > 0."""
    max_size: float = 2.0
    """Largest box side [m]; >= min_size."""
    seed: int = 0
    """Seed of the box generator; >= 0."""
    area: tuple[float, float, float, float] = (1.0, 9.0, -4.0, 4.0)
    """Region holding the boxes, ``(x_min, x_max, y_min, y_max)`` [m]; at least max_size wide."""

    def __post_init__(self) -> None:
        check_integer("count", self.count, 1)
        check_positive("min_height", self.min_height)
        if check_finite("max_height", self.max_height) < self.min_height:
            raise InvalidValueError(
                "max_height", self.max_height, f">= min_height ({self.min_height} m)"
            )
        check_positive("min_size", self.min_size)
        if check_finite("max_size", self.max_size) < self.min_size:
            raise InvalidValueError("max_size", self.max_size, f">= min_size ({self.min_size} m)")
        check_integer("seed", self.seed, 0)
        object.__setattr__(self, "area", tuple(self.area))
        if len(self.area) != 4 or not all(math.isfinite(v) for v in self.area):
            raise InvalidValueError("area", self.area, "(x_min, x_max, y_min, y_max) in m")
        x0, x1, y0, y1 = self.area
        if x1 - x0 < self.max_size or y1 - y0 < self.max_size:
            raise InvalidValueError(
                "area", self.area, f"sides >= max_size ({self.max_size} m)", "enlarge the area"
            )

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Region worth plotting, ``(x_min, x_max, y_min, y_max)`` [m]."""
        x0, x1, y0, y1 = self.area
        return (x0 - 1.0, x1 + 1.0, y0 - 0.5, y1 + 0.5)

    @cached_property
    def boxes(self) -> FloatArray:
        """Boxes as rows ``(centre_x, centre_y, half_x, half_y, top_z)`` [m], shape (count, 5)."""
        rng = np.random.default_rng(self.seed)
        half = 0.5 * rng.uniform(self.min_size, self.max_size, (self.count, 2))
        x0, x1, y0, y1 = self.area
        cx = rng.uniform(x0 + half[:, 0], x1 - half[:, 0])
        cy = rng.uniform(y0 + half[:, 1], y1 - half[:, 1])
        top = rng.uniform(self.min_height, self.max_height, self.count)
        return np.column_stack([cx, cy, half, top])

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Surface height [m] at points ``(x, y)`` [m], broadcast together."""
        xa, ya = broadcast_xy(x, y)
        cx, cy, hx, hy, top = (col[(...,) + (None,) * xa.ndim] for col in self.boxes.T)
        covered = (np.abs(xa - cx) <= hx) & (np.abs(ya - cy) <= hy)
        return np.max(np.where(covered, top, 0.0), axis=0, initial=0.0)
