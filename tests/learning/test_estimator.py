"""The concurrent velocity estimator: history window, detached estimate, MSE fit, legacy runs.

Its training in a run (loss every iteration, resumed with its optimiser) is tested with the
shared run of tests/learning/test_train.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from rsl_rl.utils import resolve_class
from tensordict import TensorDict

from controllers.schedules import schedule_from_name
from learning.env import ClimbEnv, make_env
from learning.env_config import EnvConfig
from learning.estimator import (
    HISTORY_GROUP,
    VELOCITY_GROUP,
    EstimatorActor,
    ObservationHistory,
    VelocityEstimator,
)
from learning.evaluation import load_policy, template_observations
from learning.train import TrainConfig, train_config_from_dict
from learning.vec_env import RslVecEnv
from models.presets import get_robot

SPEC = get_robot("tron1")
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _one_torch_thread():
    # Small CPU networks: a second thread on 2 shared cores is ~20x slower (FACTS.md).
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _env(num_envs: int, seed: int = 0) -> ClimbEnv:
    return make_env(SPEC, EnvConfig(num_envs=num_envs, seed=seed), "cosine")


def test_history_is_oldest_first_and_a_reset_env_restarts_from_its_first_frame() -> None:
    history = ObservationHistory(num_envs=2, length=3, frame_dim=2)
    frame = [np.full((2, 2), float(k), dtype=np.float32) for k in range(4)]
    vel = np.zeros((2, 3))
    first = history.start({"policy": frame[0]}, vel)[HISTORY_GROUP]
    np.testing.assert_array_equal(first, np.zeros((2, 6)))
    history.step({"policy": frame[1]}, vel)
    groups = history.step({"policy": frame[2]}, vel, reset=np.array([False, True]))
    np.testing.assert_array_equal(groups[HISTORY_GROUP][0], [0, 0, 1, 1, 2, 2])
    np.testing.assert_array_equal(groups[HISTORY_GROUP][1], [2, 2, 2, 2, 2, 2])
    # Returned groups are copies: the next push must not rewrite what a rollout stored.
    history.step({"policy": frame[3]}, vel + 1.0)
    np.testing.assert_array_equal(groups[HISTORY_GROUP][0], [0, 0, 1, 1, 2, 2])
    np.testing.assert_array_equal(groups[VELOCITY_GROUP], vel)
    # Without an estimator the groups pass through unchanged.
    assert set(ObservationHistory(2, 0, 2).start({"policy": frame[0]}, vel)) == {"policy"}


def test_vec_env_history_follows_the_policy_obs_and_restarts_reset_envs() -> None:
    env = _env(4)
    vec = RslVecEnv(env, schedule_from_name("constant", k=1.0), 8, history_length=3)
    obs = vec.get_observations()
    assert obs[HISTORY_GROUP].shape == (4, 3 * 31) and obs[VELOCITY_GROUP].shape == (4, 3)
    torch.testing.assert_close(obs[HISTORY_GROUP][:, -31:], obs["policy"])
    # Env 0 times out on the next step and is reset inside it.
    lengths = torch.zeros(4, dtype=torch.long)
    lengths[0] = env.config.max_episode_steps - 1
    vec.episode_length_buf = lengths
    previous = obs["policy"].clone()
    obs, _, done, _ = vec.step(torch.zeros(4, 8))
    assert done[0] and not done[1:].any()
    frames = obs[HISTORY_GROUP].reshape(4, 3, 31)
    torch.testing.assert_close(frames[:, -1], obs["policy"])
    torch.testing.assert_close(frames[1:, -2], previous[1:])
    torch.testing.assert_close(frames[0], obs["policy"][0].expand(3, 31))
    torch.testing.assert_close(
        obs[VELOCITY_GROUP], torch.from_numpy(env.state.base_lin_vel.astype(np.float32))
    )


def test_estimator_mse_falls_well_below_the_target_variance_on_real_env_data() -> None:
    env = _env(16, seed=3)
    history = ObservationHistory(16, 5, 31)
    rng = np.random.default_rng(0)
    groups = history.start(env.observations(), env.state.base_lin_vel)
    inputs, targets = [], []
    for _ in range(60):
        actions = rng.normal(0.0, 0.3, (16, 8))
        actions[:, [3, 7]] += rng.uniform(-1.0, 2.0, (16, 1))  # drive both wheels
        obs, _, done, _ = env.step(actions)
        groups = history.step(obs, env.state.base_lin_vel, done)
        inputs.append(groups[HISTORY_GROUP])
        targets.append(groups[VELOCITY_GROUP])
    x = torch.from_numpy(np.concatenate(inputs))
    y = torch.from_numpy(np.concatenate(targets))
    torch.manual_seed(0)
    estimator = VelocityEstimator(31, 5, (128, 64))
    estimator.update_normalization(x)
    optimizer = torch.optim.Adam(estimator.parameters(), lr=1e-3)
    with torch.no_grad():
        start = float((estimator(x) - y).pow(2).mean())
    for _ in range(300):
        loss = (estimator(x) - y).pow(2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        end = float((estimator(x) - y).pow(2).mean())
    variance = float(y.var(dim=0).mean())
    assert variance > 1e-3  # the data moves, so predicting the mean is not enough
    assert end < 0.1 * variance and end < 0.1 * start


def test_the_actor_gradient_stops_at_the_estimate() -> None:
    config = TrainConfig()
    cfg = config.rsl_rl()
    template = template_observations(config, 1)
    torch.manual_seed(0)
    actor_class, actor_cfg = resolve_class(cfg["actor"])
    assert actor_class is EstimatorActor
    actor = actor_class(template, cfg["obs_groups"], "actor", 8, **actor_cfg)
    obs = TensorDict(
        {
            "policy": torch.randn(32, 31),
            HISTORY_GROUP: torch.randn(32, 5 * 31),
            VELOCITY_GROUP: torch.randn(32, 3),
        },
        batch_size=[32],
    )
    # PPO's loss reaches the actor only through the log-probability, entropy and mean.
    actions = actor(obs, stochastic_output=True).detach()
    ppo_like = -actor.get_output_log_prob(actions).mean() - actor.output_entropy.mean()
    ppo_like = ppo_like + actor(obs).pow(2).mean()
    ppo_like.backward()
    for name, p in actor.estimator.named_parameters():
        assert p.grad is None or not p.grad.any(), name
    assert any(p.grad is not None and p.grad.any() for p in actor.mlp.parameters())
    # ... while the estimate itself does move the actions (it is an input).
    with torch.no_grad():
        base = actor(obs)
        shifted = obs.clone()
        shifted[HISTORY_GROUP] = shifted[HISTORY_GROUP] + 1.0
        assert not torch.allclose(actor(shifted), base)
    # The estimator's MSE reaches the estimator only.
    actor.zero_grad(set_to_none=True)
    history, target = actor.estimator_batch(obs)
    (actor.estimator(history) - target).pow(2).mean().backward()
    assert all(p.grad is None for p in actor.mlp.parameters())
    assert all(p.grad is not None for p in actor.estimator.parameters())


def test_ppo_updates_leave_the_estimator_to_its_own_loss(capsys) -> None:
    from rsl_rl.runners import OnPolicyRunner

    config = TrainConfig(num_steps_per_env=8, num_mini_batches=2, num_learning_epochs=2)
    vec = RslVecEnv(_env(8), config.k_ff(), 8, history_length=config.history_length)
    torch.manual_seed(0)
    runner = OnPolicyRunner(vec, config.rsl_rl(), log_dir=None, device="cpu")
    alg, actor = runner.alg, runner.alg.actor
    estimator_ids = {id(p) for p in actor.estimator.parameters()}
    ppo_ids = {id(p) for group in alg.optimizer.param_groups for p in group["params"]}
    assert not estimator_ids & ppo_ids
    assert len(ppo_ids) == len(list(actor.mlp.parameters())) + len(
        list(actor.distribution.parameters())
    ) + len(list(alg.critic.parameters()))
    # With the estimator's own step switched off, PPO's epochs must not move it.
    alg.update_estimator = lambda history, target: 0.0
    estimator = [p.detach().clone() for p in actor.estimator.parameters()]
    policy = [p.detach().clone() for p in actor.mlp.parameters()]
    runner.learn(1)
    for before, after in zip(estimator, actor.estimator.parameters(), strict=True):
        assert torch.equal(before, after) and after.grad is None
    assert any(not torch.equal(a, b) for a, b in zip(policy, actor.mlp.parameters(), strict=True))
    # ... and its own step moves it and reports a finite MSE, leaving no gradients behind.
    del alg.update_estimator
    runner.learn(1)
    assert any(
        not torch.equal(a, b) for a, b in zip(estimator, actor.estimator.parameters(), strict=True)
    )
    assert all(p.grad is None for p in actor.estimator.parameters())
    history, target = actor.estimator_batch(vec.get_observations())
    assert history.shape == (8, 5 * 31) and target.shape == (8, 3)
    capsys.readouterr()


def test_runs_saved_before_the_estimator_load_without_it() -> None:
    assert train_config_from_dict({"variant": "ctbc"}).estimator is False
    assert train_config_from_dict({"estimator": True, "history_length": 3}).history_length == 3
    policy = load_policy(REPO / "tests" / "fixtures" / "legacy-no-estimator")
    assert not isinstance(policy.actor, EstimatorActor) and policy.history_length == 0
    groups = policy.new_history(2).start(
        {"policy": np.zeros((2, 31), dtype=np.float32)}, np.zeros((2, 3))
    )
    actions = policy.act(groups)
    assert actions.shape == (2, 8) and np.isfinite(actions).all()


def test_invalid_history_length_is_a_typed_error() -> None:
    from models.errors import InvalidValueError

    with pytest.raises(InvalidValueError, match="history_length"):
        TrainConfig(history_length=0)
    assert TrainConfig(estimator=False, history_length=0).actor_history_length == 0


def test_stored_estimates_give_the_same_update_as_recomputing_them() -> None:
    from rsl_rl.algorithms import PPO
    from rsl_rl.runners import OnPolicyRunner

    from learning.estimator import ESTIMATE_KEY

    config = TrainConfig(num_steps_per_env=8, num_mini_batches=2, num_learning_epochs=2)

    def one_iteration(recompute: bool) -> list[torch.Tensor]:
        vec = RslVecEnv(_env(8), config.k_ff(), 8, history_length=config.history_length)
        torch.manual_seed(0)
        runner = OnPolicyRunner(vec, config.rsl_rl(), log_dir=None, device="cpu")
        alg = runner.alg
        if recompute:

            def update() -> dict[str, float]:
                history, target = alg.actor.estimator_batch(alg.storage.observations.flatten(0, 1))
                losses = PPO.update(alg)
                return {**losses, "estimator": alg.update_estimator(history, target)}

            alg.update = update
        runner.learn(1)
        assert ESTIMATE_KEY not in alg.storage.observations.keys()
        return [p.detach().clone() for p in [*alg.actor.parameters(), *alg.critic.parameters()]]

    stored, recomputed = one_iteration(False), one_iteration(True)
    for a, b in zip(stored, recomputed, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-6)
