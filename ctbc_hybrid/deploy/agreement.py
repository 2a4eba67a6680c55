"""The deploy runner against the env, step by step (``ctbc deploy compare``).

For each height, the same staircase (the env's :meth:`learning.env.ClimbEnv.set_stairs` and the
scene :func:`learning.deploy_scene.stairs_scene` writes), the same initial state (the env's reset
is the scene's ``home`` keyframe), randomisation and observation noise off, and per episode one
commanded forward speed (:func:`ctbc_hybrid.deploy.runner.episode_speeds`): the env steps with
the run's torch actor and its own trigger and instruction, as ``ctbc eval`` does; the runner with
the exported files only. At every control step where both still run the observation, the actor's
action, the joint torques and the lifts started are compared; a trial ends as ``ctbc eval``
scores it (success first, then a termination). Unlike the runner, this module uses the library.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ctbc_hybrid.deploy.runner import Controller, Deploy, Trial, episode_speeds


def compare(
    policy_dir: str | Path,
    heights: tuple[float, ...],
    episodes: int = 1,
    vx_range: tuple[float, float] = (0.5, 0.5),
    deploy_dir: str | Path | None = None,
    max_steps: int | None = None,
    sync: bool = False,
) -> dict[str, Any]:
    """Run env and runner side by side; returns per-height agreement and success figures.

    ``deploy_dir``: an export of ``policy_dir`` (made here in a temporary folder when None).
    ``max_steps``: stop every trial after this many control steps (None: the time limit).
    ``sync``: before every control step, give each runner the env's physics state (positions,
    velocities, the solver's warm start), observation, history and last action, and step it with
    the env's actor output (its own ONNX action, read from the same input, is what ``actions``
    compares), so what is compared is one control step of the controller, not the growth of a
    difference: the fused action, targets, physics, trigger and observation then agree to the
    bit. At a riser both are needed, the env's action and the env's box positions. A wheel (a
    cylinder) on a stair box is a contact MuJoCo's convex collision finds to its 1e-6
    tolerance, so its normal is not continuous in the state: a change of 1e-7 in one joint
    target turned it by 1e-3 and moved the joint and base velocities 5e-4 after one control
    step (the 6-joint run of issue 26 at its first riser; the ONNX actor differs from the torch
    one by ~3e-6), and so does a 1e-17 shift of the box (the scene's boxes sit where the env
    puts them, to the bit, for that reason). Free-running, the two differ by the actor's
    round-off alone until a wheel first touches a riser; from there the closed loop (the last
    action is an input) amplifies it. The runner's trigger state (window, lifts, refractory) is
    never copied: its lifts must start at the env's steps
    on forces alone.
    """
    import torch

    from learning.deploy_scene import stairs_scene
    from learning.env import ClimbEnv
    from learning.evaluation import Protocol, load_policy, protocol_env_config
    from learning.export import export_policy

    torch.set_num_threads(1)
    policy = load_policy(policy_dir)
    speeds = episode_speeds(episodes, vx_range)
    with tempfile.TemporaryDirectory() as tmp:
        if deploy_dir is None:
            deploy_dir = Path(tmp) / "deploy"
            export_policy(policy, deploy_dir)
        deploy = Deploy.load(deploy_dir)
        protocol = Protocol(envs=len(speeds), randomization=False)
        config = dataclasses.replace(protocol_env_config(policy, protocol), observation_noise=0.0)
        env = ClimbEnv(policy.spec, config, policy.instructions)
        env.set_k_ff(policy.k_ff)
        rows = []
        for height in heights:
            model = mujoco.MjModel.from_xml_string(
                stairs_scene(policy.spec, height, protocol.tread, protocol, config)
            )
            trial = Trial.from_model(model)
            controllers = [Controller(deploy, model) for _ in speeds]
            rows.append(
                _compare_height(
                    env, policy, protocol, controllers, trial, height, speeds, max_steps, sync
                )
            )
    return {
        "policy": str(policy_dir),
        "contract_sha256": deploy.record["contract_sha256"],
        "episodes_per_height": len(speeds),
        "synced": sync,
        "vx_mps": speeds,
        "rows": rows,
    }


def _start_runners(controllers: list[Controller], speeds: list[float]) -> list[Any]:
    """One MuJoCo state per runner, reset to the home keyframe, commanded its episode's speed."""
    datas = []
    for c, vx in zip(controllers, speeds, strict=True):
        data = mujoco.MjData(c.model)
        mujoco.mj_resetDataKeyframe(c.model, data, c.model.key("home").id)
        mujoco.mj_forward(c.model, data)
        c.commands_rule = dict(c.commands_rule, vx_mps=vx)
        c.reset(data)
        datas.append(data)
    return datas


def _sync_runners(
    env: Any,
    controllers: list[Controller],
    datas: list[Any],
    running: list[bool],
    warm: Any,
    groups: dict[str, Any],
    history: Any,
) -> None:
    """Give each running runner the env's state at the step's start.

    That is its physics state, observation, history and last action; the runner's trigger keeps
    its own state.
    """
    for i, (c, data) in enumerate(zip(controllers, datas, strict=True)):
        if running[i]:
            data.qpos[:], data.qvel[:] = env.qpos[i], env.qvel[i]
            data.qacc_warmstart[:] = warm[i]
            c.fused[:] = env.state.actions[i]
            c.obs[:] = groups["policy"][i]
            c.frames[:] = history.frames[i]


def _widen(diff: dict[str, float], key: str, env_value: Any, runner_value: Any) -> None:
    diff[key] = max(diff[key], float(np.abs(env_value - runner_value).max()))


def _compare_height(
    env: Any,
    policy: Any,
    protocol: Any,
    controllers: list[Controller],
    trial: Trial,
    height: float,
    speeds: list[float],
    max_steps: int | None,
    sync: bool,
) -> dict[str, Any]:
    """One height: every episode in the env's batch and one runner per episode."""
    from learning.evaluation import place_terrain

    n = len(speeds)
    ids = np.arange(n)
    env.reset()
    place_terrain(env, protocol, height)
    env.commands[:, 0] = speeds
    env.state.commands[:, 0] = speeds
    history = policy.new_history(n)
    groups = history.start(env.observations(), env.state.base_lin_vel)
    datas = _start_runners(controllers, speeds)
    diff = {"obs": 0.0, "actions": 0.0, "fused": 0.0, "torques": 0.0, "start_obs": 0.0}
    diff["start_obs"] = max(
        float(np.abs(groups["policy"][i] - c.obs).max()) for i, c in enumerate(controllers)
    )
    env_lifts: list[list[tuple[int, int]]] = [[] for _ in ids]
    run_lifts: list[list[tuple[int, int]]] = [[] for _ in ids]
    env_end = [""] * n
    run_end = [""] * n
    tilt = [0] * n
    steps = round(protocol.time_limit / env.config.dt) if max_steps is None else max_steps
    compared = 0
    warm = env.batch.bind("qacc_warmstart") if sync else None
    for k in range(1, steps + 1):
        if warm is not None:
            running = [not (a or b) for a, b in zip(env_end, run_end, strict=True)]
            _sync_runners(env, controllers, datas, running, warm, groups, history)
        actions = policy.act(groups)
        obs, _, done, info = env.step(actions)
        groups = history.step(obs, env.state.base_lin_vel)
        pos = env.state.base_pos
        passed = env.terrain.passed(ids, pos[:, 0], pos[:, 1], protocol.pass_margin)
        for i, (c, data) in enumerate(zip(controllers, datas, strict=True)):
            env_running, record, own = not env_end[i], None, None
            if not run_end[i]:
                if sync and env_running:
                    # The runner's ONNX action is compared; its step plays the env's (the same
                    # controller step on the same input: see the docstring of compare).
                    own = c.act()
                    record = c.step(data, actions[i])
                else:
                    record = c.step(data)
                run_lifts[i] += [(k, int(leg)) for leg in np.flatnonzero(record.started)]
                run_end[i], tilt[i] = trial.outcome(c, data, tilt[i])
            if env_running:
                env_lifts[i] += [(k, int(leg)) for leg in np.flatnonzero(env.trigger.started[i])]
                if passed[i]:
                    env_end[i] = "success"
                elif done[i] and not info["time_outs"][i]:
                    env_end[i] = "terminated"
            if env_running and record is not None:
                _widen(diff, "obs", obs["policy"][i], record.obs)
                _widen(diff, "actions", actions[i], record.actions if own is None else own)
                _widen(diff, "fused", env.state.actions[i], record.fused)
                _widen(diff, "torques", env.state.tau[i], record.torques)
                compared += 1
        if all(env_end) and all(run_end):
            break
    return _height_result(height, env_end, run_end, env_lifts, run_lifts, compared, diff)


def _height_result(
    height: float,
    env_end: list[str],
    run_end: list[str],
    env_lifts: list[list[tuple[int, int]]],
    run_lifts: list[list[tuple[int, int]]],
    compared: int,
    diff: dict[str, float],
) -> dict[str, Any]:
    """One height's outcomes, lifts and largest differences, env beside runner."""
    n = len(env_end)
    env_end = [e or "time-out" for e in env_end]
    run_end = [e or "time-out" for e in run_end]
    matched = sum(a == b for a, b in zip(env_lifts, run_lifts, strict=True))
    return {
        "height_m": height,
        "env_successes": sum(e == "success" for e in env_end),
        "runner_successes": sum(e == "success" for e in run_end),
        "episodes": n,
        "same_outcome": sum(
            (a == "success") == (b == "success") for a, b in zip(env_end, run_end, strict=True)
        ),
        "compared_steps": compared,
        "max_abs_diff": diff,
        "lifts_env": sum(len(v) for v in env_lifts),
        "lifts_runner": sum(len(v) for v in run_lifts),
        "lift_steps_matched_episodes": matched,
        "outcomes": [{"env": a, "runner": b} for a, b in zip(env_end, run_end, strict=True)],
        "lift_steps": [
            {"env": [list(x) for x in a], "runner": [list(x) for x in b]}
            for a, b in zip(env_lifts, run_lifts, strict=True)
        ],
    }


def markdown(result: dict[str, Any]) -> str:
    """The per-height table of :func:`compare`: successes, largest differences, lift timing."""
    mode = "synced each control step" if result["synced"] else "free-running"
    lines = [
        f"Runner vs env, {result['episodes_per_height']} episodes per height ({mode}; vx "
        f"{min(result['vx_mps']):g}-{max(result['vx_mps']):g} m/s, randomisation and noise off)",
        "",
        "| height | env | runner | same outcome | steps compared | max abs obs | max abs action "
        "| max abs torque [N m] | lifts env / runner | episodes with the same lift steps |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        d, n = r["max_abs_diff"], r["episodes"]
        lines.append(
            f"| {100 * r['height_m']:g} cm | {r['env_successes']}/{n} | {r['runner_successes']}/{n}"
            f" | {r['same_outcome']}/{n} | {r['compared_steps']} | {d['obs']:.2g} | "
            f"{d['actions']:.2g} | {d['torques']:.2g} | {r['lifts_env']} / {r['lifts_runner']} | "
            f"{r['lift_steps_matched_episodes']}/{n} |"
        )
    return "\n".join(lines) + "\n"
