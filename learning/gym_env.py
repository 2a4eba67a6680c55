"""Gymnasium single-env view of :class:`learning.env.ClimbEnv`: ``ctbc/Tron1Climb-v0``.

For tools that speak Gymnasium (checkers, other RL libraries, quick experiments). Training uses
the batched env directly. ``import learning`` registers the id.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from learning.env import make_env
from learning.env_config import EnvConfig
from models.presets import get_robot


class Tron1ClimbEnv(gym.Env):
    """One Tron1 on the curriculum staircases; observations are the actor's (Table I).

    ``info`` carries the privileged (critic) observation and the reward terms.
    """

    metadata = {"render_modes": []}  # noqa: RUF012 - Gymnasium's declared instance attribute

    def __init__(self, instruction: str = "optimized", robot: str = "tron1", **config: Any):
        """Build the env.

        Args:
            instruction: ``"optimized"`` or ``"cosine"``.
            robot: Preset name.
            **config: :class:`EnvConfig` fields (``num_envs`` is fixed to 1).
        """
        config.update(num_envs=1, auto_reset=False)
        self._env = make_env(get_robot(robot), EnvConfig(**config), instruction)
        clip = self._env.config.action_clip
        size = self._env.actor_layout.size
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.action_space = gym.spaces.Box(-clip, clip, (8,), np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode (``seed`` re-seeds terrain, commands and noise)."""
        super().reset(seed=seed)
        if seed is not None:
            self._env.seed(seed)
        obs = self._env.reset(np.array([0]))
        return obs["policy"][0], {"critic": obs["critic"][0]}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One policy step (50 Hz)."""
        obs, reward, done, info = self._env.step(np.asarray(action, dtype=float)[None, :])
        truncated = bool(info["time_outs"][0])
        terminated = bool(done[0]) and not truncated
        extras = {
            "critic": obs["critic"][0],
            "reward_terms": {k: float(v[0]) for k, v in info["reward_terms"].items()},
        }
        return obs["policy"][0], float(reward[0]), terminated, truncated, extras
