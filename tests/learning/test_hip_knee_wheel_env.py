"""The env of a hip-knee-wheel robot: every size and index from its joint layout (6 joints).

Tron1 without its abduction joints (``RobotSpec.without_abad``): 6 actions, observations of its
4 leg joints and 6 joint velocities and actions (25 actor inputs), per-joint randomisation of 6
columns, rewards over its own joints, its own penalised and termination bodies. Tron1's own env
is unchanged (tests/learning/test_golden_trace.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from learning.env import ClimbEnv, make_env
from learning.env_config import EnvConfig
from learning.observations import ACTOR_LAYOUT, CRITIC_LAYOUT, actor_layout, critic_layout
from learning.rewards import RewardConfig, compute_rewards, reference_rewards
from models import names
from models.errors import InvalidValueError
from models.presets import tron1

SPEC = tron1().without_abad()
N = 3
LEGS = [0, 1, 3, 4]  # hip, knee of L then R in (hip, knee, wheel) x (L, R)
WHEELS = [2, 5]


@pytest.fixture(scope="module")
def env() -> ClimbEnv:
    env = make_env(SPEC, EnvConfig(num_envs=N, seed=2), instruction="cosine")
    rng = np.random.default_rng(0)
    for _ in range(30):
        env.step(rng.normal(0.0, 0.5, (N, env.num_actions)))
    return env


def test_sizes_and_indices_come_from_the_layout(env: ClimbEnv) -> None:
    assert env.num_actions == 6 and ClimbEnv.num_actions == 8  # LimX's count unchanged
    sizes = {t.name: t.size for t in env.actor_layout.terms}
    assert sizes == {
        "base_ang_vel": 3,
        "projected_gravity": 3,
        "leg_joint_pos": 4,
        "joint_vel": 6,
        "last_actions": 6,
        "commands": 3,
    }
    assert env.actor_layout.size == 25 and env.critic_layout.size == 25 + 86
    # LimX's layouts: the shipped policies' 31 inputs, in their order.
    assert actor_layout() == ACTOR_LAYOUT and critic_layout() == CRITIC_LAYOUT
    assert ACTOR_LAYOUT.size == 31 and [t.size for t in ACTOR_LAYOUT.terms] == [3, 3, 6, 8, 8, 3]
    s = env.state
    assert s.q.shape == (N, 6) and s.leg_targets.shape == (N, 4)
    assert s.leg_index.tolist() == LEGS and s.wheel_index.tolist() == WHEELS
    assert s.hip_knee_index.tolist() == [[0, 1], [3, 4]]
    assert s.penalised_contact.shape == (N, len(SPEC.layout.penalised_bodies)) == (N, 5)
    m = env.model
    assert [m.actuator(i).name for i in env._act] == list(SPEC.layout.joint_names)
    dr = env.randomizer
    assert dr.kp_factor.shape == dr.default_offset.shape == (N, 6)
    assert np.all(dr.default_offset[:, WHEELS] == 0.0)


def test_a_step_drives_six_joints_and_observes_them(env: ClimbEnv) -> None:
    obs, reward, _, _ = env.step(np.zeros((N, 6)))
    assert obs["policy"].shape == (N, 25) and obs["critic"].shape == (N, 111)
    assert np.isfinite(obs["critic"]).all() and np.isfinite(reward).all()
    s = env.state
    sl = env.critic_layout.slices
    np.testing.assert_allclose(
        obs["critic"][:, sl["leg_joint_pos"]], s.q[:, LEGS] - s.default_q[:, LEGS], rtol=1e-6
    )
    np.testing.assert_allclose(obs["critic"][:, sl["joint_vel"]], 0.05 * s.qd, rtol=1e-6)
    # The wheels are velocity servos: their column of the targets is the commanded speed.
    target = env._default_q + env._scale * s.actions
    assert np.allclose(env.ctrl[:, env._act][:, WHEELS], target[:, WHEELS] - 0.0)
    with pytest.raises(ValueError):
        env.step(np.zeros((N, 8)))  # LimX's 8 actions do not fit 6 joints


def test_the_feedforward_moves_only_hip_and_knee(env: ClimbEnv) -> None:
    trigger = env.trigger
    for _ in range(100):  # force the left legs up once the trigger is armed
        trigger.step(np.zeros((N, 2)), np.array([[True, False]] * N))
        if trigger.lifting[:, 0].all():
            break
    for _ in range(3):
        trigger.step(np.zeros((N, 2)))
    lifting = trigger.lifting.copy()
    assert lifting[:, 0].all()
    a_ff = env.feedforward()
    assert a_ff.shape == (N, 6) and np.all(a_ff[:, WHEELS] == 0.0)
    for side, columns in ((0, [0, 1]), (1, [3, 4])):
        moved = np.abs(a_ff[:, columns]).max(axis=1) > 0.0
        np.testing.assert_array_equal(moved, lifting[:, side])  # hip and knee of lifted legs


def test_compiled_rewards_and_state_read_agree_with_their_references(env: ClimbEnv) -> None:
    s = env.state
    s.potential_prev[:] = s.potential
    fast_total, fast = compute_rewards(s, env.reward_config)
    ref_total, ref = reference_rewards(s, env.reward_config)
    for name in fast:
        np.testing.assert_allclose(fast[name], ref[name], rtol=1e-12, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(fast_total, ref_total, rtol=1e-12, atol=1e-12)
    fields = [f.name for f in dataclasses.fields(s) if f.name not in ("dt", "k_ff")]
    avg = np.zeros((N, 2, 3))
    before = {name: getattr(s, name).copy() for name in fields}
    env._read_state(avg)
    fast_state = {name: getattr(s, name).copy() for name in fields}
    for name in fields:
        getattr(s, name)[...] = before[name]
    env._read_state_reference(avg)
    for name in fields:
        np.testing.assert_array_equal(fast_state[name], getattr(s, name), err_msg=name)


def test_rewards_and_terminations_read_the_robots_own_joints_and_bodies(env: ClimbEnv) -> None:
    rewards = env.reward_config
    assert len(rewards.leg_lower) == 4 and rewards == RewardConfig.for_robot(SPEC)
    assert rewards.leg_lower[:2] == (SPEC.hip_range[0], SPEC.knee_range[0])
    layout = SPEC.layout
    assert [layout.penalised_bodies[i] for i in env._termination_contacts] == [names.BASE_LINK]
    # A LimX robot's joint limits on this robot are refused, naming the count.
    limx = EnvConfig(num_envs=1, rewards=RewardConfig(), use_instruction=False)
    with pytest.raises(InvalidValueError, match=r"rewards.leg_lower=.*4 values"):
        ClimbEnv(SPEC, limx)


def test_bench_env_drives_the_robots_six_joints(tmp_path, capsys) -> None:
    import json

    from ctbc_hybrid.cli import main

    robot = tmp_path / "tron1_hkw.json"
    robot.write_text(json.dumps(SPEC.to_dict()))
    argv = ["bench", "env", "--robot", str(robot), "--envs", "4", "--threads", "1"]
    assert main([*argv, "--steps", "5"]) == 0
    assert json.loads(capsys.readouterr().out)["env_steps_per_s"] > 0
    # The shipped policy drives LimX's 8 joints: refused, one line.
    assert main([*argv, "--steps", "5", "--actions", "policy"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "shipped policy's 8 joints" in err[0] and "has 6" in err[0]
