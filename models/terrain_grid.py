"""The paper's curriculum grid: 10 columns of terrain kinds x 10 rows of difficulty.

Paper, Sec. III-A Terrains: 8 m x 8 m tiles in 10 columns (1 smooth slope, 1 rough slope, 6 stairs,
2 discrete obstacles) x 10 rows of difficulty. Stairs go linearly from 8 cm high / 50 cm tread at
difficulty 0 to 20 cm / 28 cm at difficulty 1 (paper). Slopes and obstacles scale like legged_gym's
``Terrain.make_terrain`` (our choices, see the ``*_at`` functions).

Layout (legged_gym's): row ``i`` (difficulty ``i / (num_rows - 1)``) spans world
``x in [i S, (i + 1) S]``, column ``j`` spans ``y in [j S, (j + 1) S]``, S = ``tile_size``. Each
tile's terrain lives in its own frame, whose origin is the tile's -x edge on its centre line; the
robot spawns at ``spawn_x`` and drives +x onto the feature, which starts at ``feature_x``. One
ground plane at z = 0 serves the whole grid.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from models.errors import InvalidValueError, UnknownNameError
from models.terrain import DiscreteObstacles, FloatArray, RoughSlope, Slope, Stairs, Terrain
from models.terrain_mjcf import (
    PlaneGeom,
    TerrainElements,
    primitive_elements,
    standalone_mjcf,
    terrain_elements,
)
from models.terrain_shapes import broadcast_xy, check_integer, check_positive

PAPER_COLUMNS: tuple[str, ...] = ("slope", "rough-slope", *("stairs",) * 6, "discrete", "discrete")
"""Column kinds of the paper's grid (paper, Sec. III-A Terrains)."""
GRID_KINDS = ("slope", "rough-slope", "stairs", "discrete")
"""Kinds a grid column may hold."""


def _lerp(at_zero: float, at_one: float, difficulty: float) -> float:
    # This form returns both end values exactly.
    return (1.0 - difficulty) * at_zero + difficulty * at_one


def stairs_at(difficulty: float) -> tuple[float, float]:
    """Stair ``(step_height, tread)`` [m] at a difficulty in [0, 1].

    Linear from 0.08 / 0.50 m at 0 to 0.20 / 0.28 m at 1 (paper, Sec. III-A Terrains).
    """
    return _lerp(0.08, 0.20, difficulty), _lerp(0.50, 0.28, difficulty)


def slope_angle_at(difficulty: float) -> float:
    """Slope angle [rad] at a difficulty d in [0, 1].

    A grade of ``0.4 d``, as legged_gym's ``slope = difficulty * 0.4`` (0.38 rad at d = 1).
    """
    return math.atan(0.4 * difficulty)


def rough_noise_at(difficulty: float) -> float:
    """Rough-slope bump amplitude [m]: 2 cm at 0 to 5 cm at 1 (our choice; legged_gym: 5 cm)."""
    return _lerp(0.02, 0.05, difficulty)


def obstacle_heights_at(difficulty: float) -> tuple[float, float]:
    """Discrete obstacle ``(min_height, max_height)`` [m]: max 5 cm at 0 to 20 cm at 1, min half.

    legged_gym uses ``0.05 + 0.2 d`` with pits as well as boxes; ours are boxes only, for wheels.
    """
    high = _lerp(0.05, 0.20, difficulty)
    return 0.5 * high, high


@dataclass(frozen=True)
class Tile:
    """One cell of the grid."""

    row: int
    """Row index, the difficulty level."""
    col: int
    """Column index."""
    difficulty: float
    """Difficulty in [0, 1] [-]."""
    terrain: Terrain
    """The terrain, in its own frame."""
    origin: tuple[float, float]
    """World ``(x, y)`` of the terrain frame's origin (tile's -x edge, centre line) [m]."""
    spawn: tuple[float, float]
    """Suggested world ``(x, y)`` of the robot's start, facing +x [m]."""
    bounds: tuple[float, float, float, float]
    """World footprint ``(x_min, x_max, y_min, y_max)`` [m]."""

    @property
    def kind(self) -> str:
        """Terrain kind name of the tile."""
        return self.terrain.kind


@dataclass(frozen=True)
class CurriculumGrid:
    """The curriculum grid of tiles (paper, Sec. III-A Terrains: 10 x 10 tiles of 8 m)."""

    columns: tuple[str, ...] = PAPER_COLUMNS
    """Kind of each column, from ``GRID_KINDS``."""
    num_rows: int = 10
    """Number of difficulty rows; >= 2."""
    tile_size: float = 8.0
    """Side of a square tile [m]; >= 4."""
    feature_x: float = 2.0
    """Distance from a tile's -x edge to its ramp, first riser or obstacle area [m]."""
    spawn_x: float = 1.0
    """Distance from a tile's -x edge to the suggested spawn point [m]."""
    stairs_count: int = 6
    """Risers per stairs tile; >= 1 (at difficulty 0, with 50 cm treads, they must fit the tile)."""
    slope_length: float = 3.0
    """Horizontal ramp length of the slope tiles [m]; < tile_size - feature_x."""
    rough_cell: float = 0.2
    """Largest heightfield vertex spacing of the rough-slope tiles [m]; > 0."""
    obstacle_count: int = 20
    """Boxes per discrete-obstacle tile (legged_gym: 20)."""
    obstacle_size: tuple[float, float] = (1.0, 2.0)
    """Smallest and largest obstacle side [m] (legged_gym: 1 to 2 m)."""
    seed: int = 0
    """Seed of the rough and discrete tiles (each tile derives its own)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "columns", tuple(self.columns))
        for kind in self.columns:
            if kind not in GRID_KINDS:
                raise UnknownNameError("grid column kind", kind, GRID_KINDS)
        if not self.columns:
            raise InvalidValueError(
                "columns", self.columns, "at least one kind", str(PAPER_COLUMNS)
            )
        check_integer("num_rows", self.num_rows, 2)
        check_positive("tile_size", self.tile_size)
        if self.tile_size < 4.0:
            raise InvalidValueError("tile_size", self.tile_size, ">= 4 m", "the paper uses 8 m")
        if not 0.0 <= self.spawn_x < self.feature_x < 0.5 * self.tile_size:
            raise InvalidValueError(
                "feature_x",
                self.feature_x,
                f"in (spawn_x, tile_size / 2) = ({self.spawn_x}, "
                f"{0.5 * self.tile_size}) m, with spawn_x >= 0",
            )
        check_integer("stairs_count", self.stairs_count, 1)
        check_integer("obstacle_count", self.obstacle_count, 1)
        check_integer("seed", self.seed, 0)
        check_positive("rough_cell", self.rough_cell)
        low, high = self.obstacle_size
        check_positive("obstacle_size", low)
        if not low <= high <= self.tile_size - self.feature_x:
            raise InvalidValueError(
                "obstacle_size",
                self.obstacle_size,
                "(min, max) with min <= max <= tile_size - feature_x",
            )
        check_positive("slope_length", self.slope_length)
        if self.feature_x + self.slope_length >= self.tile_size:
            raise InvalidValueError("slope_length", self.slope_length, "< tile_size - feature_x")
        free = self.tile_size - self.feature_x - (self.stairs_count - 1) * 0.50
        if free <= 0.0:
            raise InvalidValueError("stairs_count", self.stairs_count, "stairs that fit the tile")

    @property
    def num_cols(self) -> int:
        """Number of columns."""
        return len(self.columns)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """World footprint ``(x_min, x_max, y_min, y_max)`` [m]."""
        return (0.0, self.num_rows * self.tile_size, 0.0, self.num_cols * self.tile_size)

    def difficulty(self, row: int) -> float:
        """Difficulty of a row, ``row / (num_rows - 1)`` in [0, 1]."""
        return row / (self.num_rows - 1)

    def tile(self, row: int, col: int) -> Tile:
        """The tile at ``(row, col)``, with its terrain and world placement.

        Raises:
            InvalidValueError: ``row`` or ``col`` is outside the grid.
        """
        if isinstance(row, bool) or not isinstance(row, int) or not 0 <= row < self.num_rows:
            raise InvalidValueError("row", row, f"an integer in [0, {self.num_rows - 1}]")
        if isinstance(col, bool) or not isinstance(col, int) or not 0 <= col < self.num_cols:
            raise InvalidValueError("col", col, f"an integer in [0, {self.num_cols - 1}]")
        return self._tiles[row][col]

    def tiles(self) -> tuple[Tile, ...]:
        """Every tile, row by row."""
        return tuple(t for row in self._tiles for t in row)

    @cached_property
    def _tiles(self) -> tuple[tuple[Tile, ...], ...]:
        return tuple(
            tuple(self._make_tile(r, c) for c in range(self.num_cols)) for r in range(self.num_rows)
        )

    def _make_tile(self, row: int, col: int) -> Tile:
        s, d, kind = self.tile_size, self.difficulty(row), self.columns[col]
        seed = int(np.random.SeedSequence([self.seed, row, col]).generate_state(1)[0] >> 1)
        terrain: Terrain
        if kind == "stairs":
            height, tread = stairs_at(d)
            top_x = self.feature_x + (self.stairs_count - 1) * tread
            terrain = Stairs(height, tread, self.stairs_count, self.feature_x, s, s - top_x)
        elif kind in ("slope", "rough-slope"):
            platform = s - self.feature_x - self.slope_length
            args = (self.feature_x, self.slope_length, s, platform)
            if kind == "slope":
                terrain = Slope(slope_angle_at(d), *args)
            else:
                terrain = RoughSlope(
                    slope_angle_at(d), rough_noise_at(d), self.rough_cell, seed, *args
                )
        else:
            low, high = obstacle_heights_at(d)
            area = (self.feature_x, s, -0.5 * s, 0.5 * s)
            terrain = DiscreteObstacles(
                self.obstacle_count, low, high, *self.obstacle_size, seed, area
            )
        origin = (row * s, (col + 0.5) * s)
        spawn = (origin[0] + self.spawn_x, origin[1])
        bounds = (row * s, (row + 1) * s, col * s, (col + 1) * s)
        return Tile(row, col, d, terrain, origin, spawn, bounds)

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """World surface height [m] at world points ``(x, y)`` [m]; 0 outside the grid."""
        xa, ya = broadcast_xy(x, y)
        row = np.floor(xa / self.tile_size)
        col = np.floor(ya / self.tile_size)
        inside = (row >= 0) & (row < self.num_rows) & (col >= 0) & (col < self.num_cols)
        flat = np.where(inside, row * self.num_cols + col, -1).astype(np.intp).ravel()
        order = np.argsort(flat, kind="stable")
        starts = np.searchsorted(flat[order], np.arange(self.num_rows * self.num_cols + 1))
        xs, ys, zs = xa.ravel(), ya.ravel(), np.zeros(xa.size)
        for t in self.tiles():
            k = t.row * self.num_cols + t.col
            idx = order[starts[k] : starts[k + 1]]
            if idx.size:
                zs[idx] = t.terrain.height(xs[idx] - t.origin[0], ys[idx] - t.origin[1])
        return zs.reshape(xa.shape)

    def elements(self, prefix: str = "terrain_", include_ground: bool = True) -> TerrainElements:
        """MJCF elements of the whole grid: one ground plane plus each tile's few geoms.

        Tile geoms are named ``f"{prefix}r{row}c{col}_{part}"``.

        Args:
            prefix: Prepended to every geom and asset name.
            include_ground: Add the ground plane at z = 0.

        Returns:
            Assets (the rough tiles' heightfields) and geoms.
        """
        assets: list[ET.Element] = []
        geoms: list[ET.Element] = []
        if include_ground:
            geoms.extend(primitive_elements([PlaneGeom("ground", 0.0)], prefix).geoms)
        for t in self.tiles():
            part = terrain_elements(t.terrain, f"{prefix}r{t.row}c{t.col}_", t.origin, False)
            assets.extend(part.assets)
            geoms.extend(part.geoms)
        return TerrainElements(tuple(assets), tuple(geoms))

    def mjcf(self, prefix: str = "terrain_") -> str:
        """A complete standalone MJCF of the whole grid with its ground plane."""
        return standalone_mjcf(self.elements(prefix), "curriculum-grid")
