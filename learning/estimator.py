"""Velocity estimator: an MLP from a history of actor observations to the base linear velocity.

The actor cannot sense its base velocity (Table I has none); CTBC adds "an MLP encoder for state
estimation" after Ji et al.'s concurrent estimator: a network trained by regression on the true
velocity *while* the policy trains, whose estimate the actor reads as three extra inputs. Here:

- :class:`ObservationHistory` keeps the last ``H`` actor observations per env and builds the
  observation groups ``"history"`` (N, H * 31) and ``"velocity"`` (N, 3); training
  (:class:`learning.vec_env.RslVecEnv`) and evaluation both use it, so the window is built one way;
- :class:`VelocityEstimator`: history -> base linear velocity in the base frame [m/s];
- :class:`EstimatorActor`: rsl-rl's ``MLPModel`` whose MLP input is
  ``[normalised policy obs, estimate.detach()]``: PPO's loss never reaches the estimator;
- :class:`EstimatorPPO`: rsl-rl's PPO plus the estimator's MSE, minimised by its own Adam after
  each PPO update on the same rollout (LimX's setup, FACTS.md), logged as ``Loss/estimator``.

History rule: frames are oldest first, so the last 31 numbers are the current observation; an env
that was reset this step has every frame set to its first observation (it spawned at rest, and a
repeated frame is a state the robot can be in, while zeros are not: zero projected gravity never
happens).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from itertools import chain

import numpy as np
import torch
from rsl_rl.algorithms import PPO
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP, EmpiricalNormalization, HiddenState
from rsl_rl.storage import RolloutStorage
from rsl_rl.utils import resolve_optimizer
from tensordict import TensorDict

#: Observation group of the flattened history (N, H * 31), oldest frame first.
HISTORY_GROUP = "history"
#: Observation group of the true base linear velocity in the base frame (N, 3) [m/s]: the
#: estimator's regression target, never an actor input.
VELOCITY_GROUP = "velocity"
#: ``obs_groups`` sets that name the estimator's input and target groups.
ESTIMATOR_SET, TARGET_SET = "estimator", "estimator_target"
#: Size of the estimate (vx, vy, vz).
ESTIMATE_DIM = 3
#: Observation key under which :meth:`EstimatorPPO.update` stores the rollout's estimates for
#: PPO's epochs (the estimator does not change during them), so each is computed once.
ESTIMATE_KEY = "estimate"


class ObservationHistory:
    """The last ``length`` actor observations of every env, oldest first.

    ``length = 0`` keeps nothing and adds no groups (a policy without estimator).
    """

    def __init__(self, num_envs: int, length: int, frame_dim: int) -> None:
        """An empty window of ``(num_envs, length, frame_dim)`` float32 frames."""
        if length < 0:
            raise ValueError(f"history length must be >= 0, got {length}")
        self.length = length
        self.frames = np.zeros((num_envs, length, frame_dim), dtype=np.float32)

    @property
    def flat(self) -> np.ndarray:
        """A copy of the window as ``(num_envs, length * frame_dim)``, oldest frame first."""
        n = self.frames.shape[0]
        return self.frames.reshape(n, -1).copy()

    def reset(self, frame: np.ndarray, ids: np.ndarray | None = None) -> None:
        """Fill every slot of envs ``ids`` (all when None) with their current ``frame`` (N, D)."""
        rows = slice(None) if ids is None else np.asarray(ids)
        self.frames[rows] = np.asarray(frame, dtype=np.float32)[rows, None, :]

    def push(self, frame: np.ndarray, reset: np.ndarray | None = None) -> None:
        """Append ``frame`` (N, D); envs flagged in ``reset`` (N,) bool restart from it."""
        if self.length == 0:
            return
        self.frames[:, :-1] = self.frames[:, 1:]
        self.frames[:, -1] = frame
        if reset is not None and np.any(reset):
            self.reset(frame, np.flatnonzero(reset))

    def groups(self, obs: dict[str, np.ndarray], base_lin_vel: np.ndarray) -> dict[str, np.ndarray]:
        """``obs`` plus ``"history"`` and ``"velocity"`` (copies) when the window is not empty.

        Args:
            obs: The env's groups (``"policy"``, ``"critic"``).
            base_lin_vel: True base linear velocity in the base frame (N, 3) [m/s].
        """
        out = dict(obs)
        if self.length:
            out[HISTORY_GROUP] = self.flat
            out[VELOCITY_GROUP] = np.asarray(base_lin_vel, dtype=np.float32).copy()
        return out

    def start(self, obs: dict[str, np.ndarray], base_lin_vel: np.ndarray) -> dict[str, np.ndarray]:
        """Restart every env from ``obs`` (after a full reset); returns the groups."""
        if self.length:
            self.reset(obs["policy"])
        return self.groups(obs, base_lin_vel)

    def step(
        self,
        obs: dict[str, np.ndarray],
        base_lin_vel: np.ndarray,
        reset: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Push the step's ``obs["policy"]`` (``reset``: envs reset in it); returns the groups."""
        self.push(obs["policy"], reset)
        return self.groups(obs, base_lin_vel)


class VelocityEstimator(torch.nn.Module):
    """History (B, H * D) -> base linear velocity (B, 3) [m/s].

    Frames are normalised by one running mean/std per observation entry, shared by the ``H``
    frames (they are the same quantities at different times).
    """

    def __init__(
        self,
        frame_dim: int,
        length: int,
        hidden_dims: Sequence[int] = (128, 64),
        activation: str = "elu",
        normalization: bool = True,
    ) -> None:
        """Build the normaliser and the MLP."""
        super().__init__()
        self.frame_dim, self.length = frame_dim, length
        self.normalizer: torch.nn.Module = (
            EmpiricalNormalization(frame_dim) if normalization else torch.nn.Identity()
        )
        self.mlp = MLP(frame_dim * length, ESTIMATE_DIM, list(hidden_dims), activation)

    def forward(self, history: torch.Tensor) -> torch.Tensor:
        """Estimate the velocity from the flattened history."""
        frames = history.reshape(history.shape[0], self.length, self.frame_dim)
        return self.mlp(self.normalizer(frames).flatten(1))

    def update_normalization(self, history: torch.Tensor) -> None:
        """Update the frame statistics from a batch of histories (train mode only)."""
        if isinstance(self.normalizer, EmpiricalNormalization):
            self.normalizer.update(history.reshape(-1, self.frame_dim))


class EstimatorActor(MLPModel):
    """rsl-rl's ``MLPModel`` actor that reads ``[obs, estimate]`` and owns the estimator.

    The observation normaliser covers the policy obs only; the estimate (m/s, O(1)) enters as
    is and detached, so the actor's gradients stop at it.
    """

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        hidden_dims: tuple[int, ...] | list[int] = (128, 128),
        activation: str = "elu",
        obs_normalization: bool = False,
        distribution_cfg: dict | None = None,
        estimator_hidden_dims: tuple[int, ...] | list[int] = (128, 64),
        history_length: int = 5,
    ) -> None:
        """As ``MLPModel``, plus the estimator's hidden sizes and history length [frames].

        The estimator's input groups come from ``obs_groups["estimator"]`` (default
        ``["history"]``), its target from ``obs_groups["estimator_target"]`` (``["velocity"]``).
        """
        super().__init__(
            obs,
            obs_groups,
            obs_set,
            output_dim,
            hidden_dims=hidden_dims,
            activation=activation,
            obs_normalization=obs_normalization,
            distribution_cfg=distribution_cfg,
        )
        self.history_groups = list(obs_groups.get(ESTIMATOR_SET, [HISTORY_GROUP]))
        self.target_groups = list(obs_groups.get(TARGET_SET, [VELOCITY_GROUP]))
        history_dim = sum(obs[g].shape[-1] for g in self.history_groups)
        if history_length < 1 or history_dim % history_length:
            raise ValueError(
                f"history of {history_dim} values does not split into {history_length} frames"
            )
        self.estimator = VelocityEstimator(
            history_dim // history_length,
            history_length,
            estimator_hidden_dims,
            activation,
            obs_normalization,
        )

    def _get_latent_dim(self) -> int:
        return self.obs_dim + ESTIMATE_DIM

    def get_latent(
        self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: HiddenState = None
    ) -> torch.Tensor:
        """``[normalised policy obs, estimate.detach()]`` (the stored estimate when given)."""
        latent = super().get_latent(obs, masks, hidden_state)
        estimate = obs[ESTIMATE_KEY] if ESTIMATE_KEY in obs.keys() else self.estimate(obs)
        return torch.cat([latent, estimate.detach()], dim=-1)

    def estimate(self, obs: TensorDict) -> torch.Tensor:
        """The estimator's velocity (B, 3) [m/s], with its gradient."""
        return self.estimator(torch.cat([obs[g] for g in self.history_groups], dim=-1))

    def estimator_batch(self, obs: TensorDict) -> tuple[torch.Tensor, torch.Tensor]:
        """Copies of (history, target) from a batch of observations."""
        history = torch.cat([obs[g] for g in self.history_groups], dim=-1)
        target = torch.cat([obs[g] for g in self.target_groups], dim=-1)
        return history.detach().clone(), target.detach().clone()

    def update_normalization(self, obs: TensorDict) -> None:
        """Update the actor's and the estimator's observation statistics."""
        super().update_normalization(obs)
        if self.obs_normalization:
            self.estimator.update_normalization(
                torch.cat([obs[g] for g in self.history_groups], dim=-1)
            )

    def as_onnx(self, verbose: bool) -> torch.nn.Module:
        """Not rsl-rl's single-input export: see :mod:`learning.export`."""
        raise NotImplementedError("export an EstimatorActor with learning.export.export_policy")

    def as_jit(self) -> torch.nn.Module:
        """Not supported: see :mod:`learning.export`."""
        raise NotImplementedError("export an EstimatorActor with learning.export.export_policy")


class EstimatorPPO(PPO):
    """rsl-rl's PPO plus the concurrent estimator's regression.

    PPO's optimiser gets every parameter except the estimator's; after PPO's epochs, the estimator
    fits the rollout's (history, true velocity) pairs by MSE for the same number of epochs and
    minibatches with its own Adam. The mean MSE [(m/s)^2] is returned as ``loss_dict["estimator"]``
    (TensorBoard ``Loss/estimator``); its optimiser state is saved beside PPO's.
    """

    actor: EstimatorActor

    def __init__(
        self,
        actor: MLPModel,
        critic: MLPModel,
        storage: RolloutStorage,
        estimator_learning_rate: float = 1e-3,
        **kwargs: object,
    ) -> None:
        """PPO's arguments plus ``estimator_learning_rate``."""
        if not isinstance(actor, EstimatorActor):
            raise TypeError(f"EstimatorPPO needs an EstimatorActor, got {type(actor).__name__}")
        if kwargs.get("multi_gpu_cfg") is not None:
            raise ValueError("EstimatorPPO does not reduce the estimator's gradients across GPUs")
        super().__init__(actor, critic, storage, **kwargs)
        estimator = {id(p) for p in actor.estimator.parameters()}
        ppo_params = [
            p for p in chain(actor.parameters(), critic.parameters()) if id(p) not in estimator
        ]
        optimizer = str(kwargs.get("optimizer", "adam"))
        self.optimizer = resolve_optimizer(optimizer)(ppo_params, lr=self.learning_rate)
        self.estimator_optimizer = torch.optim.Adam(
            actor.estimator.parameters(), lr=estimator_learning_rate
        )
        self.estimator_seconds: list[float] = []  # each update_estimator's wall-clock [s]

    def update(self) -> dict[str, float]:
        """PPO's update, then the estimator's; adds ``"estimator"`` to the loss dict.

        PPO's epochs read the rollout's estimates from the storage (``ESTIMATE_KEY``),
        computed once here: the estimator only changes after them.
        """
        stored = self.storage.observations
        obs = stored.flatten(0, 1)
        history, target = self._raw_actor.estimator_batch(obs)
        with torch.no_grad():
            estimate = self._raw_actor.estimate(obs)
        stored[ESTIMATE_KEY] = estimate.view(*stored.batch_size, ESTIMATE_DIM)
        try:
            loss_dict = super().update()
        finally:
            del stored[ESTIMATE_KEY]  # the next rollout's transitions have no such key
        loss_dict["estimator"] = self.update_estimator(history, target)
        return loss_dict

    def update_estimator(self, history: torch.Tensor, target: torch.Tensor) -> float:
        """Minimise the MSE on (history, target) pairs; returns the mean minibatch loss."""
        start = time.perf_counter()
        estimator = self._raw_actor.estimator
        total, count = 0.0, 0
        for _ in range(self.num_learning_epochs):
            order = torch.randperm(history.shape[0], device=history.device)
            for ids in order.chunk(self.num_mini_batches):
                loss = (estimator(history[ids]) - target[ids]).pow(2).mean()
                self.estimator_optimizer.zero_grad()
                loss.backward()
                self.estimator_optimizer.step()
                total += loss.item()
                count += 1
        # PPO clips the actor's gradient norm over all its parameters: leave no stale ones here.
        self.estimator_optimizer.zero_grad(set_to_none=True)
        self.estimator_seconds.append(time.perf_counter() - start)
        return total / max(count, 1)

    def save(self) -> dict:
        """PPO's state plus the estimator's optimiser."""
        state = super().save()
        state["estimator_optimizer_state_dict"] = self.estimator_optimizer.state_dict()
        return state

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        """PPO's load plus the estimator's optimiser (when the optimiser is loaded)."""
        iteration = super().load(loaded_dict, load_cfg, strict)
        if (load_cfg is None or load_cfg.get("optimizer")) and (
            "estimator_optimizer_state_dict" in loaded_dict
        ):
            self.estimator_optimizer.load_state_dict(loaded_dict["estimator_optimizer_state_dict"])
        return iteration
