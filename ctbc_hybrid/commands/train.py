"""``ctbc train``: PPO on the batched env, the paper's variants, resumable run directories."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from ctbc_hybrid.commands.common import (
    DefaultsHelpFormatter,
    add_override_arguments,
    add_robot_arguments,
)
from models.errors import InvalidValueError


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``train``."""
    parser = commands.add_parser(
        "train",
        help="train a contact-triggered policy (PPO, rsl-rl-lib): a recipe's stages, or one run",
        description="Train a contact-triggered residual policy. With --recipe NAME every stage "
        "of a declared recipe runs unattended into --out (ctbc recipe list); without it, one "
        "run for --iterations or --minutes. Settings are one dotted syntax, --cfg ROOT.PATH=VALUE "
        "(ROOT: robot, env, train, instruction; see `ctbc recipe show`); the other flags are "
        "short forms of --cfg settings, and a setting not given keeps its config default.",
        formatter_class=DefaultsHelpFormatter,
    )
    add_robot_arguments(parser, default=None, what="robot preset (default tron1; a recipe's own)")
    _add_recipe_arguments(parser)
    _add_budget_arguments(parser)
    _add_setting_arguments(parser)
    _add_run_arguments(parser)
    parser.set_defaults(handler=run)


def _add_recipe_arguments(parser: argparse.ArgumentParser) -> None:
    """``--recipe`` and what runs a recipe: ``--until``, ``--stage``, ``--budget-scale``."""
    parser.add_argument(
        "--recipe",
        help="run every stage of this recipe (a name from `ctbc recipe list`, or a .toml file)",
    )
    parser.add_argument(
        "--until", metavar="STAGE", help="with --recipe: stop after this stage (resume later)"
    )
    parser.add_argument(
        "--stage",
        metavar="STAGE",
        help="with --recipe: train only this stage's settings (the recipe's, its ancestors' and "
        "its own) as one plain run into --out, from --init-from or from nothing, for --iterations "
        "(default: the stage's budget): a screen of a stage from another start",
    )
    parser.add_argument(
        "--budget-scale",
        type=float,
        metavar="F",
        help="with --recipe: scale every stage's iterations (and snapshot spacing, validation "
        "envs) by F; 0.01 runs the recipe in miniature (default 1)",
    )
    parser.add_argument(
        "--arm",
        metavar="ARM",
        help="with --recipe: train one of the recipe's comparison arms (its [compare] table, "
        "e.g. no-ff), whose settings apply from the table's from_stage on",
    )


def _add_budget_arguments(parser: argparse.ArgumentParser) -> None:
    """A plain run's budget: ``--iterations`` or ``--minutes``."""
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--iterations", type=int, help="PPO iterations to run (without --recipe)")
    budget.add_argument(
        "--minutes",
        type=float,
        help="instead of --iterations, a wall-clock limit [min]: the run ends after the "
        "iteration that uses it up, so its length differs between machines (without --recipe)",
    )


def _add_setting_arguments(parser: argparse.ArgumentParser) -> None:
    """``--cfg`` and its short forms (``--envs``, ``--variant``, ``--ppo``, ...)."""
    parser.add_argument(
        "--cfg",
        action="append",
        default=[],
        metavar="ROOT.PATH=VALUE",
        help="a setting of the configuration tree, e.g. --cfg env.terrain.width=20 --cfg "
        "train.desired_kl=0.003 (with --recipe: applied to every stage, after the recipe's)",
    )
    _add_arm_shortcuts(parser)
    _add_schedule_shortcuts(parser)
    add_override_arguments(parser)
    _add_learner_shortcuts(parser)


def _add_arm_shortcuts(parser: argparse.ArgumentParser) -> None:
    """What is trained: the ablation variant, the instruction, the seed, the env count."""
    parser.add_argument(
        "--variant",
        choices=["ctbc", "no-ff", "no-trigger", "none"],
        help="the paper's ablations (train.variant; default ctbc)",
    )
    parser.add_argument(
        "--instruction",
        help="optimized | cosine | FILE.json, one leg mirrored to the other "
        "(instruction.source; default optimized)",
    )
    parser.add_argument(
        "--design-step",
        type=float,
        help="step height the optimized instruction is planned for [m] "
        "(instruction.design_step; default 0.15)",
    )
    parser.add_argument(
        "--seed", type=int, help="seed of the env and the training (default 0; a resumed run's own)"
    )
    parser.add_argument("--envs", type=int, help="parallel simulations (env.num_envs; default 256)")


def _add_schedule_shortcuts(parser: argparse.ArgumentParser) -> None:
    """How training goes: the k_ff schedule and its annealing, Stage II, the terrain mix."""
    parser.add_argument(
        "--k-ff",
        dest="k_ff",
        choices=["linear", "constant", "cosine", "exponential"],
        help="schedule of k_ff, the gain on the lift instruction in the joint targets (the "
        "policy's action plus k_ff times the instruction, paper Sec. III-D): linear is the "
        "paper's annealing to 0 over --anneal-iterations, constant keeps it (residual mode) "
        "(train.k_ff_schedule; default linear)",
    )
    parser.add_argument(
        "--anneal-iterations",
        type=int,
        help="PPO iterations over which k_ff falls linearly to 0 (the paper's annealing "
        "horizon N_ann) (train.anneal_iterations; default 2000)",
    )
    parser.add_argument(
        "--stage2",
        action="store_true",
        help="the paper's Stage II (refinement, from a Stage I run's weights): adds the "
        "'same foot x position' reward, -2.0 |x_L - x_R| (Table II), which keeps the wheels "
        "side by side (env.stage2=true)",
    )
    parser.add_argument(
        "--terrain",
        help="terrain mix KIND=WEIGHT,... over stairs, slope, discrete, flat, or one KIND "
        "(env.terrain.weights; default stairs=0.6,slope=0.15,discrete=0.15,flat=0.1)",
    )


def _add_learner_shortcuts(parser: argparse.ArgumentParser) -> None:
    """The learner: PPO settings, the velocity estimator and its history, update threads."""
    parser.add_argument(
        "--ppo",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a TrainConfig setting, e.g. --ppo desired_kl=0.005 (short for --cfg train.FIELD=V)",
    )
    parser.add_argument(
        "--no-estimator",
        action="store_true",
        help="actor on the observations alone, no velocity estimator (train.estimator=false)",
    )
    parser.add_argument(
        "--history-length",
        type=int,
        help="estimator input [policy steps] (train.history_length; default 5)",
    )
    parser.add_argument(
        "--update-threads",
        type=int,
        help="torch threads of the PPO update (train.update_threads; default 2; 1 on a "
        "shared machine; may change on --resume)",
    )


def _add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """Where the run goes and where it starts: ``--out``, ``--resume``, ``--init-from``, ..."""
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        help="run directory, new or empty (with --resume: the run to continue; a recipe's: "
        "one folder for the whole recipe run)",
    )
    parser.add_argument("--resume", action="store_true", help="continue the run in --out")
    parser.add_argument(
        "--reuse",
        type=Path,
        metavar="RUN",
        help="with --recipe: take over another recipe run's finished stages, from the first, "
        "while each trained exactly what this run's would (settings, seed, budget, parent)",
    )
    parser.add_argument(
        "--init-from",
        type=Path,
        help="without --recipe, or with --recipe --stage: start from another run's weights at "
        "iteration 0",
    )
    parser.add_argument(
        "--init-levels",
        action="store_true",
        help="with --init-from: start every env at the source run's terrain level (the "
        "curriculum goes on; same --envs)",
    )
    parser.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar (a bar shows iterations done of the budget, rate and time left)",
    )


def flag_settings(args: argparse.Namespace) -> list[str]:
    """The short flags given, as ``--cfg`` assignments in the order a later one wins."""
    items = [f"robot.{item}" for item in args.overrides]
    pairs = (
        ("variant", "train.variant"),
        ("instruction", "instruction.source"),
        ("design_step", "instruction.design_step"),
        ("envs", "env.num_envs"),
        ("k_ff", "train.k_ff_schedule"),
        ("anneal_iterations", "train.anneal_iterations"),
        ("history_length", "train.history_length"),
        ("update_threads", "train.update_threads"),
    )
    for name, path in pairs:
        value = getattr(args, name)
        if value is not None:
            items.append(f"{path}={value}")
    if args.terrain is not None:
        weights = terrain_weights(args.terrain)
        items.append(f"env.terrain.weights={','.join(str(w) for w in weights)}")
    if args.stage2:
        items.append("env.stage2=true")
    if args.no_estimator:
        items.append("train.estimator=false")
    items += [f"env.rewards.{item}" for item in args.reward]
    items += [f"env.{item}" for item in args.env_overrides]
    for item in args.ppo:
        name = item.partition("=")[0]
        if name in PPO_FIXED:
            raise InvalidValueError(
                "--ppo", name, "a PPO setting (its own flag sets this one)",
                f"use --{name.replace('_', '-')} or --cfg train.{name}=VALUE",
            )  # fmt: skip
    items += [f"train.{item}" for item in args.ppo]
    return items + list(args.cfg)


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
    """Run a recipe, or build one run's configuration (or reload it when resuming) and train."""
    # The budget checks come before the heavy imports (torch, MuJoCo): a bad value answers at once.
    if args.envs is not None and args.envs < 1:
        raise InvalidValueError("--envs", args.envs, ">= 1")
    if args.iterations is not None and args.iterations <= 0:
        raise InvalidValueError("--iterations", args.iterations, "> 0")
    if args.minutes is not None and not 0 < args.minutes < math.inf:
        raise InvalidValueError(
            "--minutes", args.minutes, "a finite number > 0", "e.g. --minutes 30, or --iterations N"
        )
    from learning.recipe import resolve_settings
    from learning.run_folder import load_run_folder
    from learning.train import train

    recipe_stage = None
    if args.recipe is not None and args.stage is None:
        return run_recipe_command(args)
    if args.recipe is not None:
        recipe_stage = recipe_stage_settings(args)
    elif args.stage is not None:
        raise InvalidValueError("--stage", args.stage, "only with --recipe")
    for name in ("until", "budget_scale", "reuse", "arm"):
        if getattr(args, name) is not None:
            flag = "--" + name.replace("_", "-")
            raise InvalidValueError(flag, getattr(args, name), "only with --recipe")
    if recipe_stage is not None and args.iterations is None and args.minutes is None:
        args.iterations = recipe_stage[2]
    if args.iterations is None and args.minutes is None:
        raise InvalidValueError(
            "--iterations/--minutes", None, "one of them (or --recipe NAME)", "ctbc recipe list"
        )
    settings = flag_settings(args)
    robot = args.robot or "tron1"
    if recipe_stage is not None:
        robot, settings = recipe_stage[0], [*recipe_stage[1], *settings]
    if args.resume:
        # The exact configuration of the run, not the command line's.
        saved = load_run_folder(args.out)
        spec, env_config, train_config = saved.spec, saved.env_config, saved.train_config
        if args.update_threads is not None:
            train_config = dataclasses.replace(train_config, update_threads=args.update_threads)
        instructions = saved.instructions
    else:
        setup = resolve_settings(robot, settings, 0 if args.seed is None else args.seed)
        spec, env_config, train_config = setup.spec, setup.env, setup.train
        instructions = setup.instructions()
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


def recipe_stage_settings(args: argparse.Namespace) -> tuple[str, tuple[str, ...], int]:
    """The recipe's robot, a stage's assignments and its budget, for ``--recipe --stage``.

    The assignments are the recipe's shared ones, the stage's ancestors' and its own, in that
    order; the budget is in iterations.

    Raises:
        UnknownNameError: No such recipe or stage.
        InvalidValueError: Another robot than the recipe's, or a recipe-run flag (``--until``,
            ``--budget-scale``, ``--reuse``) with ``--stage``.
    """
    from learning.recipe import load_recipe

    for name in ("until", "budget_scale", "reuse", "arm"):
        if getattr(args, name) is not None:
            flag = "--" + name.replace("_", "-")
            raise InvalidValueError(
                flag, getattr(args, name), "not with --stage", "--stage trains one plain run"
            )
    recipe = load_recipe(args.recipe, robot=args.robot)
    _check_recipe_robot(args, recipe.robot)
    stage = recipe.stage(args.stage)
    return recipe.robot, (*recipe.cfg, *recipe.lineage_cfg(stage)), stage.iterations


def _check_recipe_robot(args: argparse.Namespace, robot: str) -> None:
    if args.robot not in (None, robot):
        raise InvalidValueError(
            "--robot",
            args.robot,
            f"the recipe's robot {robot!r}",
            "change it with --cfg robot.FIELD=VALUE or write a recipe for that robot",
        )


def run_recipe_command(args: argparse.Namespace) -> int:
    """``ctbc train --recipe NAME``: every stage, unattended; prints the provenance's totals."""
    from learning.recipe import load_recipe
    from learning.recipe_run import run_recipe

    for name in ("iterations", "minutes", "init_from"):
        if getattr(args, name) is not None:
            flag = "--" + name.replace("_", "-")
            raise InvalidValueError(
                flag,
                getattr(args, name),
                "not with --recipe",
                "a recipe declares its budgets and parents",
            )
    if args.init_levels:
        raise InvalidValueError(
            "--init-levels", True, "not with --recipe", "a recipe stage declares init_levels"
        )
    recipe = load_recipe(args.recipe, robot=args.robot)
    _check_recipe_robot(args, recipe.robot)
    provenance = run_recipe(
        recipe,
        args.out,
        seed=args.seed,
        resume=args.resume,
        until=args.until,
        budget_scale=args.budget_scale,
        extra=tuple(flag_settings(args)),
        progress=not args.no_progress,
        reuse=args.reuse,
        arm=args.arm,
    )
    summary = {
        key: provenance[key]
        for key in ("policy", "complete", "env_steps", "env_steps_to_policy", "wall_clock_s")
    }
    summary["stages"] = [
        {
            k: s[k]
            for k in (
                "name",
                "iterations",
                "env_steps",
                "wall_clock_s",
                "samples_per_s",
                "kept_iteration",
            )
        }
        for s in provenance["stages"]
    ]
    print(json.dumps(summary, indent=2))
    return 0
