"""Configuration of the batched climbing env: frozen dataclasses, one per concern, units stated.

Defaults follow the paper and LimX's config where they give numbers (cited per field); the
rest are stated choices.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeVar, get_type_hints

from controllers.contact_trigger import PeriodicConfig, TriggerConfig
from learning.randomization import RandomizationConfig
from learning.rewards import RewardConfig
from learning.terrain_batch import TerrainConfig
from models.errors import InvalidValueError

_T = TypeVar("_T")


@dataclass(frozen=True)
class CommandConfig:
    """Velocity commands, resampled at reset.

    Attributes:
        vx: Forward speed range [m/s].
        vy: Lateral speed range [m/s].
        yaw_rate: Yaw-rate range [rad/s]; with ``heading`` set, the limits of the yaw-rate
            command the heading error makes.
        heading: Range of the world heading each env is sent toward [rad] (0: +x, the stairs),
            or None for a fixed yaw-rate command. legged_gym's ``heading_command``: every step
            the yaw-rate command is ``heading_gain * wrap(heading - yaw)`` clipped to
            ``yaw_rate``. A fixed zero yaw rate in the base frame lets a policy turn around and
            drive "forward" away from the stairs at no cost.
        heading_gain: [1/s].
    """

    vx: tuple[float, float] = (0.3, 1.0)
    vy: tuple[float, float] = (0.0, 0.0)
    yaw_rate: tuple[float, float] = (-1.0, 1.0)
    heading: tuple[float, float] | None = (0.0, 0.0)
    heading_gain: float = 0.5


@dataclass(frozen=True)
class EnvConfig:
    """The batched env.

    Attributes:
        num_envs: Simulations in the batch.
        sim_dt: Physics step [s] (LimX: 0.005, FACTS.md).
        decimation: Physics steps per policy step (LimX: 4, i.e. 50 Hz).
        episode_length_s: Time-out [s] (LimX: 20 s).
        action_clip: Policy actions are clipped to +-this [action units].
        k_fb: Policy gain in a = k_fb a_pi + k_ff a_ff (paper: constant).
        use_instruction: Add the instruction (False: the paper's "w/o feedforward").
        use_trigger: Lift on contact (False: periodic lifting, the "w/o contact-trigger").
        trigger: Contact-trigger settings (paper: 30 N, 3 frames); its ``dt`` must be the
            policy step ``sim_dt x decimation``, and its ``lift_duration`` is how long the
            instruction plays (``ClimbEnv`` refuses instructions of another duration).
        periodic: Schedule used when ``use_trigger`` is False (``dt`` and ``lift_duration`` as
            ``trigger``'s).
        terrain: Terrain kinds, geometry and curriculum.
        commands: Velocity commands.
        randomization: Domain randomisation, every row of the paper's Table III with on/off.
        observation_noise: Scale of the Table I noise (0 disables) [-].
        tilt_termination: Terminate when projected gravity z exceeds this for
            ``tilt_time`` (LimX: -0.1 for 0.5 s).
        tilt_time: [s].
        contact_termination: Terminate on base or abad contact above this [N] (LimX: 10 N).
        min_base_height: Terminate when the base is lower above the terrain [m].
        nthread: Physics threads (0: one per core).
        seed: Random seed of resets, commands and noise.
        auto_reset: Reset finished envs inside ``step`` (False: the caller resets them, as a
            Gymnasium env does).
        stage2: The paper's Stage II: adds the "same foot x position" reward (-2.0).
        rewards: Reward weights and formula parameters; ``None`` (the default): the paper's
            Table II fitted to the env's robot (``RewardConfig.for_robot``, which the env fills
            in). A config that gives them keeps them as given.
        average_contact_forces: The critic's wheel contact forces are the mean over the
            policy step's physics steps (paper, Table I "avg contact forces"). Off by default:
            it takes one physics call per substep instead of one per policy step, which costs
            env throughput (``ctbc bench env`` measures it); the critic then reads the last
            physics step's forces.
        instruction_release: Time over which a finished lift's last instruction offset is
            released linearly to 0 [s], within the trigger's ``refractory``. 0 (the default,
            and the paper's cosine, which ends at 0 anyway): the offset ends with the lift. An
            optimized instruction ends with the wheel on the tread and the leg folded by the
            step height (``controllers.lift_optimizer``); released at once, the leg's PD
            target jumps by that fold (0.65 rad at the hip for a 15 cm design step) in one
            policy step.
        practice_lift_rate: Practice lifts, a training aid that is not the paper's [1/s]:
            each policy step, an env with no lift under way (and an armed trigger) starts a
            lift of a random leg with probability ``practice_lift_rate * dt``, as if that wheel
            were in stable contact (``ContactTrigger.step``'s ``forced``; the other leg follows
            by the trigger's rules). On open ground the policy then practises driving on one
            wheel while the instruction lifts the other, the skill a riser calls for, before
            it meets risers (docs/EXPERIMENTS.md has the runs that motivated it). 0 disables;
            never active in evaluation protocols.
        penalty_scale: Factor on the penalty terms (the negative weights; 1: the paper's).
        only_positive_rewards: Clip each step's total reward at 0 (legged_gym's default, in
            LimX's config too): with the paper's penalties outweighing the tracking terms early
            in training, a falling robot would otherwise earn more than a standing one. The
            clip is logged as the reward term ``clip_to_positive``. The potential-based
            terms (``learning.rewards.SHAPING_TERMS``) are added after the clip: clipped with
            the rest, their negative steps would be cut off and their positive ones kept, so a
            base that shakes would earn the rectified differences. So is ``landing_speed``
            (ours, off by default; ``learning.rewards.UNCLIPPED_TERMS``), so a hard landing
            costs more than a soft one.
    """

    num_envs: int = 256
    sim_dt: float = 0.005
    decimation: int = 4
    episode_length_s: float = 20.0
    action_clip: float = 10.0
    k_fb: float = 1.0
    use_instruction: bool = True
    use_trigger: bool = True
    trigger: TriggerConfig = field(default_factory=TriggerConfig)
    periodic: PeriodicConfig = field(default_factory=PeriodicConfig)
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    commands: CommandConfig = field(default_factory=CommandConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    observation_noise: float = 1.0
    tilt_termination: float = -0.1
    tilt_time: float = 0.5
    contact_termination: float = 10.0
    min_base_height: float = 0.25
    nthread: int = 0
    seed: int = 0
    auto_reset: bool = True
    only_positive_rewards: bool = True
    stage2: bool = False
    rewards: RewardConfig | None = None
    penalty_scale: float = 1.0
    average_contact_forces: bool = False
    practice_lift_rate: float = 0.0
    instruction_release: float = 0.0

    #: What a saved config without a field meant before the field existed
    #: (:func:`dataclass_from_dict`): runs recorded before ``rewards`` was saved used the
    #: default ``RewardConfig()``.
    LEGACY_DEFAULTS: ClassVar[dict[str, Any]] = {"rewards": RewardConfig()}

    def __post_init__(self) -> None:
        if self.num_envs < 1:
            raise InvalidValueError("num_envs", self.num_envs, ">= 1")
        if self.decimation < 1:
            raise InvalidValueError("decimation", self.decimation, ">= 1")
        if not self.sim_dt > 0:
            raise InvalidValueError("sim_dt", self.sim_dt, "> 0 s")
        for name in ("trigger", "periodic"):
            # The lift schedules count policy steps of their own dt: another dt than the env's
            # would rescale every trigger timing (window, delays, lift and refractory times).
            schedule_dt = getattr(self, name).dt
            if not math.isclose(schedule_dt, self.dt, rel_tol=1e-9):
                raise InvalidValueError(
                    f"{name}.dt",
                    schedule_dt,
                    f"the policy step sim_dt x decimation = {self.dt:g} s",
                    f"set {name}.dt={self.dt:g} with decimation and sim_dt",
                )
        if not 0 <= self.instruction_release <= self.trigger.refractory:
            raise InvalidValueError(
                "instruction_release",
                self.instruction_release,
                f"in [0, trigger.refractory = {self.trigger.refractory:g}] s",
                "raise trigger.refractory with it",
            )
        if not 0 <= self.practice_lift_rate < 1 / self.dt:
            raise InvalidValueError(
                "practice_lift_rate", self.practice_lift_rate, f"in [0, {1 / self.dt:g}) 1/s"
            )
        if not 0 <= self.penalty_scale <= 1:
            raise InvalidValueError("penalty_scale", self.penalty_scale, "in [0, 1]")

    @property
    def dt(self) -> float:
        """Policy step [s]."""
        return self.sim_dt * self.decimation

    @property
    def max_episode_steps(self) -> int:
        """Policy steps until the time-out."""
        return round(self.episode_length_s / self.dt)


def dataclass_from_dict(cls: type[_T], data: dict[str, Any]) -> _T:
    """Rebuild a (nested) frozen config dataclass from its ``dataclasses.asdict`` JSON form.

    Lists become tuples, nested dataclass fields recurse, unknown keys are ignored and missing
    keys keep their defaults (a run directory written before a field existed still loads), or
    where a class lists one in ``LEGACY_DEFAULTS`` the value that behaves as the library did
    before the field existed (a resumed run keeps its physics).
    """
    hints = get_type_hints(cls)
    legacy: dict[str, Any] = getattr(cls, "LEGACY_DEFAULTS", {})
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name not in data:
            if f.name in legacy:
                values[f.name] = legacy[f.name]
            continue
        value, hint = data[f.name], _dataclass_hint(hints[f.name])
        if dataclasses.is_dataclass(hint) and isinstance(value, dict):
            value = dataclass_from_dict(hint, value)  # type: ignore[arg-type]
        elif isinstance(value, list):
            value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
        values[f.name] = value
    return cls(**values)


def _dataclass_hint(hint: Any) -> Any:
    """The dataclass of an optional dataclass field (``RewardConfig | None``), else ``hint``."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        classes = [a for a in typing.get_args(hint) if dataclasses.is_dataclass(a)]
        if len(classes) == 1:
            return classes[0]
    return hint


def env_config_from_dict(data: dict[str, Any]) -> EnvConfig:
    """The ``EnvConfig`` a run directory's ``config.json`` recorded under ``"env"``."""
    return dataclass_from_dict(EnvConfig, data)


def override_env_config(config: EnvConfig, assignments: list[str] | tuple[str, ...]) -> EnvConfig:
    """``config`` with dotted ``FIELD=VALUE`` overrides, e.g. ``commands.vx=0.3,0.6``.

    Values are numbers, comma-separated numbers (tuples), ``true``/``false``, ``none``, or text
    for a text field.

    Raises:
        InvalidValueError: An unknown field (naming the valid ones at that level) or a value
            that does not parse.
    """
    return override_config(config, assignments, "--env")


def override_config(config: _T, assignments: list[str] | tuple[str, ...], flag: str) -> _T:
    """Any frozen config dataclass with dotted ``FIELD=VALUE`` overrides (``flag`` in errors).

    The one override syntax of every config (``EnvConfig``, ``TrainConfig``, ...): a dotted
    path into nested dataclasses, a value read by the field's current type (text for a text
    field; numbers, comma-separated numbers, ``true``/``false`` or ``none`` otherwise).

    Raises:
        InvalidValueError: An unknown field (naming the valid ones at that level) or a value
            that does not parse.
    """
    import difflib

    data = dataclasses.asdict(config)  # type: ignore[call-overload]
    top = type(config).__name__
    # "--cfg env" names its fields as env.PATH under the flag --cfg.
    flag, _, root = flag.partition(" ")
    prefix = f"{root}." if root else ""
    for item in assignments:
        path, sep, text = item.partition("=")
        if not sep:
            raise InvalidValueError(flag, item, "FIELD=VALUE, e.g. commands.vx=0.3,0.6")
        node: dict[str, Any] = data
        keys = path.split(".")
        for depth, key in enumerate(keys):
            if not isinstance(node, dict) or key not in node:
                if node is None and depth:  # an optional sub-config left unset
                    unset = prefix + ".".join(keys[:depth])
                    fix = f"set {unset} first (EnvConfig.rewards: RewardConfig.for_robot(spec))"
                    raise InvalidValueError(flag, prefix + path, f"a set {unset}", fix)
                if not isinstance(node, dict):
                    raise InvalidValueError(flag, prefix + path, "a path with no sub-fields there")
                close = difflib.get_close_matches(key, sorted(node), n=3)
                hint = f"did you mean {', '.join(close)}?" if close else ""
                where = prefix + ".".join(keys[:depth]) if depth else root or top
                valid = ", ".join(sorted(node))
                raise InvalidValueError(flag, prefix + path, f"a field of {where}: {valid}", hint)
            if depth < len(keys) - 1:
                node = node[key]
        # A text field (e.g. randomization.airborne_gate) takes the text as it is.
        current = node[keys[-1]]
        if isinstance(current, str):
            node[keys[-1]] = text.strip()
        else:
            value = _typed(current, _parse_value(prefix + item, text, flag))
            _check_type(current, value, flag, prefix + item)
            node[keys[-1]] = value
    try:
        return dataclass_from_dict(type(config), data)
    except (TypeError, ValueError) as exc:
        raise InvalidValueError(
            flag, [prefix + a for a in assignments], "values of the fields' types", str(exc)
        ) from None


def _parse_value(item: str, text: str, flag: str = "--env") -> Any:
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered == "none":
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InvalidValueError(
            flag, item, "numbers, comma-separated numbers, true/false or none"
        ) from None
    if "," in text:
        return values
    return int(values[0]) if values[0].is_integer() and "." not in text else values[0]


def _typed(current: Any, value: Any) -> Any:
    """``value`` as the integers an integer field (or tuple of integers) holds, where it is one."""

    def whole(v: Any) -> bool:
        return isinstance(v, float) and v.is_integer()

    if isinstance(current, bool) or isinstance(value, bool):
        return value
    if isinstance(current, int) and whole(value):
        return int(value)
    if isinstance(current, float) and isinstance(value, int):
        return float(value)
    ints = (
        isinstance(current, (list, tuple))
        and current
        and all(isinstance(v, int) and not isinstance(v, bool) for v in current)
    )
    if ints and isinstance(value, list) and all(whole(v) for v in value):
        return [int(v) for v in value]
    return value


def _check_type(current: Any, value: Any, flag: str, item: str) -> None:
    """Refuse a value of another kind than the field's current one (None: any)."""
    if current is None or value is None:
        return
    if isinstance(current, bool):
        ok, kind = isinstance(value, bool), "true or false"
    elif isinstance(current, int):
        ok, kind = isinstance(value, int) and not isinstance(value, bool), "FIELD=INTEGER"
    elif isinstance(current, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        kind = "FIELD=NUMBER"
    elif isinstance(current, (list, tuple)):
        ok, kind = isinstance(value, list), "comma-separated numbers"
    else:
        return
    if not ok:
        raise InvalidValueError(flag, item, kind)
