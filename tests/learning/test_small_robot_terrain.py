"""A small robot's open stairs, hole and free jig: Tron1's geometry scaled to its size (issue 26).

The hobby biped (docs/robots/hobby_hkw.json: 3 cm wheels, 0.28 m tall, 2.83 kg) is scored at
1.5-4.5 cm; Tron1's 4 cm slab is thicker than its lowest riser (the terrain refuses it), Tron1's
1 m pit and 0.9 m free-jig run-up are three of its body lengths. The presets keep the paper's.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from learning.evaluation import (
    HOLE_DEPTHS,
    PAPER_HEIGHTS,
    Protocol,
    place_terrain,
    robot_heights,
)
from learning.free_jig import ON_TREAD_TOLERANCE, FreeJigConfig
from learning.robot_settings import lift_settings, size_ratios
from learning.terrain_batch import (
    HOLE,
    HOLE_WIDTH,
    OPEN_GAP,
    OPEN_STAIRS,
    OPEN_THICKNESS,
    BatchTerrain,
    TerrainConfig,
)
from models.errors import InvalidValueError
from models.presets import PRESETS, get_robot

HOBBY = Path(__file__).parents[2] / "docs" / "robots" / "hobby_hkw.json"


@pytest.fixture(scope="module")
def hobby():
    return get_robot(str(HOBBY))


@pytest.mark.parametrize("name", list(PRESETS))
def test_a_preset_keeps_the_papers_open_stairs_hole_and_jig(name: str) -> None:
    spec = get_robot(name)
    protocol = Protocol()
    assert protocol.for_robot(spec) is protocol
    assert (protocol.open_thickness, protocol.open_gap, protocol.hole_width) == (
        OPEN_THICKNESS, OPEN_GAP, HOLE_WIDTH
    )  # fmt: skip
    assert (OPEN_THICKNESS, HOLE_WIDTH) == (0.04, 1.0) and OPEN_GAP == pytest.approx(0.05)
    assert robot_heights(spec, "hole") == HOLE_DEPTHS == (0.10,)
    assert robot_heights(spec, "open-stairs") == robot_heights(spec) == PAPER_HEIGHTS
    open_stairs = Protocol(terrain="open-stairs")
    assert open_stairs.for_heights(PAPER_HEIGHTS) is open_stairs  # 4 cm under 8 cm
    config = FreeJigConfig()
    assert config.for_robot(spec) is config
    assert (config.start_x, config.speed, config.tread) == (0.9, 0.5, 0.30)
    assert config.on_tread_tolerance == ON_TREAD_TOLERANCE == 0.01


def test_the_hobby_protocol_has_its_own_slabs_gaps_and_pit(hobby) -> None:
    k = size_ratios(hobby)
    protocol = Protocol().for_robot(hobby)
    # The slab goes with the wheel (Tron1's 0.31 wheel radii), under the lowest riser.
    assert protocol.open_thickness == pytest.approx(0.04 * 0.03 / 0.127)
    assert protocol.open_thickness < min(robot_heights(hobby, "open-stairs")) == 0.015
    assert protocol.for_heights(robot_heights(hobby)).open_thickness == protocol.open_thickness
    # The gap and the pit go with the body, as the tread and the run-up.
    assert protocol.open_gap == pytest.approx(OPEN_GAP * k.height)
    assert 0 < protocol.open_gap < protocol.tread
    assert protocol.hole_width == pytest.approx(0.28 / 0.907, rel=1e-3)
    assert protocol.hole_width / protocol.start_x == pytest.approx(HOLE_WIDTH / Protocol().start_x)
    (depth,) = robot_heights(hobby, "hole")
    assert depth == pytest.approx(0.10 * 0.03 / 0.127)


def test_the_hobby_free_jig_meets_its_riser_as_long_after_a_reset_as_tron1(hobby) -> None:
    config = FreeJigConfig(envs_per_height=2, seed=3)
    own = config.for_robot(hobby)
    lift = lift_settings(hobby)  # ctbc profile's and ctbc jig compare's
    assert (own.speed, own.tread) == pytest.approx((lift.speed, lift.tread))
    assert own.start_x == pytest.approx(0.9 * 0.225 / 0.5)
    assert own.start_x / own.speed == pytest.approx(config.start_x / config.speed)
    assert own.on_tread_tolerance == pytest.approx(0.01 * 0.03 / 0.127)
    assert (own.envs_per_height, own.seed, own.seconds) == (2, 3, config.seconds)


@pytest.fixture(scope="module")
def hobby_terrain(hobby):
    """The env's terrain geoms bound to a model of the hobby biped, 3 envs."""
    import mujoco
    import mujoco.batch

    from models.mjcf import build_mjcf

    terrain = BatchTerrain(TerrainConfig.only("stairs"), 3)
    model = mujoco.MjModel.from_xml_string(
        build_mjcf(hobby, floor=True, world_geoms=terrain.geoms())
    )
    batch = mujoco.batch.Batch(model, terrain.num_envs)
    terrain.bind(model, batch)
    return terrain


def test_the_hobby_open_stairs_and_hole_are_placed_as_the_evaluation_places_them(
    hobby, hobby_terrain
) -> None:
    terrain, n = hobby_terrain, hobby_terrain.num_envs
    env = SimpleNamespace(num_envs=n, terrain=terrain)  # what place_terrain reads of a ClimbEnv
    tron1 = Protocol(terrain="open-stairs")
    with pytest.raises(InvalidValueError, match=r"thickness=0\.04 .*here 0\.015 m"):
        place_terrain(env, dataclasses.replace(tron1.for_robot(hobby), open_thickness=0.04), 0.015)
    protocol = tron1.for_robot(hobby)
    for height in robot_heights(hobby):
        place_terrain(env, protocol, height)
        assert (terrain.kind == OPEN_STAIRS).all()
        assert terrain.thickness == pytest.approx(protocol.open_thickness)
        assert terrain.gap == pytest.approx(protocol.open_gap)
        slab = terrain._stairs[1]  # the second slab: top at 2 h, thickness thick
        assert 2 * terrain.geom_size[:, slab, 2] == pytest.approx(protocol.open_thickness)
        assert terrain.geom_pos[:, slab, 2] == pytest.approx(
            2 * height - protocol.open_thickness / 2
        )
        front = protocol.start_x + protocol.tread
        x = np.array([front + 0.01, front - protocol.open_gap / 2])  # on the slab, in the gap
        z = terrain.height_at(np.tile(x, (n, 1)), np.zeros((n, 2)))
        assert z == pytest.approx(np.tile([2 * height, height * 0], (n, 1)))
    hole = dataclasses.replace(protocol, terrain="hole")
    (depth,) = robot_heights(hobby, "hole")
    place_terrain(env, hole, depth)
    assert (terrain.kind == HOLE).all() and terrain.hole_width == pytest.approx(hole.hole_width)
    ids, y = np.arange(n), np.zeros(n)
    edge = hole.hole_width / 2
    assert terrain.top_edge == pytest.approx(edge)
    z = terrain.height_at(np.tile([0.0, edge + 0.01], (n, 1)), np.zeros((n, 2)))
    assert z == pytest.approx(np.tile([0.0, depth], (n, 1)))
    assert terrain.passed(
        ids, np.full(n, edge + 1.01 * hole.pass_margin), y, hole.pass_margin
    ).all()
    short = np.full(n, edge + 0.99 * hole.pass_margin)
    assert not terrain.passed(ids, short, y, hole.pass_margin).any()


def test_open_stairs_slabs_are_no_thicker_than_the_lowest_riser() -> None:
    protocol = Protocol(terrain="open-stairs")
    assert protocol.for_heights((0.10, 0.02, 0.3)).open_thickness == 0.02
    assert protocol.for_heights((0.04,)) is protocol  # a slab may be its rise
    stairs = Protocol()
    assert stairs.for_heights((0.02,)) is stairs  # no slabs
    assert protocol.for_heights(()) is protocol


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"open_thickness": 0.0}, "protocol open_thickness"),
        ({"open_thickness": math.nan}, "protocol open_thickness"),
        ({"open_gap": 0.30}, "protocol open_gap"),
        ({"open_gap": -0.01}, "protocol open_gap"),
        ({"hole_width": 3.0}, "protocol hole_width"),
        ({"hole_width": 0.0}, "protocol hole_width"),
    ],
)
def test_a_protocol_refuses_geometry_the_terrain_cannot_build(changes, field) -> None:
    with pytest.raises(InvalidValueError, match=field) as error:
        Protocol(**changes)
    assert error.value.field == field and error.value.valid


def test_a_bad_on_tread_tolerance_is_refused() -> None:
    with pytest.raises(InvalidValueError, match="on_tread_tolerance"):
        FreeJigConfig(on_tread_tolerance=0.0)
