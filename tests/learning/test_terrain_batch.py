"""Per-env terrain: the analytic heights equal MuJoCo ray casts in every simulation."""

from __future__ import annotations

import dataclasses

import mujoco
import mujoco.batch
import numpy as np
import pytest

from learning.terrain_batch import (
    FAR_AWAY,
    HOLE_BOXES,
    HOLE_OUTER_WIDTH,
    KINDS,
    BatchTerrain,
    TerrainConfig,
)
from models.errors import InvalidValueError
from models.mjcf import build_mjcf
from models.presets import get_robot

N = 8
SPEC = get_robot("tron1")


def _build(config: TerrainConfig) -> tuple[BatchTerrain, mujoco.batch.Batch, mujoco.MjModel]:
    terrain = BatchTerrain(config, N)
    model = mujoco.MjModel.from_xml_string(
        build_mjcf(get_robot("tron1"), floor=True, world_geoms=terrain.geoms())
    )
    batch = mujoco.batch.Batch(model, N)
    terrain.bind(model, batch)
    return terrain, batch, model


@pytest.mark.parametrize("kind", KINDS)
def test_height_query_equals_a_ray_cast_in_every_sim(kind: str) -> None:
    terrain, batch, _ = _build(TerrainConfig.only(kind))
    rng = np.random.default_rng(0)
    terrain.level[:] = np.arange(N) % 10
    terrain.sample(np.arange(N), rng)
    x = rng.uniform(-0.5, 8.0, (N, 300))
    y = rng.uniform(-1.4, 1.4, (N, 300))
    expected = terrain.height_at(x, y)
    group = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # terrain and floor: group 0
    geomid = np.zeros(1, dtype=np.int32)
    for i in range(N):
        model = batch.get_model(i)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        for j in range(300):
            dist = mujoco.mj_ray(
                model,
                data,
                np.array([x[i, j], y[i, j], 3.0]),
                np.array([0.0, 0.0, -1.0]),
                group,
                1,
                -1,
                geomid,
            )
            z = 3.0 - dist
            # Vertical edges: skip points within 1 mm of an edge of the feature.
            near = np.abs(
                terrain.height_at(
                    x[i : i + 1, j : j + 1] + np.array([[-1e-3, 1e-3]]),
                    np.full((1, 2), y[i, j]),
                    np.array([i]),
                )
            )
            if np.ptp(near) > 1e-9:
                continue
            assert z == pytest.approx(expected[i, j], abs=1e-6), (kind, i, x[i, j], y[i, j])


def test_envs_are_independent_and_stairs_follow_the_curriculum() -> None:
    terrain, _, _ = _build(TerrainConfig.only("stairs"))
    terrain.level[:] = [0, 9, 0, 9, 0, 9, 0, 9]
    terrain.sample(np.arange(N), np.random.default_rng(1))
    np.testing.assert_allclose(terrain.height[[0, 1]], [0.08, 0.20])
    np.testing.assert_allclose(terrain.tread[[0, 1]], [0.50, 0.28])
    x = terrain.start[:, None] + np.array([[-0.01, 0.01]])
    z = terrain.height_at(x, np.zeros_like(x))
    np.testing.assert_allclose(z[:, 1] - z[:, 0], terrain.height)


def test_curriculum_promotes_past_the_top_and_demotes_short_of_the_first_tread() -> None:
    terrain, _, _ = _build(TerrainConfig.only("stairs"))
    terrain.level[:] = 5
    terrain.sample(np.arange(N), np.random.default_rng(2))
    ids = np.arange(N)
    x = np.where(ids < 4, terrain.top_edge + 0.31, terrain.start - 0.5)
    terrain.update_levels(ids, x, np.zeros(N), promote_margin=0.3)
    np.testing.assert_array_equal(terrain.level, [6, 6, 6, 6, 4, 4, 4, 4])


def test_top_to_random_sends_envs_that_pass_the_top_level_to_random_levels() -> None:
    config = TerrainConfig.only("stairs", num_levels=10)
    terrain, _, _ = _build(config)
    terrain.level[:] = [9, 9, 9, 9, 9, 9, 8, 9]
    terrain.sample(np.arange(N), np.random.default_rng(2))
    ids = np.arange(N)
    # Envs 0-6 pass, env 7 stops short of the first tread.
    x = np.where(ids < 7, terrain.top_edge + 0.31, terrain.start - 0.5)
    kept = terrain.level.copy()
    terrain.update_levels(ids, x, np.zeros(N), promote_margin=0.3)
    np.testing.assert_array_equal(terrain.level, [9, 9, 9, 9, 9, 9, 9, 8])  # the default: stay
    spread = dataclasses.replace(config, top_to_random=True)
    terrain, _, _ = _build(spread)
    terrain.level[:] = kept
    terrain.sample(np.arange(N), np.random.default_rng(2))
    levels = []
    for seed in range(40):
        terrain.level[:] = kept
        terrain.update_levels(ids, x, np.zeros(N), 0.3, np.random.default_rng(seed))
        # Only the envs that passed the top move; the one below the top is promoted as before.
        assert terrain.level[6] == 9 and terrain.level[7] == 8
        levels.append(terrain.level[:6].copy())
    drawn = np.concatenate(levels)
    assert drawn.min() == 0 and drawn.max() == 9 and len(np.unique(drawn)) == 10
    with pytest.raises(InvalidValueError, match="rng"):
        terrain.update_levels(ids, x, np.zeros(N), promote_margin=0.3)


def test_driving_around_the_stairs_is_not_passing_them() -> None:
    terrain, _, _ = _build(TerrainConfig.only("stairs"))
    terrain.level[:] = 5
    terrain.sample(np.arange(N), np.random.default_rng(2))
    ids = np.arange(N)
    x = terrain.top_edge + 0.31
    y = np.where(ids < 4, 0.0, terrain.mix.width / 2 + 0.5)  # beside the 3 m wide staircase
    np.testing.assert_array_equal(terrain.passed(ids, x, y, 0.3), ids < 4)
    terrain.update_levels(ids, x, y, promote_margin=0.3)
    np.testing.assert_array_equal(terrain.level, [6, 6, 6, 6, 5, 5, 5, 5])


# --- evaluation-only kinds: open-gap stairs and the hole ------------------------------------

#: Envs 0-3 on open stairs, 4-7 in holes, each with its own parameters [m].
OPEN = {
    "height": np.array([0.08, 0.12, 0.20, 0.30]),
    "tread": np.array([0.30, 0.45, 0.25, 0.60]),
    "start": np.array([0.5, 1.5, 0.0, 3.0]),
    "gap": np.array([0.05, 0.10, 0.0, 0.20]),
    "thickness": np.array([0.04, 0.06, 0.02, 0.10]),
}
HOLES = {"depth": np.array([0.10, 0.05, 0.25, 0.40]), "width": np.array([1.0, 0.6, 1.6, 2.5])}


def _eval_kinds() -> tuple[BatchTerrain, mujoco.batch.Batch]:
    terrain, batch, _ = _build(TerrainConfig())
    terrain.level[:] = 9
    terrain.sample(np.arange(N), np.random.default_rng(3))  # other kinds' geoms are placed
    terrain.set_open_stairs(np.arange(4), **OPEN)
    terrain.set_hole(np.arange(4, 8), **HOLES)
    return terrain, batch


def _near_an_edge(terrain: BatchTerrain, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Points within 1 mm of a vertical face (x or y), where a ray may hit either side."""
    d = np.array([-1e-3, 1e-3])
    spread = []
    for dx, dy in ((d, 0 * d), (0 * d, d)):
        z = terrain.height_at(x[..., None] + dx, y[..., None] + dy)
        spread.append(np.ptp(z, axis=-1))
    return (spread[0] > 1e-9) | (spread[1] > 1e-9)


def test_open_stairs_and_hole_heights_equal_a_ray_cast_in_every_sim() -> None:
    terrain, batch = _eval_kinds()
    rng = np.random.default_rng(4)
    n_ray = 2000
    x = np.concatenate([rng.uniform(-0.5, 7.0, (4, n_ray)), rng.uniform(-2.0, 2.0, (4, n_ray))])
    y = np.concatenate([rng.uniform(-1.4, 1.4, (4, n_ray)), rng.uniform(-2.0, 2.0, (4, n_ray))])
    expected = terrain.height_at(x, y)
    pnt = np.stack([x, y, np.full_like(x, 3.0)], axis=-1)
    group = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # terrain and floor: group 0
    dist, _ = batch.ray(pnt, np.array([0.0, 0.0, -1.0]), geomgroup=group)
    keep = ~_near_an_edge(terrain, x, y)
    assert keep.mean() > 0.95
    np.testing.assert_allclose((3.0 - dist)[keep], expected[keep], rtol=0, atol=1e-9)
    # Not vacuous: every env has slab tops / raised ground and floor (gaps, the pit) under rays.
    for i in range(N):
        tops = np.unique(np.round(expected[i][keep[i]], 9))
        assert tops[0] == 0.0 and tops.size >= (2 if i >= 4 else OPEN["height"].size), (i, tops)
    # A ray into a gap of env 1 (a 10 cm gap) reaches the floor, under the slab tops.
    gap_x = OPEN["start"][1] + OPEN["tread"][1] - OPEN["gap"][1] / 2
    dist, _ = batch.ray(np.array([gap_x, 0.0, 3.0]), np.array([0.0, 0.0, -1.0]), group, ids=[1])
    assert dist[0, 0] == pytest.approx(3.0)


def test_open_stairs_and_hole_heights_are_their_terrain_shapes() -> None:
    from models.terrain_shapes import Hole, OpenStairs

    terrain, _ = _eval_kinds()
    mix = terrain.mix
    x, y = np.meshgrid(np.linspace(-2.0, 7.0, 181), np.linspace(-2.0, 2.0, 41))
    for i in range(4):
        shape = OpenStairs(
            step_height=OPEN["height"][i],
            going=OPEN["tread"][i],
            tread_depth=OPEN["tread"][i] - OPEN["gap"][i],
            thickness=OPEN["thickness"][i],
            count=mix.step_count,
            start_x=OPEN["start"][i],
            width=mix.width,
            platform_length=mix.platform_length,
        )
        z = terrain.height_at(x[None], y[None], np.array([i]))[0]
        keep = ~near_shape_edge(shape, x, y)
        np.testing.assert_allclose(z[keep], shape.height(x, y)[keep], atol=1e-12)
    for j, i in enumerate(range(4, 8)):
        # The batch's pit floor is the world floor: the shape shifted up by its depth.
        shape = Hole(depth=HOLES["depth"][j], width=HOLES["width"][j], outer_width=HOLE_OUTER_WIDTH)
        z = terrain.height_at(x[None], y[None], np.array([i]))[0]
        keep = ~near_shape_edge(shape, x, y)
        np.testing.assert_allclose(z[keep], shape.height(x, y)[keep] + shape.depth, atol=1e-12)


def near_shape_edge(shape, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    d = 1e-3
    zs = [shape.height(x + dx, y + dy) for dx, dy in ((-d, 0), (d, 0), (0, -d), (0, d))]
    return np.ptp(np.stack(zs), axis=0) > 1e-9


def test_the_open_stairs_slabs_are_thin_and_the_hole_uses_four_obstacle_boxes() -> None:
    terrain, batch = _eval_kinds()
    pos, size = terrain.geom_pos, terrain.geom_size
    for j, g in enumerate(terrain._stairs):
        top = (j + 1) * OPEN["height"]
        np.testing.assert_allclose(pos[:4, g, 2] + size[:4, g, 2], top)
        np.testing.assert_allclose(2 * size[:4, g, 2], OPEN["thickness"])
    # Under a slab there is nothing: a ray up from the floor below slab 1 hits the slab bottom.
    x = OPEN["start"][1] + 1.2 * OPEN["tread"][1]
    group = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
    dist, _ = batch.ray(np.array([x, 0.0, 0.001]), np.array([0.0, 0.0, 1.0]), group, ids=[1])
    bottom = 2 * OPEN["height"][1] - OPEN["thickness"][1]
    assert dist[0, 0] == pytest.approx(bottom - 0.001)
    # Holes: four boxes placed, the other obstacles and every stair box far away; open stairs:
    # every obstacle far away.
    obstacles = np.array(terrain._obstacles)
    assert np.all(pos[4:, obstacles[:HOLE_BOXES], 0] < 2.0)
    assert np.all(pos[4:, obstacles[HOLE_BOXES:], 0] == FAR_AWAY)
    assert np.all(pos[4:, terrain._stairs, 0] == FAR_AWAY)
    assert np.all(pos[:4, obstacles, 0] == FAR_AWAY)
    assert np.all(pos[:, [terrain._ramp, terrain._platform], 0] == FAR_AWAY)
    # Every placement stays inside the geoms' compiled sizes (the broadphase bounds).
    model = batch.model
    assert np.all(size <= model.geom_size[None] + 1e-12)


def test_passing_open_stairs_and_the_hole_takes_the_far_edge_by_the_margin() -> None:
    terrain, _ = _eval_kinds()
    ids = np.arange(N)
    mix = terrain.mix
    landing = OPEN["start"] + (mix.step_count - 1) * OPEN["tread"]
    far_edge = HOLES["width"] / 2
    np.testing.assert_allclose(terrain.top_edge, np.concatenate([landing, far_edge]))
    y = np.zeros(N)
    for offset, expected in ((-0.01, False), (0.01, True)):
        x = terrain.top_edge + 0.3 + offset
        np.testing.assert_array_equal(terrain.passed(ids, x, y, 0.3), np.full(N, expected))
    # Over, not around: beside the stairs' width or out of the pit over its side.
    x = terrain.top_edge + 0.31
    side = np.concatenate([np.full(4, mix.width / 2 + 0.1), HOLES["width"] / 2 + 0.05])
    assert not np.any(terrain.passed(ids, x, side, 0.3))
    # Neither kind moves the curriculum; the next sample goes back to the training kinds.
    terrain.update_levels(ids, x, y, promote_margin=0.3)
    np.testing.assert_array_equal(terrain.level, 9)
    terrain.sample(ids, np.random.default_rng(5))
    assert np.all(terrain.kind < len(KINDS))


def test_bad_open_stairs_and_hole_values_name_the_field() -> None:
    terrain, _, _ = _build(TerrainConfig())
    ids = np.arange(2)
    h, w, s = np.full(2, 0.1), np.full(2, 0.3), np.full(2, 1.0)
    cases = [
        (lambda: terrain.set_open_stairs(ids, h, w, s, gap=0.3), "gap"),
        (lambda: terrain.set_open_stairs(ids, h, w, s, thickness=0.12), "thickness"),
        (lambda: terrain.set_open_stairs(ids, h, np.full(2, 0.05), s), "step_height/tread"),
        (lambda: terrain.set_hole(ids, 0.5), "depth"),
        (lambda: terrain.set_hole(ids, 0.1, width=HOLE_OUTER_WIDTH), "width"),
    ]
    for call, name in cases:
        with pytest.raises(InvalidValueError) as info:
            call()
        assert info.value.field == name
    few, _, _ = _build(TerrainConfig(obstacle_count=3))
    with pytest.raises(InvalidValueError, match="obstacle_count"):
        few.set_hole(ids, 0.1)


def _standing_env(n: int):
    from learning.env import ClimbEnv
    from learning.env_config import EnvConfig
    from learning.randomization import RandomizationConfig

    config = EnvConfig(
        num_envs=n,
        use_instruction=False,
        randomization=RandomizationConfig.off(),
        observation_noise=0.0,
        auto_reset=False,
        terrain=TerrainConfig.only("flat"),
    )
    env = ClimbEnv(SPEC, config)
    env.reset()
    return env


def test_a_wheel_on_an_open_stairs_tread_rests_at_the_analytic_height() -> None:
    env = _standing_env(2)
    ids = np.arange(2)
    height, tread, gap = np.array([0.12, 0.20]), np.array([0.30, 0.45]), np.array([0.05, 0.10])
    env.terrain.set_open_stairs(
        ids, height, tread, np.array([0.5, 0.2]), gap, np.array([0.04, 0.06])
    )
    # Both wheels over the middle of slab k (1 and 2), dropped from 2 cm above it.
    slab = np.array([1, 2])
    middle = np.array([0.5, 0.2]) + slab * tread + (tread - gap) / 2
    wheel_dx = env.state.wheel_pos[:, :, 0].mean(axis=1) - env.state.base_pos[:, 0]
    env.qpos[:, 0] = middle - wheel_dx
    env.qpos[:, 2] += (slab + 1) * height
    for _ in range(15):
        env.step(np.zeros((2, 8)))
    s = env.state
    wheel_z = env.terrain.height_at(s.wheel_pos[:, :, 0], s.wheel_pos[:, :, 1])
    np.testing.assert_allclose(wheel_z, ((slab + 1) * height)[:, None].repeat(2, axis=1))
    assert np.all(s.wheel_contact)
    np.testing.assert_allclose(s.wheel_clearance, 0.0, atol=3e-3)


def test_an_env_on_the_hole_starts_at_the_pit_bottom() -> None:
    from learning.env import SPAWN_DROP
    from models.kinematic_tree import standing_height

    env = _standing_env(3)
    holes = np.arange(2)  # env 2 stays on flat ground
    env.terrain.set_hole(holes, np.array([0.10, 0.25]), np.array([1.0, 1.6]))
    # Spawned at the normal standing height over the terrain: the pit floor is under the base,
    # the raised ground just outside the pit.
    base = env.qpos[:, :3]
    under = env.terrain.height_at(base[:, :1], base[:, 1:2])[:, 0]
    np.testing.assert_array_equal(under, 0.0)
    np.testing.assert_allclose(base[:, 2] - under, standing_height(SPEC) + SPAWN_DROP)
    ahead = env.terrain.height_at(np.array([[0.55], [0.85], [0.85]]), np.zeros((3, 1)))
    np.testing.assert_allclose(ahead[:, 0], [0.10, 0.25, 0.0])
    for _ in range(15):
        env.step(np.zeros((3, 8)))
    s = env.state
    # It lands on the pit floor and settles exactly as on flat ground (no wall touched).
    assert np.all(s.wheel_contact)
    np.testing.assert_allclose(s.wheel_clearance, 0.0, atol=3e-3)
    np.testing.assert_allclose(s.base_height[:2], s.base_height[2], atol=1e-9)
    assert not np.any(env.terrain.passed(holes, s.base_pos[:2, 0], s.base_pos[:2, 1], 0.3))


def _box_bounds(terrain: BatchTerrain, env: int, geom: int) -> tuple[np.ndarray, np.ndarray]:
    from learning.terrain_batch import _rotation

    rotation = np.abs(_rotation(terrain.geom_quat[env, geom]))
    half = rotation @ terrain.geom_size[env, geom]
    return terrain.geom_pos[env, geom] - half, terrain.geom_pos[env, geom] + half


def test_fitted_bounds_hold_every_box_and_every_child_after_each_placement() -> None:
    from learning.terrain_batch import BOUND_PAD

    config = TerrainConfig(obstacle_count=8)
    terrain, _, model = _build(config)
    rng = np.random.default_rng(3)
    ids = np.arange(N)
    placements = [
        lambda: terrain.sample(ids, rng),
        lambda: terrain.set_stairs(ids, np.full(N, 0.12), np.full(N, 0.3), np.full(N, 1.5)),
        lambda: terrain.set_open_stairs(ids, np.full(N, 0.16), np.full(N, 0.3), np.full(N, 1.5)),
        lambda: terrain.set_hole(ids, np.full(N, 0.10)),
    ]
    start, count = model.body_bvhadr[0], model.body_bvhnum[0]
    for place in placements:
        for _ in range(3):
            terrain.level[:] = rng.integers(0, config.num_levels, N)
            place()
            aabb = terrain.bvh_aabb
            for env in range(N):
                for node in range(start, start + count):
                    lo, hi = (
                        aabb[env, node, :3] - aabb[env, node, 3:],
                        aabb[env, node, :3] + aabb[env, node, 3:],
                    )
                    child = model.bvh_child[node]
                    if child[0] < 0:
                        geom = model.bvh_nodeid[node]
                        if model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_BOX:
                            continue
                        box_lo, box_hi = _box_bounds(terrain, env, geom)
                        np.testing.assert_allclose(box_lo - lo, BOUND_PAD, atol=1e-9)
                        np.testing.assert_allclose(hi - box_hi, BOUND_PAD, atol=1e-9)
                    else:
                        for c in child:
                            c_lo = aabb[env, c, :3] - aabb[env, c, 3:]
                            c_hi = aabb[env, c, :3] + aabb[env, c, 3:]
                            # 1e-5 m: nodes over the floor plane span 1e10 m (float64 steps there
                            # are ~1e-6 m), far inside BOUND_PAD.
                            assert np.all(c_lo >= lo - 1e-5) and np.all(c_hi <= hi + 1e-5)


def test_fitted_bounds_change_no_contact_of_a_climb_or_a_training_rollout() -> None:
    """Where the compiled bounds are right (they hold the stairs and the training mix), the
    fitted ones give the same physics, bitwise, over a protocol climb and a training rollout."""
    import dataclasses

    import torch

    from learning.env import ClimbEnv
    from learning.evaluation import Protocol, load_policy, place_terrain, protocol_env_config

    policy, n = load_policy("tron1"), 16

    def rollout(fitted: bool, protocol: bool) -> np.ndarray:
        if protocol:
            config = protocol_env_config(policy, Protocol(envs=n))
        else:
            config = dataclasses.replace(policy.env_config, num_envs=n)
        env = ClimbEnv(
            policy.spec, dataclasses.replace(config, observation_noise=0.0), policy.instructions
        )
        compiled = env.model.bvh_aabb.copy()
        if not fitted:
            env.terrain.refresh_bounds = lambda ids: env.terrain.bvh_aabb.__setitem__(ids, compiled)
            env.terrain.refresh_bounds(np.arange(n))
        env.set_k_ff(policy.k_ff)
        env.reset()
        if protocol:
            place_terrain(env, Protocol(envs=n), 0.10)
        history = policy.new_history(n)
        groups = history.start(env.observations(), env.state.base_lin_vel)
        path = []
        for _ in range(300):
            with torch.no_grad():
                obs, _, done, _ = env.step(policy.act(groups))
            groups = history.step(obs, env.state.base_lin_vel, None if protocol else done)
            path.append(env.qpos.copy())
        return np.array(path)

    for protocol in (True, False):
        fitted = rollout(True, protocol)
        np.testing.assert_array_equal(fitted, rollout(False, protocol))
    assert fitted[-1, :, 0].max() > 2.0  # robots drove onto the terrain


def test_the_holes_ground_holds_a_robot_dropped_onto_it_behind_the_pit() -> None:
    # The ring's back box lies outside the obstacles' compiled region (x < 0.8 m): with compiled
    # bounds it did not collide and a robot dropped on it sank to the floor.
    env = _standing_env(2)
    env.terrain.set_hole(np.arange(2), np.array([0.10, 0.25]))
    env.qpos[:, 0] = -0.9
    env.qpos[:, 2] += np.array([0.10, 0.25])
    for _ in range(15):
        env.step(np.zeros((2, 8)))
    s = env.state
    ground = env.terrain.height_at(s.wheel_pos[:, :, 0], s.wheel_pos[:, :, 1])
    np.testing.assert_allclose(ground, np.array([[0.10, 0.10], [0.25, 0.25]]))
    assert np.all(s.wheel_contact)
    np.testing.assert_allclose(s.wheel_clearance, 0.0, atol=3e-3)


def _state_points(n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Random bases, wheels and orientations over every feature (and off them)."""
    base_xy = np.column_stack([rng.uniform(-0.5, 8.0, n), rng.uniform(-2.0, 2.0, n)])
    wheel_xy = base_xy[:, None, :] + rng.uniform(-0.3, 0.3, (n, 2, 2))
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return base_xy, wheel_xy, quat


def _reference_heights(
    terrain: BatchTerrain, rows: np.ndarray, base_xy: np.ndarray, wheel_xy: np.ndarray, quat
) -> np.ndarray:
    from learning.observations import scan_points

    scan_x, scan_y = scan_points(np.column_stack([base_xy, np.zeros(len(rows))]), quat)
    px = np.concatenate([base_xy[:, :1], wheel_xy[:, :, 0], scan_x], axis=1)
    py = np.concatenate([base_xy[:, 1:], wheel_xy[:, :, 1], scan_y], axis=1)
    return terrain.height_at(px, py, rows)


@pytest.mark.parametrize("kinds", [*KINDS, "eval"])
def test_compiled_state_heights_equal_the_numpy_query_bitwise(kinds: str) -> None:
    """learning.kernels.terrain_heights == height_at at the base, wheels and scan points."""
    from learning import kernels
    from learning import terrain_batch as tb

    assert (kernels.STAIRS, kernels.SLOPE, kernels.DISCRETE, kernels.FLAT) == (
        tb.STAIRS,
        tb.SLOPE,
        tb.DISCRETE,
        tb.FLAT,
    )
    assert (kernels.OPEN_STAIRS, kernels.HOLE) == (tb.OPEN_STAIRS, tb.HOLE)
    if kinds == "eval":
        terrain, _ = _eval_kinds()
    else:
        terrain, _, _ = _build(TerrainConfig.only(kinds))
        terrain.level[:] = np.arange(N) % 10
        terrain.sample(np.arange(N), np.random.default_rng(1))
    rng = np.random.default_rng(2)
    for rows in (np.arange(N), np.array([6, 1, 3])):  # every env, and a reset's subset
        for _ in range(20):
            base_xy, wheel_xy, quat = _state_points(rows.size, rng)
            base, wheels, scan = terrain.state_heights(rows, base_xy, wheel_xy, quat)
            expected = _reference_heights(terrain, rows, base_xy, wheel_xy, quat)
            np.testing.assert_array_equal(base, expected[:, 0])
            np.testing.assert_array_equal(wheels, expected[:, 1:3])
            np.testing.assert_array_equal(scan, expected[:, 3:])
    if kinds != "flat":  # not vacuous: the points found raised ground
        assert (expected > 0).any()


def test_compiled_bounds_fit_equals_the_numpy_reference_bitwise() -> None:
    """learning.kernels.fit_bounds (refresh_bounds) == _refresh_bounds_reference, every node."""
    terrain, _, _ = _build(TerrainConfig(obstacle_count=8))
    rng = np.random.default_rng(8)
    ids = np.arange(N)
    placements = [
        lambda: terrain.sample(ids, rng, refresh=False),
        lambda: terrain.set_open_stairs(ids, np.full(N, 0.16), np.full(N, 0.3), np.full(N, 1.5)),
        lambda: terrain.set_hole(ids, np.full(N, 0.10)),
    ]
    for place in placements:
        for rows in (ids, np.array([5, 0, 3])):
            terrain.level[:] = rng.integers(0, 10, N)
            place()
            terrain.bvh_aabb[...] = rng.normal(size=terrain.bvh_aabb.shape)  # stale bounds
            start = terrain.bvh_aabb.copy()
            terrain.refresh_bounds(rows)
            fast = terrain.bvh_aabb.copy()
            terrain.bvh_aabb[...] = start
            terrain._refresh_bounds_reference(rows)
            np.testing.assert_array_equal(fast, terrain.bvh_aabb)
            assert not np.array_equal(fast, start)  # not vacuous: it wrote the nodes
