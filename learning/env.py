"""``ClimbEnv``: a batch of MuJoCo simulations of one robot climbing per-env staircases.

One policy step (``step(actions)``), in legged_gym's phases, all whole-batch numpy on live
views, no per-env loop:

1. ``_apply_actions``: the fused action ``a = k_fb a_pi + k_ff a_ff`` (``a_ff`` is the
   instruction's PD-target offset at each lifted leg's ``lift_time``, hip and knee only, in
   action units, / leg scale), this step's pushes and restitution gate, the PD targets;
2. ``_simulate``: ``decimation`` physics steps in one call (:mod:`mujoco.batch`, C threads, GIL
   released), the PD law inside MuJoCo at every step as position / velocity servos,
   ``tau_leg = kp (q_default + s_leg a - q) - kd qd``, ``tau_wheel = kd_w (s_wheel a - qd)``,
   clamped to the torque limits, with per-env randomised gains and latency;
3. ``_post_physics_step``: the state (:class:`learning.env_state.EnvState`) and the contact
   trigger's update from the wheels' xy contact forces, then ``_terminations``, ``_rewards``
   (:mod:`learning.rewards`), ``_reset_finished`` (curriculum, commands, spawn) and the
   observations (Table I).

Rewards left unset in the config are the robot's (:func:`config_for_robot`); the instructions
last as long as a lift (:func:`lift_duration`), which the env checks.

Terrain: :class:`learning.terrain_batch.BatchTerrain`, a handful of box geoms per sim re-placed
per simulation (stairs, slope, discrete obstacles or flat, on a curriculum of levels), with
analytic heights for the height scan, wheel clearance and base height.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import mujoco
import mujoco.batch
import numpy as np

from controllers.contact_trigger import ContactTrigger, PeriodicSchedule
from controllers.defaults import PAPER_LIFT_HEIGHT
from controllers.instruction import Instruction
from learning.env_config import EnvConfig
from learning.env_state import EnvState, layout_indices, quat_rotate_inverse
from learning.kernels import read_state
from learning.observations import (
    SCAN_X,
    SCAN_Y,
    actor_layout,
    assemble,
    critic_layout,
    raw_terms,
    scan_points,
)
from learning.randomization import DomainRandomizer
from learning.rewards import RewardConfig
from learning.terrain_batch import STAIRS, BatchTerrain
from models import names
from models.errors import InvalidValueError
from models.kinematic_tree import default_joint_angles, standing_height
from models.mjcf import build_mjcf
from models.robot_spec import RobotSpec

if TYPE_CHECKING:
    from controllers.lift_optimizer import LiftPlanner, LiftProblem

#: Spawn height above the standing height [m] (a small drop onto the floor).
SPAWN_DROP = 0.02
#: Spacing [m] and reach beyond the wheel radius [m] of the terrain columns an airborne wheel's
#: restitution gate reads (ClimbEnv.airborne_approach_speed).
AIRBORNE_SCAN_STEP = 0.01
AIRBORNE_SCAN_REACH = 0.1


class ClimbEnv:
    """The batched env; see the module docstring.

    Attributes:
        spec: The robot.
        config: The env configuration.
        num_envs: Batch size.
        layout: The robot's joints (``spec.layout``): names, leg and wheel columns.
        num_actions: One per joint: LimX's 8 (6 leg position targets, 2 wheel velocity
            targets); 6 for a hip-knee-wheel robot (4 and 2).
        actor_layout: Observation layout of the actor (its joint terms sized by the layout).
        critic_layout: Observation layout of the critic (actor terms + privileged).
    """

    #: LimX's count (the presets'); an env's own is its layout's (set in ``__init__``).
    num_actions = 8

    def __init__(
        self,
        spec: RobotSpec,
        config: EnvConfig | None = None,
        instructions: dict[str, Instruction] | None = None,
    ) -> None:
        """Build the model and the batch.

        Args:
            spec: The robot.
            config: Env settings (defaults: :class:`EnvConfig`).
            instructions: ``{"L": ..., "R": ...}`` lift profiles; required when
                ``config.use_instruction``.
        """
        self.spec = spec
        self.layout = spec.layout
        self.num_actions = self.layout.num_joints
        self._leg_index, self._wheel_index, self._hip_knee_index = layout_indices(self.layout)
        self.config = cfg = config_for_robot(spec, config or EnvConfig())
        _check_rewards(cfg, self.layout)
        # The x offsets of the terrain columns the airborne restitution gate reads (0 among them).
        half = int(np.ceil((spec.wheel_radius + AIRBORNE_SCAN_REACH) / AIRBORNE_SCAN_STEP))
        self._airborne_offsets = AIRBORNE_SCAN_STEP * np.arange(-half, half + 1)
        self.num_envs = n = cfg.num_envs
        self.actor_layout = actor_layout(self.layout)
        self.critic_layout = critic_layout(self.layout)
        self.instructions = _checked_instructions(cfg, instructions)
        terrain = cfg.terrain
        self.terrain = BatchTerrain(terrain, n)
        xml = build_mjcf(
            spec,
            floor=True,
            timestep=cfg.sim_dt,
            world_geoms=self.terrain.geoms(),
            actuators="pd",
            max_delay=cfg.randomization.step_delay_range[1],
        )
        self.model = mujoco.MjModel.from_xml_string(xml)
        # A diverged sim must stay non-finite so this env resets and counts it, instead of
        # MuJoCo silently resetting it to qpos0 mid-episode.
        self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        self.batch = mujoco.batch.Batch(self.model, n, nthread=cfg.nthread, persistent=True)
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        #: A simulation's mjSTATE_INTEGRATION row right after mj_resetData (time 0, qpos0, zero
        #: velocities, controls, warm start and applied forces, fresh actuator delay buffers):
        #: written over a resetting env's row, it is the reset without mj_resetData's clearing
        #: of the whole MjData (tests check the rollouts are bitwise the same).
        self._reset_row = self.batch.state[0].copy()
        self._bind()
        self.rng = np.random.default_rng(cfg.seed)
        self.randomizer = DomainRandomizer(
            cfg.randomization,
            self.model,
            self.batch,
            self.rng,
            cfg.sim_dt,
            num_joints=self.num_actions,
            wheel_columns=self.layout.wheel_index,
        )

        self.trigger: ContactTrigger | PeriodicSchedule = (
            ContactTrigger(n, cfg.trigger) if cfg.use_trigger else PeriodicSchedule(n, cfg.periodic)
        )
        self.k_ff = 1.0
        assert cfg.rewards is not None  # config_for_robot filled it
        self.reward_config = cfg.rewards.stage2() if cfg.stage2 else cfg.rewards
        self.terrain.level[:] = np.minimum(
            self.rng.integers(0, terrain.max_init_level + 1, n), terrain.num_levels - 1
        )
        self.commands = np.zeros((n, 3))
        self.heading = np.zeros(n)
        self.episode_step = np.zeros(n, dtype=np.int64)
        self.tilt_steps = np.zeros(n, dtype=np.int64)
        self.nonfinite_resets = 0
        self.state = EnvState.zeros(n, cfg.dt, self.layout)
        self.state.default_q[:] = self._default_q
        self.state.wheel_radius[:] = spec.wheel_radius
        self._avg_force = np.zeros((n, 2, 3))
        self._a_ff = np.zeros((n, self.num_actions))
        self._scan_heights = np.zeros((n, SCAN_X.size * SCAN_Y.size))
        self._rows = np.arange(n)
        self.reset()

    # --- model bindings ------------------------------------------------------------------
    def _bind(self) -> None:
        m, b = self.model, self.batch
        self.qpos, self.qvel = b.bind("qpos"), b.bind("qvel")
        self.ctrl, self.sensordata = b.bind("ctrl"), b.bind("sensordata")
        self.xpos = b.bind("xpos")
        self.actuator_force = b.bind("actuator_force")
        layout = self.layout
        self._jq = np.array([m.joint(j).qposadr[0] for j in layout.joint_names])
        self._jv = np.array([m.joint(j).dofadr[0] for j in layout.joint_names])
        self._act = np.array([m.actuator(j).id for j in layout.joint_names])
        self._wheel_body = np.array([m.body(names.link_name("wheel", s)).id for s in names.SIDES])
        self._wheel_sensor = np.array(
            [m.sensor(names.wheel_contact_sensor(s)).adr[0] for s in names.SIDES]
        )
        self._normal_sensor = np.array(
            [m.sensor(names.wheel_normal_sensor(s)).adr[0] for s in names.SIDES]
        )
        self._body_sensor = np.array(
            [m.sensor(names.body_contact_sensor(b)).adr[0] for b in layout.penalised_bodies]
        )
        #: Columns of ``state.penalised_contact`` whose contact ends an episode.
        self._termination_contacts = np.array(
            [layout.penalised_bodies.index(b) for b in layout.termination_bodies]
        )
        self.terrain.bind(m, b)
        self.gainprm = b.expand("actuator_gainprm")
        self.biasprm = b.expand("actuator_biasprm")
        self.delay = b.expand("actuator_delay")
        q0 = default_joint_angles(self.spec)
        self._default_q = np.array([q0[j] for j in layout.joint_names])
        spec = self.spec
        self._scale = np.array(
            [
                spec.wheel_action_scale if j in layout.wheel_joint_names else spec.leg_action_scale
                for j in layout.joint_names
            ]
        )
        self._is_wheel = np.isin(np.arange(layout.num_joints), self._wheel_index)
        self._standing = standing_height(spec)

    # --- terrain and resets --------------------------------------------------------------
    def set_stairs(
        self, ids: np.ndarray, height: np.ndarray, tread: np.ndarray, start: np.ndarray
    ) -> None:
        """Give envs ``ids`` explicit staircases (heights, treads, first-riser x, (k,)) [m]."""
        self.terrain.set_stairs(np.asarray(ids), height, tread, start)

    @property
    def level(self) -> np.ndarray:
        """Curriculum level of every env (N,)."""
        return self.terrain.level

    def reset(self, ids: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Reset envs ``ids`` (all when None): terrain, commands, pose; returns observations."""
        n = self.num_envs
        ids = np.arange(n) if ids is None else np.asarray(ids, dtype=np.int64)
        if ids.size:
            self._reset_envs(ids)
        return self.observations()

    def _reset_envs(self, ids: np.ndarray) -> None:
        cfg, rng, k = self.config, self.rng, ids.size
        self.terrain.sample(ids, rng, refresh=False)
        self.randomizer.sample(ids)
        self.terrain.refresh_bounds(ids)  # after set_const put the compiled (loose) ones back
        self._apply_randomization(ids)
        c = cfg.commands
        self.commands[ids] = np.stack(
            [rng.uniform(*c.vx, k), rng.uniform(*c.vy, k), rng.uniform(*c.yaw_rate, k)], axis=1
        )
        if c.heading is not None:
            self.heading[ids] = rng.uniform(*c.heading, k)
        self._reset_physics(ids)
        qpos = np.zeros((k, self.model.nq))
        qpos[:, 2] = self._standing + SPAWN_DROP
        qpos[:, 3] = 1.0
        qpos[:, self._jq] = self._default_q
        self.qpos[ids] = qpos
        self.qvel[ids] = 0.0
        self.ctrl[ids] = 0.0
        self.batch.forward(ids, stage=mujoco.mjtStage.mjSTAGE_VEL)

        self.episode_step[ids] = 0
        self.tilt_steps[ids] = 0
        self.trigger.reset(ids)
        self._a_ff[ids] = 0.0
        s = self.state
        for arr in (s.actions, s.last_actions, s.last_last_actions, s.qdd, s.tau):
            arr[ids] = 0.0
        s.air_time[ids] = 0.0
        self._read_state(np.zeros((self.num_envs, 2, 3)), ids)
        # The potential-based terms are 0 on the first step after a reset.
        potential = self.reward_config.potentials(s)[ids]
        s.potential[ids], s.potential_prev[ids] = potential, potential

    def _reset_physics(self, ids: np.ndarray) -> None:
        """Put envs ``ids``' simulations in MuJoCo's reset state (the caller writes the pose).

        Writes the saved reset row over their state rows: every later computation starts
        from the row, so this equals ``batch.reset(ids, stage=mjSTAGE_NONE)`` (kept in the
        tests as the reference) without its clearing of each MjData's ~0.8 MB buffer.
        """
        self.batch.state[ids] = self._reset_row

    # --- stepping ------------------------------------------------------------------------
    def _apply_randomization(self, ids: np.ndarray) -> None:
        """Write envs ``ids``' randomised PD gains, motor strength and latency into the servos.

        Leg servo: force = tf kpf kp (ctrl - q) - tf kdf kd qd; wheel servo: force =
        tf kdf kd_w (ctrl - qd); tf, kpf, kdf the per-env torque, Kp and Kd factors; forces stay
        clamped at the nominal limits; the delay is ``delay_steps`` physics steps.
        """
        dr, a = self.randomizer, self._act
        tf, kpf, kdf = dr.torque_factor[ids], dr.kp_factor[ids], dr.kd_factor[ids]
        spec = self.spec
        kp = np.where(self._is_wheel, 0.0, spec.leg_kp) * kpf * tf
        kd = np.where(self._is_wheel, spec.wheel_kd, spec.leg_kd) * kdf * tf
        gain = np.where(self._is_wheel, kd, kp)
        self.gainprm[ids[:, None], a[None, :], 0] = gain
        self.biasprm[ids[:, None], a[None, :], 1] = -kp
        self.biasprm[ids[:, None], a[None, :], 2] = -kd
        self.delay[ids[:, None], a[None, :]] = dr.delay_steps[ids, None] * self.config.sim_dt

    def seed(self, seed: int) -> None:
        """Re-seed every random draw of the env (terrain, commands, noise, randomisation)."""
        self.rng = np.random.default_rng(seed)
        self.randomizer.rng = self.rng

    def set_k_ff(self, value: float) -> None:
        """Feedforward gain k_ff of the fused action (annealed by the runner)."""
        self.k_ff = float(value)

    def feedforward(self) -> np.ndarray:
        """a_ff (N, J) in action units from the trigger's current lifts."""
        a_ff = np.zeros((self.num_envs, self.num_actions))
        if not self.config.use_instruction:
            return a_ff
        release = self.config.instruction_release
        if release > 0:
            # Played to the lift's end, then the end offset ramps to 0 over ``release``.
            time = self.trigger.time_since_start
            fade = 1.0 - (time - self.trigger.config.lift_duration) / release
            weight = np.where(time >= 0, np.clip(fade, 0.0, 1.0), 0.0)
        else:
            time, weight = self.trigger.lift_time, self.trigger.lifting.astype(float)
        for side_index, side in enumerate(names.SIDES):
            hip, knee = self.instructions[side].targets_at(time[:, side_index])
            hi, ki = self._hip_knee_index[side_index]
            a_ff[:, hi] = weight[:, side_index] * hip / self._scale[hi]
            a_ff[:, ki] = weight[:, side_index] * knee / self._scale[ki]
        return a_ff

    def _practice_lifts(self) -> np.ndarray | None:
        """Legs forced to lift this step (``EnvConfig.practice_lift_rate``), or None."""
        rate = self.config.practice_lift_rate
        if rate <= 0 or not self.config.use_trigger:
            return None
        n = self.num_envs
        due = (self.rng.random(n) < rate * self.config.dt) & ~self.trigger.lifting.any(axis=1)
        leg = self.rng.integers(0, 2, n)
        return due[:, None] & (np.arange(2) == leg[:, None])

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, dict[str, Any]]:
        """Advance one policy step: actions, ``decimation`` physics steps, then the step's state.

        The phases in legged_gym's order: :meth:`_apply_actions`, :meth:`_simulate`, then
        :meth:`_post_physics_step` (state and trigger, terminations, rewards, resets,
        observations).

        Args:
            actions: Policy actions (N, J), J = ``num_actions`` (LimX's 8).

        Returns:
            observations ``{"policy": (N, 31), "critic": (N, 117)}`` (LimX's sizes; the
            layouts' ``size``), reward (N,), done (N,)
            bool, and info with ``time_outs`` (N,) bool, ``reward_terms`` {name: (N,)},
            ``nonfinite_resets`` (total so far), ``stairs_episodes`` (stairs episodes that
            ended this step, those of them that passed the top; auto-reset only).
        """
        target = self._apply_actions(actions)
        avg_force = self._simulate()
        return self._post_physics_step(target, avg_force)

    def _apply_actions(self, actions: np.ndarray) -> np.ndarray:
        """Fuse the action, keep its history, randomise this step, write the PD targets.

        Returns:
            The joint targets (N, J): leg angles [rad], wheel speeds [rad/s].
        """
        cfg, s = self.config, self.state
        a_pi = np.clip(np.asarray(actions, dtype=float), -cfg.action_clip, cfg.action_clip)
        self._a_ff = self.feedforward()
        a = cfg.k_fb * a_pi + self.k_ff * self._a_ff
        target = self._default_q + self._scale * a
        s.last_last_actions[:] = s.last_actions
        s.last_actions[:] = s.actions
        s.actions[:] = a
        dr = self.randomizer
        dr.push(self.episode_step, cfg.dt)
        if dr.config.on("restitution") and dr.config.bounce_threshold is not None:
            dr.gate_restitution(self.wheel_normal_speed())
        # The PD law runs inside MuJoCo at every physics step (position / velocity servos with
        # per-sim randomised gains and delays, see _apply_randomization); ctrl holds the targets.
        # The default-pose offset acts like a calibration error the policy does not see.
        self.ctrl[:, self._act] = np.where(
            self._is_wheel, target - self._default_q, target + dr.default_offset
        )
        return target

    def _simulate(self) -> np.ndarray:
        """``decimation`` physics steps; fills the torques and accelerations of the state.

        Returns:
            The wheels' contact forces (N, 2, 3) [N] the critic reads: the mean over the
            physics steps (``average_contact_forces``) or the last step's.
        """
        cfg, s = self.config, self.state
        qd_before = self.qvel[:, self._jv].copy()
        if cfg.average_contact_forces:
            # One call per physics step so the wheel forces of every substep can be averaged
            # (Table I's "avg contact forces"); each reading is that substep's mj_forward.
            avg_force = np.zeros((self.num_envs, 2, 3))
            for _ in range(cfg.decimation):
                self.batch.step(nstep=1, stage=mujoco.mjtStage.mjSTAGE_VEL)
                avg_force += self._wheel_forces()
            avg_force /= cfg.decimation
        else:
            self.batch.step(nstep=cfg.decimation, stage=mujoco.mjtStage.mjSTAGE_VEL)
            avg_force = self._wheel_forces()  # the last physics step's
        s.tau[:] = self.actuator_force[:, self._act]
        s.qdd[:] = (self.qvel[:, self._jv] - qd_before) / cfg.dt
        return avg_force

    def _post_physics_step(
        self, target: np.ndarray, avg_force: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, dict[str, Any]]:
        """The step's state and trigger, terminations, rewards, resets and observations."""
        s = self.state
        s.leg_targets[:] = target[:, self._leg_index]
        self.episode_step += 1
        finite = np.all(np.isfinite(self.qpos), axis=1) & np.all(np.isfinite(self.qvel), axis=1)
        self._read_state(avg_force)
        force_xy = self.obstacle_force_xy()
        self.trigger.step(np.where(finite[:, None], force_xy, 0.0), self._practice_lifts())
        done, time_out = self._terminations(finite)
        reward, terms = self._rewards()
        reward = np.where(finite, reward, 0.0)
        self.nonfinite_resets += int((~finite).sum())
        stairs_episodes = self._reset_finished(done, finite)
        info = {
            "time_outs": time_out,
            "reward_terms": terms,
            "nonfinite_resets": self.nonfinite_resets,
            "stairs_episodes": stairs_episodes,
        }
        return self.observations(avg_force), reward, done, info

    def _rewards(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The step's reward and its logged terms (which sum to it), per policy step.

        Per-step rewards are weight x term x dt (legged_gym's convention, which the paper's
        coefficients come from), so episode returns do not depend on the control rate.
        """
        from learning.rewards import UNCLIPPED_TERMS, compute_rewards

        cfg, s = self.config, self.state
        s.potential_prev[:] = s.potential
        s.potential[:] = self.reward_config.potentials(s)
        reward, terms = compute_rewards(s, self.reward_config, cfg.penalty_scale)
        reward = reward * cfg.dt
        terms = {name: value * cfg.dt for name, value in terms.items()}
        if cfg.only_positive_rewards:
            # legged_gym's only_positive_rewards: while penalties outweigh the task terms,
            # ending an episode early would pay; the lift to 0 is logged as its own term. The
            # potential-based terms and landing_speed stay outside the clip
            # (rewards.UNCLIPPED_TERMS, see EnvConfig.only_positive_rewards).
            unclipped = sum(terms[name] for name in UNCLIPPED_TERMS)
            terms["clip_to_positive"] = np.maximum(0.0, unclipped - reward)
            reward = reward + terms["clip_to_positive"]
        # The feet-air-time term has read the finished air phases; touching wheels restart.
        s.air_time[s.wheel_contact] = 0.0
        return reward, terms

    def _reset_finished(self, done: np.ndarray, finite: np.ndarray) -> tuple[int, int]:
        """Curriculum and reset of the finished envs (``auto_reset``).

        Returns:
            The stairs episodes that ended, and those of them that passed the top.
        """
        cfg = self.config
        ids = np.flatnonzero(done)
        if not (ids.size and cfg.auto_reset):
            return 0, 0
        ok = ids[finite[ids]]
        on_stairs = self.terrain.kind[ok] == STAIRS
        passed = self.terrain.update_levels(
            ok, self.qpos[ok, 0], self.qpos[ok, 1], cfg.terrain.promote_margin, self.rng
        )
        self._reset_envs(ids)
        return int(on_stairs.sum()), int((passed & on_stairs).sum())

    def obstacle_force_xy(self) -> np.ndarray:
        """Horizontal part of each wheel's normal contact forces (N, 2) [N], the trigger's input.

        Sum over the wheel's contacts of ``f_normal |n_xy|``: a riser or an edge pushes the wheel
        horizontally, the floor only vertically. The paper's "xy contact force" read as the net
        force would include friction, and a balancing 22 kg wheeled pendulum pushes the floor
        tangentially by tens of newtons: with it, 71 % of wheel frames of a trained policy on
        flat ground exceeded 30 N (docs/EXPERIMENTS.md), so the rule could not tell a riser
        from traction.
        """
        data = self._normal_contacts()
        normal_force = np.abs(data[..., 0])
        return (normal_force * np.hypot(data[..., 3], data[..., 4])).sum(axis=-1)

    def wheel_normal_speed(self) -> np.ndarray:
        """Each wheel's speed into the ground (N, 2) [m/s], for ``gate_restitution``.

        Along its contact normals; a wheel with no contact: its approach speed to the nearest
        terrain surface (:meth:`airborne_approach_speed`), or its whole speed under
        ``randomization.airborne_gate = "speed"``. The centre's velocity over the last policy
        step (``state.wheel_vel``) along a contact normal is the contact point's normal velocity
        (the wheel's spin moves the rim point tangentially); the largest over the wheel's
        contacts counts.
        """
        data = self._normal_contacts()
        v = self.state.wheel_vel
        along = np.abs(np.einsum("nwkc,nwc->nwk", data[..., 3:6], v))
        touching = data[..., 0] != 0.0
        speed = np.where(touching, along, 0.0).max(axis=-1)
        airborne = ~touching.any(axis=-1)
        if self.randomizer.config.airborne_gate == "speed":
            return np.where(airborne, np.linalg.norm(v, axis=-1), speed)
        env, wheel = np.nonzero(airborne)
        if env.size:
            speed[env, wheel] = self.airborne_approach_speed(env, wheel)
        return speed

    def airborne_approach_speed(self, env: np.ndarray, wheel: np.ndarray) -> np.ndarray:
        """How fast wheels close on the nearest terrain surface (k,) [m/s], >= 0.

        PhysX gates restitution on the relative normal velocity of the contact; a wheel in the
        air has none yet, so this takes the normal of the surface it is nearest to
        (:meth:`BatchTerrain.closing_speed`), read every ``AIRBORNE_SCAN_STEP`` along x within
        ``wheel radius + AIRBORNE_SCAN_REACH`` of the centre, in the world x-z plane through it
        (the terrain's steps run along x; a wheel driving along x is a disc in that plane, so
        its nearest point to the terrain lies on the line from its centre to the terrain's
        nearest point): the tread below for a wheel coming down, a riser or its edge for one
        driving into it. Terrain that varies across y (the discrete obstacles' sides) is read
        only along the wheel's line.
        """
        s = self.state
        return self.terrain.closing_speed(
            env, s.wheel_pos[env, wheel], s.wheel_vel[env, wheel], self._airborne_offsets
        )

    def _normal_contacts(self) -> np.ndarray:
        """The wheels' per-contact sensor (N, 2, contacts, 6): contact-frame force, world normal."""
        k = names.WHEEL_NORMAL_CONTACTS
        adr = self._normal_sensor[:, None] + np.arange(6 * k)[None, :]
        return self.sensordata[:, adr].reshape(self.num_envs, 2, k, 6)

    def _wheel_forces(self) -> np.ndarray:
        adr = self._wheel_sensor[:, None] + np.arange(3)[None, :]
        return self.sensordata[:, adr]

    def _read_state(self, avg_force: np.ndarray, ids: np.ndarray | None = None) -> None:
        """Fill ``self.state`` from the live views: every env, or only the reset ``ids``.

        The kinematics, contacts and terrain heights are compiled loops
        (:func:`learning.kernels.read_state`, :meth:`BatchTerrain.state_heights`); what they
        compute is the numpy expression ``_read_state_reference`` keeps (tests check the two
        give the same state bit for bit).
        """
        s, dt = self.state, self.config.dt
        r = slice(None) if ids is None else ids
        rows = self._rows if ids is None else np.asarray(ids, dtype=np.int64)
        read_state(
            rows,
            self.qpos,
            self.qvel,
            self.xpos,
            self.sensordata,
            self._jq,
            self._jv,
            self._wheel_body,
            self._wheel_sensor,
            self._body_sensor,
            dt,
            ids is None,
            s.base_pos,
            s.base_quat,
            s.base_lin_vel,
            s.base_ang_vel,
            s.projected_gravity,
            s.q,
            s.qd,
            s.wheel_pos,
            s.wheel_vel,
            s.wheel_force,
            s.wheel_contact,
            s.first_contact,
            s.air_time,
            s.penalised_contact,
        )
        # One compiled terrain query for the base, both wheels and the 77 scan points.
        base_z, wheel_z, scan_z = self.terrain.state_heights(
            rows, s.base_pos[r, 0:2], s.wheel_pos[r][:, :, 0:2], s.base_quat[r]
        )
        self._scan_heights[r] = scan_z
        s.base_height[r] = s.base_pos[r, 2] - base_z
        s.wheel_clearance[r] = s.wheel_pos[r, :, 2] - self.spec.wheel_radius - wheel_z
        self._read_commands_and_lifts(avg_force, ids)

    def _read_state_reference(self, avg_force: np.ndarray, ids: np.ndarray | None = None) -> None:
        """:meth:`_read_state` as whole-batch numpy expressions (the definition; for tests)."""
        s, dt = self.state, self.config.dt
        r = slice(None) if ids is None else ids
        qpos, qvel = self.qpos[r], self.qvel[r]
        quat = qpos[:, 3:7]
        s.base_pos[r] = qpos[:, 0:3]
        s.base_quat[r] = quat
        s.base_lin_vel[r] = quat_rotate_inverse(quat, qvel[:, 0:3])
        s.base_ang_vel[r] = qvel[:, 3:6]
        down = np.broadcast_to(np.array([0.0, 0.0, -1.0]), qpos[:, 0:3].shape)
        s.projected_gravity[r] = quat_rotate_inverse(quat, down)
        wheel_pos = self.xpos[r][:, self._wheel_body]
        scan_x, scan_y = scan_points(qpos[:, 0:3], quat)
        px = np.concatenate([qpos[:, 0:1], wheel_pos[:, :, 0], scan_x], axis=1)
        py = np.concatenate([qpos[:, 1:2], wheel_pos[:, :, 1], scan_y], axis=1)
        heights = self.terrain.height_at(px, py, r)
        self._scan_heights[r] = heights[:, 3:]
        s.base_height[r] = qpos[:, 2] - heights[:, 0]
        s.q[r] = qpos[:, self._jq]
        s.qd[r] = qvel[:, self._jv]
        s.wheel_vel[r] = 0.0 if ids is not None else (wheel_pos - s.wheel_pos) / dt
        s.wheel_pos[r] = wheel_pos
        force = self._wheel_forces()[r]
        s.wheel_force[r] = force
        contact = np.linalg.norm(force, axis=2) > 1.0
        if ids is None:
            # air_time keeps the finished air phase on the touchdown step (the feet-air-time
            # reward reads it); step() zeroes it after the rewards.
            s.first_contact[:] = contact & (s.air_time > 0)
            s.air_time[:] = np.where(contact, s.air_time, s.air_time + dt)
        else:
            s.first_contact[r], s.air_time[r] = False, 0.0
        s.wheel_contact[r] = contact
        s.wheel_clearance[r] = wheel_pos[:, :, 2] - self.spec.wheel_radius - heights[:, 1:3]
        body = self._body_sensor[:, None] + np.arange(3)[None, :]
        s.penalised_contact[r] = np.linalg.norm(self.sensordata[r][:, body], axis=2)
        self._read_commands_and_lifts(avg_force, ids)

    def _read_commands_and_lifts(self, avg_force: np.ndarray, ids: np.ndarray | None) -> None:
        """The commands (heading control), the trigger's lifts and the feedforward targets."""
        s = self.state
        r = slice(None) if ids is None else ids
        quat = s.base_quat[r]
        c = self.config.commands
        if c.heading is not None:
            w, x, y, z = quat.T
            yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            error = np.angle(np.exp(1j * (self.heading[r] - yaw)))  # wrapped to (-pi, pi]
            self.commands[r, 2] = np.clip(c.heading_gain * error, *c.yaw_rate)
        s.commands[r] = self.commands[r]
        s.lifting[r] = self.trigger.lifting[r]
        s.lift_time[r] = self.trigger.lift_time[r]
        s.lift_active[r] = self.trigger.any_contact_triggered[r]
        s.k_ff = self.k_ff
        hk = self._hip_knee_index
        targets = np.broadcast_to(self._default_q[hk], (self.num_envs, 2, 2)).copy()
        if self.config.use_instruction:
            # The feedforward this step's action used (reset envs have none).
            targets += self._a_ff[:, hk] * self._scale[hk]
        s.instruction_targets[r] = targets[r]
        if ids is None:
            self._avg_force = avg_force
        else:
            self._avg_force[r] = avg_force[r]

    def _terminations(self, finite: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cfg, s = self.config, self.state
        tilted = s.projected_gravity[:, 2] > cfg.tilt_termination
        self.tilt_steps = np.where(tilted, self.tilt_steps + 1, 0)
        fell = self.tilt_steps * cfg.dt >= cfg.tilt_time
        contact = s.penalised_contact[:, self._termination_contacts]
        hard = contact.max(axis=1) > cfg.contact_termination
        low = s.base_height < cfg.min_base_height
        time_out = self.episode_step >= cfg.max_episode_steps
        done = fell | hard | low | time_out | ~finite
        return done, time_out & ~(fell | hard | low)

    # --- observations --------------------------------------------------------------------
    def observations(self, avg_force: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """``{"policy": actor obs, "critic": privileged obs}`` for the current state."""
        s = self.state
        force = self._avg_force if avg_force is None else avg_force
        terms = raw_terms(s, force, self._scan_heights)
        noise = self.config.observation_noise
        # The actor reads a randomly tilted IMU (Table III "IMU offset"); the critic the truth.
        actor_terms = dict(terms)
        for name in ("base_ang_vel", "projected_gravity"):
            actor_terms[name] = self.randomizer.imu(terms[name])
        rng = self.rng if noise > 0 else None
        return {
            "policy": assemble(self.actor_layout, actor_terms, rng, noise),
            "critic": assemble(self.critic_layout, terms),
        }

    def physics_only_step(self) -> None:
        """One policy step of physics alone (same batch and controls): the benchmark baseline."""
        self.batch.step(nstep=self.config.decimation, stage=mujoco.mjtStage.mjSTAGE_VEL)


#: The step height the optimized instruction is planned for by default [m] (Tron1's; a smaller
#: robot's is scaled to its wheel, :func:`learning.robot_settings.design_step_for_robot`).
DESIGN_STEP = 0.15


def config_for_robot(spec: RobotSpec, config: EnvConfig) -> EnvConfig:
    """``config`` with the robot's rewards (:meth:`RewardConfig.for_robot`) where it has none.

    ``EnvConfig.rewards`` left at ``None`` means the robot's; a config that gives rewards (a
    user's, or a saved run's recorded values) keeps them as given.
    """
    if config.rewards is not None:
        return config
    return dataclasses.replace(config, rewards=RewardConfig.for_robot(spec))


def _check_rewards(config: EnvConfig, layout: names.JointLayout) -> None:
    """The rewards' joint limits are one per leg joint of the robot's layout.

    Raises:
        InvalidValueError: ``rewards.leg_lower`` has another count (e.g. a LimX robot's config
            on a hip-knee-wheel robot).
    """
    assert config.rewards is not None
    legs = len(layout.leg_joint_names)
    if len(config.rewards.leg_lower) != legs:
        raise InvalidValueError(
            "rewards.leg_lower",
            config.rewards.leg_lower,
            f"{legs} values, one per leg joint of the robot ({', '.join(layout.leg_joint_names)})",
            "leave EnvConfig.rewards unset (the robot's) or use RewardConfig.for_robot(spec)",
        )


def lift_duration(config: EnvConfig) -> float:
    """How long one lift lasts [s]: the trigger's, or the periodic schedule's without trigger."""
    schedule = config.trigger if config.use_trigger else config.periodic
    return schedule.lift_duration


def _checked_instructions(
    config: EnvConfig, instructions: dict[str, Instruction] | None
) -> dict[str, Instruction]:
    """The instructions an env of ``config`` plays: both legs, as long as a lift.

    Raises:
        InvalidValueError: ``config.use_instruction`` and a leg has none, or an instruction
            lasts another number of policy steps than the lift that plays it.
    """
    if not config.use_instruction:
        return instructions or {}
    if not instructions or set(instructions) != set(names.SIDES):
        raise InvalidValueError(
            "instructions",
            None if not instructions else sorted(instructions),
            '{"L": Instruction, "R": Instruction}',
            "pass instructions or set use_instruction=False",
        )
    lift, dt = lift_duration(config), config.dt
    field = "trigger.lift_duration" if config.use_trigger else "periodic.lift_duration"
    for side, instruction in instructions.items():
        if round(instruction.duration / dt) != round(lift / dt):
            raise InvalidValueError(
                f"instructions[{side!r}].duration",
                instruction.duration,
                f"the lift's {lift:g} s ({field}), to a policy step of {dt:g} s",
                f"plan the instruction for {lift:g} s or set {field}={instruction.duration:g}",
            )
    return instructions


def make_env(
    spec: RobotSpec,
    config: EnvConfig | None = None,
    instruction: str | Instruction = "optimized",
    design_step_height: float = DESIGN_STEP,
    cosine_lift: float = PAPER_LIFT_HEIGHT,
) -> ClimbEnv:
    """An env with instructions for both legs (:func:`build_instructions`)."""
    cfg = config or EnvConfig()
    both = build_instructions(spec, cfg, instruction, design_step_height, cosine_lift)
    return ClimbEnv(spec, cfg, both)


def build_instructions(
    spec: RobotSpec,
    config: EnvConfig,
    instruction: str | Instruction = "optimized",
    design_step_height: float = DESIGN_STEP,
    cosine_lift: float = PAPER_LIFT_HEIGHT,
) -> dict[str, Instruction]:
    """The instructions of both legs an env of ``config`` plays.

    ``"optimized"`` is planned for ``design_step_height`` at the commands' mean speed, on
    Tron1's 0.30 m tread scaled to the robot (``SizeRatios.tread``; a preset's unchanged);
    ``"cosine"`` is the paper's, its amplitude lifting the wheel ``cosine_lift`` at its peak
    (the paper's 10 cm by default, whatever the robot); both last one lift
    (:func:`lift_duration`). An ``Instruction`` for one leg is mirrored onto the other by the
    legs' lift signs.

    Raises:
        InvalidValueError: ``instruction`` is none of those, the optimized plan fails its own
            check (a plan that fails is never trained on), or the leg cannot lift its wheel
            ``cosine_lift``.
    """
    from controllers.instruction_builders import cosine_instruction, default_amplitude
    from controllers.lift_optimizer import LiftPlanner, LiftProblem
    from learning.robot_settings import lift_margin_for_robot, size_ratios
    from models.leg import leg_from_spec

    speed = float(np.mean(config.commands.vx))
    duration = lift_duration(config)
    instructions: dict[str, Instruction] = {}
    for side in names.SIDES:
        if instruction == "cosine":
            leg = leg_from_spec(spec, side)
            try:
                amplitude = default_amplitude(leg, cosine_lift)
            except InvalidValueError as exc:
                raise InvalidValueError(
                    "instruction.cosine_lift",
                    cosine_lift,
                    f"a peak wheel rise {spec.name}'s {side} leg reaches ({exc.valid})",
                    "lower instruction.cosine_lift",
                ) from None
            instructions[side] = cosine_instruction(
                leg,
                amplitude=amplitude,
                step_height=design_step_height,
                speed=speed,
                period=duration,
                robot=spec.name,
                side=side,
            )
        elif instruction == "optimized":
            planner = LiftPlanner.for_robot(spec, side)
            tread = size_ratios(spec).tread(LiftProblem.tread)  # Tron1's 0.30 m, scaled
            margin = lift_margin_for_robot(spec, LiftProblem.margin)  # Tron1's 4 cm, scaled
            problem = LiftProblem(
                design_step_height, tread, speed=speed, duration=duration, margin=margin
            )
            result = planner.solve(problem)  # retries a failure from other initial points
            if not result.success:  # never train on a plan that fails its own check
                low = min(0.01, design_step_height / 2)
                highest = _highest_plannable_design_step(spec, problem, low, {side: planner})
                fix = (
                    f"no step from {low:g} m up is plannable for "
                    f"both legs at {speed:g} m/s; set instruction.source=cosine"
                    if highest is None
                    else f"highest plannable for both legs: {highest:g} m at {speed:g} m/s; set "
                    f"instruction.design_step={highest:g} or instruction.source=cosine"
                )
                raise InvalidValueError(
                    "instruction.design_step",
                    design_step_height,
                    f"a step the optimizer can plan for {spec.name}'s {side} leg at "
                    f"{speed:g} m/s (IPOPT: {result.status}, constraints checked)",
                    fix,
                )
            instructions[side] = result.instruction
        elif isinstance(instruction, Instruction):
            instructions[side] = _for_side(instruction, spec, side)
        else:
            raise InvalidValueError("instruction", instruction, '"optimized", "cosine" or a file')
    return instructions


def _highest_plannable_design_step(
    spec: RobotSpec, problem: LiftProblem, low: float, planners: dict[str, LiftPlanner]
) -> float | None:
    """The highest design step [m] in ``[low, problem.step_height]`` both legs plan, or ``None``.

    What :func:`build_instructions` names when the design step fails: a bisection
    (:func:`controllers.instruction_builders.highest_step`, 1 mm) over heights rounded to
    0.1 mm, each solved cold on both legs as a new env's planners solve it, so the height it
    returns plans when given as the design step. ``planners`` are reused (their NLPs are
    built), the other leg's is made. The hobby biped (tests/fixtures/hobby_biped.urdf) at its
    0.29 m/s: 0.0235 m against its 0.0354 m default (1.2 wheel radii), the whole refusal 6.7 s
    of CPU time, the bisection about 4.5 s of it (2026-12-24).
    """
    from controllers.instruction_builders import highest_step
    from controllers.lift_optimizer import LiftPlanner

    legs = {side: planners.get(side) or LiftPlanner.for_robot(spec, side) for side in names.SIDES}

    def plannable(height: float) -> bool:
        trial = dataclasses.replace(problem, step_height=round(height, 4))
        return all(leg.solve(trial, warm=False).success for leg in legs.values())

    highest = highest_step(plannable, low, problem.step_height, tolerance=0.001)
    return None if highest is None else round(highest, 4)


def _for_side(instruction: Instruction, spec: RobotSpec, side: str) -> Instruction:
    """The same lift on ``side``: offsets scaled by the ratio of the legs' lift signs."""
    from models.leg import leg_from_spec

    if instruction.leg == side:
        return instruction
    own = leg_from_spec(spec, instruction.leg).lift_signs()  # type: ignore[arg-type]
    other = leg_from_spec(spec, side).lift_signs()  # type: ignore[arg-type]
    sh, sk = other[0] * own[0], other[1] * own[1]
    assert instruction.hip_target is not None and instruction.knee_target is not None
    return dataclasses.replace(
        instruction,
        leg=side,
        joints={k: names.joint_name(k, side) for k in ("hip", "knee", "wheel")},  # type: ignore[arg-type]
        hip=sh * instruction.hip,
        knee=sk * instruction.knee,
        q_hip=sh * instruction.q_hip,
        q_knee=sk * instruction.q_knee,
        hip_target=sh * instruction.hip_target,
        knee_target=sk * instruction.knee_target,
    )
