"""``ctbc train``: PPO on the batched env, the paper's variants, resumable run directories."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

from ctbc_hybrid.commands.common import (
    add_override_arguments,
    add_robot_arguments,
    robot_from_args,
)
from models.errors import InvalidValueError


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``train``."""
    parser = commands.add_parser(
        "train",
        help="train a contact-triggered policy (PPO, rsl-rl-lib) into a run directory",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_robot_arguments(parser)
    parser.add_argument(
        "--variant",
        choices=["ctbc", "no-ff", "no-trigger", "none"],
        default="ctbc",
        help="the paper's ablations",
    )
    parser.add_argument(
        "--instruction",
        default="optimized",
        help="optimized | cosine | FILE.json (one leg, mirrored to the other)",
    )
    parser.add_argument(
        "--design-step",
        type=float,
        default=0.15,
        help="step height the optimized instruction is planned for [m]",
    )
    parser.add_argument("--seed", type=int, default=1)
    budget = parser.add_mutually_exclusive_group(required=True)
    budget.add_argument("--iterations", type=int, help="PPO iterations to run")
    budget.add_argument("--minutes", type=float, help="wall-clock budget [min]")
    parser.add_argument("--envs", type=int, default=512, help="parallel simulations")
    parser.add_argument(
        "--k-ff",
        dest="k_ff",
        default="linear",
        choices=["linear", "constant", "cosine", "exponential"],
        help="k_ff schedule (linear: the paper's annealing; constant: residual)",
    )
    parser.add_argument("--anneal-iterations", type=int, default=2000, help="N_ann [iterations]")
    parser.add_argument("--stage2", action="store_true", help="add the same-foot-x reward")
    parser.add_argument(
        "--terrain",
        default="stairs=0.6,slope=0.15,discrete=0.15,flat=0.1",
        help="terrain mix KIND=WEIGHT,... over stairs, slope, discrete, flat (or one KIND); "
        "a flat-only first stage teaches driving before stairs",
    )
    add_override_arguments(parser)
    parser.add_argument(
        "--ppo",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a numeric PPO setting of TrainConfig, e.g. --ppo desired_kl=0.005 "
        "--ppo entropy_coef=0.005 (a later stage may take smaller steps)",
    )
    parser.add_argument(
        "--no-estimator",
        action="store_true",
        help="actor on the observations alone (no velocity estimator)",
    )
    parser.add_argument(
        "--history-length", type=int, default=5, help="estimator input [policy steps]"
    )
    parser.add_argument(
        "--update-threads", type=int, default=2, help="torch threads of the PPO update"
    )
    parser.add_argument("--out", type=Path, required=True, help="run directory")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out")
    parser.add_argument(
        "--init-from",
        type=Path,
        help="start from another run's weights at iteration 0 (e.g. stairs after --terrain flat)",
    )
    parser.add_argument(
        "--init-levels",
        action="store_true",
        help="with --init-from: start every env at the source run's terrain level (the "
        "curriculum goes on; same --envs)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


def terrain_weights(text: str) -> tuple[float, float, float, float]:
    """``stairs=0.7,flat=0.3`` (or ``flat``) as weights in ``learning.terrain_batch.KINDS`` order.

    Raises:
        InvalidValueError: An unknown kind, a weight that is not a number >= 0, or all zero.
    """
    from learning.terrain_batch import KINDS

    weights = dict.fromkeys(KINDS, 0.0)
    for item in text.split(","):
        kind, _, value = item.strip().partition("=")
        if kind not in weights:
            raise InvalidValueError("--terrain", kind, f"one of {', '.join(KINDS)}")
        try:
            weights[kind] = float(value) if value else 1.0
        except ValueError:
            raise InvalidValueError("--terrain", item, "KIND=WEIGHT with a number") from None
        if not weights[kind] >= 0:
            raise InvalidValueError("--terrain", item, "a weight >= 0")
    if sum(weights.values()) <= 0:
        raise InvalidValueError("--terrain", text, "at least one weight > 0")
    w = tuple(weights[k] for k in KINDS)
    return (w[0], w[1], w[2], w[3])


def numeric_overrides(
    cls: type, items: list[str], flag: str, exclude: tuple[str, ...], where: str
) -> dict[str, Any]:
    """``FIELD=VALUE`` items as ``{field: number}`` for the numeric fields of dataclass ``cls``.

    Integer fields take integers. ``where`` names the file to read when a field is unknown.

    Raises:
        InvalidValueError: An unknown field (with the closest names) or a value of the wrong
            type.
    """
    import difflib

    types = {
        f.name: f.type
        for f in dataclasses.fields(cls)
        if f.name not in exclude and f.type in ("int", "float", int, float)
    }
    values: dict[str, Any] = {}
    for item in items:
        name, _, value = item.partition("=")
        if name not in types:
            close = difflib.get_close_matches(name, sorted(types), n=3)
            hint = f"did you mean {', '.join(close)}?" if close else f"see {where}"
            raise InvalidValueError(flag, name, f"a numeric {cls.__name__} field", hint)
        integer = types[name] in ("int", int)
        try:
            values[name] = int(value) if integer else float(value)
        except ValueError:
            raise InvalidValueError(
                flag, item, "FIELD=INTEGER" if integer else "FIELD=NUMBER"
            ) from None
    return values


def reward_config(items: list[str], spec: Any) -> Any:
    """``RewardConfig.for_robot(spec)`` with ``FIELD=VALUE`` overrides (numbers only).

    Raises:
        InvalidValueError: An unknown field (with the closest names) or a value that is not a
            number.
    """
    from learning.rewards import RewardConfig

    values = numeric_overrides(
        RewardConfig, items, "--reward", ("leg_lower", "leg_upper"), "learning/rewards.py"
    )
    return RewardConfig.for_robot(spec, **values)


#: TrainConfig fields that ``--ppo`` may not set: they have their own flags, or they shape the
#: networks (a checkpoint of other shapes would not load).
PPO_FIXED = ("seed", "anneal_iterations", "history_length", "update_threads", "k0")


def ppo_overrides(items: list[str]) -> dict[str, Any]:
    """``--ppo FIELD=VALUE`` as TrainConfig fields (learning_rate, desired_kl, entropy_coef...).

    Raises:
        InvalidValueError: An unknown or fixed field, or a value of the wrong type.
    """
    from learning.train import TrainConfig

    return numeric_overrides(TrainConfig, items, "--ppo", PPO_FIXED, "learning/train.py")


def run(args: argparse.Namespace) -> int:
    """Build env and instructions (or reload them when resuming) and train."""
    from controllers.instruction import Instruction
    from learning.env import make_env
    from learning.env_config import EnvConfig, env_config_from_dict, override_env_config
    from learning.terrain_batch import TerrainConfig
    from learning.train import CONFIG, TrainConfig, train, train_config_from_dict

    if args.envs < 1:
        raise InvalidValueError("--envs", args.envs, ">= 1")
    for name in ("iterations", "minutes"):
        value = getattr(args, name)
        if value is not None and value <= 0:
            raise InvalidValueError(f"--{name}", value, "> 0")
    spec = robot_from_args(args)
    train_config = TrainConfig(
        variant=args.variant,
        seed=args.seed,
        k_ff_schedule=args.k_ff,
        anneal_iterations=args.anneal_iterations,
        estimator=not args.no_estimator,
        history_length=args.history_length,
        update_threads=args.update_threads,
        **ppo_overrides(args.ppo),
    )
    env_config = EnvConfig(
        num_envs=args.envs,
        seed=args.seed,
        stage2=args.stage2,
        terrain=TerrainConfig(weights=terrain_weights(args.terrain)),
        rewards=reward_config(args.reward, spec),
    )
    env_config = override_env_config(env_config, args.env_overrides)
    if args.resume:
        # The exact configuration of the run, not the command line's.
        from models.robot_spec import RobotSpec

        record = json.loads((args.out / CONFIG).read_text())
        spec = RobotSpec.from_dict(record["robot"])
        train_config = train_config_from_dict(record["train"])
        env_config = env_config_from_dict(record["env"])
        instructions = {
            side: Instruction.load(args.out / "instructions" / f"{side}.json")
            for side in ("L", "R")
        }
    else:
        source = args.instruction
        if source not in ("optimized", "cosine"):
            source = Instruction.load(Path(source))
        env = make_env(spec, env_config, source, design_step_height=args.design_step)
        instructions = env.instructions
    summary = train(
        spec,
        env_config,
        train_config,
        instructions,
        args.out,
        iterations=args.iterations,
        minutes=args.minutes,
        resume=args.resume,
        init_from=args.init_from,
        init_levels=args.init_levels,
        progress=not args.no_progress,
    )
    print(json.dumps(summary, indent=2))
    return 0
