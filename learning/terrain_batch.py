"""Per-env terrain for the batched env: staircases, smooth slopes, discrete obstacles, flat.

Every simulation holds the same few box geoms: ``step_count`` stair boxes, a ramp and its
platform, and ``obstacle_count`` obstacle boxes. Each is compiled over the whole region any
placement may occupy (MuJoCo's broadphase bounds come from the compiled sizes and positions, so
per-sim placements must stay inside them) and re-placed per simulation through the
``geom_pos``/``geom_size``/``geom_quat`` per-simulation fields. An env uses one kind; the geoms of
the other kinds are moved ``FAR_AWAY``, outside every bound, where nothing collides with them.
Heights (height scan, wheel clearance, base height) come from the same numbers analytically.

Kinds and difficulty ``d = level / (num_levels - 1)`` (paper, Sec. III-A: 10 difficulty rows;
6 stairs, 2 slope (smooth and rough), 2 discrete columns of 10; rough slopes are not simulated
per env yet, their share goes to the smooth slope):

- ``stairs``: riser and tread linear from 8 cm / 50 cm to 20 cm / 28 cm (paper, Fig. 6);
- ``slope``: a ramp of grade ``0.4 d`` (legged_gym's slope range) up to a platform;
- ``discrete``: boxes 5 + 15 d cm high, 0.4-1.0 m wide, scattered ahead (legged_gym-like);
- ``flat``: nothing.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np

from models.errors import InvalidValueError

KINDS = ("stairs", "slope", "discrete", "flat")
PREFIX = "env_terrain_"
FAR_AWAY = 1000.0
BOX_BOTTOM = -0.1
MAX_STEP_HEIGHT = 0.30
MIN_TREAD, MAX_TREAD = 0.10, 0.60
#: Range of the first feature's distance ahead of the spawn point [m].
START_RANGE = (0.0, 6.0)
MAX_RAMP_LENGTH, MAX_GRADE = 3.0, 0.6
OBSTACLE_AREA = (0.8, 6.0, -1.5, 1.5)
OBSTACLE_SIZE = (0.4, 1.0)
MAX_OBSTACLE_HEIGHT = 0.4


@dataclass(frozen=True)
class TerrainConfig:
    """Which kinds the envs train on, and their geometry.

    Attributes:
        weights: Sampling weight per kind in ``KINDS`` order (paper grid: 6 stairs, 2 slope,
            2 discrete columns; flat is ours, for plain driving).
        num_levels: Difficulty rows (paper: 10).
        step_count: Risers per staircase.
        start_x: Range of the first riser's / ramp's distance ahead of the spawn [m].
        platform_length: Top platform length of stairs and ramps [m].
        width: Staircase and ramp width [m].
        ramp_length: Horizontal ramp length [m].
        obstacle_count: Boxes of a discrete-obstacle terrain.
        easiest: (riser, tread) of stairs at d = 0 [m].
        hardest: (riser, tread) of stairs at d = 1 [m].
        max_init_level: Highest level an env starts at.
        promote_margin: Passing the feature's end by this much promotes the env [m] (the paper
            protocol's success criterion, 0.3 m).
    """

    weights: tuple[float, float, float, float] = (0.6, 0.15, 0.15, 0.1)
    num_levels: int = 10
    step_count: int = 5
    start_x: tuple[float, float] = (1.0, 2.0)
    platform_length: float = 3.0
    width: float = 3.0
    ramp_length: float = 2.0
    obstacle_count: int = 8
    easiest: tuple[float, float] = (0.08, 0.50)
    hardest: tuple[float, float] = (0.20, 0.28)
    max_init_level: int = 0
    promote_margin: float = 0.3

    @classmethod
    def only(cls, kind: str, **changes: object) -> TerrainConfig:
        """All envs on one kind (``"stairs"``, ``"slope"``, ``"discrete"``, ``"flat"``)."""
        if kind not in KINDS:
            from models.errors import UnknownNameError

            raise UnknownNameError("terrain kind", kind, KINDS)
        weights = tuple(1.0 if k == kind else 0.0 for k in KINDS)
        return cls(weights=weights, **changes)  # type: ignore[arg-type]

    def __post_init__(self) -> None:
        if len(self.weights) != len(KINDS) or min(self.weights) < 0 or sum(self.weights) <= 0:
            raise InvalidValueError("weights", self.weights, f"{len(KINDS)} weights >= 0, sum > 0")
        if self.num_levels < 1 or self.step_count < 1 or self.obstacle_count < 1:
            raise InvalidValueError("num_levels/step_count/obstacle_count", 0, ">= 1")
        if not 0 < self.ramp_length <= MAX_RAMP_LENGTH:
            raise InvalidValueError(
                "ramp_length", self.ramp_length, f"0 < L <= {MAX_RAMP_LENGTH} m"
            )

    def difficulty(self, level: np.ndarray) -> np.ndarray:
        """D in [0, 1] of integer levels."""
        return np.asarray(level, float) / max(self.num_levels - 1, 1)

    def stairs_at(self, level: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(riser, tread) [m] of levels, linear from ``easiest`` to ``hardest``."""
        d = self.difficulty(np.asarray(level))
        return (
            self.easiest[0] + d * (self.hardest[0] - self.easiest[0]),
            self.easiest[1] + d * (self.hardest[1] - self.easiest[1]),
        )


def _box(name: str, x: tuple[float, float], half_y: float, top: float) -> ET.Element:
    half_z = (top - BOX_BOTTOM) / 2
    return ET.Element(
        "geom",
        name=name,
        type="box",
        size=f"{(x[1] - x[0]) / 2} {half_y} {half_z}",
        pos=f"{sum(x) / 2} 0 {half_z + BOX_BOTTOM}",
        rgba="0.55 0.5 0.45 1",
    )


@dataclass
class BatchTerrain:
    """Per-env terrain parameters and the geoms that realise them (see the module docstring)."""

    mix: TerrainConfig
    num_envs: int
    kind: np.ndarray = field(init=False)
    level: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = self.num_envs
        self.kind = np.full(n, KINDS.index("flat"))
        self.level = np.zeros(n, dtype=np.int64)
        self.start = np.full(n, FAR_AWAY)
        self.height = np.full(n, self.mix.easiest[0])
        self.tread = np.full(n, self.mix.easiest[1])
        self.grade = np.zeros(n)
        self.boxes = np.zeros((n, self.mix.obstacle_count, 5))  # x0, x1, y0, y1, top
        self.boxes[:, :, :2] = FAR_AWAY

    # --- model ---------------------------------------------------------------------------
    def geoms(self) -> list[ET.Element]:
        """The MJCF geoms, each compiled over every placement it may take."""
        mix, out = self.mix, []
        for k in range(mix.step_count):
            length = MAX_TREAD if k < mix.step_count - 1 else mix.platform_length
            x = (START_RANGE[0] + k * MIN_TREAD, START_RANGE[1] + k * MAX_TREAD + length)
            out.append(_box(f"{PREFIX}stair_{k}", x, mix.width / 2, (k + 1) * MAX_STEP_HEIGHT))
        top = MAX_RAMP_LENGTH * MAX_GRADE
        ramp_x = (START_RANGE[0] - 0.5, START_RANGE[1] + MAX_RAMP_LENGTH + 0.5)
        ramp = _box(f"{PREFIX}ramp", ramp_x, mix.width / 2, top + 0.5)
        # A non-identity compiled rotation: MuJoCo marks an unrotated geom "same rotation as its
        # body" and would then ignore the per-simulation geom_quat the ramp needs.
        ramp.set("quat", "1 0 -0.001 0")
        out.append(ramp)
        plat_x = (START_RANGE[0], START_RANGE[1] + MAX_RAMP_LENGTH + mix.platform_length)
        out.append(_box(f"{PREFIX}platform", plat_x, mix.width / 2, top))
        x0, x1, y0, y1 = OBSTACLE_AREA
        for k in range(mix.obstacle_count):
            box = _box(f"{PREFIX}obstacle_{k}", (x0, x1), (y1 - y0) / 2, MAX_OBSTACLE_HEIGHT)
            out.append(box)
        return out

    def bind(self, model: mujoco.MjModel, batch: mujoco.batch.Batch) -> None:
        """Look up the geoms and expand their per-simulation placement fields."""
        mix = self.mix
        self._stairs = [model.geom(f"{PREFIX}stair_{k}").id for k in range(mix.step_count)]
        self._ramp, self._platform = (
            model.geom(f"{PREFIX}ramp").id,
            model.geom(f"{PREFIX}platform").id,
        )
        self._obstacles = [
            model.geom(f"{PREFIX}obstacle_{k}").id for k in range(mix.obstacle_count)
        ]
        self.geom_pos = batch.expand("geom_pos")
        self.geom_size = batch.expand("geom_size")
        self.geom_quat = batch.expand("geom_quat")

    def _place_box(self, ids: np.ndarray, geom: int, x0, x1, y0, y1, top) -> None:
        self.geom_pos[ids, geom] = np.stack(
            [(x0 + x1) / 2, (y0 + y1) / 2, (top + BOX_BOTTOM) / 2], 1
        )
        self.geom_size[ids, geom] = np.stack(
            [(x1 - x0) / 2, (y1 - y0) / 2, (top - BOX_BOTTOM) / 2], 1
        )
        self.geom_quat[ids, geom] = [1.0, 0.0, 0.0, 0.0]

    def _hide(self, ids: np.ndarray, geoms: list[int]) -> None:
        for g in geoms:
            self.geom_pos[ids, g] = [FAR_AWAY, 0.0, 0.0]

    # --- placement -----------------------------------------------------------------------
    def sample(self, ids: np.ndarray, rng: np.random.Generator) -> None:
        """Draw a kind for envs ``ids`` and place it at their current levels."""
        weights = np.asarray(self.mix.weights, float)
        self.kind[ids] = rng.choice(len(KINDS), size=ids.size, p=weights / weights.sum())
        self.place(ids, rng)

    def place(self, ids: np.ndarray, rng: np.random.Generator) -> None:
        """Build every env's current kind at its current level (random positions)."""
        mix, k = self.mix, ids.size
        half_w = mix.width / 2
        start = rng.uniform(*mix.start_x, k)
        kind = self.kind[ids]
        h, w = mix.stairs_at(self.level[ids])
        d = mix.difficulty(self.level[ids])
        self.height[ids], self.tread[ids] = h, w
        self.start[ids] = np.where(kind == KINDS.index("flat"), FAR_AWAY, start)
        self.grade[ids] = 0.4 * d
        stairs = ids[kind == KINDS.index("stairs")]
        others = ids[kind != KINDS.index("stairs")]
        self._hide(others, self._stairs)
        for j, g in enumerate(self._stairs):
            x0 = self.start[stairs] + j * self.tread[stairs]
            length = (
                self.tread[stairs]
                if j < mix.step_count - 1
                else np.full(stairs.size, mix.platform_length)
            )
            top = (j + 1) * self.height[stairs]
            self._place_box(
                stairs,
                g,
                x0,
                x0 + length,
                -half_w * np.ones(stairs.size),
                half_w * np.ones(stairs.size),
                top,
            )
        slopes = ids[kind == KINDS.index("slope")]
        self._hide(ids[kind != KINDS.index("slope")], [self._ramp, self._platform])
        self._place_ramp(slopes)
        discrete = ids[kind == KINDS.index("discrete")]
        self.boxes[ids, :, :2] = FAR_AWAY
        self._hide(ids[kind != KINDS.index("discrete")], self._obstacles)
        self._place_obstacles(discrete, rng)

    def _place_ramp(self, ids: np.ndarray) -> None:
        if ids.size == 0:
            return
        mix, half = self.mix, 0.05
        x0, length = self.start[ids], mix.ramp_length
        theta = np.arctan(self.grade[ids])
        top = length * self.grade[ids]
        # The ramp's top face runs from (x0, 0) to (x0 + L, L tan(theta)) (see module docs).
        cx = x0 + length / 2 + half * np.sin(theta)
        cz = top / 2 - half * np.cos(theta)
        self.geom_pos[ids, self._ramp] = np.stack([cx, np.zeros_like(cx), cz], 1)
        self.geom_size[ids, self._ramp] = np.stack(
            [length / (2 * np.cos(theta)), np.full_like(cx, mix.width / 2), np.full_like(cx, half)],
            1,
        )
        # Rotation about y by -theta raises the +x end.
        self.geom_quat[ids, self._ramp] = np.stack(
            [np.cos(-theta / 2), np.zeros_like(cx), np.sin(-theta / 2), np.zeros_like(cx)], 1
        )
        end = x0 + length
        half_w = np.full(ids.size, mix.width / 2)
        self._place_box(
            ids,
            self._platform,
            end,
            end + mix.platform_length,
            -half_w,
            half_w,
            top,
        )

    def _place_obstacles(self, ids: np.ndarray, rng: np.random.Generator) -> None:
        if ids.size == 0:
            return
        n, m = ids.size, self.mix.obstacle_count
        ax0, ax1, ay0, ay1 = OBSTACLE_AREA
        size = rng.uniform(*OBSTACLE_SIZE, (n, m, 2))
        x0 = rng.uniform(ax0, ax1 - size[..., 0])
        y0 = rng.uniform(ay0, ay1 - size[..., 1])
        d = self.mix.difficulty(self.level[ids])[:, None]
        top = rng.uniform(0.5, 1.0, (n, m)) * (0.05 + 0.15 * d)
        self.boxes[ids] = np.stack([x0, x0 + size[..., 0], y0, y0 + size[..., 1], top], axis=2)
        for j, g in enumerate(self._obstacles):
            b = self.boxes[ids, j]
            self._place_box(ids, g, b[:, 0], b[:, 1], b[:, 2], b[:, 3], b[:, 4])

    def set_stairs(
        self, ids: np.ndarray, height: np.ndarray, tread: np.ndarray, start: np.ndarray
    ) -> None:
        """Put explicit staircases in envs ``ids`` (for evaluation protocols) [m]."""
        bad = (height <= 0) | (height > MAX_STEP_HEIGHT) | (tread < MIN_TREAD) | (tread > MAX_TREAD)
        if np.any(bad):
            raise InvalidValueError(
                "step_height/tread",
                (float(height.max()), float(tread.max())),
                f"0 < h <= {MAX_STEP_HEIGHT} m and {MIN_TREAD} <= tread <= {MAX_TREAD} m",
            )
        placed = start != FAR_AWAY
        if np.any(placed & ((start < START_RANGE[0]) | (start > START_RANGE[1]))):
            raise InvalidValueError(
                "start",
                float(start[placed].max()),
                f"{START_RANGE[0]}..{START_RANGE[1]} m ahead",
                "or FAR_AWAY for flat ground",
            )
        self.kind[ids] = KINDS.index("stairs")
        rng = np.random.default_rng(0)
        self.place(ids, rng)  # hides the other kinds
        self.height[ids], self.tread[ids], self.start[ids] = height, tread, start
        mix, half_w = self.mix, np.full(ids.size, self.mix.width / 2)
        for j, g in enumerate(self._stairs):
            x0 = start + j * tread
            length = tread if j < mix.step_count - 1 else np.full(ids.size, mix.platform_length)
            self._place_box(ids, g, x0, x0 + length, -half_w, half_w, (j + 1) * height)

    # --- queries -------------------------------------------------------------------------
    @property
    def top_edge(self) -> np.ndarray:
        """End of each env's feature: last riser / ramp top / obstacle field end, x (N,) [m]."""
        stairs = self.start + (self.mix.step_count - 1) * self.tread
        ramp = self.start + self.mix.ramp_length
        kind = self.kind
        return np.select(
            [kind == 0, kind == 1, kind == 2],
            [stairs, ramp, np.full_like(ramp, OBSTACLE_AREA[1])],
            FAR_AWAY,
        )

    def height_at(
        self, x: np.ndarray, y: np.ndarray, rows: slice | np.ndarray = slice(None)
    ) -> np.ndarray:
        """Terrain height at world (x, y) for env rows ``rows``; x, y shaped (k, ...) [m].

        Each env's height comes from its own kind only (flat envs are 0).
        """
        env = np.arange(self.num_envs)[rows]
        out = np.zeros(x.shape)
        kind = self.kind[env]
        for code, fn in ((0, self._stairs_z), (1, self._slope_z), (2, self._discrete_z)):
            sel = np.flatnonzero(kind == code)
            if sel.size:
                out[sel] = fn(x[sel], y[sel], env[sel])
        return out

    def _stairs_z(self, x: np.ndarray, y: np.ndarray, env: np.ndarray) -> np.ndarray:
        mix, shape = self.mix, (-1,) + (1,) * (x.ndim - 1)
        start, h, w = (a[env].reshape(shape) for a in (self.start, self.height, self.tread))
        end = start + (mix.step_count - 1) * w + mix.platform_length
        level = np.clip(np.floor((x - start) / w) + 1.0, 0.0, mix.step_count)
        on = (x >= start) & (x <= end) & (np.abs(y) <= mix.width / 2)
        return np.where(on, level * h, 0.0)

    def _slope_z(self, x: np.ndarray, y: np.ndarray, env: np.ndarray) -> np.ndarray:
        mix, shape = self.mix, (-1,) + (1,) * (x.ndim - 1)
        start, grade = self.start[env].reshape(shape), self.grade[env].reshape(shape)
        top = mix.ramp_length * grade
        ramp = np.clip((x - start) / mix.ramp_length, 0.0, 1.0) * top
        end = start + mix.ramp_length + mix.platform_length
        on = (x >= start) & (x <= end) & (np.abs(y) <= mix.width / 2)
        return np.where(on, ramp, 0.0)

    def _discrete_z(self, x: np.ndarray, y: np.ndarray, env: np.ndarray) -> np.ndarray:
        boxes = self.boxes[env]
        bshape = (boxes.shape[0],) + (1,) * (x.ndim - 1) + (boxes.shape[1],)
        bx0, bx1, by0, by1, btop = (boxes[..., i].reshape(bshape) for i in range(5))
        xe, ye = x[..., None], y[..., None]
        hit = (xe >= bx0) & (xe <= bx1) & (ye >= by0) & (ye <= by1)
        return np.where(hit, btop, 0.0).max(axis=-1)

    def passed(self, ids: np.ndarray, x: np.ndarray, y: np.ndarray, margin: float) -> np.ndarray:
        """Whether bases at (x, y) [m] of envs ``ids`` went over their feature's end by ``margin``.

        Over, not around: the base must also be within the feature's width (|y| <= width / 2).
        Without that, policies that drifted sideways past a 3 m wide staircase counted as
        climbing it (measured: every "success" of a policy at 15 cm was at |y| = 3-9 m).
        """
        return (x > self.top_edge[ids] + margin) & (np.abs(y) <= self.mix.width / 2)

    def update_levels(
        self, ids: np.ndarray, x: np.ndarray, y: np.ndarray, promote_margin: float
    ) -> None:
        """Move envs ``ids`` up or down a level from where their episode ended (x, y, (k,)) [m].

        Promote when the base went over the feature's end by ``promote_margin``
        (:meth:`passed`); demote when it did not get a tread / half a ramp / 1.5 m into it; flat
        envs keep their level.
        """
        kind, start = self.kind[ids], self.start[ids]
        passed = self.passed(ids, x, y, promote_margin)
        shallow = np.select(
            [kind == 0, kind == 1, kind == 2],
            [start + self.tread[ids], start + self.mix.ramp_length / 2, np.full_like(x, 1.5)],
            -np.inf,
        )
        up = passed & (kind != KINDS.index("flat"))
        down = (x < shallow) & (kind != KINDS.index("flat"))
        self.level[ids] = np.clip(self.level[ids] + up - down, 0, self.mix.num_levels - 1)
