"""Free-base jig: an instruction played at the trigger on a free robot balanced by a policy.

The kinematic jig (:mod:`learning.jig`) drives the base and asks only whether an instruction
alone lifts the wheel. Here the robot is free in the env (:class:`learning.env.ClimbEnv`,
the run's own physics, trigger and PD law), balanced and driven by a trained policy (the
shipped flat-driving one, ``tron1-flat``, by default), towards one staircase per env; when
the contact trigger fires, the instruction is played on the lifted leg as in training
(``a = k_fb a_pi + k_ff a_ff``, the policy's k_ff). Per step height it reports what the
instruction does to the balance and whether it gets the wheel onto the tread:

- ``pitch_excursion``: the largest |base pitch - base pitch at the first trigger| from the
  first trigger on [rad] (the kick a profile gives a balancing robot);
- ``roll_excursion``: the same for base roll [rad] (a lifted wheel leaves the robot on one
  wheel: it falls sideways as readily as forwards);
- ``fell``: the env terminated (tilt, base or abad contact, too low, non-finite) after the
  first trigger, and ``fall_time``: how long after it [s];
- ``airborne``: how long the first-lifted wheel was off every surface after the trigger [s]
  (until it first touched down again, within the run);
- ``onto_tread``: the first-lifted wheel rested on the first tread (bottom within
  ``FreeJigConfig.on_tread_tolerance`` of the tread, centre past the edge, in contact) within
  ``ONTO_TREAD_WINDOW`` of the trigger.

The staircase, speed and tolerance are Tron1's by default; ``FreeJigConfig.for_robot`` scales
them to another robot (``ctbc jig free`` does, for the policy's robot).

Every env of a height sees the same staircase; they differ by the evaluation protocol's
domain randomisation (on by default, seeded), so a table row is a small sample, not one
deterministic run.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from controllers.defaults import PROTOCOL_SPEED, PROTOCOL_TREAD
from controllers.instruction import Instruction
from learning.env import ClimbEnv, build_instructions
from learning.evaluation import LoadedPolicy, Protocol, protocol_env_config
from models.errors import InvalidValueError
from models.robot_spec import RobotSpec

#: How close to the tread the lifted wheel's bottom must come to count as on it [m].
ON_TREAD_TOLERANCE = 0.01
#: Time after the first trigger within which the wheel must get onto the tread [s].
ONTO_TREAD_WINDOW = 1.2


@dataclass(frozen=True)
class FreeJigConfig:
    """Settings of :func:`run_free_jig`.

    The defaults are Tron1's; :meth:`for_robot` gives another robot's.

    Attributes:
        envs_per_height: Simulations per step height.
        speed: Commanded forward speed [m/s].
        start_x: First riser ahead of the spawn [m] (the trigger arms 1 s after a reset;
            Tron1's wheel, 0.127 m ahead of the base, meets it 1.55 s after one at 0.5 m/s).
        seconds: Simulated time per run [s].
        step_count: Steps of each staircase.
        tread: Tread depth [m].
        randomization: The evaluation protocol's domain randomisation on (off: every env of a
            height is the same run).
        seed: Seed of the env's random draws.
        on_tread_tolerance: How close to the tread the lifted wheel's bottom must come to
            count as on it [m] (``ON_TREAD_TOLERANCE``).
    """

    envs_per_height: int = 16
    speed: float = PROTOCOL_SPEED
    start_x: float = 0.9
    seconds: float = 3.5
    step_count: int = 3
    tread: float = PROTOCOL_TREAD
    randomization: bool = True
    seed: int = 0
    on_tread_tolerance: float = ON_TREAD_TOLERANCE

    def __post_init__(self) -> None:
        checks = [
            ("envs_per_height", self.envs_per_height, 1 <= self.envs_per_height <= 1024, "1..1024"),
            ("speed", self.speed, 0 < self.speed <= 3, "0 < v <= 3 m/s"),
            ("start_x", self.start_x, 0.3 <= self.start_x <= 10, "0.3..10 m"),
            ("seconds", self.seconds, 0.5 <= self.seconds <= 30, "0.5..30 s"),
            ("step_count", self.step_count, 1 <= self.step_count <= 20, "1..20"),
            ("tread", self.tread, 0.1 <= self.tread <= 2, "0.1..2 m"),
            ("on_tread_tolerance", self.on_tread_tolerance, 0 < self.on_tread_tolerance <= 0.1,
             "0 < tolerance <= 0.1 m"),
        ]  # fmt: skip
        for name, value, ok, valid in checks:
            if not ok or (isinstance(value, float) and math.isnan(value)):
                raise InvalidValueError(name, value, valid)

    def for_robot(self, spec: RobotSpec) -> FreeJigConfig:
        """These settings on ``spec``'s scale (``self`` for a preset itself).

        As the evaluation protocol scales its own (``Protocol.for_robot``,
        :func:`learning.robot_settings.size_ratios`): the speed x the speed ratio, the tread
        x the standing-height ratio (at least the terrain's ``MIN_TREAD``), the on-tread
        tolerance x the wheel-radius ratio (a height at the wheel). The riser's distance
        ``start_x`` x the speed ratio: the trigger arms 1 s after a reset and the run lasts
        ``seconds``, times the env keeps for every robot, so the riser comes as long after a
        reset as Tron1's (1.8 s at the commanded speed): the hobby biped's wheel (3 cm, at
        0.225 m/s) meets it 1.67 s after one, Tron1's 1.55 s; by the height ratio (0.28 m)
        at 1.10 s, as its trigger has just armed. The hobby: 0.405 m, 0.225 m/s, 0.10 m
        treads, 2.4 mm.
        """
        from learning.robot_settings import size_ratios

        k = size_ratios(spec)
        if k.identity:
            return self
        return dataclasses.replace(
            self,
            speed=self.speed * k.speed,
            start_x=self.start_x * k.speed,
            tread=k.tread(self.tread),
            on_tread_tolerance=self.on_tread_tolerance * k.radius,
        )


def _pitch(quat: np.ndarray) -> np.ndarray:
    """Base pitch [rad] (rotation about y, nose down positive) of (w, x, y, z) quaternions."""
    w, x, y, z = quat.T
    return np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))


def _roll(quat: np.ndarray) -> np.ndarray:
    """Base roll [rad] (rotation about x) of (w, x, y, z) quaternions."""
    w, x, y, z = quat.T
    return np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))


def run_free_jig(
    policy: LoadedPolicy,
    instruction: Instruction,
    heights: Sequence[float],
    config: FreeJigConfig | None = None,
) -> dict[str, Any]:
    """Drive the policy at one staircase per env; play ``instruction`` at the trigger.

    Args:
        policy: The balancing policy (its env settings, trigger and k_ff are used).
        instruction: One leg's profile (mirrored for the other, as in training).
        heights: Step heights [m], ``config.envs_per_height`` envs each.
        config: Run settings.

    Returns:
        JSON-ready ``{"rows": [per height: envs, triggered, fell, onto_tread, pitch excursion
        mean/max], "config": ...}``.

    Raises:
        InvalidValueError: A height outside (0, 1] m, or an instruction another length than
            the trigger's lift (the env's own check).
    """
    config = config or FreeJigConfig()
    heights = [float(h) for h in heights]
    if not heights or any(not 0 < h <= 1.0 for h in heights):
        raise InvalidValueError("heights", heights, "step heights in (0, 1] m")
    per, n = config.envs_per_height, config.envs_per_height * len(heights)
    protocol = Protocol(
        name="free-jig",
        envs=n,
        step_count=config.step_count,
        tread=config.tread,
        speed=config.speed,
        start_x=config.start_x,
        time_limit=config.seconds,
        randomization=config.randomization,
    )
    env_config = protocol_env_config(policy, protocol, config.seed)
    both = build_instructions(policy.spec, env_config, instruction)
    env = ClimbEnv(policy.spec, env_config, both)
    env.set_k_ff(policy.k_ff)
    torch.set_num_threads(1)
    height = np.repeat(heights, per)
    env.reset()
    ids = np.arange(n)
    env.set_stairs(ids, height, np.full(n, config.tread), np.full(n, config.start_x))
    trace = _rollout(policy, env, height, config)
    rows = []
    for i, h in enumerate(heights):
        part = slice(i * per, (i + 1) * per)
        rows.append(_row(h, {key: value[part] for key, value in trace.items()}))
    return {
        "rows": rows,
        "profile": profile_stats(instruction),
        "config": dataclasses.asdict(config),
        "k_ff": policy.k_ff,
    }


def profile_stats(instruction: Instruction) -> dict[str, float]:
    """What an instruction asks of the leg, to read beside its free-jig rows.

    ``peak_rise_m``: the planned wheel centre's highest rise above its start [m] (the
    kinematic path, base pitch 0); ``hip/knee_target_max_rad``: the largest PD-target offset
    per joint; ``hip/knee_target_at_trigger_rad``: the offset at ``t = 0`` (the step the
    policy's targets take at the trigger); ``hip/knee_lead_max_rad``: the largest
    ``|target - planned offset|``.
    """
    assert instruction.hip_target is not None and instruction.knee_target is not None
    out = {"peak_rise_m": round(float(np.max(instruction.wheel_z - instruction.wheel_z[0])), 4)}
    for joint, target, planned in (
        ("hip", instruction.hip_target, instruction.hip),
        ("knee", instruction.knee_target, instruction.knee),
    ):
        out[f"{joint}_target_max_rad"] = round(float(np.max(np.abs(target))), 3)
        out[f"{joint}_target_at_trigger_rad"] = round(float(target[0]), 3)
        out[f"{joint}_lead_max_rad"] = round(float(np.max(np.abs(target - planned))), 3)
    return out


def _rollout(
    policy: LoadedPolicy, env: ClimbEnv, height: np.ndarray, config: FreeJigConfig
) -> dict[str, np.ndarray]:
    """Step the batch; per env: first trigger, pitch excursion after it, fall, onto tread."""
    n = env.num_envs
    r = policy.spec.wheel_radius
    history = policy.new_history(n)
    groups = history.start(env.observations(), env.state.base_lin_vel)
    t_first = np.full(n, np.nan)
    side = np.zeros(n, dtype=np.int64)
    pitch0, roll0 = np.zeros(n), np.zeros(n)
    excursion, roll_excursion = np.zeros(n), np.zeros(n)
    fall_time = np.full(n, np.nan)
    lifted_off = np.zeros(n, dtype=bool)  # the lifted wheel has left the ground
    airborne = np.full(n, np.nan)
    fell = np.zeros(n, dtype=bool)
    onto = np.zeros(n, dtype=bool)
    done_any = np.zeros(n, dtype=bool)
    rows = np.arange(n)
    steps = round(config.seconds / env.config.dt)
    for k in range(steps):
        obs, _, done, info = env.step(policy.act(groups))
        groups = history.step(obs, env.state.base_lin_vel)
        t = (k + 1) * env.config.dt
        s = env.state
        pitch, roll = _pitch(s.base_quat), _roll(s.base_quat)
        first = np.isnan(t_first) & env.trigger.started.any(axis=1) & ~done_any
        side[first] = np.argmax(env.trigger.started[first], axis=1)
        t_first[first], pitch0[first], roll0[first] = t, pitch[first], roll[first]
        live = ~np.isnan(t_first) & ~done_any
        # A finished env is reset within the step: its state is the new episode's, so only
        # envs that go on are measured.
        going = live & ~done
        excursion[going] = np.maximum(excursion[going], np.abs(pitch[going] - pitch0[going]))
        roll_excursion[going] = np.maximum(
            roll_excursion[going], np.abs(_wrap(roll[going] - roll0[going]))
        )
        falling = live & done & ~info["time_outs"]
        fell |= falling
        fall_time[falling] = t - t_first[falling]
        touching = s.wheel_contact[rows, side]
        lifted_off |= going & ~touching
        landed = going & lifted_off & touching & np.isnan(airborne)
        airborne[landed] = t - t_first[landed]
        wheel = s.wheel_pos[rows, side]
        on = (
            (np.abs(wheel[:, 2] - r - height) < config.on_tread_tolerance)
            & (wheel[:, 0] > config.start_x)
            & (wheel[:, 0] < config.start_x + config.tread)
            & s.wheel_contact[rows, side]
        )
        onto |= going & on & (t - t_first <= ONTO_TREAD_WINDOW)
        done_any |= done
    return {
        "triggered": ~np.isnan(t_first),
        "fell": fell,
        "onto_tread": onto,
        "pitch_excursion": excursion,
        "roll_excursion": roll_excursion,
        "fall_time": fall_time,
        "airborne": airborne,
    }


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped into [-pi, pi)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def _stat(values: np.ndarray, how: Any) -> float | None:
    """``how`` of the finite ``values``, rounded; ``None`` when there are none."""
    values = values[np.isfinite(values)]
    return round(float(how(values)), 4) if values.size else None


def _row(height: float, trace: Mapping[str, np.ndarray]) -> dict[str, Any]:
    triggered = trace["triggered"]
    excursion = trace["pitch_excursion"][triggered]
    roll = trace["roll_excursion"][triggered]
    return {
        "height_m": height,
        "envs": int(triggered.size),
        "triggered": int(triggered.sum()),
        "fell": int(trace["fell"].sum()),
        "onto_tread": int(trace["onto_tread"].sum()),
        "pitch_excursion_mean_rad": _stat(excursion, np.mean),
        "pitch_excursion_max_rad": _stat(excursion, np.max),
        "roll_excursion_mean_rad": _stat(roll, np.mean),
        "fall_time_median_s": _stat(trace["fall_time"], np.median),
        "airborne_median_s": _stat(trace["airborne"][triggered], np.median),
    }


def compare_instructions(
    policy: LoadedPolicy,
    instructions: Mapping[str, Instruction],
    heights: Sequence[float],
    config: FreeJigConfig | None = None,
) -> dict[str, Any]:
    """:func:`run_free_jig` per named instruction, same seeds; ``{name: result}``."""
    return {name: run_free_jig(policy, ins, heights, config) for name, ins in instructions.items()}


def markdown(results: Mapping[str, Mapping[str, Any]]) -> str:
    """One table: per height and instruction, falls, onto-tread and pitch excursion."""
    lines = [
        "| height [m] | instruction | triggered | fell | onto tread | pitch excursion "
        "mean / max [rad] | roll excursion mean [rad] | fell after [s] | wheel airborne [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    names = list(results)
    first = results[names[0]]["rows"]
    for i, row in enumerate(first):
        for name in names:
            r = results[name]["rows"][i]
            pitch = (
                "-"
                if r["pitch_excursion_mean_rad"] is None
                else f"{r['pitch_excursion_mean_rad']:.3f} / {r['pitch_excursion_max_rad']:.3f}"
            )
            extra = [r.get(key) for key in ("roll_excursion_mean_rad", "fall_time_median_s",
                                              "airborne_median_s")]  # fmt: skip
            cells = " | ".join("-" if v is None else f"{v:.3f}" if i == 0 else f"{v:.2f}"
                               for i, v in enumerate(extra))  # fmt: skip
            lines.append(
                f"| {row['height_m']:g} | {name} | {r['triggered']}/{r['envs']} | {r['fell']} | "
                f"{r['onto_tread']} | {pitch} | {cells} |"
            )
    profiles = [(name, results[name].get("profile")) for name in names]
    if all(profile is not None for _, profile in profiles):
        lines += [
            "",
            "| instruction | planned peak rise [m] | largest target offset hip / knee [rad] | "
            "at the trigger hip / knee [rad] | largest lead hip / knee [rad] |",
            "|---|---|---|---|---|",
        ]
        for name, p in profiles:
            assert p is not None
            lines.append(
                f"| {name} | {p['peak_rise_m']:.3f} | {p['hip_target_max_rad']:.2f} / "
                f"{p['knee_target_max_rad']:.2f} | {p['hip_target_at_trigger_rad']:.2f} / "
                f"{p['knee_target_at_trigger_rad']:.2f} | {p['hip_lead_max_rad']:.2f} / "
                f"{p['knee_lead_max_rad']:.2f} |"
            )
    return "\n".join(lines) + "\n"


def free_instructions(
    policy: LoadedPolicy, files: Sequence[str | Path], methods: Sequence[str]
) -> dict[str, Instruction]:
    """Named left-leg instructions to compare: files by stem, then named methods.

    ``"cosine"`` is the paper's cosine as the policy's env builds it
    (:func:`learning.env.build_instructions`); ``"policy"`` the policy's own instruction.

    Raises:
        InvalidValueError: A method other than those, or none at all.
    """
    named: dict[str, Instruction] = {}
    for path in files:
        named[Path(path).stem] = Instruction.load(path)
    for method in methods:
        if method == "cosine":
            named["cosine"] = build_instructions(policy.spec, policy.env_config, "cosine")["L"]
        elif method == "policy":
            named["policy"] = policy.instructions["L"]
        else:
            raise InvalidValueError("--method", method, "cosine or policy")
    if not named:
        raise InvalidValueError("instructions", [], "one instruction file or method at least")
    return named
