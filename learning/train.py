"""Training: rsl-rl-lib's PPO (asymmetric actor-critic) on the batched env, resumable.

:func:`train` trains one run directory (layout: :mod:`learning.run_folder`) in one
:class:`TrainingRunner` call, i.e. one rsl-rl ``learn()``: the budget is PPO iterations
(wall-clock is reported); the checkpoint is written every ``save_interval`` iterations and
after the last, a kept snapshot every ``snapshot_interval`` (the curriculum can fall again;
``ctbc eval --iteration ITER``); each call writes one TensorBoard event file in ``RUN_DIR/tb``
(rewards per term, terrain level, k_ff, losses, the velocity estimator's MSE as
``Loss/estimator``), its iterations numbered on from the run's checkpoint.

Checkpoints hold tensors and plain numbers only and load with ``torch.load(weights_only=True)``
(no unpickling of code). After a ``kill -9`` the run resumes from the last checkpoint, losing
at most ``save_interval`` iterations.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import statistics
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils.logger import Logger

from controllers.instruction import Instruction
from controllers.schedules import schedule_from_name
from learning.env import ClimbEnv, config_for_robot
from learning.env_config import EnvConfig
from learning.estimator import ESTIMATOR_SET, HISTORY_GROUP, TARGET_SET, VELOCITY_GROUP
from learning.run_folder import CHECKPOINT, load_checkpoint, snapshot_path, write_run_folder
from learning.run_folder import CONFIG as CONFIG  # re-exported: the run folder's names
from learning.symmetry import MODES, symmetry_cfg
from learning.vec_env import RslVecEnv
from models.errors import InvalidValueError
from models.robot_spec import RobotSpec

VARIANTS = ("ctbc", "no-ff", "no-trigger", "none")


@dataclass(frozen=True)
class TrainConfig:
    """PPO settings sized for a CPU of a few cores.

    [128, 128] networks (FACTS.md); with [512, 256, 128] the PPO update, not the rollouts,
    takes most of an iteration on such a machine.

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
        symmetry: Left-right mirror (:mod:`learning.symmetry`, rsl-rl-lib's ``Symmetry``):
            ``off``, ``augment`` (every PPO minibatch gets its mirrored samples) or
            ``mirror-loss`` (a penalty on the policy's disagreement with its mirror).
        mirror_loss_coef: Weight of the mirror loss (``mirror-loss`` only).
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
    symmetry: str = "off"
    mirror_loss_coef: float = 1.0

    def __post_init__(self) -> None:
        if self.symmetry not in MODES:
            raise InvalidValueError("symmetry", self.symmetry, f"one of {', '.join(MODES)}")
        if not self.mirror_loss_coef >= 0:
            raise InvalidValueError("mirror_loss_coef", self.mirror_loss_coef, ">= 0")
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
                "symmetry_cfg": symmetry_cfg(self.symmetry, self.mirror_loss_coef),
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
    )


class _OutOfTime(Exception):
    """Raised after the iteration that used up a run's wall-clock limit (``minutes``)."""


class _IterationLogger(Logger):
    """rsl-rl's ``Logger``, also calling ``after_iteration(it, seconds)`` once it logged ``it``.

    ``seconds`` is the iteration's collection + update time. With a wall-clock ``deadline``
    (``time.perf_counter`` seconds) the console's total is the iterations expected by then.
    A resumed run's writer starts with a purge at ``purge_step`` (its first iteration):
    TensorBoard then hides what an earlier process logged from there on, the iterations it
    ran after its last checkpoint, which this call trains again.
    """

    after_iteration: Callable[[int, float], None] | None = None
    deadline: float | None = None
    purge_step: int | None = None

    def init_logging_writer(self) -> None:
        """A TensorBoard writer in ``log_dir`` (one event file), and rsl-rl's code state."""
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(log_dir=self.log_dir, flush_secs=10, purge_step=self.purge_step)
        self._store_code_state()

    def log(self, *args: Any, **kwargs: Any) -> None:
        it, seconds = int(kwargs["it"]), float(kwargs["collect_time"]) + float(kwargs["learn_time"])
        if self.deadline is not None:
            mean = (self.tot_time + seconds) / (it + 1 - int(kwargs["start_it"]))
            left = max(0.0, self.deadline - time.perf_counter())
            kwargs["total_it"] = it + 1 + math.ceil(left / max(mean, 1e-9))
        super().log(*args, **kwargs)
        if self.after_iteration is not None:
            self.after_iteration(it, seconds)


class TrainingRunner(OnPolicyRunner):
    """rsl-rl's ``OnPolicyRunner`` for one training call of a run directory.

    :meth:`run` is one ``learn()``: rsl-rl numbers the iterations on from
    ``current_learning_iteration`` (a resumed run's next one), logs each to one TensorBoard
    event file and calls :meth:`save` every ``save_interval`` iterations and after the last.
    :meth:`save` writes the run's checkpoint atomically, weights only, once per iteration at
    most, and at every ``snapshot_interval`` a kept snapshot of the same state. The PPO and
    estimator update runs on ``update_threads`` torch threads, the rollouts on one.

    Attributes:
        climb_env: The env whose terrain levels the checkpoints keep.
        run_dir: The run directory.
        snapshot_interval: Iterations between kept snapshots (0: none).
        seconds_before: Training wall-clock of the processes that trained this run before [s].
        iteration_seconds: Collection + update time of each iteration of this call [s].
    """

    def __init__(
        self,
        env: ClimbEnv,
        config: TrainConfig,
        run_dir: Path,
        *,
        start_iteration: int = 0,
        seconds_before: float = 0.0,
    ) -> None:
        """A runner over ``env`` whose next iteration is ``start_iteration``."""
        vec = RslVecEnv(
            env,
            config.k_ff(),
            config.num_steps_per_env,
            start_iteration,
            history_length=config.actor_history_length,
        )
        log_dir = str(Path(run_dir) / "tb")
        super().__init__(vec, config.rsl_rl(), log_dir=log_dir, device="cpu")
        self.logger = logger = _IterationLogger(
            log_dir=log_dir,
            cfg=self.cfg,
            env_cfg=self.env.cfg,
            num_envs=self.env.num_envs,
            is_distributed=self.is_distributed,
            gpu_world_size=self.gpu_world_size,
            gpu_global_rank=self.gpu_global_rank,
            device=self.device,
        )
        logger.after_iteration = self._after_iteration
        logger.purge_step = start_iteration or None
        self._logger = logger
        self.update_seconds: list[float] = []  # PPO + estimator update of each iteration [s]
        self.alg.update = _with_threads(self.alg.update, config.update_threads, self.update_seconds)
        self.climb_env = env
        self.run_dir = Path(run_dir)
        self.snapshot_interval = config.snapshot_interval
        self.current_learning_iteration = start_iteration
        self.seconds_before = seconds_before
        self.iteration_seconds: list[float] = []
        self._started = time.perf_counter()  # again when :meth:`run` starts
        self._saved_iteration: int | None = None
        self._deadline: float | None = None
        self._on_iteration: Callable[[int], None] | None = None

    def train_seconds(self) -> float:
        """Wall-clock of training so far, over every process that trained this run [s]."""
        return self.seconds_before + time.perf_counter() - self._started

    def run(
        self,
        iterations: int | None,
        minutes: float | None = None,
        on_iteration: Callable[[int], None] | None = None,
    ) -> int:
        """Train ``iterations`` PPO iterations in one ``learn()``; returns those done.

        With ``minutes`` the call ends after the iteration that used up that wall-clock (or
        after ``iterations``, if given, when they come first), with a checkpoint of it.
        ``on_iteration(it)`` is called after each iteration is logged.

        Raises:
            InvalidValueError: Neither ``iterations`` nor ``minutes``, or one not > 0.
        """
        _check_budget(iterations, minutes)
        first = self.current_learning_iteration
        self._started = time.perf_counter()
        self._deadline = None if minutes is None else self._started + 60.0 * minutes
        self._logger.deadline = self._deadline if iterations is None else None
        self._on_iteration = on_iteration
        try:
            self.learn(iterations if iterations is not None else _UNBOUNDED)
        except _OutOfTime:
            self.save()
        finally:
            if self.logger.writer is not None:
                self.logger.writer.close()
        return int(self.current_learning_iteration) - first + 1

    def _after_iteration(self, iteration: int, seconds: float) -> None:
        self.iteration_seconds.append(seconds)
        if self._on_iteration is not None:
            self._on_iteration(iteration)
        if self._deadline is not None and time.perf_counter() >= self._deadline:
            raise _OutOfTime

    def save(self, path: str = "", infos: dict | None = None) -> None:
        """Write the run's checkpoint and, at snapshot intervals, the same state as a snapshot.

        rsl-rl calls this every ``save_interval`` iterations and after the last; ``path`` (a
        file in rsl-rl's log folder) and ``infos`` are not used. An iteration saved already
        is not written again. The TensorBoard events are flushed first, so a checkpoint's
        iterations are on disk in the curves too whenever a kill comes.
        """
        del path, infos
        iteration = int(self.current_learning_iteration)
        if iteration == self._saved_iteration:
            return
        if self.logger.writer is not None:
            self.logger.writer.flush()
        state = self.checkpoint_state()
        _write_atomically(state, self.run_dir / CHECKPOINT)
        if self.snapshot_interval and iteration > 0 and iteration % self.snapshot_interval == 0:
            target = snapshot_path(self.run_dir, iteration)
            target.parent.mkdir(exist_ok=True)
            _write_atomically(state, target)
        self._saved_iteration = iteration

    def checkpoint_state(self) -> dict[str, Any]:
        """Weights, optimiser states, iteration, training wall-clock and every env's level.

        Tensors and plain numbers only (``torch.load(weights_only=True)`` reads it).
        """
        state = self.alg.save()
        state["iter"] = int(self.current_learning_iteration)
        state["train_seconds"] = float(self.train_seconds())
        state["terrain_level"] = torch.as_tensor(self.climb_env.level.copy())
        return state


def _write_atomically(state: dict[str, Any], path: Path) -> None:
    """``torch.save`` to a temporary file, then a rename: a kill leaves the old file whole."""
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


#: ``learn()``'s iterations when only a wall-clock limit ends the call.
_UNBOUNDED = 10**9


def _check_budget(iterations: int | None, minutes: float | None) -> None:
    if iterations is None and minutes is None:
        raise InvalidValueError("iterations/minutes", None, "one of them")
    for name, value in (("iterations", iterations), ("minutes", minutes)):
        if value is not None and not (value > 0 and math.isfinite(value)):
            raise InvalidValueError(name, value, "> 0 and finite")


def _with_threads(
    update: Callable[[], dict[str, float]], threads: int, seconds: list[float]
) -> Callable[[], Any]:
    """``update`` run on ``threads`` torch threads, then back to the rollouts' one.

    Each call's wall-clock is appended to ``seconds``.
    """

    def threaded() -> dict[str, float]:
        torch.set_num_threads(threads)
        start = time.perf_counter()
        try:
            return update()
        finally:
            seconds.append(time.perf_counter() - start)
            torch.set_num_threads(1)

    return threaded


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

    The budget is ``iterations`` PPO iterations; ``minutes`` instead ends the call after the
    iteration that used up that wall-clock (the hand-run commands ``docs/`` records and
    ``ctbc compare --minutes``; a recipe's budgets are iterations).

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
        InvalidValueError: Neither or both of ``iterations``/``minutes``, or one that is not
            > 0; an existing run directory without ``resume``; a resume without a checkpoint;
            ``init_from`` with ``resume``, or a source whose networks differ from this run's;
            ``init_levels`` without ``init_from``, or with a source that has no levels for
            this many envs.
    """
    if (iterations is None) == (minutes is None):
        raise InvalidValueError("iterations/minutes", (iterations, minutes), "exactly one of them")
    _check_budget(iterations, minutes)
    run_dir = Path(run_dir)
    env_config = config_for_robot(spec, env_config)  # what the env plays, recorded as such
    source = _source_state(init_from, init_levels, resume, env_config.num_envs)
    start = _start(run_dir, resume, source, init_levels)
    if start.resumed is None:
        write_run_folder(
            run_dir, spec, env_config, train_config, instructions, init_from, init_levels
        )
    torch.set_num_threads(1)
    torch.manual_seed(train_config.seed)
    env = ClimbEnv(spec, variant_env_config(env_config, train_config.variant), instructions)
    if start.levels is not None and "terrain_level" in start.levels:
        restore_levels(env, start.levels["terrain_level"].numpy())
    began = time.perf_counter()
    with (
        (run_dir / "console.log").open("a") as log,
        contextlib.redirect_stdout(log),
        _progress_bar(progress, iterations, train_config.variant, env, minutes) as on_iteration,
    ):
        runner = TrainingRunner(
            env,
            train_config,
            run_dir,
            start_iteration=start.iteration,
            seconds_before=start.seconds_before,
        )
        if start.resumed is not None:
            runner.alg.load(start.resumed, None, strict=True)
        elif source is not None:
            _load_source(runner, source, init_from, spec)
        done = runner.run(iterations, minutes, on_iteration)
    return _summary(runner, done, time.perf_counter() - began)


@dataclass(frozen=True)
class _Start:
    """Where one :func:`train` call starts.

    Attributes:
        resumed: The checkpoint a resumed run continues from; None for a new run.
        iteration: The call's first iteration (a resumed run's next one).
        seconds_before: Training wall-clock of the processes before this one [s].
        levels: The checkpoint whose terrain levels the envs start at, if any.
    """

    resumed: dict[str, Any] | None
    iteration: int
    seconds_before: float
    levels: dict[str, Any] | None


def _start(run_dir: Path, resume: bool, source: dict[str, Any] | None, init_levels: bool) -> _Start:
    """A resumed run's checkpoint and iteration, or a new run's start (``run_dir`` made)."""
    state = _open_run_dir(run_dir, resume)
    if state is None:
        return _Start(None, 0, 0.0, source if init_levels else None)
    return _Start(state, int(state["iter"]) + 1, float(state.get("train_seconds", 0.0)), state)


def _source_state(
    init_from: Path | None, init_levels: bool, resume: bool, num_envs: int
) -> dict[str, Any] | None:
    """The checkpoint a new run starts from (``init_from``), checked against the run's envs."""
    if init_from is not None and resume:
        raise InvalidValueError("--init-from", str(init_from), "not with --resume")
    if init_levels and init_from is None:
        raise InvalidValueError("--init-levels", True, "with --init-from", "name the source run")
    if init_from is None:
        return None
    source = load_checkpoint(Path(init_from) / CHECKPOINT)
    levels = source.get("terrain_level")
    if init_levels and (levels is None or tuple(levels.shape) != (num_envs,)):
        found = "none" if levels is None else f"{levels.numel()} envs"
        raise InvalidValueError(
            "--init-levels",
            str(init_from),
            f"a source checkpoint with the terrain levels of {num_envs} envs (it has {found})",
            "train with that source's --envs, or use --env terrain.max_init_level=N instead",
        )
    return source


def _open_run_dir(run_dir: Path, resume: bool) -> dict[str, Any] | None:
    """The checkpoint a resumed run continues from; None for a new run (``run_dir`` made)."""
    if resume:
        if not (run_dir / CHECKPOINT).is_file():
            raise InvalidValueError("--resume", str(run_dir), "a run directory with a checkpoint")
        return load_checkpoint(run_dir / CHECKPOINT)
    if run_dir.exists() and any(run_dir.iterdir()):
        raise InvalidValueError(
            "--out", str(run_dir), "a new or empty run directory", "pass --resume to continue it"
        )
    run_dir.mkdir(parents=True, exist_ok=True)
    return None


def _load_source(
    runner: TrainingRunner, source: dict[str, Any], init_from: Path | None, spec: RobotSpec
) -> None:
    """Start ``runner`` from another run's weights and optimiser states (``init_from``).

    A source of another joint layout (Tron1's 8 joints for a hip-knee-wheel robot's 6) gives
    its weights of the joints of the same names (:func:`learning.layout_transfer.
    transfer_checkpoint`) and no optimiser states.
    """
    from learning.layout_transfer import transfer_checkpoint
    from learning.run_folder import load_run_folder

    load_cfg = None
    if init_from is not None:
        origin = load_run_folder(Path(init_from)).spec.layout
        if origin != spec.layout:
            source = transfer_checkpoint(source, origin, spec.layout)
            load_cfg = {"actor": True, "critic": True, "optimizer": False}
    try:
        runner.alg.load(source, load_cfg, strict=True)
    except (RuntimeError, KeyError) as exc:
        raise InvalidValueError(
            "--init-from",
            str(init_from),
            "a run with the same networks (sizes, estimator) as this one",
            str(exc).splitlines()[0],
        ) from None


@contextlib.contextmanager
def _progress_bar(
    show: bool, iterations: int | None, variant: str, env: ClimbEnv, minutes: float | None = None
) -> Iterator[Callable[[int], None] | None]:
    """A tqdm bar over the iterations (mean terrain level and k_ff beside it), or None.

    With a wall-clock budget (``minutes``, no ``iterations``) the bar counts seconds of that
    budget, so it too shows a total and the time left; the iterations done go beside it.
    """
    if not show:
        yield None
        return
    from tqdm import tqdm

    by_time = iterations is None and minutes is not None
    total = round(60.0 * minutes) if by_time and minutes is not None else iterations
    unit = "s" if by_time else "it"
    started, done = time.perf_counter(), 0
    with tqdm(total=total, unit=unit, desc=f"train {variant}") as bar:

        def advance(iteration: int) -> None:
            nonlocal done
            del iteration
            done += 1
            postfix = {"level": f"{env.level.mean():.2f}", "k_ff": f"{env.k_ff:.2f}"}
            if by_time:
                bar.n = min(int(time.perf_counter() - started), total or 0)
                bar.refresh()
                postfix = {"it": str(done), **postfix}
            else:
                bar.update(1)
            bar.set_postfix(postfix)

        yield advance


def _median_after_first(seconds: list[float]) -> float | None:
    return round(statistics.median(seconds[1:] or seconds), 4) if seconds else None


def _summary(runner: TrainingRunner, done: int, wall: float) -> dict[str, Any]:
    env, seconds = runner.climb_env, runner.iteration_seconds
    samples = done * int(runner.cfg["num_steps_per_env"]) * env.num_envs
    return {
        "run_dir": str(runner.run_dir),
        "iterations": done,
        "last_iteration": int(runner.current_learning_iteration),
        "samples": samples,
        "wall_clock_s": round(wall, 1),
        "samples_per_s": round(samples / max(wall, 1e-9), 1),
        # Collection + update of one iteration, the first (warm-up) left out when others ran.
        "iteration_s_median": _median_after_first(seconds),
        # The update's share: PPO with the estimator, and the estimator's own minibatches.
        "update_s_median": _median_after_first(runner.update_seconds),
        "estimator_update_s_median": _median_after_first(
            getattr(runner.alg, "estimator_seconds", [])
        ),
        "terrain_level_mean": float(env.level.mean()),
        "k_ff": env.k_ff,
    }
