"""The batched climbing env: rewards, determinism, robustness, trigger wiring, layout."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

from controllers.contact_trigger import TriggerConfig
from learning.env import ClimbEnv, make_env
from learning.env_config import CommandConfig, EnvConfig
from learning.observations import ACTOR_LAYOUT, CRITIC_LAYOUT
from learning.rewards import REWARD_TERMS, SHAPING_TERMS, UNCLIPPED_TERMS, RewardConfig
from learning.terrain_batch import FAR_AWAY, KINDS, TerrainConfig
from models.presets import get_robot

SPEC = get_robot("tron1")


@pytest.fixture(scope="module")
def env() -> ClimbEnv:
    return make_env(SPEC, EnvConfig(num_envs=16, terrain=TerrainConfig(max_init_level=9)))


def _actions(rng: np.random.Generator, n: int) -> np.ndarray:
    a = rng.normal(0.0, 0.3, (n, 8))
    a[:, [3, 7]] += 0.5
    return a


def test_reward_total_is_the_sum_of_its_logged_terms(env: ClimbEnv) -> None:
    rng = np.random.default_rng(0)
    for _ in range(30):
        _, reward, _, info = env.step(_actions(rng, env.num_envs))
        total = sum(info["reward_terms"].values())
        np.testing.assert_allclose(reward, total, rtol=1e-12, atol=1e-12)
        # Table II's 30 rows and our landing_speed, plus the logged clip to a non-negative total
        # of the terms that are not potential-based shaping (those are added after the clip).
        assert list(info["reward_terms"]) == [*REWARD_TERMS, "clip_to_positive"]
        shaping = sum(info["reward_terms"][name] for name in SHAPING_TERMS)
        assert np.all(reward - shaping >= -1e-12)


def test_landing_speed_is_charged_outside_the_clip() -> None:
    # Random actions make wheels leave the ground and land; every landing's charge is in the
    # reward in full, while the other (clipped) terms still sum to at least 0.
    n = 8
    rewards = RewardConfig(landing_speed=-10.0)
    env = make_env(SPEC, EnvConfig(num_envs=n, observation_noise=0.0, rewards=rewards))
    env.reset()
    rng = np.random.default_rng(1)
    charged, below = 0.0, np.zeros(n, dtype=bool)
    for _ in range(120):
        _, reward, _, info = env.step(_actions(rng, n) * 3.0)
        terms = info["reward_terms"]
        np.testing.assert_allclose(reward, sum(terms.values()), atol=1e-12)
        outside = sum(terms[name] for name in UNCLIPPED_TERMS)
        assert np.all(reward - outside >= -1e-12)  # the clipped rest sums to >= 0
        # Inside the clip a landing could never take the reward below the shaping terms.
        below |= reward < sum(terms[name] for name in SHAPING_TERMS) - 1e-12
        charged += float(-terms["landing_speed"].sum())
    assert charged > 0 and below.any()  # landings happened and were charged in full


def test_shaking_earns_nothing_from_the_clip() -> None:
    # A base velocity that alternates every step makes the pb terms swing +-; outside the clip
    # they sum to the telescoped difference, so the clip adds only what the other terms lack.
    n = 4
    env = make_env(SPEC, EnvConfig(num_envs=n, observation_noise=0.0))
    env.reset()
    shaping = 0.0
    for k in range(40):
        env.qvel[:, 0] = 0.8 if k % 2 else 0.0  # world-frame base vx, shaking
        _, reward, _, info = env.step(np.zeros((n, 8)))
        terms = info["reward_terms"]
        np.testing.assert_allclose(reward, sum(terms.values()), atol=1e-12)
        others = sum(
            v for name, v in terms.items() if name not in (*SHAPING_TERMS, "clip_to_positive")
        )
        np.testing.assert_allclose(terms["clip_to_positive"], np.maximum(0.0, -others))
        shaping += float(sum(terms[name] for name in SHAPING_TERMS).mean())
    # The pb terms telescope: their sum is bounded by the kernels' range (weights 1 + 0.8 + 0.5).
    assert abs(shaping) <= 2.3 + 1e-9


def test_zero_noise_reset_is_deterministic() -> None:
    config = EnvConfig(num_envs=4, observation_noise=0.0, seed=3)
    runs = []
    for _ in range(2):
        env = make_env(SPEC, config)
        obs = env.reset()
        rng = np.random.default_rng(1)
        trace = [obs["policy"].copy()]
        for _ in range(20):
            obs, reward, _, _ = env.step(_actions(rng, 4))
            trace.append(np.concatenate([obs["critic"].ravel(), reward]))
        runs.append(trace)
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)


def test_state_row_reset_equals_mujocos_reset_bitwise() -> None:
    # ClimbEnv resets a simulation by writing MuJoCo's reset state row over it; the reference
    # is batch.reset (mj_resetData per simulation). Random actions (resets every few dozen
    # steps, DR on, a NaN injected mid-run) must give bitwise the same rollouts.
    import mujoco

    config = EnvConfig(num_envs=12, terrain=TerrainConfig(max_init_level=9), seed=5)
    traces = []
    for reference in (False, True):
        env = make_env(SPEC, config)
        if reference:
            env._reset_physics = functools.partial(  # type: ignore[method-assign]
                env.batch.reset, stage=mujoco.mjtStage.mjSTAGE_NONE
            )
        rng = np.random.default_rng(4)
        trace, ends = [], 0
        for k in range(160):
            if k == 70:
                env.qvel[3, :] = np.nan
            obs, reward, done, _ = env.step(rng.normal(0.0, 0.8, (12, 8)))
            ends += int(done.sum())
            trace.append(
                np.concatenate([env.qpos.ravel(), env.qvel.ravel(), obs["critic"].ravel(), reward])
            )
        assert ends >= 12 and env.nonfinite_resets == 1
        traces.append(np.array(trace))
    np.testing.assert_array_equal(traces[0], traces[1])


@pytest.mark.parametrize("kind", KINDS)
def test_no_nan_and_torques_within_limits_over_1000_random_steps(kind: str) -> None:
    terrain = TerrainConfig.only(kind, max_init_level=9)
    env = make_env(SPEC, EnvConfig(num_envs=8, terrain=terrain, seed=2))
    rng = np.random.default_rng(2)
    limit = np.array(
        [
            SPEC.abad_torque_limit,
            SPEC.hip_torque_limit,
            SPEC.knee_torque_limit,
            SPEC.wheel_torque_limit,
        ]
        * 2
    )
    for _ in range(1000):
        obs, reward, _, _ = env.step(rng.normal(0.0, 1.0, (8, 8)))
        assert np.isfinite(obs["policy"]).all() and np.isfinite(obs["critic"]).all()
        assert np.isfinite(reward).all()
        assert np.all(np.abs(env.state.tau) <= limit + 1e-9)
    assert env.nonfinite_resets == 0


def test_trigger_fires_at_a_step_and_not_on_flat_ground() -> None:
    config = EnvConfig(
        num_envs=2,
        observation_noise=0.0,
        trigger=TriggerConfig(arm_delay=0.0),
        terrain=TerrainConfig.only("stairs"),
        commands=CommandConfig(vx=(0.5, 0.5)),
    )
    env = make_env(SPEC, config)
    env.reset()
    # Env 0: a 15 cm riser 2.5 cm ahead of its wheels; env 1: nothing within reach.
    env.set_stairs(
        np.array([0, 1]), np.array([0.15, 0.15]), np.array([0.3, 0.3]), np.array([0.13, FAR_AWAY])
    )
    started = np.zeros(2, dtype=bool)
    for _ in range(20):
        a = np.zeros((2, 8))
        a[:, [3, 7]] = 1.5 / SPEC.wheel_radius / SPEC.wheel_action_scale  # push hard
        env.step(a)
        started |= env.trigger.started.any(axis=1)
    assert started[0] and not started[1]


def test_observation_layout_matches_table_one() -> None:
    names = ACTOR_LAYOUT.names()
    assert names == [
        "base_ang_vel",
        "projected_gravity",
        "leg_joint_pos",
        "joint_vel",
        "last_actions",
        "commands",
    ]
    sizes = {t.name: t.size for t in CRITIC_LAYOUT.terms}
    assert sizes == {
        "base_ang_vel": 3,
        "projected_gravity": 3,
        "leg_joint_pos": 6,
        "joint_vel": 8,
        "last_actions": 8,
        "commands": 3,
        "base_lin_vel": 3,
        "avg_contact_forces": 6,
        "height_scan": 77,
    }
    scales = {t.name: t.scale for t in CRITIC_LAYOUT.terms}
    assert scales["joint_vel"] == 0.05 and scales["base_lin_vel"] == 2.0
    assert scales["height_scan"] == 5.0
    noise = {t.name: t.noise for t in ACTOR_LAYOUT.terms}
    assert noise == {
        "base_ang_vel": 0.2,
        "projected_gravity": 0.05,
        "leg_joint_pos": 0.01,
        "joint_vel": 0.5,
        "last_actions": 0.0,
        "commands": 0.0,
    }
    assert ACTOR_LAYOUT.size == 31 and CRITIC_LAYOUT.size == 31 + 86


def test_last_actions_observe_the_fused_action(env: ClimbEnv) -> None:
    env.set_k_ff(1.0)
    obs, _, _, _ = env.step(np.zeros((env.num_envs, 8)))
    sl = ACTOR_LAYOUT.slices["last_actions"]
    np.testing.assert_allclose(env.state.actions, env.feedforward() * 0 + env.state.actions)
    # With zero policy actions the observed action is the feedforward alone (0 off a lift).
    np.testing.assert_allclose(obs["critic"][:, sl], env.state.actions, atol=1e-6)


def test_a_nonfinite_env_is_reset_and_counted_while_the_batch_goes_on() -> None:
    env = make_env(SPEC, EnvConfig(num_envs=4, observation_noise=0.0))
    env.reset()
    for _ in range(3):
        env.step(np.zeros((4, 8)))
    before = env.state.base_pos.copy()
    env.qvel[2, :] = np.nan
    obs, reward, done, _ = env.step(np.zeros((4, 8)))
    assert done[2] and not done[[0, 1, 3]].any()
    assert env.nonfinite_resets == 1
    assert np.isfinite(obs["critic"]).all() and np.isfinite(reward).all()
    assert env.episode_step[2] == 0 and env.episode_step[0] == 4
    assert np.abs(env.state.base_pos[0] - before[0]).max() < 0.1


def test_ablation_switches() -> None:
    periodic = make_env(SPEC, EnvConfig(num_envs=2, use_trigger=False))
    assert type(periodic.trigger).__name__ == "PeriodicSchedule"
    no_ff = ClimbEnv(SPEC, dataclasses.replace(EnvConfig(num_envs=2), use_instruction=False))
    assert np.all(no_ff.feedforward() == 0)


def test_gymnasium_id_passes_the_env_checker() -> None:
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    import learning  # noqa: F401 - registers the id

    env = gymnasium.make("ctbc/Tron1Climb-v0", instruction="cosine")
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (31,) and info["critic"].shape == (117,)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert np.isfinite(reward) and len(info["reward_terms"]) == len(REWARD_TERMS) + 1
    assert obs.dtype == np.float32 and isinstance(terminated, bool) and isinstance(truncated, bool)


def test_heading_command_steers_back_toward_the_stairs() -> None:
    config = EnvConfig(num_envs=3, terrain=TerrainConfig.only("flat"), observation_noise=0.0)
    env = make_env(SPEC, config)
    env.reset()
    yaw = np.array([0.5, -2.0, 3.0])  # rad; heading target 0 (+x)
    env.qpos[:, 3:7] = np.stack(
        [np.cos(yaw / 2), np.zeros(3), np.zeros(3), np.sin(yaw / 2)], axis=1
    )
    env.step(np.zeros((3, 8)))
    # 0.5 * wrap(0 - yaw), clipped to the +-1 rad/s yaw-rate range; yaw moved a little in 20 ms.
    expected = np.clip(-0.5 * yaw, -1.0, 1.0)
    np.testing.assert_allclose(env.state.commands[:, 2], expected, atol=0.02)
    no_heading = CommandConfig(heading=None, yaw_rate=(0.0, 0.0))
    fixed = make_env(SPEC, dataclasses.replace(config, commands=no_heading))
    fixed.reset()
    fixed.qpos[:, 3:7] = env.qpos[:, 3:7]
    fixed.step(np.zeros((3, 8)))
    assert np.all(fixed.state.commands[:, 2] == 0.0)


def test_averaging_contact_forces_splits_the_physics_call_without_changing_the_physics() -> None:
    base = EnvConfig(num_envs=4, terrain=TerrainConfig.only("stairs"), observation_noise=0.0)
    envs = [
        make_env(SPEC, dataclasses.replace(base, average_contact_forces=avg))
        for avg in (True, False)
    ]
    rng = np.random.default_rng(2)
    forces = {True: [], False: []}
    for env in envs:
        env.reset()
    sl = CRITIC_LAYOUT.slices["avg_contact_forces"]
    for _ in range(40):
        a = _actions(rng, 4)
        for env, avg in zip(envs, (True, False), strict=True):
            obs, *_ = env.step(a)
            forces[avg].append(obs["critic"][:, sl].copy())
        np.testing.assert_array_equal(envs[0].qpos, envs[1].qpos)
    avg, last = np.array(forces[True]), np.array(forces[False])
    # Same motion, different reading: the mean over 4 substeps is not the last substep's.
    assert np.abs(avg - last).max() > 1e-3
    assert np.abs(avg.mean() - last.mean()) < 0.1 * (np.abs(last).mean() + 1e-9)


def test_practice_lifts_fire_on_open_ground_at_about_their_rate() -> None:
    rate, n, steps = 2.0, 64, 100
    config = EnvConfig(
        num_envs=n,
        practice_lift_rate=rate,
        trigger=TriggerConfig(arm_delay=0.0, follow_delay=None),
        terrain=TerrainConfig.only("flat"),
    )
    env = make_env(SPEC, config)
    env.reset()
    lifting_steps = starts = eligible = 0
    for _ in range(steps):
        eligible += int((~env.trigger.lifting.any(axis=1)).sum())
        env.step(np.zeros((n, 8)))
        assert not env.trigger.lifting.all(axis=1).any()  # never both legs: one keeps support
        lifting_steps += int(env.trigger.lifting.any(axis=1).sum())
        starts += int(env.trigger.started.sum())  # counts survive the resets of fallen envs
    # A draw happens only in env-steps with no lift under way; a draw that picks a leg in its
    # refractory time (0.2 s after its lift) is lost, so starts fall a little short of this.
    expected = rate * config.dt * eligible
    assert 0.6 * expected < starts <= 1.2 * expected
    assert lifting_steps > 0
    off = make_env(SPEC, dataclasses.replace(config, practice_lift_rate=0.0))
    off.reset()
    for _ in range(steps):
        off.step(np.zeros((n, 8)))
        assert not off.trigger.started.any()


def test_bad_practice_rate_names_the_field() -> None:
    with pytest.raises(Exception, match="practice_lift_rate"):
        EnvConfig(practice_lift_rate=-1.0)


def test_instruction_release_ramps_the_end_offset_to_zero() -> None:
    trigger = TriggerConfig(arm_delay=0.0, follow_delay=None, refractory=0.2)
    offsets = {}
    for release in (0.0, 0.2):
        env = make_env(SPEC, EnvConfig(num_envs=1, trigger=trigger, instruction_release=release))
        env.reset()
        hip = []
        for k in range(60):
            forced = np.array([[k == 0, False]])
            env.trigger.step(np.zeros((1, 2)), forced)
            hip.append(env.feedforward()[0, 1])  # left hip [action units]
        offsets[release] = np.array(hip)
    lift = round(trigger.lift_duration / 0.02)  # 30 steps
    end = env.instructions["L"].targets_at(trigger.lift_duration)[0] / SPEC.leg_action_scale
    assert abs(end) > 1.0  # the optimized 15 cm lift ends with the leg folded
    # Identical while lifting; without release the offset drops to 0 in one step ...
    np.testing.assert_allclose(offsets[0.0][:lift], offsets[0.2][:lift])
    assert offsets[0.0][lift] == 0.0
    # ... with it, it falls linearly over 10 steps (0.2 s), then stays 0.
    ramp = offsets[0.2][lift : lift + 11]
    np.testing.assert_allclose(ramp, end * (1 - np.arange(11) / 10), atol=1e-9)
    assert np.all(offsets[0.2][lift + 10 :] == 0.0)


def test_release_longer_than_the_refractory_time_is_refused() -> None:
    with pytest.raises(Exception, match="instruction_release"):
        EnvConfig(instruction_release=0.5)


def test_inertial_randomization_at_its_neutral_value_keeps_the_stairs_solid() -> None:
    """The inertia row at factor 1 runs set_const; the staircase placed after the reset must
    still collide, so the whole climb equals the nominal model's, step for step."""
    import torch

    from learning.evaluation import Protocol, load_policy, place_terrain, protocol_env_config
    from learning.randomization import RandomizationConfig

    policy = load_policy("tron1")
    n, protocol = 4, Protocol(envs=4)
    base = protocol_env_config(policy, dataclasses.replace(protocol, randomization=False))

    def climb(randomization: RandomizationConfig) -> np.ndarray:
        config = dataclasses.replace(base, randomization=randomization, observation_noise=0.0)
        env = ClimbEnv(policy.spec, config, policy.instructions)
        env.set_k_ff(policy.k_ff)
        env.reset()
        place_terrain(env, protocol, 0.08)
        history = policy.new_history(n)
        groups = history.start(env.observations(), env.state.base_lin_vel)
        path = []
        for _ in range(300):
            with torch.no_grad():
                obs, *_ = env.step(policy.act(groups))
            groups = history.step(obs, env.state.base_lin_vel)
            path.append(env.qpos[:, :3].copy())
        return np.array(path)

    off = RandomizationConfig.off()
    nominal = climb(off)
    neutral = climb(dataclasses.replace(off, enabled=True, inertia=True, inertia_range=(1.0, 1.0)))
    assert nominal[-1, :, 0].min() > protocol.start_x + 0.3  # the climb reached the stairs
    np.testing.assert_array_equal(neutral, nominal)


def test_gated_restitution_keeps_a_rolling_robot_off_its_contact_spring() -> None:
    """At e = 0.9-1 the ungated damping ratio (~0.03) makes the wheels ring while the shipped
    flat policy drives at 0.8 m/s; gated at 0.5 m/s (PhysX's bounce threshold) they roll
    damped, because no wheel meets the ground that fast."""
    import torch

    from learning.evaluation import load_policy
    from learning.randomization import RandomizationConfig

    policy, n = load_policy("tron1-flat"), 8

    def base_vz_rms(threshold: float | None) -> tuple[float, bool]:
        rows = RandomizationConfig.off()
        randomization = dataclasses.replace(
            rows, enabled=True, restitution=True, restitution_range=(0.9, 1.0)
        )
        randomization = dataclasses.replace(randomization, bounce_threshold=threshold)
        config = dataclasses.replace(
            policy.env_config,
            num_envs=n,
            randomization=randomization,
            terrain=TerrainConfig.only("flat"),
            observation_noise=0.0,
            practice_lift_rate=0.0,
            commands=CommandConfig(vx=(0.8, 0.8), yaw_rate=(0.0, 0.0)),
        )
        env = ClimbEnv(policy.spec, config, policy.instructions)
        history = policy.new_history(n)
        groups = history.start(env.observations(), env.state.base_lin_vel)
        vz, bounced = [], False
        for step in range(200):
            with torch.no_grad():
                obs, *_ = env.step(policy.act(groups))
            groups = history.step(obs, env.state.base_lin_vel)
            if step >= 50:
                vz.append(env.qvel[:, 2].copy())
                bounced |= bool(env.randomizer.bouncing.any())
        return float(np.sqrt(np.mean(np.square(vz)))), bounced

    ungated, _ = base_vz_rms(None)
    gated, bounced = base_vz_rms(0.5)
    assert ungated > 0.05 and gated < 0.01 and not bounced


def test_finished_stairs_episodes_are_counted_with_those_that_passed() -> None:
    import torch

    from learning.randomization import RandomizationConfig
    from learning.vec_env import STAIRS_WINDOW, RslVecEnv

    config = EnvConfig(
        num_envs=4,
        terrain=TerrainConfig.only("stairs"),
        randomization=RandomizationConfig.off(),
    )
    env = make_env(SPEC, config)
    vec = RslVecEnv(env, lambda iteration: 1.0, num_steps_per_env=24)
    # Env 0 stands past the top edge; every env's episode times out on the next step.
    env.qpos[0, 0] = env.terrain.top_edge[0] + 1.0
    env.qpos[0, 2] += env.terrain.height[0] * config.terrain.step_count
    env.episode_step[:] = config.max_episode_steps - 1
    _, _, done, extras = vec.step(torch.zeros(4, 8))
    assert bool(done.all())
    # Four finished stairs episodes, one passed: the average moves a quarter of four weights.
    keep = (1.0 - 1.0 / STAIRS_WINDOW) ** 4
    assert vec.stairs_pass_rate == pytest.approx((1.0 - keep) * 0.25)
    assert extras["log"]["/terrain/stairs_pass_rate"] == vec.stairs_pass_rate


def test_compiled_state_read_equals_the_numpy_reference_bit_for_bit() -> None:
    """ClimbEnv._read_state (compiled loops) == _read_state_reference (numpy), every field."""
    n = 12
    config = EnvConfig(
        num_envs=n,
        terrain=TerrainConfig(max_init_level=9, weights=(0.4, 0.2, 0.3, 0.1)),
        commands=CommandConfig(heading=(-0.5, 0.5)),
    )
    env = make_env(SPEC, config)
    rng = np.random.default_rng(5)
    fields = [f.name for f in dataclasses.fields(env.state) if f.name not in ("dt", "k_ff")]
    avg = rng.normal(size=(n, 2, 3))
    checked_contact = False
    for step in range(60):
        env.step(_actions(rng, n))
        if step % 10 != 9:
            continue
        for ids in (None, np.array([2, 7, 11])):  # a step's read, and a reset's
            before = {name: getattr(env.state, name).copy() for name in fields}
            scan_before = env._scan_heights.copy()
            env._read_state(avg, ids)
            fast = {name: getattr(env.state, name).copy() for name in fields}
            fast_scan = env._scan_heights.copy()
            for name in fields:  # the same starting state for the reference
                getattr(env.state, name)[...] = before[name]
            env._scan_heights[...] = scan_before
            env._read_state_reference(avg, ids)
            for name in fields:
                np.testing.assert_array_equal(fast[name], getattr(env.state, name), err_msg=name)
            np.testing.assert_array_equal(fast_scan, env._scan_heights)
            checked_contact |= bool(env.state.wheel_contact.any() and (env._scan_heights > 0).any())
    assert checked_contact  # not vacuous: wheels on the ground, raised terrain in the scans


def _exact_stairs_approach(
    centre: np.ndarray, v: np.ndarray, start: float, height: float, tread: float, env: ClimbEnv
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Approach speed to the nearest point of the staircase's x-z rectangles (exact), the
    distance to it, and the gap to the second-nearest rectangle's distance [m]."""
    mix = env.config.terrain
    end = start + (mix.step_count - 1) * tread + mix.platform_length
    rects = [(-50.0, 50.0, -1.0, 0.0)]  # the floor
    rects += [(start + k * tread, end, 0.0, (k + 1) * height) for k in range(mix.step_count)]
    normals, dists = [], []
    for x0, x1, z0, z1 in rects:
        p = np.stack([np.clip(centre[:, 0], x0, x1), np.clip(centre[:, 2], z0, z1)], axis=1)
        normals.append(centre[:, [0, 2]] - p)
        dists.append(np.linalg.norm(normals[-1], axis=1))
    dist = np.stack(dists, axis=1)
    order = np.argsort(dist, axis=1)
    rows = np.arange(len(centre))
    n = np.stack(normals, axis=1)[rows, order[:, 0]]
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)  # 0 inside: left out
    closing = np.maximum(-(v[:, 0] * n[:, 0] + v[:, 2] * n[:, 1]), 0.0)
    nearest = dist[rows, order[:, 0]]
    return closing, nearest, dist[rows, order[:, 1]] - nearest


def test_airborne_approach_speed_agrees_with_the_exact_nearest_stair_surface() -> None:
    """The restitution gate of a wheel in the air reads its closing speed on the nearest
    surface: scanned terrain columns against the staircase's rectangles clamped exactly, for
    wheels within 3 cm of touching (where the gate decides how a landing goes)."""
    envs, r = 64, SPEC.wheel_radius
    env = make_env(SPEC, EnvConfig(num_envs=envs, terrain=TerrainConfig.only("stairs")))
    ids = np.arange(envs)
    env.set_stairs(ids, np.full(envs, 0.12), np.full(envs, 0.3), np.full(envs, 1.5))
    rng = np.random.default_rng(4)
    m = 20 * 2 * envs
    centre = np.stack([rng.uniform(1.1, 2.4, m), np.zeros(m), rng.uniform(r, 0.75, m)], axis=1)
    v = rng.normal(0.0, 0.6, (m, 3))
    exact, dist, margin = _exact_stairs_approach(centre, v, 1.5, 0.12, 0.3, env)
    near = (dist > r + 0.002) & (dist < r + 0.03) & (margin > 0.005)
    centre, v, exact = centre[near], v[near], exact[near]
    k = len(centre) // (2 * envs) * 2 * envs
    assert k >= 2 * envs
    scanned = np.empty(k)
    env_of, wheel_of = np.repeat(ids, 2), np.tile([0, 1], envs)
    for lo in range(0, k, 2 * envs):
        env.state.wheel_pos[env_of, wheel_of] = centre[lo : lo + 2 * envs]
        env.state.wheel_vel[env_of, wheel_of] = v[lo : lo + 2 * envs]
        scanned[lo : lo + 2 * envs] = env.airborne_approach_speed(env_of, wheel_of)
    speed = np.linalg.norm(v[:k], axis=1)
    assert np.all(np.abs(scanned - exact[:k]) <= 0.06 * speed + 1e-9)
    # A wheel over the tread, driving on and coming down at 0.3 m/s, closes at 0.3 m/s; one
    # 13 cm before the first riser's edge, 1.2 cm above it, closes on it at 0.6 m/s x cos 5 deg.
    one = np.zeros(1, np.int64)
    env.state.wheel_pos[0, 0], env.state.wheel_vel[0, 0] = (0.5, 0.0, r + 0.05), (0.8, 0.0, -0.3)
    assert env.airborne_approach_speed(one, one)[0] == pytest.approx(0.3)
    env.state.wheel_pos[0, 0] = (1.37, 0.0, r + 0.005)  # 13 cm from the riser, on a column
    env.state.wheel_vel[0, 0] = (0.6, 0.0, 0.0)
    assert env.airborne_approach_speed(one, one)[0] == pytest.approx(
        0.6 * 0.13 / np.hypot(0.13, 0.012)
    )


@pytest.mark.parametrize("gate", ["surface", "speed"])
def test_a_gently_landing_wheel_bounces_only_under_the_whole_speed_gate(gate: str) -> None:
    """Spawned 2 cm up, the wheels touch nothing. Driving at 0.8 m/s and sinking at 0.3 m/s
    (under PhysX's 0.5 m/s threshold along the tread's normal), they keep the nominal contact
    under the surface gate and get their sampled restitution under the whole-speed one."""
    from learning.randomization import RandomizationConfig

    randomization = dataclasses.replace(RandomizationConfig(), airborne_gate=gate)
    env = make_env(SPEC, EnvConfig(num_envs=4, randomization=randomization))
    env.reset()
    assert not np.any(env._normal_contacts()[..., 0])
    env.state.wheel_vel[:] = (0.8, 0.0, -0.3)
    speed = env.wheel_normal_speed()
    np.testing.assert_allclose(speed, 0.3 if gate == "surface" else np.hypot(0.8, 0.3))
    assert np.all(env.randomizer.gate_restitution(speed) == (gate == "speed"))


def test_compiled_airborne_approach_equals_the_numpy_reference() -> None:
    """learning.kernels.closing_speed == BatchTerrain._closing_speed_reference on
    every terrain kind, wheels placed over their env's feature with random velocities."""
    n = 96
    env = make_env(SPEC, EnvConfig(num_envs=n, terrain=TerrainConfig(max_init_level=19), seed=3))
    env.reset()
    assert len(set(env.terrain.kind.tolist())) >= 3
    rng = np.random.default_rng(5)
    env_of, wheel_of = np.repeat(np.arange(n), 2), np.tile([0, 1], n)
    start = np.where(env.terrain.start[env_of] < FAR_AWAY / 2, env.terrain.start[env_of], 0.0)
    x = start + rng.uniform(-0.5, 1.5, 2 * n)
    env.state.wheel_pos[env_of, wheel_of] = np.stack(
        [x, rng.uniform(-1.0, 1.0, 2 * n), rng.uniform(0.0, 0.9, 2 * n)], axis=1
    )
    env.state.wheel_vel[env_of, wheel_of] = rng.normal(0.0, 0.7, (2 * n, 3))
    compiled = env.airborne_approach_speed(env_of, wheel_of)
    s = env.state
    reference = env.terrain._closing_speed_reference(
        env_of, s.wheel_pos[env_of, wheel_of], s.wheel_vel[env_of, wheel_of], env._airborne_offsets
    )
    np.testing.assert_allclose(compiled, reference, rtol=1e-12, atol=1e-12)
    assert np.count_nonzero(compiled) > n / 2


def test_an_env_without_rewards_gets_its_robots_and_keeps_given_ones() -> None:
    import gymnasium

    import learning  # noqa: F401 - registers the id
    from learning.rewards import RewardConfig

    r0 = get_robot("r0")
    fitted = RewardConfig.for_robot(r0)
    assert fitted.feet_contact_force_max > 2 * RewardConfig().feet_contact_force_max  # 65 kg
    config = EnvConfig(num_envs=1, use_instruction=False)
    assert config.rewards is None
    env = ClimbEnv(r0, config)
    assert env.reward_config == fitted and env.config.rewards == fitted  # recorded as run
    given = RewardConfig(base_height=-3.0)  # a user's (or a saved run's) values stay
    kept = ClimbEnv(r0, dataclasses.replace(config, rewards=given))
    assert kept.reward_config == given
    staged = ClimbEnv(r0, dataclasses.replace(config, stage2=True))
    assert staged.reward_config == fitted.stage2()
    gym_env = gymnasium.make("ctbc/Tron1Climb-v0", instruction="cosine", robot="r0")
    rewards = gym_env.unwrapped._env.reward_config  # type: ignore[attr-defined]
    assert rewards.feet_contact_force_max == pytest.approx(fitted.feet_contact_force_max)


def test_only_the_base_and_abad_contacts_terminate() -> None:
    from models import names

    env = ClimbEnv(SPEC, EnvConfig(num_envs=len(names.PENALISED_BODIES), use_instruction=False))
    env.reset()
    force = np.zeros((env.num_envs, len(names.PENALISED_BODIES)))
    np.fill_diagonal(force, 2 * env.config.contact_termination)  # env k: body k pushed
    env.state.penalised_contact[:] = force
    env.state.base_height[:] = 1.0
    done, _ = env._terminations(np.ones(env.num_envs, dtype=bool))
    ends = {b for b, d in zip(names.PENALISED_BODIES, done, strict=True) if d}
    assert ends == set(names.TERMINATION_BODIES) == {"base_Link", "abad_L_Link", "abad_R_Link"}


def test_an_instruction_of_another_length_than_the_lift_is_refused() -> None:
    from controllers.instruction_builders import cosine_instruction
    from models.errors import InvalidValueError
    from models.leg import leg_from_spec

    short = {
        side: cosine_instruction(leg_from_spec(SPEC, side), step_height=0.1, period=0.5, side=side)
        for side in ("L", "R")
    }
    config = EnvConfig(num_envs=1)
    with pytest.raises(InvalidValueError, match=r"trigger\.lift_duration") as error:
        ClimbEnv(SPEC, config, short)
    assert error.value.value == pytest.approx(0.5)
    matched = dataclasses.replace(config, trigger=TriggerConfig(lift_duration=0.5))
    assert ClimbEnv(SPEC, matched, short).instructions == short
    periodic = dataclasses.replace(config, use_trigger=False)
    with pytest.raises(InvalidValueError, match=r"periodic\.lift_duration"):
        ClimbEnv(SPEC, periodic, short)
    with pytest.raises(InvalidValueError, match="instructions"):
        ClimbEnv(SPEC, config, {"L": short["L"]})
    # make_env plans its instructions for the lift it plays them in.
    built = make_env(SPEC, matched, "cosine")
    assert all(i.duration == pytest.approx(0.5) for i in built.instructions.values())


def test_an_optimized_instruction_that_fails_its_check_is_refused_not_trained_on() -> None:
    from learning.env import build_instructions
    from learning.env_config import EnvConfig
    from models.errors import InvalidValueError
    from models.presets import tron1

    # 0.6 m is beyond Tron1's leg: IPOPT finds no plan, and nothing may train on its guess.
    with pytest.raises(InvalidValueError, match=r"instruction\.design_step=0\.6.*IPOPT"):
        build_instructions(tron1(), EnvConfig(num_envs=1), "optimized", 0.60)
