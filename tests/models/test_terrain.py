"""Terrains: exact geometry, analytic heights equal MuJoCo ray casts, the grid, errors, plots."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from ctbc_hybrid.terrain_plot import plot_grid, plot_terrain
from models.errors import InvalidValueError, UnknownNameError
from models.terrain import (
    TERRAIN_KINDS,
    DiscreteObstacles,
    Flat,
    Hole,
    OpenStairs,
    RoughSlope,
    Slope,
    Stairs,
    Terrain,
    terrain_from_name,
)
from models.terrain_grid import PAPER_COLUMNS, CurriculumGrid
from models.terrain_mjcf import terrain_elements, terrain_mjcf, terrain_primitives

EPS = 1e-7  # offset from an edge when probing either side of it [m]
TOL = 1e-6  # analytic height vs MuJoCo ray cast [m]

TERRAINS: dict[str, Terrain] = {
    "flat": Flat(),
    "slope": Slope(angle=0.3, start_x=0.7, length=2.5, width=3.0, platform_length=1.5),
    "slope-flat": Slope(angle=0.0),
    "slope-short-top": Slope(angle=1.2, length=0.5, platform_length=0.02),
    "rough-slope": RoughSlope(angle=0.25, noise_amplitude=0.05, cell=0.13, seed=3, width=2.9),
    "rough-flat": RoughSlope(angle=0.0, noise_amplitude=0.02, cell=0.1, length=1.0, width=1.0),
    "stairs": Stairs(step_height=0.15, tread=0.28, count=6, start_x=1.2, width=2.0),
    "one-step": Stairs(step_height=0.2, tread=0.3, count=1, start_x=0.0, platform_length=0.5),
    "open-stairs": OpenStairs(0.18, going=0.32, tread_depth=0.22, thickness=0.05, count=4),
    "open-stairs-closed": OpenStairs(0.1, going=0.3, tread_depth=0.3, thickness=0.1, count=3),
    "discrete": DiscreteObstacles(count=12, min_size=0.3, max_size=1.2, seed=5),
    "hole": Hole(depth=0.1, width=0.8, outer_width=4.0),
}


class RayCaster:
    """Downward ray casts on a compiled model, restricted to geom group 0."""

    def __init__(self, xml: str) -> None:
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self.data)
        self.group = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
        self.geom = np.zeros(1, dtype=np.int32)

    def heights(self, x: np.ndarray, y: np.ndarray, top: float = 10.0) -> np.ndarray:
        out = np.full(np.shape(x), np.nan)
        down = np.array([0.0, 0.0, -1.0])
        for i, (xi, yi) in enumerate(zip(np.ravel(x), np.ravel(y), strict=True)):
            start = np.array([xi, yi, top])
            dist = mujoco.mj_ray(self.model, self.data, start, down, self.group, 1, -1, self.geom)
            out.flat[i] = top - dist if dist >= 0.0 else np.nan
        return out


def near_vertical_edge(height, x: np.ndarray, y: np.ndarray, e: float = 1e-6) -> np.ndarray:
    """True where the surface jumps (a riser or box side) within e of the point."""
    jump_x = np.abs(height(x + e, y) - height(x - e, y)) > 1e-4
    jump_y = np.abs(height(x, y + e) - height(x, y - e)) > 1e-4
    return jump_x | jump_y


@pytest.fixture(scope="module")
def casters() -> dict[str, RayCaster]:
    return {name: RayCaster(terrain_mjcf(t)) for name, t in TERRAINS.items()}


@pytest.mark.parametrize("name", list(TERRAINS))
def test_height_equals_mujoco_ray_cast(name: str, casters: dict[str, RayCaster]) -> None:
    terrain = TERRAINS[name]
    x0, x1, y0, y1 = terrain.bounds
    rng = np.random.default_rng(list(TERRAINS).index(name))
    x, y = rng.uniform(x0, x1, 400), rng.uniform(y0, y1, 400)
    keep = ~near_vertical_edge(terrain.height, x, y)
    assert keep.sum() > 350
    ray = casters[name].heights(x[keep], y[keep])
    np.testing.assert_allclose(ray, terrain.height(x[keep], y[keep]), rtol=0.0, atol=TOL)


def test_stair_risers_exactly_where_specified(casters: dict[str, RayCaster]) -> None:
    stairs = TERRAINS["stairs"]
    assert isinstance(stairs, Stairs)
    h, ray = stairs.step_height, casters["stairs"]
    risers = np.array(stairs.riser_x)
    np.testing.assert_allclose(risers, 1.2 + 0.28 * np.arange(6), rtol=0.0, atol=1e-12)
    before, after = stairs.height(risers - EPS, 0.3), stairs.height(risers + EPS, 0.3)
    np.testing.assert_allclose(before, h * np.arange(6), rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(after, h * np.arange(1, 7), rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(ray.heights(risers - EPS, 0.3 + 0 * risers), before, atol=TOL)
    np.testing.assert_allclose(ray.heights(risers + EPS, 0.3 + 0 * risers), after, atol=TOL)
    assert stairs.top_x == risers[-1] and stairs.top_height == pytest.approx(0.9, abs=1e-12)
    # Platform end and the side edges.
    probe_x = np.array([stairs.end_x - EPS, stairs.end_x + EPS, 2.0, 2.0])
    probe_y = np.array([0.0, 0.0, 1.0 - EPS, 1.0 + EPS])
    expect = np.array([0.9, 0.0, stairs.height(2.0, 0.0), 0.0])
    np.testing.assert_allclose(stairs.height(probe_x, probe_y), expect, atol=1e-12)
    np.testing.assert_allclose(ray.heights(probe_x, probe_y), expect, atol=TOL)
    assert stairs.height(1.2 - 1.0, 0.0) == 0.0
    assert len(terrain_primitives(stairs)) == stairs.count + 1  # boxes + ground


def test_open_stair_gaps_exactly_where_specified(casters: dict[str, RayCaster]) -> None:
    stairs = TERRAINS["open-stairs"]
    assert isinstance(stairs, OpenStairs)
    ray = casters["open-stairs"]
    for k, (front, back, top) in enumerate(stairs.slabs):
        assert front == pytest.approx(1.0 + 0.32 * k, abs=1e-12)
        depth = stairs.platform_length if k == stairs.count - 1 else 0.22
        assert back - front == pytest.approx(depth, abs=1e-12)
        assert top == pytest.approx(0.18 * (k + 1), abs=1e-12)
        x = np.array([front - EPS, front + EPS, back - EPS, back + EPS])
        expect = np.array([0.0, top, top, 0.0])
        np.testing.assert_allclose(stairs.height(x, 0.0), expect, atol=1e-12)
        np.testing.assert_allclose(ray.heights(x, np.zeros(4)), expect, atol=TOL)
    # Abutting slabs (tread_depth == going): no gap, each edge shows the upper slab.
    closed = TERRAINS["open-stairs-closed"]
    x = np.array([s[0] for s in closed.slabs[1:]])  # type: ignore[union-attr]
    np.testing.assert_allclose(closed.height(x - EPS, 0.0), [0.1, 0.2], atol=1e-12)
    np.testing.assert_allclose(closed.height(x + EPS, 0.0), [0.2, 0.3], atol=1e-12)


def test_hole_depth_and_edges(casters: dict[str, RayCaster]) -> None:
    hole, ray = TERRAINS["hole"], casters["hole"]
    a = 0.4
    x = np.array([0.0, a - EPS, a + EPS, -a + EPS, -a - EPS, 0.0, 0.0, 1.9, 2.1])
    y = np.array([0.0, 0.0, 0.0, 0.3, 0.3, a - EPS, -a - EPS, 1.9, 0.0])
    expect = np.array([-0.1, -0.1, 0.0, -0.1, 0.0, -0.1, 0.0, 0.0, -0.1])
    np.testing.assert_allclose(hole.height(x, y), expect, atol=1e-12)
    np.testing.assert_allclose(ray.heights(x, y), expect, atol=TOL)


def test_slope_surface(casters: dict[str, RayCaster]) -> None:
    slope = TERRAINS["slope"]
    assert isinstance(slope, Slope)
    x = np.array([0.7 - EPS, 0.7 + 1.0, slope.top_x - EPS, slope.top_x + 0.5, slope.end_x + EPS])
    expect = np.array([0.0, math.tan(0.3), slope.top_height, slope.top_height, 0.0])
    np.testing.assert_allclose(slope.height(x, 0.0), expect, atol=1e-12)
    np.testing.assert_allclose(casters["slope"].heights(x, np.zeros(5)), expect, atol=TOL)
    assert slope.top_height == pytest.approx(2.5 * math.tan(0.3), abs=1e-12)


def test_rough_slope_bumps_on_the_slope() -> None:
    rough = TERRAINS["rough-slope"]
    assert isinstance(rough, RoughSlope)
    nrow, ncol = rough.grid_shape
    assert (rough.end_x - rough.start_x) / (ncol - 1) <= rough.cell
    assert rough.width / (nrow - 1) <= rough.cell
    xv = np.linspace(rough.start_x, rough.end_x, ncol)
    yv = np.linspace(-0.5 * rough.width, 0.5 * rough.width, nrow)
    at_vertices = rough.height(xv[None, :], yv[:, None])
    smooth = Slope(rough.angle, rough.start_x, rough.length, rough.width, rough.platform_length)
    bumps = at_vertices - smooth.height(np.clip(xv, None, smooth.end_x - 1e-9)[None, :], 0.0)
    assert bumps.min() >= -1e-6 and bumps.max() <= rough.noise_amplitude + 1e-6
    assert bumps[1:-1, 1:-1].std() > 0.2 * rough.noise_amplitude
    np.testing.assert_allclose(bumps[[0, -1], :], 0.0, atol=1e-6)  # borders meet the slope
    assert RoughSlope(seed=3).height(2.0, 0.1) == RoughSlope(seed=3).height(2.0, 0.1)
    assert RoughSlope(seed=3).height(2.0, 0.1) != RoughSlope(seed=4).height(2.0, 0.1)


def test_rough_slope_collisions_see_the_same_triangles() -> None:
    """A tiny sphere 1 cm above the surface is 1 cm * n_z from it, inside every triangle."""
    rough = TERRAINS["rough-slope"]
    assert isinstance(rough, RoughSlope)
    host = ET.fromstring(
        '<mujoco><worldbody><body name="probe"><freejoint/>'
        '<geom name="probe" type="sphere" size="0.001" margin="0.015"/></body></worldbody></mujoco>'
    )
    parts = terrain_elements(rough, include_ground=False)
    ET.SubElement(host, "asset").extend(parts.assets)
    host.find("worldbody").extend(parts.geoms)  # type: ignore[union-attr]
    model = mujoco.MjModel.from_xml_string(ET.tostring(host, encoding="unicode"))
    data = mujoco.MjData(model)
    nrow, ncol = rough.grid_shape
    rng = np.random.default_rng(7)
    u, v = rng.uniform(0, ncol - 1, 400), rng.uniform(0, nrow - 1, 400)
    fu, fv = u % 1.0, v % 1.0
    interior = np.minimum.reduce([fu, 1 - fu, fv, 1 - fv, np.abs(fu - fv)]) > 0.15
    x = rough.start_x + u[interior] * (rough.end_x - rough.start_x) / (ncol - 1)
    y = -0.5 * rough.width + v[interior] * rough.width / (nrow - 1)
    assert x.size > 50
    for xi, yi, zi in zip(x, y, rough.height(x, y), strict=True):
        data.qpos[:7] = [xi, yi, zi + 0.01, 1.0, 0.0, 0.0, 0.0]
        mujoco.mj_forward(model, data)
        contact = min(data.contact[: data.ncon], key=lambda c: c.dist)
        assert contact.dist + 0.001 == pytest.approx(0.01 * abs(contact.frame[2]), abs=1e-9)


def test_discrete_obstacles_inside_area_and_in_range() -> None:
    obstacles = DiscreteObstacles(count=30, min_height=0.05, max_height=0.2, seed=1)
    cx, cy, hx, hy, top = obstacles.boxes.T
    x0, x1, y0, y1 = obstacles.area
    assert np.all(cx - hx >= x0) and np.all(cx + hx <= x1)
    assert np.all(cy - hy >= y0) and np.all(cy + hy <= y1)
    assert np.all((2 * hx >= 1.0) & (2 * hx <= 2.0) & (top >= 0.05) & (top <= 0.2))
    assert np.all(obstacles.height(cx, cy) >= top)


def test_height_broadcasts() -> None:
    x, y = np.linspace(0.0, 4.0, 7)[:, None], np.linspace(-1.0, 1.0, 5)[None, :]
    for terrain in TERRAINS.values():
        assert terrain.height(x, y).shape == (7, 5)
        assert np.ndim(terrain.height(1.0, 0.0)) == 0


def test_elements_insert_into_a_host_model() -> None:
    host = ET.fromstring(
        '<mujoco><worldbody><body name="robot" pos="0 0 1"><freejoint/>'
        '<geom type="sphere" size="0.1" group="1"/></body></worldbody></mujoco>'
    )
    parts = terrain_elements(TERRAINS["rough-slope"], prefix="t_")
    ET.SubElement(host, "asset").extend(parts.assets)
    host.find("worldbody").extend(parts.geoms)  # type: ignore[union-attr]
    model = mujoco.MjModel.from_xml_string(ET.tostring(host, encoding="unicode"))
    names = [model.geom(i).name for i in range(model.ngeom)]
    assert names[:2] == ["t_ground", "t_hfield"] and model.nhfield == 1
    assert all(model.geom(i).group[0] == 0 for i in range(2))
    offset = terrain_elements(Stairs(), prefix="s_", offset=(5.0, -2.0), include_ground=False)
    assert len(offset.geoms) == Stairs().count and not offset.assets
    first = offset.geoms[0].get("pos", "").split()
    assert float(first[0]) == pytest.approx(5.0 + 1.0 + 0.15)


def test_curriculum_grid_layout() -> None:
    grid = CurriculumGrid()
    assert (grid.num_rows, grid.num_cols, grid.tile_size) == (10, 10, 8.0)
    assert grid.columns == PAPER_COLUMNS
    kinds = [grid.tile(0, c).kind for c in range(10)]
    assert kinds == ["slope", "rough-slope", *["stairs"] * 6, "discrete", "discrete"]
    assert [grid.difficulty(r) for r in (0, 9)] == [0.0, 1.0]
    for col in range(2, 8):
        low, high = grid.tile(0, col).terrain, grid.tile(9, col).terrain
        assert isinstance(low, Stairs) and isinstance(high, Stairs)
        assert (low.step_height, low.tread) == (0.08, 0.50)
        assert (high.step_height, high.tread) == (0.20, 0.28)
    mid = grid.tile(3, 2).terrain
    assert isinstance(mid, Stairs)
    assert mid.step_height == pytest.approx(0.08 + 0.12 / 3) and mid.tread == pytest.approx(
        0.50 - 0.22 / 3
    )
    steep = grid.tile(9, 0).terrain
    assert isinstance(steep, Slope) and steep.angle == pytest.approx(math.atan(0.4))
    assert isinstance(grid.tile(0, 0).terrain, Slope) and grid.tile(0, 0).terrain.angle == 0.0
    tile = grid.tile(4, 7)
    assert tile.bounds == (32.0, 40.0, 56.0, 64.0) and tile.origin == (32.0, 60.0)
    for t in grid.tiles():
        x0, x1, _, _ = t.terrain.bounds
        assert (
            t.bounds[0] <= t.origin[0] + x0 + 1.0 and t.origin[0] + x1 - 1.0 <= t.bounds[1] + 1e-9
        )
        assert len(terrain_primitives(t.terrain, include_ground=False)) <= 20
    assert len(grid.tiles()) == 100


def test_curriculum_grid_height_equals_ray_cast() -> None:
    grid = CurriculumGrid(seed=2)
    caster = RayCaster(grid.mjcf())
    assert caster.model.nhfield == 10
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-1.0, 81.0, 600), rng.uniform(-1.0, 81.0, 600)
    keep = ~near_vertical_edge(grid.height, x, y)
    ray = caster.heights(x[keep], y[keep])
    np.testing.assert_allclose(ray, grid.height(x[keep], y[keep]), rtol=0.0, atol=TOL)
    tile = grid.tile(9, 5)
    lx = np.array(tile.terrain.riser_x) + EPS  # type: ignore[union-attr]
    z = grid.height(tile.origin[0] + lx, tile.origin[1])
    np.testing.assert_allclose(z, 0.2 * np.arange(1, 7), atol=1e-12)


def test_terrain_from_name() -> None:
    assert set(TERRAIN_KINDS) == {
        "flat",
        "slope",
        "rough-slope",
        "stairs",
        "open-stairs",
        "discrete",
        "hole",
    }
    for kind, cls in TERRAIN_KINDS.items():
        assert type(terrain_from_name(kind)) is cls
    assert terrain_from_name("stairs", step_height=0.2, count=3) == Stairs(step_height=0.2, count=3)
    with pytest.raises(UnknownNameError, match="stairs") as err:
        terrain_from_name("stair")
    assert err.value.name == "stair" and "hole" in err.value.valid_names
    with pytest.raises(UnknownNameError, match="step_hieght"):
        terrain_from_name("stairs", step_hieght=0.1)


@pytest.mark.parametrize(
    ("cls", "kwargs", "field"),
    [
        (Stairs, {"step_height": -0.1}, "step_height"),
        (Stairs, {"tread": 0.0}, "tread"),
        (Stairs, {"count": 0}, "count"),
        (Stairs, {"count": 2.5}, "count"),
        (Stairs, {"width": 0.0}, "width"),
        (Stairs, {"start_x": math.nan}, "start_x"),
        (Slope, {"angle": -0.1}, "angle"),
        (Slope, {"angle": 1.6}, "angle"),
        (Slope, {"length": 0.0}, "length"),
        (RoughSlope, {"noise_amplitude": 0.0}, "noise_amplitude"),
        (RoughSlope, {"cell": -1.0}, "cell"),
        (RoughSlope, {"seed": -1}, "seed"),
        (RoughSlope, {"width": 0.3, "cell": 0.2}, "width"),
        (OpenStairs, {"tread_depth": 0.4, "going": 0.3}, "tread_depth"),
        (OpenStairs, {"thickness": 0.3, "step_height": 0.2}, "thickness"),
        (OpenStairs, {"count": 0}, "count"),
        (DiscreteObstacles, {"max_height": 0.01}, "max_height"),
        (DiscreteObstacles, {"max_size": 0.5}, "max_size"),
        (DiscreteObstacles, {"area": (0.0, 1.0, 0.0, 1.0)}, "area"),
        (DiscreteObstacles, {"count": 0}, "count"),
        (Hole, {"depth": -0.1}, "depth"),
        (Hole, {"width": 0.0}, "width"),
        (Hole, {"outer_width": 0.5}, "outer_width"),
        (CurriculumGrid, {"num_rows": 1}, "num_rows"),
        (CurriculumGrid, {"tile_size": 2.0}, "tile_size"),
    ],
)
def test_bad_input_names_the_field(cls: type, kwargs: dict, field: str) -> None:
    with pytest.raises(InvalidValueError) as err:
        cls(**kwargs)
    assert err.value.field == field
    assert field in str(err.value)


def test_grid_bad_input() -> None:
    with pytest.raises(UnknownNameError):
        CurriculumGrid(columns=("stairs", "lava"))
    with pytest.raises(InvalidValueError) as err:
        CurriculumGrid().tile(10, 0)
    assert err.value.field == "row"


def test_plots_draw_the_terrain_they_are_given(tmp_path, record_figures) -> None:
    from matplotlib.image import imread

    with record_figures() as figures:
        outs = {
            kind: plot_terrain(terrain_from_name(kind), tmp_path / f"{kind}.png", resolution=0.05)
            for kind in ("stairs", "rough-slope", "hole")
        }
        grid_png = plot_grid(CurriculumGrid(), tmp_path / "sub" / "grid.png", resolution=0.25)
    for kind, out in outs.items():
        terrain = terrain_from_name(kind)
        top, side, colour_bar = figures[f"{kind}.png"].axes
        assert top.get_title() == f"{terrain.kind}: height map"
        assert (top.get_xlabel(), top.get_ylabel()) == ("x [m]", "y [m]")
        assert colour_bar.get_ylabel() == "height [m]"
        # The height map is the terrain's heights on the plotted grid, over its bounds.
        (image,) = top.get_images()
        x0, x1, y0, y1 = terrain.bounds
        shown = np.asarray(image.get_array())
        xs, ys = np.linspace(x0, x1, shown.shape[1]), np.linspace(y0, y1, shown.shape[0])
        np.testing.assert_allclose(shown, terrain.height(xs[None, :], ys[:, None]), atol=1e-12)
        assert tuple(image.get_extent()) == (x0, x1, y0, y1)
        assert np.ptp(shown) > 0.01, kind  # not a flat picture
        # The side profile is the terrain along y = 0.
        (profile,) = side.get_lines()
        x = np.asarray(profile.get_xdata())
        np.testing.assert_allclose(profile.get_ydata(), terrain.height(x, 0.0), atol=1e-12)
        assert (x[0], x[-1]) == (x0, x1) and side.get_title() == "profile along y = 0"
        # The PNG is that figure (8 x 7 in at 110 dpi), drawn in the colour map's many colours
        # (a blank or text-only picture has a few).
        pixels = imread(out)[..., :3]
        assert pixels.shape[:2] == (770, 880)
        assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50, kind
    grid = CurriculumGrid()
    ax = figures["grid.png"].axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == [
        f"{c}: {k}" for c, k in enumerate(grid.columns)
    ]
    assert len(ax.get_xticklabels()) == grid.num_rows
    # One white line between neighbouring tiles: rows - 1 vertical, columns - 1 horizontal.
    assert len(ax.get_lines()) == (grid.num_rows - 1) + (grid.num_cols - 1)
    (image,) = ax.get_images()
    assert tuple(image.get_extent()) == grid.bounds and np.ptp(image.get_array()) > 0.05
    assert imread(grid_png).shape[:2] == (900, 1000)
