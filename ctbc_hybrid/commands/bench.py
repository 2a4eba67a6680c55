"""``ctbc bench``: performance figures as JSON, each with its baseline from the same run.

``ctbc bench profile`` times the optimized lift of a 0.6 s, 30-knot problem: cold solves
(from the cosine-shaped guess) and warm solves (from the solution of a neighbouring problem,
step height +-2 mm), medians over repeats; the ratio warm/cold is the figure that survives a
noisy shared machine. The share of time spent evaluating CasADi functions tells what dominates.

``ctbc bench train`` runs ``--repeats`` pairs: a PPO training of ``--iterations`` iterations
(its median iteration after the first, collection + update, gives ``train_samples_per_s``; the
whole call with its set-up gives ``train_wall_samples_per_s``), then the same number of env steps
without an update (``collection_only_samples_per_s``). Interleaving keeps each pair in the same
window of a shared machine; the medians over pairs are reported beside each pair's figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import statistics
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from controllers.cosine import PAPER_PERIOD
from controllers.defaults import LIFT_KNOTS
from ctbc_hybrid.commands.common import add_robot_arguments, robot_from_args
from models.errors import InvalidValueError

if TYPE_CHECKING:
    from learning.env_config import EnvConfig
    from learning.train import TrainConfig
    from models.robot_spec import RobotSpec


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``bench profile``."""
    parser = commands.add_parser("bench", help="benchmarks (JSON with in-run baselines)")
    sub = parser.add_subparsers(dest="bench_command", metavar="SUBCOMMAND")
    sub.required = True
    profile = sub.add_parser(
        "profile",
        help="cold and warm solve time of the optimized lift",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_robot_arguments(profile)
    profile.add_argument("--step-height", type=float, default=0.15, help="[m]")
    profile.add_argument(
        "--knots", type=int, default=LIFT_KNOTS, help="time intervals of the profile"
    )
    profile.add_argument("--repeats", type=int, default=10, help="solves timed; medians reported")
    profile.add_argument("--json", type=Path, help="also write the result here")
    profile.set_defaults(handler=run_profile_bench)
    env = sub.add_parser(
        "env",
        help="env steps/s of the full training step beside raw physics of the same batch",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_robot_arguments(env)
    env.add_argument("--envs", type=int, default=256, help="simulations in the batch")
    env.add_argument("--steps", type=int, default=200, help="policy steps to time")
    env.add_argument("--threads", type=int, default=0, help="physics threads (0: all cores)")
    env.add_argument(
        "--actions",
        choices=["random", "policy"],
        default="random",
        help="random: Gaussian actions (robots fall and reset often); policy: the shipped "
        "policy of the robot (tron1's for any robot) on its own training env, its inference "
        "untimed (the training workload)",
    )
    env.add_argument("--json", type=Path, help="also write the result here")
    env.set_defaults(handler=run_env_bench)
    train = sub.add_parser(
        "train",
        help="end-to-end PPO samples/s (collection + update) beside collection alone",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_robot_arguments(train)
    train.add_argument("--envs", type=int, default=512, help="simulations in the batch")
    train.add_argument("--iterations", type=int, default=10, help="PPO iterations per repeat")
    train.add_argument(
        "--repeats", type=int, default=3, help="train + baseline pairs; medians are reported"
    )
    train.add_argument(
        "--update-threads", type=int, default=2, help="torch threads of the PPO update"
    )
    train.add_argument(
        "--cfg",
        action="append",
        default=[],
        metavar="ROOT.PATH=VALUE",
        help="a training or env setting, as ctbc train --cfg, e.g. "
        "--cfg train.num_learning_epochs=3 (--envs and --update-threads win over it)",
    )
    train.add_argument("--json", type=Path, help="also write the result here")
    train.set_defaults(handler=run_train_bench)


def run_profile_bench(args: argparse.Namespace) -> int:
    """Time cold and warm solves; print JSON."""
    from controllers.lift_optimizer import LiftPlanner, LiftProblem
    from models.leg import leg_from_spec

    if args.repeats < 1:
        raise InvalidValueError("--repeats", args.repeats, ">= 1")
    spec = robot_from_args(args)
    planner = LiftPlanner(leg_from_spec(spec, "L"), spec.name, "L")
    problem = LiftProblem(step_height=args.step_height, knots=args.knots, duration=PAPER_PERIOD)
    planner.solve(problem, warm=False)  # build and JIT-free warm-up
    cold, warm, cold_it, warm_it = [], [], [], []
    eval_share: list[float] = []
    hessian_share: list[float] = []
    for i in range(args.repeats):
        result = planner.solve(problem, warm=False)
        cold.append(result.solve_time_s)
        cold_it.append(result.iterations)
        stats = planner.nlp(problem).solver.stats()
        evals = sum(v for k, v in stats.items() if k.startswith("t_wall_nlp"))
        eval_share.append(evals / max(result.solve_time_s, 1e-12))
        hessian_share.append(stats["t_wall_nlp_hess_l"] / max(result.solve_time_s, 1e-12))
        neighbour = dataclasses.replace(
            problem, step_height=args.step_height + (0.002 if i % 2 == 0 else -0.002)
        )
        result = planner.solve(neighbour)
        warm.append(result.solve_time_s)
        warm_it.append(result.iterations)
    cold_ms, warm_ms = 1000 * statistics.median(cold), 1000 * statistics.median(warm)
    report: dict[str, Any] = {
        "bench": "profile",
        "robot": spec.name,
        "step_height_m": args.step_height,
        "knots": args.knots,
        "duration_s": PAPER_PERIOD,
        "repeats": args.repeats,
        "cold_solve_ms": round(cold_ms, 2),
        "warm_solve_ms": round(warm_ms, 2),
        "warm_over_cold": round(warm_ms / cold_ms, 3),
        "cold_iterations": statistics.median(cold_it),
        "warm_iterations": statistics.median(warm_it),
        "casadi_evaluation_share_of_cold_solve": round(statistics.median(eval_share), 3),
        "hessian_share_of_cold_solve": round(statistics.median(hessian_share), 3),
        "targets_ms": {"cold": 50, "warm": 10},
        "machine": platform.machine(),
    }
    _emit(report, args.json)
    return 0


def run_env_bench(args: argparse.Namespace) -> int:
    """Time (a) the full env step, (b) physics only on the same batch, (c) one mj_step."""
    import time

    import mujoco
    import numpy as np

    from learning.env import make_env
    from learning.env_config import EnvConfig

    for name in ("envs", "steps"):
        if getattr(args, name) < 1:
            raise InvalidValueError(f"--{name}", getattr(args, name), ">= 1")
    spec = robot_from_args(args)
    if args.actions == "policy":
        env, act = _policy_env(spec, args.envs, args.threads)
        config = env.config
    else:
        config = EnvConfig(num_envs=args.envs, nthread=args.threads)
        env = make_env(spec, config)
        rng = np.random.default_rng(0)
        noise = rng.normal(0.0, 0.3, (args.steps + 5, args.envs, env.num_actions))
        noise[:, :, list(env.layout.wheel_index)] += 0.5  # LimX's (3, 7)

        def act(step: int, obs: Any) -> np.ndarray:
            return noise[step]

    obs = env.observations()
    for i in range(5):  # warm-up
        obs = env.step(act(i, obs))[0]
    recorder = PhysicsRecorder(env.batch)
    env.batch = recorder
    env_time = 0.0
    resets = 0
    for i in range(args.steps):
        actions = act(i + 5, obs)
        start = time.perf_counter()
        obs, _, done, _ = env.step(actions)
        env_time += time.perf_counter() - start
        resets += int(done.sum())
    env.batch = recorder.batch
    env_time -= recorder.record_s
    replay_time = recorder.replay()
    start = time.perf_counter()
    for _ in range(args.steps):
        env.physics_only_step()
    raw_time = time.perf_counter() - start
    single = mujoco.MjData(env.model)
    mujoco.mj_resetDataKeyframe(env.model, single, env.model.key("home").id)
    n_single = 2000
    start = time.perf_counter()
    for _ in range(n_single):
        mujoco.mj_step(env.model, single)
    single_time = time.perf_counter() - start
    env_sps = args.envs * args.steps / env_time
    replay_sps = recorder.physics_steps / replay_time
    raw_sps = args.envs * args.steps * config.decimation / raw_time
    report = {
        "bench": "env",
        "robot": spec.name,
        "envs": args.envs,
        "steps": args.steps,
        "threads": env.batch.nthread,
        "actions": args.actions,
        "episode_ends_per_env_step": round(resets / (args.envs * args.steps), 5),
        "decimation": config.decimation,
        "env_steps_per_s": round(env_sps, 1),
        "raw_physics_steps_per_s": round(replay_sps, 1),
        "raw_physics_baseline": "the env's own physics calls replayed from their recorded states",
        "recording_s_excluded": round(recorder.record_s, 6),
        "free_run_physics_steps_per_s": round(raw_sps, 1),
        "single_sim_steps_per_s": round(n_single / single_time, 1),
        "ratio": round(env_sps * config.decimation / replay_sps, 3),
        "free_run_ratio": round(env_sps * config.decimation / raw_sps, 3),
        "nonfinite_resets": env.nonfinite_resets,
        "targets": {"ratio": 0.85, "env_steps_per_s_at_256": 25000},
        "machine": platform.machine(),
    }
    _emit(report, args.json)
    return 0


def _policy_env(spec: Any, envs: int, threads: int) -> tuple[Any, Callable[[int, Any], Any]]:
    """The shipped policy's own training env for ``spec`` and an untimed actor for it."""
    import numpy as np
    import torch

    from learning.env import ClimbEnv
    from learning.env_config import env_config_from_dict
    from learning.evaluation import load_policy
    from learning.train import variant_env_config

    policy = load_policy("tron1")
    if spec.layout != policy.spec.layout:
        raise InvalidValueError(
            "--actions",
            "policy",
            f"a robot with the shipped policy's {policy.spec.layout.num_joints} joints (its "
            f"legs {policy.spec.layout.topology}); {spec.name} has {spec.layout.num_joints}",
            "use --actions random",
        )
    trained = env_config_from_dict(policy.record["env"])
    config = variant_env_config(
        dataclasses.replace(trained, num_envs=envs, nthread=threads), policy.train_config.variant
    )
    env = ClimbEnv(spec, config, policy.instructions)
    env.set_k_ff(policy.k_ff)
    # Episodes at random points of their time limit, so that time-outs (and their resets)
    # come at the steady rate of training (one per env per episode) from the first step.
    rng = np.random.default_rng(0)
    env.episode_step[:] = rng.integers(0, config.max_episode_steps, envs)
    torch.set_num_threads(1)
    history = policy.new_history(envs)
    state = {"g": history.start(env.observations(), env.state.base_lin_vel)}

    def act(step: int, obs: Any) -> Any:
        if step > 0:  # the observation of the step before
            state["g"] = history.step(obs, env.state.base_lin_vel)
        return policy.act(state["g"])

    return env, act


class PhysicsRecorder:
    """Stands in for the env's ``mujoco.batch.Batch`` and records each physics call's state.

    The same calls can then be replayed as physics alone. Why replay, not a free run: MuJoCo's
    solver stops when it converges, so the cost of a physics step depends on the state (robots
    driving into stairs under random actions may cost more than robots lying still after the
    env's last step). Replaying the env's own calls from their recorded ``qpos``, ``qvel``,
    ``ctrl``, ``history`` (the actuators' delay buffers), ``qacc_warmstart`` and
    ``qfrc_applied`` makes the baseline the same physics work (a test checks the replayed
    state is bitwise the original's); only the batch's ``step`` calls are timed.
    """

    FIELDS = ("qpos", "qvel", "ctrl", "history", "qacc_warmstart", "qfrc_applied")

    def __init__(self, batch: Any) -> None:
        self.batch = batch
        self._views = {name: batch.bind(name) for name in self.FIELDS}
        self._calls: list[tuple[dict[str, Any], dict[str, Any]]] = []
        self.physics_steps = 0
        #: Seconds spent copying states: the benchmark's own work inside the env's step,
        #: subtracted from the env's time.
        self.record_s = 0.0

    def step(self, **kwargs: Any) -> Any:
        """Record the state, then step the real batch."""
        import time

        start = time.perf_counter()
        self._calls.append(({k: v.copy() for k, v in self._views.items()}, kwargs))
        self.record_s += time.perf_counter() - start
        self.physics_steps += kwargs.get("nstep", 1) * self.batch.nsim
        return self.batch.step(**kwargs)

    def replay(self) -> float:
        """Replay every recorded call from its state; returns the seconds spent in ``step``."""
        import time

        import mujoco

        total = 0.0
        for state, kwargs in self._calls:
            for name, value in state.items():
                self._views[name][...] = value
            # A persistent batch starts a step from the stages the last call computed; make
            # them those of the written state (untimed, as the env's own call had them).
            self.batch.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)
            start = time.perf_counter()
            self.batch.step(**kwargs)
            total += time.perf_counter() - start
        return total

    def __getattr__(self, name: str) -> Any:
        return getattr(self.batch, name)


def _emit(report: dict[str, Any], path: Path | None) -> None:
    """Print the report as JSON and also write it to ``path`` when given."""
    text = json.dumps(report, indent=2)
    print(text)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + "\n")


def run_train_bench(args: argparse.Namespace) -> int:
    """Time PPO iterations end to end, and the same rollouts without the update, interleaved."""
    spec, config, train_config = _train_bench_configs(args)
    timed = _time_train_repeats(spec, config, train_config, args.iterations, args.repeats)
    steady, wall, collect = timed["steady"], timed["wall"], timed["collect"]
    update, estimator = timed["update"], timed["estimator"]
    samples_per_iteration = args.envs * train_config.num_steps_per_env
    median = statistics.median
    report = {
        "bench": "train",
        "robot": spec.name,
        "envs": args.envs,
        "iterations": args.iterations,
        "repeats": args.repeats,
        "num_steps_per_env": train_config.num_steps_per_env,
        "networks": [list(train_config.actor_hidden), list(train_config.critic_hidden)],
        "update_threads": train_config.update_threads,
        "train_samples_per_s": round(median(steady), 1),
        "train_samples_per_s_each": [round(v, 1) for v in steady],
        "train_wall_samples_per_s": round(median(wall), 1),
        "collection_only_samples_per_s": round(median(collect), 1),
        "collection_only_samples_per_s_each": [round(v, 1) for v in collect],
        "ratio": round(median(steady) / median(collect), 3),
        "cfg": list(args.cfg),
        "num_learning_epochs": train_config.num_learning_epochs,
        "num_mini_batches": train_config.num_mini_batches,
        "estimator": train_config.estimator,
        "iteration_s": round(samples_per_iteration / median(steady), 4),
        "update_s": round(median(update), 4),
        "estimator_update_s": round(median(estimator), 4),
        "update_share": round(median(update) * median(steady) / samples_per_iteration, 3),
        "measures": "train: median iteration (collection + PPO and estimator update) after the "
        "first, median over repeats; train_wall: the whole train call, set-up and checkpoint "
        "included; collection_only: the same env steps with a same-sized MLP's inference and no "
        "update, run right after each repeat; update_s: the median iteration's PPO + estimator "
        "update, estimator_update_s the estimator's part, update_share update_s / iteration_s",
        "targets": {"minimum_samples_per_s": 8000, "target_samples_per_s": 15000},
        "machine": platform.machine(),
    }
    _emit(report, args.json)
    return 0


def _train_bench_configs(args: argparse.Namespace) -> tuple[RobotSpec, EnvConfig, TrainConfig]:
    """The robot, env and training settings of ``bench train``, its counts checked.

    ``--cfg`` takes ``env.*`` and ``train.*`` settings only (the robot comes from
    ``--robot``/``--set``); the env gets ``--envs`` envs, the training saves once at the end and
    keeps no snapshots.
    """
    from learning.env_config import EnvConfig, override_config
    from learning.recipe import split_assignments
    from learning.train import TrainConfig

    for name in ("envs", "iterations", "repeats"):
        if getattr(args, name) < 1:
            raise InvalidValueError(f"--{name}", getattr(args, name), ">= 1")
    spec = robot_from_args(args)
    groups = split_assignments(args.cfg)
    for root in ("robot", "instruction"):
        if groups[root]:
            raise InvalidValueError(
                "--cfg",
                f"{root}.{groups[root][0]}",
                "train.* or env.* settings",
                "use --robot/--set",
            )
    config = override_config(EnvConfig(), groups["env"], "--cfg env")
    config = dataclasses.replace(config, num_envs=args.envs)
    train_config = override_config(TrainConfig(), groups["train"], "--cfg train")
    train_config = dataclasses.replace(
        train_config,
        save_interval=max(args.iterations, 1),
        snapshot_interval=0,
        update_threads=args.update_threads,
    )
    return spec, config, train_config


def _time_train_repeats(
    spec: RobotSpec,
    config: EnvConfig,
    train_config: TrainConfig,
    iterations: int,
    repeats: int,
) -> dict[str, list[float]]:
    """``repeats`` interleaved pairs: a training of ``iterations``, then its rollouts alone.

    Returns, one value per repeat: ``steady`` (samples/s of the median iteration), ``wall``
    (samples/s of the whole train call), ``update`` and ``estimator`` (the median iteration's
    update and its estimator part [s]) and ``collect`` (samples/s of the same env steps without
    an update).
    """
    import tempfile

    import torch

    from learning.env import make_env
    from learning.train import train

    env = make_env(spec, config)
    samples_per_iteration = config.num_envs * train_config.num_steps_per_env
    timed: dict[str, list[float]] = {
        "steady": [], "wall": [], "collect": [], "update": [], "estimator": []
    }  # fmt: skip
    for repeat in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            summary = train(
                spec,
                config,
                train_config,
                env.instructions,
                Path(tmp) / "run",
                iterations=iterations,
                progress=False,
            )
        timed["steady"].append(samples_per_iteration / summary["iteration_s_median"])
        timed["update"].append(summary["update_s_median"])
        timed["estimator"].append(summary["estimator_update_s_median"] or 0.0)
        timed["wall"].append(summary["samples_per_s"])
        torch.manual_seed(repeat)
        timed["collect"].append(_collection_rate(env, iterations * train_config.num_steps_per_env))
    return timed


def _collection_rate(env: Any, steps: int) -> float:
    """Env samples/s of ``steps`` batched steps driven by an untrained [128, 128] MLP."""
    import time

    import numpy as np
    import torch

    torch.set_num_threads(1)
    actor = torch.nn.Sequential(
        torch.nn.Linear(env.actor_layout.size, 128),
        torch.nn.ELU(),
        torch.nn.Linear(128, 128),
        torch.nn.ELU(),
        torch.nn.Linear(128, env.num_actions),
    )
    obs = env.reset()
    start = time.perf_counter()
    for _ in range(steps):
        with torch.inference_mode():
            actions = actor(torch.from_numpy(obs["policy"])).numpy()
        obs, _, _, _ = env.step(np.asarray(actions, dtype=float))
    return float(env.num_envs * steps / (time.perf_counter() - start))
