"""The env against a recorded golden trace: fixed seed, fixed actions, a few hundred steps.

A refactor of the env, its rewards or its kernels must leave every observation, reward term,
done flag and trigger event of these rollouts as they were recorded. Two configurations:

- ``default``: ``EnvConfig(num_envs=3)`` of Tron1 with the optimized instruction (the env
  ``gym.make("ctbc/Tron1Climb-v0")`` and ``ctbc train`` without a recipe build);
- ``stairs``: the ``tron1`` recipe's ``stairs-curriculum`` stage's env settings (cosine
  instruction, released over 0.2 s, no follow, practice lifts, 2-20 cm risers), 3 envs.

The instructions are stored in the fixture, so a change of the lift optimizer does not show up
here as an env change. Regenerate (only when a behaviour change is intended, and say so in the
commit) with ``python tests/learning/test_golden_trace.py``.

Tolerances. The fixture stores floats as float32 to stay small (a few hundred kB), so values
are compared after rounding the current ones to float32. Observations come from the physics
and the state read, whose arithmetic a refactor of the rewards does not touch: they must agree
to float32 rounding (relative 1e-6, i.e. a few float32 ulps, which covers a float64 value that
moved by 1e-15 and crossed a float32 rounding boundary). Reward terms and the total are
computed by a compiled kernel that may sum in another order: float64 sums of ~30 terms of size
<= 10 differ by <= ~1e-14, far below the float32 rounding, so the same relative 1e-6 with an
absolute 1e-9 (rewards are weight x term x dt; a float32 near 1e-3 resolves 1e-10) applies.
The rollouts are chaotic (random actions, falls, resets), so any real change of a term, an
observation, the order of random draws or the physics grows far beyond these bounds within a
few steps. Boolean records (dones, time-outs, trigger lifts and starts) and levels must be
equal.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Any, cast

import numpy as np
import pytest

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "golden_trace.npz"
NUM_ENVS = 3
STEPS = 250
ACTION_SEED = 1234
#: Columns of the critic observation that repeat the actor's terms (without noise); the fixture
#: keeps only the privileged rest.
ACTOR_SIZE = 31
#: The ``tron1`` recipe's stairs-curriculum env settings (``ctbc recipe show tron1``), written
#: out so the trace does not move when the recipe does.
STAIRS_OVERRIDES = (
    "rewards.yaw_tracking_sharpness=4.0",
    "trigger.follow_delay=none",
    "instruction_release=0.2",
    "terrain.weights=0.7,0.0,0.1,0.2",
    "terrain.width=20.0",
    "terrain.num_levels=20",
    "terrain.easiest=0.02,0.3",
    "terrain.max_init_level=0",
    "terrain.top_to_random=true",
    "commands.vx=0.3,0.7",
    "practice_lift_rate=0.3",
    "randomization.friction_range=0.2,1.0",
)
CASES = {"default": "optimized", "stairs": "cosine"}
RTOL, ATOL_OBS, ATOL_REWARD = 1e-6, 1e-6, 1e-9


def _config(case: str) -> Any:
    from learning.env_config import EnvConfig, override_env_config
    from learning.rewards import RewardConfig
    from models.presets import get_robot

    if case == "default":
        return EnvConfig(num_envs=NUM_ENVS)
    # As a recipe builds it: the robot's rewards, then the stage's overrides.
    config = EnvConfig(num_envs=NUM_ENVS, rewards=RewardConfig.for_robot(get_robot("tron1")))
    return override_env_config(config, STAIRS_OVERRIDES)


class _Recorder:
    """Actions for the generation: the shipped ``tron1`` policy on envs 0 and 1, noise on 2.

    The policy makes the robots balance, drive to the risers, trigger lifts and climb; the
    seeded noise makes the last env fall and reset every ~30 steps. Rounded to float16 (what is
    stored) before they are played, so the test replays exactly what the recording played.
    """

    def __init__(self, seed: int) -> None:
        from learning.evaluation import load_policy

        self.policy = load_policy("tron1")
        self.rng = np.random.default_rng(seed)
        self.history: Any = None

    def __call__(self, env: Any, obs: dict[str, np.ndarray]) -> np.ndarray:
        import torch

        if self.history is None:
            self.history = self.policy.new_history(env.num_envs)
            groups = self.history.start(obs, env.state.base_lin_vel)
        else:
            groups = self.history.step(obs, env.state.base_lin_vel)
        with torch.no_grad():
            a = np.array(self.policy.act(groups), dtype=np.float64)
        noise = self.rng.normal(0.0, 0.4, 8)
        noise[[3, 7]] += 0.6
        a[-1] = noise
        return a.astype(np.float16)


def rollout(
    case: str,
    instructions: dict[str, Any],
    actions: np.ndarray | None = None,
    recorder: _Recorder | None = None,
) -> dict[str, Any]:
    """Run one case's env over ``actions`` (or the recorder's); every record of the trace."""
    from learning.env import ClimbEnv
    from models.presets import get_robot

    env = ClimbEnv(get_robot("tron1"), _config(case), instructions)
    obs = env.reset()
    records: dict[str, list[np.ndarray]] = {
        "actions": [],
        "policy": [obs["policy"]],
        "critic": [obs["critic"][:, ACTOR_SIZE:]],
        "reward": [],
        "terms": [],
        "done": [],
        "time_out": [],
        "lifting": [],
        "started": [],
        "level": [],
        "stairs_episodes": [],
    }
    names: list[str] = []
    for step in range(STEPS):
        a = actions[step] if actions is not None else recorder(env, obs)  # type: ignore[misc]
        records["actions"].append(a)
        obs, reward, done, info = env.step(a.astype(np.float64))
        names = list(info["reward_terms"])
        records["policy"].append(obs["policy"])
        records["critic"].append(obs["critic"][:, ACTOR_SIZE:])
        records["reward"].append(reward)
        records["terms"].append(np.stack([info["reward_terms"][k] for k in names], axis=-1))
        records["done"].append(done)
        records["time_out"].append(info["time_outs"])
        records["lifting"].append(env.trigger.lifting.copy())
        records["started"].append(env.trigger.started.copy())
        records["level"].append(env.level.copy())
        records["stairs_episodes"].append(np.array(info["stairs_episodes"]))
    out: dict[str, Any] = {k: np.array(v) for k, v in records.items()}
    out["term_names"] = names
    out["nonfinite_resets"] = env.nonfinite_resets
    out["config"] = dataclasses.asdict(env.config)  # as the env resolved it
    return out


def generate(path: Path = FIXTURE) -> None:
    """Write the fixture: both cases' instructions, actions and records."""
    from learning.env import build_instructions
    from models.presets import get_robot

    arrays: dict[str, np.ndarray] = {}
    meta: dict[str, Any] = {"num_envs": NUM_ENVS, "steps": STEPS, "cases": {}}
    for index, (case, source) in enumerate(CASES.items()):
        instructions = build_instructions(get_robot("tron1"), _config(case), source)
        trace = rollout(case, instructions, recorder=_Recorder(ACTION_SEED + index))
        arrays[f"{case}/actions"] = trace["actions"].astype(np.float16)
        for key in ("policy", "critic", "reward", "terms"):
            arrays[f"{case}/{key}"] = trace[key].astype(np.float32)
        for key in ("done", "time_out", "lifting", "started"):
            arrays[f"{case}/{key}"] = np.packbits(trace[key].astype(bool).ravel())
        arrays[f"{case}/level"] = trace["level"].astype(np.int8)
        arrays[f"{case}/stairs_episodes"] = trace["stairs_episodes"].astype(np.int8)
        meta["cases"][case] = {
            "instruction": source,
            "instructions": {side: i.to_dict() for side, i in instructions.items()},
            "term_names": trace["term_names"],
            "nonfinite_resets": trace["nonfinite_resets"],
            "shapes": {k: list(trace[k].shape) for k in ("done", "time_out", "lifting", "started")},
            "config": trace["config"],
        }
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.npz")
    np.savez_compressed(tmp, **cast(dict[str, Any], arrays))
    tmp.replace(path)


def _load() -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    with np.load(FIXTURE) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(arrays.pop("meta").tobytes().decode())
    return meta, arrays


def _unpack(packed: np.ndarray, shape: list[int]) -> np.ndarray:
    return np.unpackbits(packed, count=int(np.prod(shape))).reshape(shape).astype(bool)


def _flat(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def deviations(case: str) -> dict[str, float]:
    """Largest relative deviation of each float record from the fixture (for reports)."""
    from controllers.instruction import Instruction

    meta, arrays = _load()
    info = meta["cases"][case]
    instructions = {s: Instruction.from_dict(d) for s, d in info["instructions"].items()}
    trace = rollout(case, instructions, arrays[f"{case}/actions"])
    out = {}
    for key in ("policy", "critic", "reward", "terms"):
        got = trace[key].astype(np.float32).astype(np.float64)
        want = arrays[f"{case}/{key}"].astype(np.float64)
        out[key] = float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1e-3)))
    return out


@pytest.fixture(scope="module")
def golden() -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    return _load()


@pytest.mark.parametrize("case", list(CASES))
def test_env_reproduces_the_golden_trace(case: str, golden) -> None:
    from controllers.instruction import Instruction

    meta, arrays = golden
    info = meta["cases"][case]
    instructions = {s: Instruction.from_dict(d) for s, d in info["instructions"].items()}
    trace = rollout(case, instructions, arrays[f"{case}/actions"])
    # The env's config (defaults resolved) is the recorded one; fields added since are ignored.
    recorded, current = _flat(info["config"]), _flat(trace["config"])
    changed = {
        k: (v, current.get(k))
        for k, v in recorded.items()
        if k in current and json.loads(json.dumps(current[k])) != v
    }
    missing = sorted(k for k in recorded if k not in current)
    assert not changed and not missing, f"the {case} config changed: {changed} {missing}"
    assert trace["term_names"] == info["term_names"]
    for key in ("done", "time_out", "lifting", "started"):
        want = _unpack(arrays[f"{case}/{key}"], info["shapes"][key])
        np.testing.assert_array_equal(trace[key], want, err_msg=f"{case}/{key}")
    np.testing.assert_array_equal(trace["level"], arrays[f"{case}/level"])
    np.testing.assert_array_equal(trace["stairs_episodes"], arrays[f"{case}/stairs_episodes"])
    assert trace["nonfinite_resets"] == info["nonfinite_resets"]
    for key, atol in (("policy", ATOL_OBS), ("critic", ATOL_OBS)):
        got = trace[key].astype(np.float32)
        np.testing.assert_allclose(got, arrays[f"{case}/{key}"], rtol=RTOL, atol=atol, err_msg=key)
    for key in ("reward", "terms"):
        got = trace[key].astype(np.float32)
        np.testing.assert_allclose(
            got, arrays[f"{case}/{key}"], rtol=RTOL, atol=ATOL_REWARD, err_msg=f"{case}/{key}"
        )
    # Not vacuous: the rollouts fall and reset, lift legs and pay every weighted term.
    done = trace["done"]
    assert done.sum() >= 1 and trace["started"].any() and trace["lifting"].any()
    weights = info["config"]["rewards"]
    paid = np.any(trace["terms"] != 0.0, axis=(0, 1))
    for name, any_paid in zip(trace["term_names"], paid, strict=True):
        if weights.get(name, 0.0) != 0.0 and name not in ("same_foot_x_position",):
            assert any_paid, f"{case}: {name} never paid"


if __name__ == "__main__":
    if "--deviation" in sys.argv:
        print(json.dumps({case: deviations(case) for case in CASES}, indent=1))
    else:
        generate()
        print(f"wrote {FIXTURE} ({FIXTURE.stat().st_size / 1024:.0f} kB)")
