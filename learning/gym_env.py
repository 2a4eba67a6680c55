"""Gymnasium single-env view of :class:`learning.env.ClimbEnv`: ``ctbc/Tron1Climb-v0``.

For tools that speak Gymnasium (checkers, other RL libraries, quick experiments). Training uses
the batched env directly. ``import learning`` registers the id.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np

from learning.env import DESIGN_STEP, make_env
from learning.env_config import EnvConfig
from learning.robot_settings import design_step_for_robot, env_config_for_robot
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
            robot: Preset name or spec file (``FILE.json``), whose robot-dependent settings
                are scaled to it (:func:`learning.robot_settings.env_config_for_robot`, the
                optimized instruction's design step too; a preset's unchanged).
            **config: :class:`EnvConfig` fields (``num_envs`` is fixed to 1), set last.
        """
        config.update(num_envs=1, auto_reset=False)
        spec = get_robot(robot)
        env_config = dataclasses.replace(env_config_for_robot(spec, EnvConfig()), **config)
        design_step = design_step_for_robot(spec, DESIGN_STEP)
        self._env = make_env(spec, env_config, instruction, design_step)
        clip = self._env.config.action_clip
        size = self._env.actor_layout.size
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.action_space = gym.spaces.Box(-clip, clip, (self._env.num_actions,), np.float32)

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
