"""``RslVecEnv``: :class:`learning.env.ClimbEnv` behind rsl-rl-lib's ``VecEnv`` interface.

Observation groups ``"policy"`` (actor, Table I) and ``"critic"`` (privileged) as TensorDicts on
the CPU, plus, with a history length H > 0, ``"history"`` (the last H actor observations, oldest
first, (N, H * 31)) and ``"velocity"`` (the true base linear velocity in the base frame, (N, 3)
[m/s], the estimator's target), built by :class:`learning.estimator.ObservationHistory`; an env
reset in a step restarts its history from its first observation. ``extras["time_outs"]`` marks
time-outs (PPO bootstraps them); ``extras["log"]`` carries per-step means that rsl-rl writes to
TensorBoard: every reward term, the terrain level, k_ff, lift events per env-second, and for the
stairs envs their mean riser height and the share of their finished episodes that passed the top
(a moving average over about the last ``STAIRS_WINDOW`` of them: unlike the level, it falls when
robots climb a few steps and fall). k_ff follows its schedule by PPO iteration, counted from the
env steps (``num_steps_per_env`` per iteration).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from controllers.schedules import KffSchedule
from learning.env import ClimbEnv
from learning.estimator import ObservationHistory
from learning.terrain_batch import STAIRS

#: Finished stairs episodes the logged pass rate averages over, roughly (exponential weights).
STAIRS_WINDOW = 500


class RslVecEnv(VecEnv):
    """rsl-rl view of a ClimbEnv (numpy inside, torch at the boundary, one torch thread)."""

    def __init__(
        self,
        env: ClimbEnv,
        k_ff_schedule: KffSchedule,
        num_steps_per_env: int,
        start_iteration: int = 0,
        history_length: int = 0,
    ) -> None:
        """Wrap ``env``.

        Args:
            env: The batched env.
            k_ff_schedule: Feedforward gain by PPO iteration.
            num_steps_per_env: Rollout length per iteration (to count iterations).
            start_iteration: Iteration the count starts from (a resumed run).
            history_length: Actor observations kept for the estimator (0: no ``"history"`` and
                ``"velocity"`` groups).
        """
        self.env = env
        self.num_envs = env.num_envs
        self.num_actions = env.num_actions
        self.max_episode_length = env.config.max_episode_steps
        self.device = "cpu"
        self.cfg = {"env": repr(env.config)}
        self.k_ff_schedule = k_ff_schedule
        self.num_steps_per_env = num_steps_per_env
        self.steps = start_iteration * num_steps_per_env
        self.env.set_k_ff(k_ff_schedule(start_iteration))
        self.history = ObservationHistory(env.num_envs, history_length, env.actor_layout.size)
        self.stairs_pass_rate = 0.0
        self._obs = self._to_tensordict(
            self.history.start(env.observations(), env.state.base_lin_vel)
        )

    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Current episode lengths (policy steps), (N,)."""
        return torch.as_tensor(self.env.episode_step)

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self.env.episode_step[:] = value.cpu().numpy()

    @property
    def iteration(self) -> int:
        """PPO iteration the current rollout belongs to."""
        return self.steps // self.num_steps_per_env

    def _to_tensordict(self, obs: dict[str, np.ndarray]) -> TensorDict:
        return TensorDict(
            {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in obs.items()},
            batch_size=[self.num_envs],
        )

    def get_observations(self) -> TensorDict:
        """The latest observations."""
        return self._obs

    def step(
        self, actions: torch.Tensor
    ) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict[str, Any]]:
        """One policy step; k_ff is updated at iteration boundaries."""
        if self.steps % self.num_steps_per_env == 0:
            self.env.set_k_ff(self.k_ff_schedule(self.iteration))
        obs, reward, done, info = self.env.step(actions.detach().cpu().numpy())
        self.steps += 1
        reset = done if self.env.config.auto_reset else None
        self._obs = self._to_tensordict(self.history.step(obs, self.env.state.base_lin_vel, reset))
        dt = self.env.config.dt
        log = {f"/reward/{k}": float(v.mean()) / dt for k, v in info["reward_terms"].items()}
        finished, passed = info["stairs_episodes"]
        if finished:
            # One weight per finished stairs episode: about the last STAIRS_WINDOW of them.
            keep = (1.0 - 1.0 / STAIRS_WINDOW) ** finished
            self.stairs_pass_rate = keep * self.stairs_pass_rate + (1.0 - keep) * (
                passed / finished
            )
        terrain = self.env.terrain
        stairs = terrain.kind == STAIRS
        stairs_height = terrain.height[stairs].mean() if stairs.any() else 0.0
        log.update(
            {
                "/terrain/level": float(self.env.level.mean()),
                "/terrain/stairs_pass_rate": self.stairs_pass_rate,
                "/terrain/stairs_height_cm": 100.0 * float(stairs_height),
                "/curriculum/k_ff": self.env.k_ff,
                "/trigger/lift_starts_per_env_s": float(self.env.trigger.started.sum())
                / (self.num_envs * dt),
                "/env/nonfinite_resets": float(info["nonfinite_resets"]),
            }
        )
        extras = {
            "time_outs": torch.from_numpy(info["time_outs"].astype(np.float32)),
            "log": log,
        }
        return (
            self._obs,
            torch.from_numpy(reward.astype(np.float32)),
            torch.from_numpy(done.astype(np.int64)),
            extras,
        )
