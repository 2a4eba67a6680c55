"""The left-right mirror (``learning.symmetry``): the env's own physics is its mirror image.

The strong check: a simulation started in the mirror image of another's state, given the
mirror of its actions, stays the mirror image, and the env's own observations of it are the
mirror maps' images of the other's. A wrong sign or index in any term fails it.
"""

from __future__ import annotations

import numpy as np
import pytest

from learning.env import make_env
from learning.env_config import EnvConfig
from learning.observations import ACTOR_LAYOUT, CRITIC_LAYOUT
from learning.randomization import RandomizationConfig
from learning.symmetry import (
    MirrorMap,
    group_mirrors,
    joint_mirror,
    symmetry_cfg,
    term_mirror,
)
from learning.terrain_batch import TerrainConfig
from models import names
from models.errors import InvalidValueError
from models.presets import get_robot

SPEC = get_robot("tron1")


def _mirror_state(env, rng: np.random.Generator) -> None:
    """Env 0 in a random state, env 1 in its mirror image about its own spawn point."""
    joints = joint_mirror(env.layout.joint_names)
    nj = env.num_actions
    spawn = env.qpos[:, :2].copy()
    q, qd = env.qpos, env.qvel
    roll, pitch, yaw = rng.uniform(-0.15, 0.15, 3)
    quat = _quat(roll, pitch, yaw)
    q[0, 0:2] = spawn[0] + rng.uniform(-0.05, 0.05, 2)
    q[0, 3:7] = quat
    q[0, env._jq] += rng.uniform(-0.2, 0.2, nj)
    qd[0, :6] = rng.uniform(-0.5, 0.5, 6)
    qd[0, env._jv] = rng.uniform(-2.0, 2.0, nj)
    offset = q[0, 0:2] - spawn[0]
    q[1, 0:2] = spawn[1] + offset * (1.0, -1.0)
    q[1, 2] = q[0, 2]
    q[1, 3:7] = quat * (1.0, -1.0, 1.0, -1.0)  # the mirror: roll and yaw flip
    q[1, env._jq] = joints(q[0, env._jq])
    qd[1, 0:3] = qd[0, 0:3] * (1.0, -1.0, 1.0)  # world linear velocity: y flips
    qd[1, 3:6] = qd[0, 3:6] * (-1.0, 1.0, -1.0)  # body angular velocity: x and z flip
    qd[1, env._jv] = joints(qd[0, env._jv])
    env.commands[1] = env.commands[0] * (1.0, -1.0, -1.0)  # drawn per env at reset
    env.heading[1] = -env.heading[0]


def _quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


@pytest.mark.parametrize("legs", ["abad-hip-knee-wheel", "hip-knee-wheel"])
def test_a_mirrored_simulation_observes_the_mirror_of_the_original(legs) -> None:
    spec = SPEC if legs == "abad-hip-knee-wheel" else SPEC.without_abad()
    config = EnvConfig(
        num_envs=2,
        terrain=TerrainConfig.only("flat"),
        observation_noise=0.0,
        randomization=RandomizationConfig.off(),
    )
    env = make_env(spec, config, instruction="cosine")
    env.reset()
    rng = np.random.default_rng(3)
    _mirror_state(env, rng)
    joints = env.layout.joint_names
    groups = group_mirrors(env.actor_layout, env.critic_layout, joints, history_length=0)
    actions = joint_mirror(joints)
    moved = 0.0
    for _ in range(15):
        a = np.zeros((2, env.num_actions))
        a[0] = rng.uniform(-0.5, 0.5, env.num_actions)
        a[1] = actions(a[0])
        obs, _, done, _ = env.step(a)
        assert not done.any()
        for group in ("policy", "critic"):
            np.testing.assert_allclose(
                obs[group][1], groups[group](obs[group][0]), atol=2e-5, err_msg=group
            )
        moved = max(moved, float(np.abs(obs["policy"][0] - obs["policy"][1]).max()))
    assert moved > 0.1  # the two are not simply equal: the mirror is what matches


def test_the_scan_and_contact_mirrors_against_the_layout() -> None:
    critic = group_mirrors(ACTOR_LAYOUT, CRITIC_LAYOUT, names.JOINT_NAMES, 5)
    assert critic["history"].size == 5 * ACTOR_LAYOUT.size
    scan = term_mirror("height_scan", 77, names.JOINT_NAMES)
    grid = np.arange(77).reshape(11, 7)  # x-major, y from -0.3 to +0.3
    assert np.array_equal(scan(grid.ravel().astype(float)).reshape(11, 7), grid[:, ::-1])
    forces = term_mirror("avg_contact_forces", 6, names.JOINT_NAMES)
    np.testing.assert_array_equal(forces(np.arange(1.0, 7.0)), [4, -5, 6, 1, -2, 3])
    # Hip and knee flip sign with LimX's mirrored axes; abduction and the wheel keep it.
    j = joint_mirror(names.JOINT_NAMES)
    x = np.arange(1.0, 9.0)  # L abad hip knee wheel, R abad hip knee wheel
    np.testing.assert_array_equal(j(x), [5, -6, -7, 8, 1, -2, -3, 4])


@pytest.mark.parametrize(
    ("call", "needle"),
    [
        (lambda: joint_mirror(["hip_L_Joint"]), "hip_R_Joint"),
        (lambda: joint_mirror(["left_hip"]), "{kind}"),
        (lambda: term_mirror("foot_height", 2, names.JOINT_NAMES), "foot_height"),
        (lambda: term_mirror("commands", 4, names.JOINT_NAMES), "3 values"),
        (lambda: symmetry_cfg("mirrored", 0.0), "augment"),
    ],
)
def test_bad_mirror_input_names_what_is_wrong(call, needle) -> None:
    with pytest.raises(InvalidValueError, match=needle):
        call()


def test_a_map_that_is_not_its_own_inverse_is_refused() -> None:
    with pytest.raises(ValueError, match="own inverse"):
        MirrorMap(np.array([1, 2, 0]), np.ones(3))
    with pytest.raises(ValueError, match="own inverse"):
        MirrorMap(np.array([1, 0]), np.array([1.0, -1.0]))


def test_augment_doubles_every_group_rsl_rl_stores_and_the_config_turns_it_on() -> None:
    import types

    import torch
    from tensordict import TensorDict

    from learning.estimator import ESTIMATE_KEY, HISTORY_GROUP, VELOCITY_GROUP
    from learning.symmetry import augment
    from learning.train import TrainConfig

    climb = types.SimpleNamespace(actor_layout=ACTOR_LAYOUT, critic_layout=CRITIC_LAYOUT, spec=SPEC)
    env = types.SimpleNamespace(env=climb, history=types.SimpleNamespace(length=5))
    sizes = {"policy": 31, "critic": 117, HISTORY_GROUP: 155, VELOCITY_GROUP: 3, ESTIMATE_KEY: 3}
    obs = TensorDict({k: torch.randn(4, n) for k, n in sizes.items()}, batch_size=[4])
    actions = torch.randn(4, 8)
    doubled, mirrored = augment(env, obs, actions)
    assert doubled is not None and mirrored is not None
    assert doubled.batch_size[0] == 8 and mirrored.shape == (8, 8)
    maps = group_mirrors(ACTOR_LAYOUT, CRITIC_LAYOUT, names.JOINT_NAMES, 5)
    for key in sizes:
        assert torch.equal(doubled[key][:4], obs[key])
        np.testing.assert_allclose(doubled[key][4:].numpy(), maps[key](obs[key].numpy()))
    # The history is 5 policy frames, each mirrored as the policy's observation is.
    frames = doubled[HISTORY_GROUP][4:].reshape(4, 5, 31)
    np.testing.assert_allclose(
        frames[:, -1].numpy(), maps["policy"](obs[HISTORY_GROUP][:, -31:].numpy())
    )
    np.testing.assert_allclose(
        mirrored[4:].numpy(), joint_mirror(names.JOINT_NAMES)(actions.numpy())
    )
    assert augment(env, None, actions)[0] is None and augment(env, obs, None)[1] is None
    algorithm = TrainConfig(symmetry="augment").rsl_rl()["algorithm"]
    assert algorithm["symmetry_cfg"]["use_data_augmentation"] is True
    assert TrainConfig().rsl_rl()["algorithm"]["symmetry_cfg"] is None  # off by default
    with pytest.raises(InvalidValueError, match="symmetry"):
        TrainConfig(symmetry="mirror")
