"""Training: rsl-rl-lib's PPO (asymmetric actor-critic) on the batched env, resumable.

A run directory holds everything needed to continue or reproduce it::

    RUN_DIR/config.json        exact robot spec, env, training config and variant
    RUN_DIR/instructions/      the lift instructions the env plays (L.json, R.json)
    RUN_DIR/checkpoint.pt      latest weights + optimiser + iteration, written atomically
    RUN_DIR/snapshots/         model_ITER.pt every ``snapshot_interval`` iterations (the
                               curriculum can fall again; ``ctbc eval --iteration ITER``)
    RUN_DIR/tb/                TensorBoard logs (rewards per term, terrain level, k_ff, losses,
                               the velocity estimator's MSE as Loss/estimator)
    RUN_DIR/console.log        rsl-rl's per-iteration console report

Checkpoints hold tensors and plain numbers only and load with ``torch.load(weights_only=True)``
(no unpickling of code). After a ``kill -9`` the run resumes from the last checkpoint, losing
at most ``save_interval`` iterations.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from rsl_rl.runners import OnPolicyRunner

from controllers.instruction import Instruction
from controllers.schedules import schedule_from_name
from learning.env import ClimbEnv
from learning.env_config import EnvConfig
from learning.estimator import ESTIMATOR_SET, HISTORY_GROUP, TARGET_SET, VELOCITY_GROUP
from learning.vec_env import RslVecEnv
from models.errors import InvalidValueError
from models.robot_spec import RobotSpec

CHECKPOINT = "checkpoint.pt"
SNAPSHOTS = "snapshots"


def snapshot_path(run_dir: Path, iteration: int) -> Path:
    """Where the snapshot of ``iteration`` is kept."""
    return run_dir / SNAPSHOTS / f"model_{iteration:06d}.pt"


CONFIG = "config.json"
VARIANTS = ("ctbc", "no-ff", "no-trigger", "none")


@dataclass(frozen=True)
class TrainConfig:
    """PPO settings sized for a 2-core CPU.

    FACTS.md: [128, 128] networks learned flat balance in minutes here; [512, 256, 128] makes
    the update dominate.

    Attributes:
        variant: ``ctbc`` (trigger + instruction), ``no-ff``, ``no-trigger``, ``none``
            (the paper's ablations).
        num_steps_per_env: Rollout length per iteration.
        actor_hidden: Actor MLP sizes.
        critic_hidden: Critic MLP sizes.
        init_std: Initial action noise std [action units].
        learning_rate: Adam learning rate (adaptive by KL).
        desired_kl: Target KL of the adaptive schedule.
        num_learning_epochs: PPO epochs per iteration.
        num_mini_batches: Minibatches per epoch.
        entropy_coef: Entropy bonus.
        gamma: Discount.
        lam: GAE lambda.
        k_ff_schedule: ``linear`` (the paper's annealing), ``constant`` (residual mode),
            ``cosine``, ``exponential``.
        k0: Initial k_ff.
        anneal_iterations: N_ann of the paper's linear annealing [iterations].
        save_interval: Iterations between checkpoints.
        snapshot_interval: Iterations between kept snapshots (0: none); a multiple of
            ``save_interval``.
        seed: Torch and env seed.
        estimator: Concurrent velocity estimator (:mod:`learning.estimator`): the actor reads
            its observations plus the estimated base velocity (False: observations only, as the
            runs saved before the estimator existed).
        history_length: Actor observations the estimator reads [frames] (the current one
            included).
        estimator_hidden: Estimator MLP sizes.
        estimator_learning_rate: The estimator's own Adam learning rate.
        update_threads: Torch threads of the PPO and estimator update; rollouts run on one
            (the physics has its own threads, ``EnvConfig.nthread``).
    """

    variant: str = "ctbc"
    num_steps_per_env: int = 24
    actor_hidden: tuple[int, ...] = (128, 128)
    critic_hidden: tuple[int, ...] = (128, 128)
    init_std: float = 1.0
    learning_rate: float = 1e-3
    desired_kl: float = 0.01
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    entropy_coef: float = 0.01
    gamma: float = 0.99
    lam: float = 0.95
    k_ff_schedule: str = "linear"
    k0: float = 1.0
    anneal_iterations: int = 2000
    save_interval: int = 20
    snapshot_interval: int = 100
    seed: int = 0
    estimator: bool = True
    history_length: int = 5
    estimator_hidden: tuple[int, ...] = (128, 64)
    estimator_learning_rate: float = 1e-3
    update_threads: int = 2

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise InvalidValueError("variant", self.variant, f"one of {', '.join(VARIANTS)}")
        if self.save_interval < 1:
            raise InvalidValueError("save_interval", self.save_interval, ">= 1")
        if self.snapshot_interval < 0 or self.snapshot_interval % self.save_interval:
            raise InvalidValueError(
                "snapshot_interval",
                self.snapshot_interval,
                f"0 or a multiple of save_interval ({self.save_interval})",
            )
        if self.estimator and self.history_length < 1:
            raise InvalidValueError("history_length", self.history_length, ">= 1 frame")
        if self.estimator and not self.estimator_hidden:
            raise InvalidValueError("estimator_hidden", self.estimator_hidden, "one size or more")
        if self.update_threads < 1:
            raise InvalidValueError("update_threads", self.update_threads, ">= 1")
        if self.estimator and not self.estimator_learning_rate > 0:
            raise InvalidValueError("estimator_learning_rate", self.estimator_learning_rate, "> 0")
        for name in ("learning_rate", "desired_kl", "init_std"):
            if not getattr(self, name) > 0:
                raise InvalidValueError(name, getattr(self, name), "> 0")
        if not self.entropy_coef >= 0:
            raise InvalidValueError("entropy_coef", self.entropy_coef, ">= 0")
        for name in ("gamma", "lam"):
            if not 0 < getattr(self, name) <= 1:
                raise InvalidValueError(name, getattr(self, name), "in (0, 1]")
        for name in ("num_steps_per_env", "num_learning_epochs", "num_mini_batches"):
            if getattr(self, name) < 1:
                raise InvalidValueError(name, getattr(self, name), ">= 1")

    @property
    def actor_history_length(self) -> int:
        """Frames of history the actor needs (0 without estimator)."""
        return self.history_length if self.estimator else 0

    def k_ff(self) -> Any:
        """The k_ff schedule object."""
        if self.k_ff_schedule == "constant":
            return schedule_from_name("constant", k=self.k0)
        if self.k_ff_schedule == "exponential":
            return schedule_from_name(
                "exponential", half_life_iterations=self.anneal_iterations / 4, k0=self.k0
            )
        return schedule_from_name(
            self.k_ff_schedule, annealing_iterations=self.anneal_iterations, k0=self.k0
        )

    def rsl_rl(self) -> dict[str, Any]:
        """The rsl-rl-lib 5.x training configuration (FACTS.md: separate actor/critic models).

        With the estimator, the actor is :class:`learning.estimator.EstimatorActor` and the
        algorithm :class:`learning.estimator.EstimatorPPO` (rsl-rl resolves both by name), and
        ``obs_groups`` names the estimator's input and target groups.
        """
        cfg = self._rsl_rl_base()
        if self.estimator:
            cfg["obs_groups"].update({ESTIMATOR_SET: [HISTORY_GROUP], TARGET_SET: [VELOCITY_GROUP]})
            cfg["actor"].update(
                {
                    "class_name": "learning.estimator:EstimatorActor",
                    "estimator_hidden_dims": list(self.estimator_hidden),
                    "history_length": self.history_length,
                }
            )
            cfg["algorithm"].update(
                {
                    "class_name": "learning.estimator:EstimatorPPO",
                    "estimator_learning_rate": self.estimator_learning_rate,
                }
            )
        return cfg

    def _rsl_rl_base(self) -> dict[str, Any]:
        return {
            "num_steps_per_env": self.num_steps_per_env,
            "save_interval": self.save_interval,
            "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
            "actor": {
                "class_name": "MLPModel",
                "hidden_dims": list(self.actor_hidden),
                "activation": "elu",
                "obs_normalization": True,
                "distribution_cfg": {
                    "class_name": "GaussianDistribution",
                    "init_std": self.init_std,
                },
            },
            "critic": {
                "class_name": "MLPModel",
                "hidden_dims": list(self.critic_hidden),
                "activation": "elu",
                "obs_normalization": True,
            },
            "algorithm": {
                "class_name": "PPO",
                "learning_rate": self.learning_rate,
                "schedule": "adaptive",
                "desired_kl": self.desired_kl,
                "num_learning_epochs": self.num_learning_epochs,
                "num_mini_batches": self.num_mini_batches,
                "entropy_coef": self.entropy_coef,
                "gamma": self.gamma,
                "lam": self.lam,
                "clip_param": 0.2,
                "value_loss_coef": 1.0,
                "max_grad_norm": 1.0,
            },
            "logger": "tensorboard",
            "check_for_nan": True,
        }


def train_config_from_dict(data: dict[str, Any]) -> TrainConfig:
    """A ``TrainConfig`` from its saved ``asdict`` form (lists back to tuples).

    A record without ``estimator`` was saved before the estimator existed: its actor reads the
    observations only (``estimator=False``).
    """
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    values: dict[str, Any] = {
        k: tuple(v) if isinstance(v, list) else v for k, v in data.items() if k in names
    }
    values.setdefault("estimator", False)
    return TrainConfig(**values)


def variant_env_config(config: EnvConfig, variant: str) -> EnvConfig:
    """The env switches of an ablation variant."""
    return dataclasses.replace(
        config,
        use_instruction=variant in ("ctbc", "no-trigger"),
        use_trigger=variant in ("ctbc", "no-ff"),
        seed=config.seed,
    )


class _Runner(OnPolicyRunner):
    """rsl-rl's runner with atomic, weights-only checkpoints in the run directory."""

    run_dir: Path
    snapshot_interval: int = 0
    #: Training seconds before this process (a resumed run's) and this process's start.
    seconds_before: float = 0.0
    started: float = 0.0
    #: The env whose terrain levels the checkpoints keep.
    climb_env: ClimbEnv | None = None

    def train_seconds(self) -> float:
        """Wall-clock of training so far, over every process that trained this run [s]."""
        return self.seconds_before + time.perf_counter() - self.started

    def save(self, path: str, infos: dict | None = None) -> None:
        del path, infos
        save_checkpoint(self.run_dir / CHECKPOINT, self)
        iteration = int(self.current_learning_iteration)
        if self.snapshot_interval and iteration > 0 and iteration % self.snapshot_interval == 0:
            target = snapshot_path(self.run_dir, iteration)
            target.parent.mkdir(exist_ok=True)
            save_checkpoint(target, self)


def _with_threads(update: Callable[[], dict[str, float]], threads: int) -> Callable[[], Any]:
    """``update`` run on ``threads`` torch threads, then back to the rollouts' one."""

    def threaded() -> dict[str, float]:
        torch.set_num_threads(threads)
        try:
            return update()
        finally:
            torch.set_num_threads(1)

    return threaded


def _timing(log: Callable[..., Any], seconds: list[float]) -> Callable[..., Any]:
    """rsl-rl's ``Logger.log``, also keeping each iteration's collection + update time."""

    def timed(*args: Any, **kwargs: Any) -> Any:
        seconds.append(float(kwargs["collect_time"]) + float(kwargs["learn_time"]))
        return log(*args, **kwargs)

    return timed


def save_checkpoint(path: Path, runner: OnPolicyRunner) -> None:
    """Write weights, optimiser state and iteration through a temporary file and a rename."""
    state = runner.alg.save()
    state["iter"] = int(runner.current_learning_iteration)
    if isinstance(runner, _Runner):
        state["train_seconds"] = float(runner.train_seconds())
        if runner.climb_env is not None:
            state["terrain_level"] = torch.as_tensor(runner.climb_env.level.copy())
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def restore_levels(env: ClimbEnv, levels: np.ndarray) -> None:
    """Put every env of ``env`` at its level in ``levels`` (N,) and rebuild their terrain.

    Levels above this env's ``num_levels - 1`` are clipped to it.

    Raises:
        InvalidValueError: ``levels`` not one integer per env.
    """
    levels = np.asarray(levels)
    if levels.shape != (env.num_envs,) or not np.issubdtype(levels.dtype, np.integer):
        raise InvalidValueError("terrain_level", levels.shape, f"({env.num_envs},) integers")
    top = env.config.terrain.num_levels - 1
    env.terrain.level[:] = np.clip(levels, 0, top)
    env.reset()


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Load a checkpoint as tensors and numbers only (``weights_only=True``).

    Raises:
        InvalidValueError: Missing or unreadable file.
    """
    if not path.is_file():
        raise InvalidValueError("checkpoint", str(path), "an existing checkpoint file")
    try:
        return dict(torch.load(path, map_location="cpu", weights_only=True))
    except Exception as exc:  # a truncated or foreign file
        raise InvalidValueError("checkpoint", str(path), "a ctbc checkpoint", str(exc)) from None


def _json_default(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return dataclasses.asdict(value)  # type: ignore[arg-type]
    if isinstance(value, tuple):
        return list(value)
    return str(value)


def train(
    spec: RobotSpec,
    env_config: EnvConfig,
    train_config: TrainConfig,
    instructions: dict[str, Instruction],
    run_dir: Path,
    *,
    iterations: int | None = None,
    minutes: float | None = None,
    resume: bool = False,
    init_from: Path | None = None,
    init_levels: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Train (or resume) a policy; returns a summary (iterations, samples, wall-clock).

    ``samples_per_s`` is over this call's whole wall-clock (set-up and checkpoints included);
    ``iteration_s_median`` is the median collection + update time of one iteration, the first
    (warm-up: compilation, first allocations) left out when later ones ran.

    ``init_from`` starts a new run from another run's weights (actor with its estimator and
    normalisers, critic, optimiser) at iteration 0, e.g. stairs after a flat-ground driving
    stage; the source run is recorded in ``config.json`` and left untouched. With
    ``init_levels`` its envs also start at the source's terrain levels (the curriculum goes on
    where the source left it; same number of envs). Checkpoints hold every env's terrain level
    (``terrain_level``), and a resumed run starts from them.

    Raises:
        InvalidValueError: Neither or both of ``iterations``/``minutes``; an existing run
            directory without ``resume``; a resume without a checkpoint; ``init_from`` with
            ``resume``, or a source whose networks differ from this run's; ``init_levels``
            without ``init_from``, or with a source that has no levels for this many envs.
    """
    if (iterations is None) == (minutes is None):
        raise InvalidValueError("iterations/minutes", (iterations, minutes), "exactly one of them")
    run_dir = Path(run_dir)
    checkpoint = run_dir / CHECKPOINT
    if init_from is not None and resume:
        raise InvalidValueError("--init-from", str(init_from), "not with --resume")
    if init_levels and init_from is None:
        raise InvalidValueError("--init-levels", True, "with --init-from", "name the source run")
    source_state = load_checkpoint(Path(init_from) / CHECKPOINT) if init_from is not None else None
    if init_levels and source_state is not None:
        source_levels = source_state.get("terrain_level")
        if source_levels is None or tuple(source_levels.shape) != (env_config.num_envs,):
            found = "none" if source_levels is None else f"{source_levels.numel()} envs"
            raise InvalidValueError(
                "--init-levels",
                str(init_from),
                f"a source checkpoint with the terrain levels of {env_config.num_envs} envs "
                f"(it has {found})",
                "train with that source's --envs, or use --env terrain.max_init_level=N instead",
            )
    if resume:
        if not checkpoint.is_file():
            raise InvalidValueError("--resume", str(run_dir), "a run directory with a checkpoint")
    elif run_dir.exists() and any(run_dir.iterdir()):
        raise InvalidValueError(
            "--out", str(run_dir), "a new or empty run directory", "pass --resume to continue it"
        )
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "instructions").mkdir(exist_ok=True)
    if not resume:
        for side, ins in instructions.items():
            ins.save(run_dir / "instructions" / f"{side}.json")
        record = {
            "robot": spec.to_dict(),
            "env": dataclasses.asdict(env_config),
            "train": dataclasses.asdict(train_config),
            "init_from": None if init_from is None else str(init_from),
            "init_levels": init_levels,
        }
        (run_dir / CONFIG).write_text(json.dumps(record, indent=1, default=_json_default) + "\n")
    torch.set_num_threads(1)
    torch.manual_seed(train_config.seed)
    env = ClimbEnv(spec, variant_env_config(env_config, train_config.variant), instructions)
    start_iteration = 0
    state = load_checkpoint(checkpoint) if resume else None
    if state is not None:
        start_iteration = int(state["iter"]) + 1
    levels = state if state is not None else source_state if init_levels else None
    if levels is not None and "terrain_level" in levels:
        restore_levels(env, levels["terrain_level"].numpy())
    start = time.perf_counter()
    done = 0
    bar = None
    if progress:
        from tqdm import tqdm

        total = iterations if iterations is not None else None
        bar = tqdm(total=total, unit="it", desc=f"train {train_config.variant}")
    with (run_dir / "console.log").open("a") as log, contextlib.redirect_stdout(log):
        vec = RslVecEnv(
            env,
            train_config.k_ff(),
            train_config.num_steps_per_env,
            start_iteration,
            history_length=train_config.actor_history_length,
        )
        runner = _Runner(vec, train_config.rsl_rl(), log_dir=str(run_dir / "tb"), device="cpu")
        runner.alg.update = _with_threads(runner.alg.update, train_config.update_threads)
        iteration_seconds: list[float] = []
        runner.logger.log = _timing(runner.logger.log, iteration_seconds)
        runner.run_dir = run_dir
        runner.climb_env = env
        runner.snapshot_interval = train_config.snapshot_interval
        runner.started = time.perf_counter()
        if state is not None:
            runner.seconds_before = float(state.get("train_seconds", 0.0))
        if state is not None:
            runner.alg.load(state, None, strict=True)
            runner.current_learning_iteration = start_iteration
        elif source_state is not None:
            try:
                runner.alg.load(source_state, None, strict=True)
            except (RuntimeError, KeyError) as exc:
                raise InvalidValueError(
                    "--init-from",
                    str(init_from),
                    "a run with the same networks (sizes, estimator) as this one",
                    str(exc).splitlines()[0],
                ) from None
        while True:
            elapsed = (time.perf_counter() - start) / 60
            if iterations is not None and done >= iterations:
                break
            if minutes is not None and elapsed >= minutes:
                break
            chunk = train_config.save_interval
            if iterations is not None:
                chunk = min(chunk, iterations - done)
            runner.learn(chunk)
            runner.current_learning_iteration += 1
            done += chunk
            if bar is not None:
                bar.update(chunk)
                bar.set_postfix(level=f"{env.level.mean():.2f}", k_ff=f"{env.k_ff:.2f}")
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - start
    samples = done * train_config.num_steps_per_env * env.num_envs
    return {
        "run_dir": str(run_dir),
        "iterations": done,
        "last_iteration": runner.current_learning_iteration - 1,
        "samples": samples,
        "wall_clock_s": round(wall, 1),
        "samples_per_s": round(samples / max(wall, 1e-9), 1),
        # Collection + update of one iteration, the first (warm-up) left out when others ran.
        "iteration_s_median": round(
            statistics.median(iteration_seconds[1:] or iteration_seconds), 4
        )
        if iteration_seconds
        else None,
        "terrain_level_mean": float(env.level.mean()),
        "k_ff": env.k_ff,
    }
