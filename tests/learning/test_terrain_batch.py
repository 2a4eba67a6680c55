"""Per-env terrain: the analytic heights equal MuJoCo ray casts in every simulation."""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np
import pytest

from learning.terrain_batch import KINDS, BatchTerrain, TerrainConfig
from models.mjcf import build_mjcf
from models.presets import get_robot

N = 8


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
