"""Training recipes: named stages declared as data (``learning/recipes/*.toml``).

A recipe says how to train a policy from nothing, unattended: its robot and instruction,
settings every stage shares, and stages, each with

- a ``name`` that says what it is (``flat-drive``, ``stairs-curriculum``, ...) and ``why`` (one
  line: the reason the stage exists);
- its ``parent`` (the stage whose kept snapshot it starts from; none for the first) and whether
  its envs start at the parent's terrain levels (``init_levels``); a stage without a parent
  starts from new networks, or with ``init_from = "NAME"`` from the weights of a policy shipped
  in the package (``learning/policies/NAME``; the run records that checkpoint's sha256 and its
  own env steps only, so a report adds the source's: its ``provenance.json`` has them);
- its budget in PPO ``iterations`` (env steps follow from the batch: iterations x
  ``env.num_envs`` x ``train.num_steps_per_env``; wall-clock is reported, never the budget);
- its config overrides (``[stage.cfg]``), dotted paths into the configuration tree (below);
- how its output is chosen (``[stage.select]``): ``last`` (the final checkpoint) or ``best``
  (every ``every`` iterations a candidate snapshot, plus the last, each scored by the paper
  protocol on validation seeds disjoint from :data:`REPORTING_SEEDS`, the most successes
  summed over ``heights`` and ``seeds`` kept, the later on a tie).

The configuration tree, one dotted override syntax everywhere (recipe files and ``ctbc train
--cfg PATH=VALUE``):

- ``robot.FIELD``: a :class:`models.robot_spec.RobotSpec` field of the recipe's robot;
- ``env.PATH``: :class:`learning.env_config.EnvConfig` (``env.rewards.*`` after
  ``RewardConfig.for_robot``, ``env.terrain.*``, ``env.randomization.*``, ...);
- ``train.FIELD``: :class:`learning.train.TrainConfig` (PPO, k_ff schedule, networks);
- ``instruction.source`` (``cosine``, ``optimized`` or an instruction file) and
  ``instruction.design_step`` [m] (:class:`InstructionConfig`).

A recipe may declare the arms ``ctbc compare`` trains (``[compare]``): ``from_stage``, the
first stage an arm's settings apply to (the stages before it are trained once per seed and
shared by every arm), and per comparison kind (:data:`COMPARE_KINDS`) a table of arms, each a
list of assignments; the arm with none is the recipe itself (the reference row, e.g. ``ctbc`` or
``cosine``). ``ctbc train --recipe NAME --arm ARM`` trains one arm. The ``[compare]`` table does
not enter the recipe's hash: declaring arms changes nothing the recipe trains.

Values in a recipe file are TOML values (numbers, booleans, strings, arrays; ``"none"`` for an
unset optional field); on the command line they are text, read by the field's type. A number (or
an element of an array, or a selection height) may be given in a quantity of the robot,
``"NUMBER*QUANTITY"`` (:func:`learning.robot_settings.robot_quantities`: ``wheel_radius``,
``standing_height``, ``speed``, ``tread``), e.g. ``env.terrain.hardest = ["1.9*wheel_radius",
"1.0*tread"]``: it is that multiple of the stage's robot's quantity (:func:`bind_relative`).

A recipe whose ``robot`` is ``"any"`` (:data:`ANY_ROBOT`, ``learning/recipes/generic.toml``)
trains the robot it is loaded for (``load_recipe(name, robot=...)``, ``ctbc train --recipe
generic --robot FILE.json``); loaded for none, it is checked and shown for
:data:`EXAMPLE_ROBOT`. Every other recipe trains its own robot only.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controllers.defaults import PAPER_LIFT_HEIGHT
from learning.env import DESIGN_STEP
from learning.env_config import EnvConfig, override_config
from learning.rewards import RewardConfig
from learning.robot_settings import (
    design_step_for_robot,
    env_config_for_robot,
    is_relative,
    relative_value,
    robot_quantities,
)
from learning.train import TrainConfig
from models.errors import InvalidValueError, UnknownNameError
from models.presets import robot_from_cli
from models.robot_spec import RobotSpec

#: Folder of the recipes shipped with the package.
RECIPE_ROOT = Path(__file__).resolve().parent / "recipes"
#: Evaluation seeds the reporting protocol and ``docs/RESULTS.md`` use (the paper protocol on
#: seeds 0 and 1; seeds 2 and 11 in the shipped policies' provenance). A recipe's validation
#: seeds must avoid them.
REPORTING_SEEDS = (0, 1, 2, 11)
#: Roots of the configuration tree.
ROOTS = ("robot", "env", "train", "instruction")
SELECT_RULES = ("last", "best")
#: Kinds of comparison a recipe's ``[compare]`` table may declare arms for.
COMPARE_KINDS = ("ablations", "instructions")
#: Format of recipe files this library reads.
RECIPE_FORMAT = 1
#: A recipe's ``robot`` that means the robot it is loaded for.
ANY_ROBOT = "any"
#: The robot an any-robot recipe loaded for no robot is checked and shown for.
EXAMPLE_ROBOT = "tron1"


@dataclass(frozen=True)
class InstructionConfig:
    """Which lift instruction the env plays.

    Attributes:
        source: ``cosine`` (the paper's), ``optimized`` (``controllers.lift_optimizer``,
            planned for ``design_step``) or the path of an instruction file (one leg, mirrored).
        design_step: Step height the optimized instruction is planned for [m].
        cosine_lift: Peak wheel rise of the cosine instruction [m] (the paper's "about 10 cm"
            on the Tron1, Sec. III-D; the same 10 cm on any robot unless stated, e.g.
            ``"0.7874*wheel_radius"`` for the Tron1's share of its wheel).
    """

    source: str = "optimized"
    design_step: float = DESIGN_STEP
    cosine_lift: float = PAPER_LIFT_HEIGHT


@dataclass(frozen=True)
class Selection:
    """How a stage's kept snapshot is chosen.

    Attributes:
        rule: ``last`` or ``best``.
        every: Candidate snapshots every this many iterations (``best``).
        seeds: Validation evaluation seeds (``best``), none of :data:`REPORTING_SEEDS`.
        envs: Envs per height and seed (``best``).
        heights: Step heights of the validation [m] (``best``).
        time_limit: Seconds per attempt (the paper protocol's 20 s; shorter only in a
            miniature run, :func:`scaled`).
    """

    rule: str = "last"
    every: int = 0
    seeds: tuple[int, ...] = ()
    envs: int = 100
    heights: tuple[float, ...] = ()
    time_limit: float = 20.0

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Stage:
    """One stage of a recipe (see the module docstring)."""

    name: str
    why: str
    iterations: int
    parent: str | None = None
    init_levels: bool = False
    cfg: tuple[str, ...] = ()
    select: Selection = field(default_factory=Selection)
    init_from: str | None = None  # a shipped policy's name, for a stage without a parent


@dataclass(frozen=True)
class Arm:
    """One arm of a comparison: the recipe with ``cfg`` applied from ``Recipe.arms_from`` on.

    Attributes:
        kind: One of :data:`COMPARE_KINDS`.
        name: The arm's name (unique among the recipe's arms), e.g. ``no-ff``.
        cfg: Its assignments (none: the recipe itself, the reference arm).
    """

    kind: str
    name: str
    cfg: tuple[str, ...] = ()

    @property
    def is_reference(self) -> bool:
        """The recipe itself (no assignment)."""
        return not self.cfg

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {"kind": self.kind, "name": self.name, "cfg": list(self.cfg)}


@dataclass(frozen=True)
class StageSetup:
    """A stage's resolved configuration."""

    spec: RobotSpec
    env: EnvConfig
    train: TrainConfig
    instruction: InstructionConfig
    assignments: tuple[str, ...]

    @property
    def samples_per_iteration(self) -> int:
        """Env steps one PPO iteration collects."""
        return self.env.num_envs * self.train.num_steps_per_env

    def instructions(self) -> dict[str, Any]:
        """Both legs' instructions this setup's env plays (``learning.env.build_instructions``).

        Raises:
            InvalidValueError: An instruction file that does not load.
        """
        from controllers.instruction import Instruction
        from learning.env import build_instructions

        name = self.instruction.source
        source = name if name in ("cosine", "optimized") else Instruction.load(Path(name))
        ins = self.instruction
        return build_instructions(self.spec, self.env, source, ins.design_step, ins.cosine_lift)


@dataclass(frozen=True)
class Recipe:
    """A parsed recipe file (see the module docstring)."""

    name: str
    about: str
    robot: str
    cfg: tuple[str, ...]
    stages: tuple[Stage, ...]
    path: Path
    text: str
    arms: tuple[Arm, ...] = ()
    arms_from: str | None = None
    any_robot: bool = False  # the file's robot is ANY_ROBOT; ``robot`` the one it is loaded for

    @property
    def sha256(self) -> str:
        """Hash of what the recipe trains (its parsed TOML as canonical JSON, less ``[compare]``).

        Comments and layout do not change it, so a run resumes after a recipe's comments were
        edited; any setting, budget, parent or selection does. The arms (``[compare]``) do
        not: a run records its arm itself.
        """
        data = tomllib.loads(self.text)
        data.pop("compare", None)
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()

    def arm(self, name: str) -> Arm:
        """The arm called ``name``.

        Raises:
            UnknownNameError: No such arm (the recipe's arms are the choices).
        """
        for arm in self.arms:
            if arm.name == name:
                return arm
        raise UnknownNameError(f"arm of recipe {self.name}", name, [a.name for a in self.arms])

    def arms_of(self, kind: str) -> tuple[Arm, ...]:
        """The arms of one comparison kind, the reference first.

        Raises:
            UnknownNameError: ``kind`` is not one of :data:`COMPARE_KINDS`.
            InvalidValueError: The recipe declares no arms of that kind.
        """
        if kind not in COMPARE_KINDS:
            raise UnknownNameError("comparison", kind, COMPARE_KINDS)
        arms = tuple(a for a in self.arms if a.kind == kind)
        if not arms:
            raise InvalidValueError(
                f"compare.{kind}",
                None,
                f"arms declared in recipe {self.name}'s [compare.{kind}] table",
                f"add them to {self.path}",
            )
        return tuple(sorted(arms, key=lambda a: not a.is_reference))

    def arm_cfg(self, stage: Stage, arm: Arm | None) -> tuple[str, ...]:
        """``arm``'s assignments if they apply to ``stage`` (at or after ``arms_from``)."""
        if arm is None or not arm.cfg:
            return ()
        names = [s.name for s in self.stages]
        first = names.index(self.arms_from) if self.arms_from else 0
        return arm.cfg if names.index(stage.name) >= first else ()

    def shared_stages(self) -> tuple[Stage, ...]:
        """The stages every arm of a seed shares (those before ``arms_from``)."""
        if self.arms_from is None:
            return ()
        names = [s.name for s in self.stages]
        return self.stages[: names.index(self.arms_from)]

    def stage(self, name: str) -> Stage:
        """The stage called ``name``.

        Raises:
            UnknownNameError: No such stage.
        """
        for stage in self.stages:
            if stage.name == name:
                return stage
        raise UnknownNameError(f"stage of recipe {self.name}", name, [s.name for s in self.stages])

    def stages_until(self, until: str | None) -> tuple[Stage, ...]:
        """The stages from the first up to ``until`` (all with None).

        Raises:
            UnknownNameError: ``until`` is no stage of this recipe.
        """
        if until is None:
            return self.stages
        self.stage(until)
        names = [s.name for s in self.stages]
        return self.stages[: names.index(until) + 1]

    def lineage(self, stage: Stage) -> tuple[Stage, ...]:
        """``stage``'s ancestors, the first stage first, and ``stage`` itself last."""
        chain = [stage]
        while chain[-1].parent is not None:
            chain.append(self.stage(chain[-1].parent))
        return tuple(reversed(chain))

    def lineage_cfg(self, stage: Stage) -> tuple[str, ...]:
        """The stage's own and inherited assignments, the first ancestor's first."""
        return tuple(item for s in self.lineage(stage) for item in s.cfg)

    def resolve(self, stage: Stage, seed: int = 0, extra: tuple[str, ...] = ()) -> StageSetup:
        """``stage``'s configuration: defaults, the recipe's, its ancestors', its own, ``extra``.

        A stage inherits its parent's settings (the parent's own inherited ones included) and
        lists only what it changes. ``seed`` seeds the env and the training; ``extra``
        (``--cfg`` assignments) apply to every stage, last.

        Raises:
            InvalidValueError: An assignment to an unknown root or field, or a bad value.
        """
        robot = EXAMPLE_ROBOT if self.robot == ANY_ROBOT else self.robot
        return resolve_settings(robot, (*self.cfg, *self.lineage_cfg(stage), *extra), seed)


def resolve_settings(
    robot: str, assignments: tuple[str, ...] | list[str], seed: int = 0
) -> StageSetup:
    """Robot, env, training and instruction configs from the defaults and ``assignments``.

    The one place a training configuration is built (``ctbc train`` with or without
    ``--recipe``): each config's own defaults, the robot-dependent ones scaled to the robot
    (:func:`learning.robot_settings.env_config_for_robot`, the design step by
    ``design_step_for_robot``; a preset's unchanged), the reward parameters fitted to the robot
    (``RewardConfig.for_robot``), ``seed`` for the env and the training, then the
    ``ROOT.PATH=VALUE`` assignments in order (a later one wins), their ``NUMBER*QUANTITY``
    values in the robot's quantities (:func:`bind_relative`).

    Raises:
        InvalidValueError: An assignment to an unknown root or field, or a bad value.
    """
    assignments = tuple(assignments)
    groups = split_assignments(assignments)
    spec = robot_from_cli(robot, groups["robot"])
    for root in ("env", "train", "instruction"):
        groups[root] = bind_relative(groups[root], spec, f"--cfg {root}")
    env = env_config_for_robot(spec, EnvConfig(seed=seed, rewards=RewardConfig.for_robot(spec)))
    env = override_config(env, groups["env"], "--cfg env")
    train = override_config(TrainConfig(seed=seed), groups["train"], "--cfg train")
    design_step = design_step_for_robot(spec, InstructionConfig.design_step)
    instruction = override_config(
        InstructionConfig(design_step=design_step), groups["instruction"], "--cfg instruction"
    )
    return StageSetup(spec, env, train, instruction, assignments)


def bind_relative(items: list[str], spec: RobotSpec, flag: str) -> list[str]:
    """``PATH=VALUE`` items with each ``NUMBER*QUANTITY`` (of a list too) as the number it is.

    The quantities are ``spec``'s (:func:`learning.robot_settings.robot_quantities`); items
    without one are returned as they are.

    Raises:
        InvalidValueError: A ``*`` value of an unknown quantity or form (names the item).
    """
    if not any("*" in item.partition("=")[2] for item in items):
        return items
    quantities = robot_quantities(spec)
    bound = []
    for item in items:
        path, sep, text = item.partition("=")
        if "*" in text:
            parts = [
                repr(relative_value(part, quantities, f"{flag} {item}")) if "*" in part else part
                for part in text.split(",")
            ]
            item = f"{path}{sep}{','.join(parts)}"
        bound.append(item)
    return bound


def split_assignments(assignments: tuple[str, ...] | list[str]) -> dict[str, list[str]]:
    """``ROOT.PATH=VALUE`` items grouped by root, the root taken off.

    Raises:
        InvalidValueError: An item that is not ``ROOT.PATH=VALUE`` with a root of :data:`ROOTS`.
    """
    groups: dict[str, list[str]] = {root: [] for root in ROOTS}
    for item in assignments:
        root, dot, rest = item.partition(".")
        if root not in groups or not dot or "=" not in rest:
            raise InvalidValueError(
                "--cfg",
                item,
                f"ROOT.FIELD=VALUE with ROOT one of {', '.join(ROOTS)}",
                "e.g. --cfg env.terrain.width=20 or --cfg train.desired_kl=0.003",
            )
        groups[root].append(rest)
    return groups


def recipe_names(root: Path | None = None) -> list[str]:
    """Names of the recipes shipped with the package."""
    root = root or RECIPE_ROOT
    return sorted(p.stem for p in root.glob("*.toml"))


def load_recipe(
    name_or_path: str | Path, root: Path | None = None, robot: str | None = None
) -> Recipe:
    """A shipped recipe by name, or a recipe file by path, for ``robot`` (None: its own).

    An any-robot recipe (:data:`ANY_ROBOT`) is loaded for ``robot`` (a preset or a spec file;
    for none, its ``robot`` stays ``"any"`` and it resolves for :data:`EXAMPLE_ROBOT`); any other
    recipe takes its own robot only.

    Raises:
        UnknownNameError: Neither a shipped recipe nor an existing ``.toml`` file.
        InvalidValueError: A recipe file that breaks its format (each error names the key), or a
            ``robot`` that is not the recipe's own.
    """
    root = root or RECIPE_ROOT
    path = Path(name_or_path)
    if not (path.suffix == ".toml" and path.is_file()):
        path = root / f"{name_or_path}.toml"
        if "/" in str(name_or_path) or not path.is_file():
            raise UnknownNameError("recipe", str(name_or_path), recipe_names(root))
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidValueError("recipe", str(path), "a TOML file", str(exc)) from None
    return parse_recipe(data, path, text, robot)


def _flatten(table: dict[str, Any], where: str, prefix: str = "") -> list[str]:
    """A nested TOML table as ``dotted.path=text`` assignments."""
    items: list[str] = []
    for key, value in table.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            items += _flatten(value, where, f"{path}.")
        else:
            items.append(f"{path}={_text(value, f'{where}.{path}')}")
    return items


def _text(value: Any, where: str) -> str:
    """A TOML value in the command line's text form."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float, str)):
        return str(value)
    if isinstance(value, list) and all(
        (isinstance(v, (int, float)) and not isinstance(v, bool)) or is_relative(v) for v in value
    ):
        return ",".join(str(v) for v in value)
    raise InvalidValueError(
        where, value, "a number, boolean, string or array of numbers (or NUMBER*QUANTITY texts)"
    )


def _get(table: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in table:
        raise InvalidValueError(f"{where}.{key}", None, "a value (the key is missing)")
    value = table[key]
    if not isinstance(value, kind) or (isinstance(value, bool) and kind in (int, float)):
        raise InvalidValueError(f"{where}.{key}", value, f"a {getattr(kind, '__name__', kind)}")
    return value


def _selection(table: dict[str, Any], where: str) -> Selection:
    known = {f.name for f in dataclasses.fields(Selection)} - {"time_limit"}
    for key in table:
        if key not in known:
            raise InvalidValueError(f"{where}.{key}", table[key], f"one of {', '.join(known)}")
    rule = table.get("rule", "last")
    if rule not in SELECT_RULES:
        raise InvalidValueError(f"{where}.rule", rule, f"one of {', '.join(SELECT_RULES)}")
    if rule == "last":
        return Selection()
    every = _get(table, "every", int, where)
    seeds = tuple(int(s) for s in _get(table, "seeds", list, where))
    # NUMBER*QUANTITY heights stay text until the stage's robot is known (_checked).
    heights = tuple(h if is_relative(h) else float(h) for h in _get(table, "heights", list, where))
    envs = int(table.get("envs", 100))
    if every < 1:
        raise InvalidValueError(f"{where}.every", every, ">= 1 iteration")
    if not seeds or not heights or envs < 1:
        raise InvalidValueError(where, table, "seeds and heights non-empty, envs >= 1")
    shared = sorted(set(seeds) & set(REPORTING_SEEDS))
    if shared:
        raise InvalidValueError(
            f"{where}.seeds",
            list(seeds),
            f"validation seeds disjoint from the reporting seeds {list(REPORTING_SEEDS)}",
            f"drop {shared}",
        )
    return Selection(rule, every, seeds, envs, heights)


def parse_recipe(data: dict[str, Any], path: Path, text: str, robot: str | None = None) -> Recipe:
    """A :class:`Recipe` from a parsed TOML document; checks every stage (see the module).

    ``robot``: the robot an any-robot recipe is for (as :func:`load_recipe`).

    Raises:
        InvalidValueError: A missing or mistyped key, an unknown stage key, duplicate stage
            names, a parent that is missing or not an earlier stage, ``init_levels`` without a
            parent, iterations < 1, a bad selection, an assignment that does not resolve, or a
            ``robot`` that is not the recipe's own.
    """
    head = data.get("recipe")
    if not isinstance(head, dict):
        raise InvalidValueError("recipe", str(path), "a [recipe] table")
    fmt = head.get("format", RECIPE_FORMAT)
    if fmt != RECIPE_FORMAT:
        raise InvalidValueError("recipe.format", fmt, f"{RECIPE_FORMAT}")
    name = _get(head, "name", str, "recipe")
    own_robot = _get(head, "robot", str, "recipe")
    any_robot = own_robot == ANY_ROBOT
    if robot is not None and not any_robot and robot != own_robot:
        raise InvalidValueError(
            "--robot",
            robot,
            f"the recipe's robot {own_robot!r}",
            "change it with --cfg robot.FIELD=VALUE or train it with --recipe generic",
        )
    robot = robot if any_robot and robot is not None else own_robot
    about = str(head.get("about", ""))
    cfg = tuple(_flatten(data.get("cfg", {}), "cfg"))
    stages: list[Stage] = []
    known = {"name", "why", "iterations", "parent", "init_levels", "cfg", "select", "init_from"}
    raw = data.get("stage", [])
    if not isinstance(raw, list) or not raw:
        raise InvalidValueError("stage", raw, "one [[stage]] table or more")
    for index, table in enumerate(raw):
        where = f"stage[{index}]"
        for key in table:
            if key not in known:
                raise InvalidValueError(f"{where}.{key}", table[key], f"one of {sorted(known)}")
        stage_name = _get(table, "name", str, where)
        where = f"stage {stage_name!r}"
        if any(s.name == stage_name for s in stages):
            raise InvalidValueError(f"{where}.name", stage_name, "a name no other stage has")
        parent = table.get("parent") or None
        if parent is not None and parent not in [s.name for s in stages]:
            raise InvalidValueError(
                f"{where}.parent",
                parent,
                f"an earlier stage: {', '.join(s.name for s in stages) or 'none before it'}",
            )
        init_levels = bool(table.get("init_levels", False))
        if init_levels and parent is None:
            raise InvalidValueError(f"{where}.init_levels", True, "a stage with a parent")
        init_from = _init_from(table, parent, where)
        iterations = _get(table, "iterations", int, where)
        if iterations < 1:
            raise InvalidValueError(f"{where}.iterations", iterations, ">= 1")
        stage = Stage(
            stage_name,
            str(_get(table, "why", str, where)),
            iterations,
            parent,
            init_levels,
            tuple(_flatten(table.get("cfg", {}), f"{where}.cfg")),
            _selection(table.get("select", {}), f"{where}.select"),
            init_from,
        )
        stages.append(stage)
    arms, arms_from = _arms(data.get("compare"), stages)
    return _checked(
        Recipe(name, about, robot, cfg, tuple(stages), path, text, arms, arms_from, any_robot)
    )


def _checked(recipe: Recipe) -> Recipe:
    """``recipe`` once every arm and stage resolves, its selection heights in metres.

    Raises:
        InvalidValueError: An assignment that does not resolve, a selection interval that is no
            multiple of the snapshot interval, or a bad ``NUMBER*QUANTITY`` height.
    """
    stages = recipe.stages
    for arm in recipe.arms:  # every arm resolves where it applies
        recipe.resolve(stages[-1], 0, recipe.arm_cfg(stages[-1], arm))
    bound = []
    for stage in stages:  # every stage resolves
        setup = recipe.resolve(stage)
        select = stage.select
        if select.rule == "best" and select.every % setup.train.snapshot_interval:
            raise InvalidValueError(
                f"stage {stage.name!r}.select.every",
                select.every,
                f"a multiple of train.snapshot_interval ({setup.train.snapshot_interval})",
            )
        if any(isinstance(h, str) for h in select.heights):
            quantities = robot_quantities(setup.spec)
            where = f"stage {stage.name!r}.select.heights"
            heights = tuple(
                relative_value(h, quantities, where) if isinstance(h, str) else h
                for h in select.heights
            )
            stage = dataclasses.replace(stage, select=dataclasses.replace(select, heights=heights))
        bound.append(stage)
    return dataclasses.replace(recipe, stages=tuple(bound))


def _init_from(table: dict[str, Any], parent: str | None, where: str) -> str | None:
    """A stage's ``init_from``: a shipped policy's name, only where there is no parent."""
    from learning.policies import policy_dir, shipped_policies

    name = table.get("init_from")
    if name is None:
        return None
    if parent is not None:
        raise InvalidValueError(f"{where}.init_from", name, "only on a stage without a parent")
    if not isinstance(name, str) or policy_dir(name) is None:
        raise InvalidValueError(
            f"{where}.init_from", name, f"a shipped policy: {', '.join(shipped_policies())}"
        )
    return name


def _arms(table: Any, stages: list[Stage]) -> tuple[tuple[Arm, ...], str | None]:
    """The ``[compare]`` table's arms and first stage (see the module docstring)."""
    if table is None:
        return (), None
    if not isinstance(table, dict):
        raise InvalidValueError("compare", table, "a [compare] table")
    names = [s.name for s in stages]
    arms_from = table.get("from_stage")
    if arms_from is not None and arms_from not in names:
        raise InvalidValueError("compare.from_stage", arms_from, f"a stage: {', '.join(names)}")
    arms: list[Arm] = []
    for key, value in table.items():
        if key in ("from_stage", "why"):
            continue
        if key not in COMPARE_KINDS or not isinstance(value, dict):
            raise InvalidValueError(
                f"compare.{key}", value, f"from_stage, why or a table of one of {COMPARE_KINDS}"
            )
        for arm_name, cfg in value.items():
            where = f"compare.{key}.{arm_name}"
            if not isinstance(cfg, list) or not all(isinstance(c, str) for c in cfg):
                raise InvalidValueError(where, cfg, "a list of ROOT.FIELD=VALUE strings")
            if any(a.name == arm_name for a in arms):
                raise InvalidValueError(where, arm_name, "a name no other arm has")
            split_assignments(cfg)  # each one names a root
            arms.append(Arm(key, arm_name, tuple(cfg)))
        if sum(1 for a in arms if a.kind == key and a.is_reference) != 1:
            raise InvalidValueError(
                f"compare.{key}",
                value,
                "exactly one arm with no assignment (the recipe itself, the reference row)",
            )
    return tuple(arms), arms_from


def scaled(stage: Stage, setup: StageSetup, scale: float) -> tuple[int, StageSetup, Selection]:
    """``stage``'s iterations, config and selection at ``scale`` x its budget.

    Iterations, the checkpoint and snapshot intervals and the candidates' spacing scale
    together (at least 1, the intervals kept multiples of each other), and so do the
    validation's envs (at least 2) and attempt time (at least 1 s): ``scale`` 0.01 runs a recipe
    in miniature.

    Raises:
        InvalidValueError: ``scale`` <= 0.
    """
    if not scale > 0:
        raise InvalidValueError("--budget-scale", scale, "> 0", "e.g. 0.01 for a miniature run")
    if scale == 1:
        return stage.iterations, setup, stage.select
    iterations = max(1, round(stage.iterations * scale))
    save = max(1, round(setup.train.save_interval * scale))
    snapshot = setup.train.snapshot_interval
    if snapshot:
        snapshot = max(1, round(snapshot * scale / save)) * save
    train = dataclasses.replace(setup.train, save_interval=save, snapshot_interval=snapshot)
    select = stage.select
    if select.rule == "best":
        spacing = snapshot or save
        every = max(1, round(select.every * scale / spacing)) * spacing
        envs = max(2, round(select.envs * scale))
        time_limit = min(select.time_limit, max(1.0, select.time_limit * scale))
        select = dataclasses.replace(select, every=every, envs=envs, time_limit=time_limit)
    return iterations, dataclasses.replace(setup, train=train), select
