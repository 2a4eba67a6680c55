"""Per-env terrain for the batched env: staircases, smooth slopes, discrete obstacles, flat.

Every simulation holds the same few box geoms: ``step_count`` stair boxes, a ramp and its
platform, and ``obstacle_count`` obstacle boxes, compiled over the region a placement may occupy
and re-placed per simulation through the ``geom_pos``/``geom_size``/``geom_quat``
per-simulation fields; after each placement the world's collision bounds are fitted to the
boxes (:meth:`BatchTerrain.refresh_bounds`). An env uses one kind; the geoms of the other kinds
are moved ``FAR_AWAY``, where nothing collides with them.
Heights (height scan, wheel clearance, base height) come from the same numbers analytically.

Kinds and difficulty ``d = level / (num_levels - 1)`` (paper, Sec. III-A: 10 difficulty rows;
6 stairs, 2 slope (smooth and rough), 2 discrete columns of 10; rough slopes are not simulated
per env yet, their share goes to the smooth slope):

- ``stairs``: riser and tread linear from 8 cm / 50 cm to 20 cm / 28 cm (paper, Fig. 6);
- ``slope``: a ramp of grade ``0.4 d`` (legged_gym's slope range) up to a platform;
- ``discrete``: boxes 5 + 15 d cm high, 0.4-1.0 m wide, scattered ahead (legged_gym-like);
- ``flat``: nothing.

Two evaluation-only kinds (``EVAL_KINDS``) reuse those geoms; they are never drawn by
:meth:`BatchTerrain.sample` (not in the training mix) and are placed by their setters, until the
env's next reset draws a training kind again:

- ``open-stairs`` (:meth:`BatchTerrain.set_open_stairs`): the paper's open-gap stairs,
  :class:`models.terrain_shapes.OpenStairs` on the stair boxes: slab ``k`` is ``thickness``
  thick (default 4 cm) with its top at ``(k + 1) h`` and its front at ``start + k tread``
  (``tread`` is ``OpenStairs.going``), and ``tread - gap`` deep (default gap 5 cm: 0.25 m slabs
  at the protocol's 0.30 m, OpenStairs' defaults); the top landing is the stairs'
  ``platform_length`` deep (OpenStairs' own default is 1 m). Nothing below or between the
  slabs: from above, the gaps show the floor. Thickness and gap are per placement: the
  defaults are the paper's, for Tron1; ``learning.evaluation.Protocol.for_robot`` scales them
  to another robot (a 3 cm-wheel robot's lowest riser, 1.5 cm, is lower than a 4 cm slab
  may be).
- ``hole`` (:meth:`BatchTerrain.set_hole`): the paper's hole escape,
  :class:`models.terrain_shapes.Hole` (a square pit, default 1 m wide and 0.10 m deep) centred
  on the spawn point. The pit floor is the world floor (z = 0, where every env spawns), the
  ground around it four obstacle boxes ``depth`` high forming a ``HOLE_OUTER_WIDTH`` square:
  ``Hole(depth, width, HOLE_OUTER_WIDTH)`` shifted up by ``depth``. Depth and width are per
  placement (``Protocol.for_robot`` scales the width, ``learning.evaluation.robot_heights``
  the depth to another robot).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np

from models.errors import InvalidValueError
from models.terrain_shapes import Hole, OpenStairs

KINDS = ("stairs", "slope", "discrete", "flat")
#: Evaluation-only kinds, placed by their setters; their codes in ``BatchTerrain.kind`` follow
#: ``KINDS`` (4, 5).
EVAL_KINDS = ("open-stairs", "hole")
ALL_KINDS = KINDS + EVAL_KINDS
STAIRS, SLOPE, DISCRETE, FLAT, OPEN_STAIRS, HOLE = range(len(ALL_KINDS))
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
_OPEN, _HOLE = OpenStairs(), Hole()
#: Open stairs' slab thickness [m] (``OpenStairs.thickness``, 0.04 m).
OPEN_THICKNESS = _OPEN.thickness
#: Open stairs' gap from a slab's back to the next slab's front [m] (``OpenStairs.going -
#: OpenStairs.tread_depth``, 0.30 - 0.25 = 0.05 m).
OPEN_GAP = _OPEN.going - _OPEN.tread_depth
#: Default pit depth [m] and side [m] of the hole (``Hole.depth``, ``Hole.width``: 0.10, 1.0).
HOLE_DEPTH, HOLE_WIDTH = _HOLE.depth, _HOLE.width
#: Side of the square of ground around the pit [m]: the obstacle boxes' compiled y extent, the
#: largest square their compiled sizes hold (``Hole.outer_width`` defaults to 20 m).
HOLE_OUTER_WIDTH = OBSTACLE_AREA[3] - OBSTACLE_AREA[2]
#: Obstacle boxes a hole uses for its ground (ahead, behind, left, right of the pit).
HOLE_BOXES = 4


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
        top_to_random: An env that passes the top level moves to a uniformly random level
            (legged_gym's curriculum) instead of staying at the top, so the envs stay spread
            over the levels once the curriculum has climbed (False: stay, as runs made before
            this field).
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
    top_to_random: bool = False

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


def box_geom(name: str, x: tuple[float, float], half_y: float, top: float) -> ET.Element:
    """A terrain box geom over ``x`` [m], ``half_y`` [m] to each side, ``BOX_BOTTOM`` to ``top``.

    The env's terrain and the deploy scene's stairs (``learning.deploy_scene``) are built from it.
    """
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
    """Per-env terrain parameters and the geoms that realise them (see the module docstring).

    Per-env arrays (N,): ``kind`` (index into ``ALL_KINDS``), ``level``, ``start`` (first riser /
    ramp / first slab x; the hole's far edge) [m], ``height`` (riser, slab rise, or pit depth)
    [m], ``tread`` (riser to riser; slab front to front) [m], ``grade``, ``gap`` and
    ``thickness`` (open stairs) [m], ``hole_width`` [m]; ``boxes`` (N, obstacle_count, 5) holds
    the obstacle boxes (discrete obstacles, the hole's ground) as x0, x1, y0, y1, top [m].
    """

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
        self.gap = np.full(n, OPEN_GAP)
        self.thickness = np.full(n, OPEN_THICKNESS)
        self.hole_width = np.full(n, HOLE_WIDTH)
        self.boxes = np.zeros((n, self.mix.obstacle_count, 5))  # x0, x1, y0, y1, top
        self.boxes[:, :, :2] = FAR_AWAY

    # --- model ---------------------------------------------------------------------------
    def geoms(self) -> list[ET.Element]:
        """The MJCF geoms, each compiled over every placement it may take."""
        mix, out = self.mix, []
        for k in range(mix.step_count):
            length = MAX_TREAD if k < mix.step_count - 1 else mix.platform_length
            x = (START_RANGE[0] + k * MIN_TREAD, START_RANGE[1] + k * MAX_TREAD + length)
            out.append(box_geom(f"{PREFIX}stair_{k}", x, mix.width / 2, (k + 1) * MAX_STEP_HEIGHT))
        top = MAX_RAMP_LENGTH * MAX_GRADE
        ramp_x = (START_RANGE[0] - 0.5, START_RANGE[1] + MAX_RAMP_LENGTH + 0.5)
        ramp = box_geom(f"{PREFIX}ramp", ramp_x, mix.width / 2, top + 0.5)
        # A non-identity compiled rotation: MuJoCo marks an unrotated geom "same rotation as its
        # body" and would then ignore the per-simulation geom_quat the ramp needs.
        ramp.set("quat", "1 0 -0.001 0")
        out.append(ramp)
        plat_x = (START_RANGE[0], START_RANGE[1] + MAX_RAMP_LENGTH + mix.platform_length)
        out.append(box_geom(f"{PREFIX}platform", plat_x, mix.width / 2, top))
        x0, x1, y0, y1 = OBSTACLE_AREA
        for k in range(mix.obstacle_count):
            box = box_geom(f"{PREFIX}obstacle_{k}", (x0, x1), (y1 - y0) / 2, MAX_OBSTACLE_HEIGHT)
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
        # The world body's bounding-volume tree: its leaves for our boxes, and every inner node
        # deepest first, so a node's box is the union of its children's, already refreshed.
        start, count = model.body_bvhadr[0], model.body_bvhnum[0]
        nodes = np.arange(start, start + count)
        leaf = model.bvh_child[nodes, 0] < 0
        ours = {*self._stairs, self._ramp, self._platform, *self._obstacles}
        self._bvh_leaves = np.array(
            [n for n in nodes[leaf] if model.bvh_nodeid[n] in ours], dtype=np.int64
        )
        self._bvh_geoms = model.bvh_nodeid[self._bvh_leaves].astype(np.int64)
        inner = nodes[~leaf]
        depth = model.bvh_depth[inner]
        # Inner nodes grouped by depth, deepest first: one vectorised union per depth.
        self._bvh_levels = [
            (inner[depth == d], model.bvh_child[inner[depth == d]].astype(np.int64))
            for d in sorted(set(depth.tolist()), reverse=True)
        ]
        # The same, flattened for the compiled fit (a node after its children).
        levels = self._bvh_levels or [(np.zeros(0, np.int64), np.zeros((0, 2), np.int64))]
        self._bvh_inner = np.concatenate([lv for lv, _ in levels]).astype(np.int64)
        self._bvh_children = np.concatenate([ch for _, ch in levels]).astype(np.int64)
        self.bvh_aabb = batch.expand("bvh_aabb")
        self.refresh_bounds(np.arange(self.num_envs))

    def refresh_bounds(self, ids: np.ndarray) -> None:
        """Fit the world's collision bounds of envs ``ids`` to where their boxes are now.

        The world body's bounding-volume tree (``bvh_aabb``, per simulation) is what MuJoCo's
        midphase prunes with. Compiled, it is loose over the stairs (every wheel met every stair
        box in the narrow phase: 19.6 of 33 us per physics step, 6.7 of 23 us fitted) and wrong
        for the hole, whose ring of boxes lies outside the obstacles' compiled region (their
        walls did not collide where x < 0.8 m). Each leaf becomes its box's axis-aligned bounds
        plus ``BOUND_PAD``, each inner node the union of its children; nodes above the floor
        plane stay infinite. Every placement method calls this, and so must whoever overwrites
        ``bvh_aabb`` (``DomainRandomizer.sample`` writes the compiled ones back after
        ``mj_setConst``; :meth:`learning.env.ClimbEnv._reset_envs` calls this next).
        """
        from learning.kernels import fit_bounds

        ids = np.asarray(ids, dtype=np.int64)
        if ids.size == 0:
            return
        fit_bounds(
            ids,
            self.geom_pos,
            self.geom_size,
            self.geom_quat,
            self._bvh_leaves,
            self._bvh_geoms,
            self._bvh_inner,
            self._bvh_children,
            BOUND_PAD,
            self.bvh_aabb,
        )

    def _refresh_bounds_reference(self, ids: np.ndarray) -> None:
        """:meth:`refresh_bounds` as numpy expressions (the definition; for tests)."""
        ids = np.asarray(ids, dtype=np.int64)
        if ids.size == 0:
            return
        g = self._bvh_geoms
        pos, size, quat = (
            self.geom_pos[ids][:, g],
            self.geom_size[ids][:, g],
            self.geom_quat[ids][:, g],
        )
        half = np.einsum("kgij,kgj->kgi", np.abs(_rotation(quat)), size) + BOUND_PAD
        aabb = self.bvh_aabb
        aabb[ids[:, None], self._bvh_leaves] = np.concatenate([pos, half], axis=-1)
        rows = ids[:, None]
        for level, children in self._bvh_levels:
            ca, cb = aabb[rows, children[:, 0]], aabb[rows, children[:, 1]]
            lo = np.minimum(ca[..., :3] - ca[..., 3:], cb[..., :3] - cb[..., 3:])
            hi = np.maximum(ca[..., :3] + ca[..., 3:], cb[..., :3] + cb[..., 3:])
            aabb[rows, level] = np.concatenate([(lo + hi) / 2, (hi - lo) / 2], axis=-1)

    def _place_box(
        self, ids: np.ndarray, geom: int | list[int], x0, x1, y0, y1, top, bottom=BOX_BOTTOM
    ) -> None:
        """Axis-aligned boxes ``geom`` of envs ``ids``: bounds (k,) for one geom, (k, J) for J."""
        geoms = np.atleast_1d(np.asarray(geom, dtype=np.int64))
        k, j = np.asarray(ids).size, geoms.size
        if k == 0:
            return
        rows, cols = np.asarray(ids)[:, None], geoms[None, :]

        def table(a, b, c):
            out = np.empty((k, j, 3))
            for axis, value in enumerate((a, b, c)):
                out[..., axis] = np.reshape(value, (k, -1)) if np.ndim(value) else value
            return out

        self.geom_pos[rows, cols] = table((x0 + x1) / 2, (y0 + y1) / 2, (top + bottom) / 2)
        self.geom_size[rows, cols] = table((x1 - x0) / 2, (y1 - y0) / 2, (top - bottom) / 2)
        self.geom_quat[rows, cols] = [1.0, 0.0, 0.0, 0.0]

    def _hide(self, ids: np.ndarray, geoms: list[int]) -> None:
        for g in geoms:
            self.geom_pos[ids, g] = [FAR_AWAY, 0.0, 0.0]

    # --- placement -----------------------------------------------------------------------
    def sample(self, ids: np.ndarray, rng: np.random.Generator, refresh: bool = True) -> None:
        """Draw a kind for envs ``ids`` and place it at their current levels.

        ``refresh=False`` leaves the collision bounds to the caller (:meth:`refresh_bounds`),
        for one that overwrites them next anyway (the env's reset).
        """
        weights = np.asarray(self.mix.weights, float)
        self.kind[ids] = rng.choice(len(KINDS), size=ids.size, p=weights / weights.sum())
        self.place(ids, rng, refresh)

    def place(self, ids: np.ndarray, rng: np.random.Generator, refresh: bool = True) -> None:
        """Build every env's current kind at its current level (random positions).

        ``refresh``: as in :meth:`sample`.
        """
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
        if stairs.size:
            x0, length, top = self._stair_boxes(
                self.start[stairs], self.tread[stairs], self.height[stairs], self.tread[stairs]
            )
            self._place_box(stairs, self._stairs, x0, x0 + length, -half_w, half_w, top)
        slopes = ids[kind == KINDS.index("slope")]
        self._hide(ids[kind != KINDS.index("slope")], [self._ramp, self._platform])
        self._place_ramp(slopes)
        discrete = ids[kind == KINDS.index("discrete")]
        self.boxes[ids, :, :2] = FAR_AWAY
        self._hide(ids[kind != KINDS.index("discrete")], self._obstacles)
        self._place_obstacles(discrete, rng)
        if refresh:
            self.refresh_bounds(ids)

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
        b = self.boxes[ids]
        self._place_box(ids, self._obstacles, *(b[..., i] for i in range(5)))

    def set_stairs(
        self, ids: np.ndarray, height: np.ndarray, tread: np.ndarray, start: np.ndarray
    ) -> None:
        """Put explicit staircases in envs ``ids`` (for evaluation protocols) [m]."""
        _check_staircase(height, tread, start)
        self._place_staircase(np.asarray(ids), STAIRS, height, tread, start, tread, None)

    def _place_staircase(
        self,
        ids: np.ndarray,
        kind: int,
        height: np.ndarray,
        tread: np.ndarray,
        start: np.ndarray,
        depth: np.ndarray,
        thickness: np.ndarray | None,
    ) -> None:
        """Place stair box ``j`` of envs ``ids`` (and record the kind and its numbers).

        Front at ``start + j tread``, ``depth`` deep (the last one ``platform_length``), top at
        ``(j + 1) height``, down to ``BOX_BOTTOM`` or, with ``thickness``, a slab that thick.
        """
        self.kind[ids] = kind
        self.place(ids, np.random.default_rng(0), refresh=False)  # hides the other kinds' geoms
        self.height[ids], self.tread[ids], self.start[ids] = height, tread, start
        half_w = self.mix.width / 2
        x0, length, top = self._stair_boxes(start, tread, height, depth)
        bottom = BOX_BOTTOM if thickness is None else top - np.reshape(thickness, (-1, 1))
        self._place_box(ids, self._stairs, x0, x0 + length, -half_w, half_w, top, bottom)
        self.refresh_bounds(ids)

    def _stair_boxes(
        self, start: np.ndarray, tread: np.ndarray, height: np.ndarray, depth: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Front x, length and top (k, step_count) [m] of every stair box of k staircases."""
        mix, k = self.mix, np.size(start)
        j = np.arange(mix.step_count)[None, :]
        x0 = np.reshape(start, (k, 1)) + j * np.reshape(tread, (k, 1))
        length = np.empty((k, mix.step_count))
        length[:, :-1] = np.reshape(np.broadcast_to(depth, (k,)), (k, 1))
        length[:, -1] = mix.platform_length
        top = (j + 1) * np.reshape(height, (k, 1))
        return x0, length, top

    def set_open_stairs(
        self,
        ids: np.ndarray,
        height: np.ndarray,
        tread: np.ndarray,
        start: np.ndarray,
        gap: np.ndarray | float = OPEN_GAP,
        thickness: np.ndarray | float = OPEN_THICKNESS,
    ) -> None:
        """Put open-gap stairs in envs ``ids`` (evaluation only; see the module docstring).

        Args:
            ids: Envs (k,).
            height: Rise from one slab top to the next (k,) [m].
            tread: Slab front to slab front (k,) [m] (``OpenStairs.going``).
            start: First slab's front edge x (k,) [m], or ``FAR_AWAY``.
            gap: Open gap between a slab's back and the next slab's front, (k,) or one value
                [m]; the slabs are ``tread - gap`` deep (``OpenStairs.tread_depth``).
            thickness: Slab thickness, (k,) or one value [m] (``OpenStairs.thickness``).

        Raises:
            InvalidValueError: Height or tread outside the stair geoms' range, start out of
                range, ``gap`` not in [0, tread), ``thickness`` not in (0, height].
        """
        ids = np.asarray(ids)
        height, tread, start = (np.asarray(a, float) for a in (height, tread, start))
        gap = np.broadcast_to(np.asarray(gap, float), ids.shape)
        thickness = np.broadcast_to(np.asarray(thickness, float), ids.shape)
        _check_staircase(height, tread, start)
        if np.any((gap < 0) | (gap >= tread)):
            raise InvalidValueError(
                "gap", float(gap.max()), "0 <= gap < tread m", "the slabs are tread - gap deep"
            )
        bad = ~((thickness > 0) & (thickness <= height))
        if np.any(bad):
            rise = float(np.broadcast_to(height, bad.shape)[bad][0])
            raise InvalidValueError(
                "thickness",
                float(thickness[bad][0]),
                f"0 < thickness <= step height m (here {rise:g} m)",
                "a slab is at most its rise: thinner slabs (Protocol.open_thickness; "
                "Protocol.for_robot scales Tron1's 4 cm to a robot's wheel) or higher steps",
            )
        self._place_staircase(ids, OPEN_STAIRS, height, tread, start, tread - gap, thickness)
        self.gap[ids], self.thickness[ids] = gap, thickness

    def set_hole(
        self, ids: np.ndarray, depth: np.ndarray | float, width: np.ndarray | float = HOLE_WIDTH
    ) -> None:
        """Put envs ``ids`` in a square pit centred on their spawn point (evaluation only).

        The pit floor is the world floor; the ground around it is raised by ``depth`` over a
        ``HOLE_OUTER_WIDTH`` square (see the module docstring).

        Args:
            ids: Envs (k,).
            depth: Pit depth, (k,) or one value [m] (paper: 0.10 m).
            width: Side of the square pit, (k,) or one value [m] (``Hole.width``, 1 m).

        Raises:
            InvalidValueError: ``depth`` not in (0, MAX_OBSTACLE_HEIGHT], ``width`` not in
                (0, HOLE_OUTER_WIDTH), or fewer than ``HOLE_BOXES`` obstacle boxes.
        """
        ids = np.asarray(ids)
        depth = np.broadcast_to(np.asarray(depth, float), ids.shape)
        width = np.broadcast_to(np.asarray(width, float), ids.shape)
        if self.mix.obstacle_count < HOLE_BOXES:
            raise InvalidValueError(
                "obstacle_count",
                self.mix.obstacle_count,
                f">= {HOLE_BOXES} for a hole",
                "the ground around the pit is made of obstacle boxes",
            )
        if np.any((depth <= 0) | (depth > MAX_OBSTACLE_HEIGHT)):
            raise InvalidValueError(
                "depth", float(depth.max()), f"0 < depth <= {MAX_OBSTACLE_HEIGHT} m"
            )
        if np.any((width <= 0) | (width >= HOLE_OUTER_WIDTH)):
            raise InvalidValueError(
                "width", float(width.max()), f"0 < width < {HOLE_OUTER_WIDTH} m (the ground around)"
            )
        self.kind[ids] = HOLE
        # Hides every geom and clears the boxes.
        self.place(ids, np.random.default_rng(0), refresh=False)
        a, b = width / 2, np.full(ids.size, HOLE_OUTER_WIDTH / 2)
        self.height[ids], self.hole_width[ids], self.start[ids] = depth, width, a
        ring = [(a, b, -b, b), (-b, -a, -b, b), (-a, a, a, b), (-a, a, -b, -a)]
        for j, (x0, x1, y0, y1) in enumerate(ring):
            self.boxes[ids, j] = np.stack([x0, x1, y0, y1, depth], axis=1)
            self._place_box(ids, self._obstacles[j], x0, x1, y0, y1, depth)
        self.refresh_bounds(ids)

    # --- queries -------------------------------------------------------------------------
    @property
    def top_edge(self) -> np.ndarray:
        """End of each env's feature, x (N,) [m].

        The last riser / ramp top / obstacle field end; open stairs: the top landing's front
        edge; hole: the pit's far edge.
        """
        stairs = self.start + (self.mix.step_count - 1) * self.tread
        ramp = self.start + self.mix.ramp_length
        kind = self.kind
        return np.select(
            [kind == STAIRS, kind == SLOPE, kind == DISCRETE, kind == OPEN_STAIRS, kind == HOLE],
            [stairs, ramp, np.full_like(ramp, OBSTACLE_AREA[1]), stairs, self.hole_width / 2],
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
        for code, fn in (
            (STAIRS, self._stairs_z),
            (SLOPE, self._slope_z),
            (DISCRETE, self._discrete_z),
            (OPEN_STAIRS, self._open_stairs_z),
            (HOLE, self._discrete_z),  # the hole's ground is obstacle boxes
        ):
            sel = np.flatnonzero(kind == code)
            if sel.size:
                out[sel] = fn(x[sel], y[sel], env[sel])
        return out

    def state_heights(
        self, rows: np.ndarray, base_xy: np.ndarray, wheel_xy: np.ndarray, base_quat: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`height_at` under the base, the wheels and the 77 scan points, in one call.

        Args:
            rows: (k,) env indices.
            base_xy: (k, 2) base x, y [m].
            wheel_xy: (k, 2, 2) wheel centres' x, y [m].
            base_quat: (k, 4) base orientations (w, x, y, z); the scan turns with their yaw.

        Returns:
            base (k,), wheels (k, 2) and scan (k, 77) heights [m], bitwise equal to
            :meth:`height_at` at those points (:func:`learning.observations.scan_points`).
        """
        from learning.kernels import terrain_heights
        from learning.observations import GRID_X, GRID_Y, scan_yaw

        c, s = scan_yaw(base_quat)
        return terrain_heights(
            np.ascontiguousarray(rows, dtype=np.int64),
            *self._kernel_arrays(),
            np.ascontiguousarray(base_xy, dtype=float),
            np.ascontiguousarray(wheel_xy, dtype=float),
            c,
            s,
            GRID_X,
            GRID_Y,
            *self._kernel_sizes(),
        )

    def closing_speed(
        self, rows: np.ndarray, centre: np.ndarray, vel: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        """How fast points close on this terrain's nearest surface (k,) [m/s], >= 0.

        The terrain is read as :meth:`height_at` columns at ``centre`` x + ``offsets`` in the
        world x-z plane through each centre: a column lower than the centre offers its top, a
        higher one its face at the centre's height. The nearest such point gives the normal n
        (from the surface to the centre) and the speed is max(0, -vel . n); a centre on the
        surface itself (no direction) gives its whole speed. Compiled
        (:func:`learning.kernels.closing_speed`); :meth:`_closing_speed_reference` is the numpy
        definition.

        Args:
            rows: (k,) env indices.
            centre: (k, 3) points [m].
            vel: (k, 3) their velocities [m/s].
            offsets: (P,) x offsets of the columns read [m].
        """
        from learning.kernels import closing_speed

        return closing_speed(
            np.ascontiguousarray(rows, dtype=np.int64),
            np.ascontiguousarray(centre, dtype=float),
            np.ascontiguousarray(vel, dtype=float),
            *self._kernel_arrays(),
            np.ascontiguousarray(offsets, dtype=float),
            *self._kernel_sizes(),
        )

    def _closing_speed_reference(
        self, rows: np.ndarray, centre: np.ndarray, vel: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        """The numpy definition of :meth:`closing_speed`."""
        c, v = centre, vel
        x = c[:, :1] + offsets[None, :]
        z = self.height_at(x, np.repeat(c[:, 1:2], offsets.size, axis=1), rows)
        dz = c[:, 2:3] - np.minimum(z, c[:, 2:3])
        dx = c[:, :1] - x
        nearest = np.argmin(dx**2 + dz**2, axis=1)
        k = np.arange(rows.size)
        n = np.stack([dx[k, nearest], dz[k, nearest]], axis=1)
        norm = np.linalg.norm(n, axis=1)
        closing = -(v[:, 0] * n[:, 0] + v[:, 2] * n[:, 1]) / np.maximum(norm, 1e-12)
        return np.where(norm > 1e-9, np.maximum(closing, 0.0), np.linalg.norm(v, axis=1))

    def _kernel_arrays(self) -> tuple[np.ndarray, ...]:
        """The per-env arrays :mod:`learning.kernels`' terrain loops take, in their order."""
        return (self.kind, self.start, self.height, self.tread, self.gap, self.grade, self.boxes)

    def _kernel_sizes(self) -> tuple[int, float, float, float]:
        """The mix's sizes :mod:`learning.kernels`' terrain loops take, in their order."""
        mix = self.mix
        return (mix.step_count, mix.platform_length, mix.width, mix.ramp_length)

    def _stairs_z(self, x: np.ndarray, y: np.ndarray, env: np.ndarray) -> np.ndarray:
        mix, shape = self.mix, (-1,) + (1,) * (x.ndim - 1)
        start, h, w = (a[env].reshape(shape) for a in (self.start, self.height, self.tread))
        end = start + (mix.step_count - 1) * w + mix.platform_length
        level = np.clip(np.floor((x - start) / w) + 1.0, 0.0, mix.step_count)
        on = (x >= start) & (x <= end) & (np.abs(y) <= mix.width / 2)
        return np.where(on, level * h, 0.0)

    def _open_stairs_z(self, x: np.ndarray, y: np.ndarray, env: np.ndarray) -> np.ndarray:
        """Slab tops seen from above (``OpenStairs.height``): the floor (0) in the gaps."""
        mix, shape = self.mix, (-1,) + (1,) * (x.ndim - 1)
        start, h, w, gap = (
            a[env].reshape(shape) for a in (self.start, self.height, self.tread, self.gap)
        )
        last = mix.step_count - 1
        k = np.floor((x - start) / w)  # the slab whose front is at or behind x
        kc = np.clip(k, 0.0, last)
        back = start + kc * w + np.where(kc == last, mix.platform_length, w - gap)
        on = (k >= 0) & (x <= back) & (np.abs(y) <= mix.width / 2)
        return np.where(on, (kc + 1.0) * h, 0.0)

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

        Over, not around: the base must also be within the feature's width (|y| <= width / 2;
        for a hole the pit's width: out over its far edge). Without that, policies that drifted
        sideways past a 3 m wide staircase counted as climbing it (measured: every "success" of
        a policy at 15 cm was at |y| = 3-9 m).
        """
        half = np.where(self.kind[ids] == HOLE, self.hole_width[ids] / 2, self.mix.width / 2)
        return (x > self.top_edge[ids] + margin) & (np.abs(y) <= half)

    def update_levels(
        self,
        ids: np.ndarray,
        x: np.ndarray,
        y: np.ndarray,
        promote_margin: float,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Move envs ``ids`` up or down a level from where their episode ended (x, y, (k,)) [m].

        Promote when the base went over the feature's end by ``promote_margin``
        (:meth:`passed`); demote when it did not get a tread / half a ramp / 1.5 m into it; flat
        envs and the evaluation-only kinds keep their level. With
        ``TerrainConfig.top_to_random``, an env that passes the top level draws a level from
        ``rng`` instead (uniform over all levels).

        Raises:
            InvalidValueError: ``top_to_random`` without ``rng``.

        Returns:
            (k,) bool: the envs of ``ids`` that passed their feature (promoted or at the top).
        """
        kind, start = self.kind[ids], self.start[ids]
        passed = self.passed(ids, x, y, promote_margin)
        shallow = np.select(
            [kind == STAIRS, kind == SLOPE, kind == DISCRETE],
            [start + self.tread[ids], start + self.mix.ramp_length / 2, np.full_like(x, 1.5)],
            -np.inf,
        )
        learns = (kind != FLAT) & (kind < len(KINDS))
        up = passed & learns
        down = (x < shallow) & learns
        top = self.mix.num_levels - 1
        level = self.level[ids]
        self.level[ids] = np.clip(level + up - down, 0, top)
        if self.mix.top_to_random:
            if rng is None:
                raise InvalidValueError("rng", None, "a generator with top_to_random")
            again = ids[up & (level == top)]
            self.level[again] = rng.integers(0, top + 1, again.size)
        return up


#: Slack added to every fitted box bound [m]. Measured against the compiled bounds on one
#: protocol climb (32 envs x 400 policy steps, each compared over its 4 physics steps): exact
#: bounds missed a base-on-stair contact in 146 checks, 1 cm in 24, 5 cm in none; 10 cm gives
#: bitwise-equal climbs and training-mix rollouts (tests/learning/test_terrain_batch.py).
BOUND_PAD = 0.10


def _rotation(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4), MuJoCo's (w, x, y, z)."""
    w, x, y, z = np.moveaxis(quat / np.linalg.norm(quat, axis=-1, keepdims=True), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _check_staircase(height: np.ndarray, tread: np.ndarray, start: np.ndarray) -> None:
    """Raise unless riser / tread [m] fit the stair geoms and ``start`` is in ``START_RANGE``."""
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
