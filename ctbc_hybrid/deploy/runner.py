"""The deploy runner: an exported policy run in plain MuJoCo from its files alone.

The reference for anyone porting the controller to a robot: it reads ``deploy.json``
(``ctbc-deploy/2``, written by ``ctbc export``) and its ONNX files, and a scene MJCF (``ctbc model
export --stairs``), and imports nothing but numpy, onnxruntime, mujoco and the standard library:
no code of the training library (``learning``, ``controllers``, ``models``). One control step
(:meth:`Controller.step`), in the contract's words:

1. the estimator reads the history (whole frames, oldest first) and the actor the observation and
   the estimate; the fused action is ``a = k_fb clip(a_pi) + k_ff a_ff``, ``a_ff`` the
   instruction table of each lifting leg at its lift time (linear, 0 before, the last value
   held after, faded over ``release_s`` once the lift is over);
2. targets ``q_default + scale a`` (position joints), ``scale a`` (velocity joints), held over
   the ``decimation`` physics steps, the previous step's for the first
   ``actuation_delay_physics_steps`` of them; the PD law at every physics step (the scene's
   position / velocity servos, or the runner's own torque on motor actuators);
3. the trigger reads the wheels' horizontal normal contact forces of the last physics step and
   starts lifts by its rule set (window, threshold, arming, tie-break, support, refractory);
4. the command generator (heading error, gain, clip), the observation terms, the history push.

Every problem with the input (another format version, a missing file or key, an ONNX file of
another contract, a scene whose joints or sensors do not match) raises :class:`DeployError`, one
line naming what differs.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

#: The one ``deploy.json`` format this runner reads.
DEPLOY_FORMAT = "ctbc-deploy/2"
#: The scene format tag (MJCF text field ``ctbc_scene``).
SCENE_FORMAT = "ctbc-scene/1"
DEPLOY_JSON = "deploy.json"


class DeployError(ValueError):
    """Bad runner input: a deploy folder or scene that does not match the contract (one line)."""


def _get(record: dict[str, Any], path: str) -> Any:
    """``record["a"]["b"]`` for ``path == "a.b"``; a missing key raises :class:`DeployError`."""
    value: Any = record
    for key in path.split("."):
        if not isinstance(value, dict) or key not in value:
            raise DeployError(f"deploy.json has no {path!r}: not a complete {DEPLOY_FORMAT} file")
        value = value[key]
    return value


def contract_hash(record: dict[str, Any]) -> str:
    """SHA-256 of the record's canonical JSON (sorted keys), ``contract_sha256`` left out."""
    body = {k: v for k, v in record.items() if k != "contract_sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class Deploy:
    """A deploy folder, read and checked: the contract and its ONNX sessions.

    Attributes:
        path: The folder.
        record: ``deploy.json``.
        actor: onnxruntime session of ``actor.onnx``.
        estimator: Session of ``estimator.onnx`` (None without estimator).
    """

    path: Path
    record: dict[str, Any]
    actor: Any
    estimator: Any | None

    @classmethod
    def load(cls, path: str | Path) -> Deploy:
        """Read ``path/deploy.json`` and its ONNX files; check format, hash and metadata.

        Raises:
            DeployError: No folder or file, not JSON, another format, an edited file, an ONNX
                file that belongs to another contract.
        """
        import onnxruntime as ort

        path = Path(path)
        file = path / DEPLOY_JSON
        if not path.is_dir():
            raise DeployError(f"--deploy {path}: no such folder (write one with ctbc export)")
        if not file.is_file():
            raise DeployError(f"--deploy {path}: missing {DEPLOY_JSON} (write it with ctbc export)")
        try:
            record = json.loads(file.read_text())
        except json.JSONDecodeError as exc:
            raise DeployError(f"{file}: not JSON ({exc})") from None
        found = record.get("format") if isinstance(record, dict) else None
        if found != DEPLOY_FORMAT:
            raise DeployError(
                f"{file}: format {found!r}, this runner reads {DEPLOY_FORMAT!r}; re-export the "
                "policy with ctbc export"
            )
        stated, actual = record.get("contract_sha256"), contract_hash(record)
        if stated != actual:
            raise DeployError(
                f"{file}: contract_sha256 {str(stated)[:12]}... does not match its content "
                f"({actual[:12]}...): the file was edited after export"
            )
        sessions: dict[str, Any] = {}
        for key, spec in _get(record, "onnx").items():
            onnx_file = path / _get(spec, "file")
            if not onnx_file.is_file():
                raise DeployError(
                    f"--deploy {path}: missing {onnx_file.name} (deploy.json onnx.{key})"
                )
            session = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"])
            meta = session.get_modelmeta().custom_metadata_map
            theirs = meta.get("ctbc_contract_sha256")
            if theirs != stated:
                raise DeployError(
                    f"{onnx_file.name}: contract hash {str(theirs)[:12]}... is not deploy.json's "
                    f"{str(stated)[:12]}...: the network belongs to another export"
                )
            sessions[key] = session
        if "actor" not in sessions:
            raise DeployError(f"{file}: no onnx.actor")
        if bool(record.get("history")) != ("estimator" in sessions):
            raise DeployError(f"{file}: history and onnx.estimator must come together")
        return cls(path, record, sessions["actor"], sessions.get("estimator"))


def _address(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str, what: str) -> int:
    """The sensordata address of sensor ``name``.

    Raises:
        DeployError: The model has no such sensor.
    """
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        raise DeployError(f"the scene: no {what} {name!r}")
    return int(model.sensor_adr[i])


@dataclass(frozen=True)
class Trial:
    """A scene's staircase and trial rules (its ``custom`` fields)."""

    height: float
    tread: float
    start_x: float
    step_count: int
    width: float
    platform_length: float
    time_limit: float
    pass_margin: float
    tilt_termination: float
    tilt_time: float
    contact_termination: float
    min_base_height: float
    termination_sensors: tuple[str, ...]

    @classmethod
    def from_model(cls, model: mujoco.MjModel, scene: str = "the scene") -> Trial:
        """Read the fields ``ctbc model export --stairs`` writes.

        Raises:
            DeployError: A field is missing or of another scene format.
        """

        def field(kind: str, name: str) -> Any:
            obj = mujoco.mjtObj.mjOBJ_NUMERIC if kind == "numeric" else mujoco.mjtObj.mjOBJ_TEXT
            i = mujoco.mj_name2id(model, obj, name)
            if i < 0:
                raise DeployError(
                    f"{scene}: no custom {kind} {name!r}; write the scene with ctbc model export "
                    "--stairs"
                )
            if kind == "numeric":
                adr, size = model.numeric_adr[i], model.numeric_size[i]
                return model.numeric_data[adr : adr + size]
            adr, size = model.text_adr[i], model.text_size[i]
            return bytes(model.text_data[adr : adr + size - 1]).decode()

        tag = field("text", "ctbc_scene")
        if tag != SCENE_FORMAT:
            raise DeployError(f"{scene}: scene format {tag!r}, this runner reads {SCENE_FORMAT!r}")
        stairs, trial = field("numeric", "ctbc_stairs"), field("numeric", "ctbc_trial")
        if len(stairs) != 6 or len(trial) != 6:
            raise DeployError(f"{scene}: ctbc_stairs and ctbc_trial need 6 numbers each")
        sensors = tuple(s for s in field("text", "ctbc_termination_sensors").split(",") if s)
        h, tread, start, count, width, platform = (float(v) for v in stairs)
        limit, margin, tilt, tilt_time, contact, low = (float(v) for v in trial)
        return cls(
            h, tread, start, round(count), width, platform,
            limit, margin, tilt, tilt_time, contact, low, sensors,
        )  # fmt: skip

    def outcome(
        self, controller: Controller, data: mujoco.MjData, tilt_steps: int
    ) -> tuple[str, int]:
        """How a trial stands after a control step: ``""`` (going on) or how it ended.

        ``ctbc eval``'s order: success (the base past the top edge by the margin, within the
        width) first, then a termination: ``"non-finite"``, ``"fell"`` (projected gravity z above
        the tilt termination for the tilt time; ``tilt_steps`` counts it, returned updated),
        ``"contact"`` (a termination sensor's net force above the contact termination), ``"low"``
        (the base lower than ``min_base_height`` above the terrain).

        Raises:
            DeployError: A termination sensor the scene lacks.
        """
        model, bq = controller.model, controller._base_q
        x, y, z = data.qpos[bq : bq + 3]
        if x > self.top_edge + self.pass_margin and abs(y) <= self.width / 2:
            return "success", tilt_steps
        if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
            return "non-finite", tilt_steps
        _, qx, qy, _ = data.qpos[bq + 3 : bq + 7]
        gravity_z = -(1.0 - 2.0 * (qx * qx + qy * qy))
        tilt_steps = tilt_steps + 1 if gravity_z > self.tilt_termination else 0
        if tilt_steps * controller.dt >= self.tilt_time:
            return "fell", tilt_steps
        for name in self.termination_sensors:
            adr = _address(model, mujoco.mjtObj.mjOBJ_SENSOR, name, "termination sensor")
            if np.linalg.norm(data.sensordata[adr : adr + 3]) > self.contact_termination:
                return "contact", tilt_steps
        if z - self.terrain_height(x, y) < self.min_base_height:
            return "low", tilt_steps
        return "", tilt_steps

    @property
    def top_edge(self) -> float:
        """The last riser's x [m]."""
        return self.start_x + (self.step_count - 1) * self.tread

    def terrain_height(self, x: float, y: float) -> float:
        """Height of the stairs (or the floor) at world (x, y) [m]."""
        end = self.top_edge + self.platform_length
        if abs(y) > self.width / 2 or not self.start_x <= x <= end:
            return 0.0
        level = min(max(math.floor((x - self.start_x) / self.tread) + 1.0, 0.0), self.step_count)
        return level * self.height


@dataclass
class _Trigger:
    """The lift scheduler of one robot, by ``deploy.json``'s ``trigger`` rules (2 legs)."""

    rules: dict[str, Any]
    dt: float
    k: int = 0
    phase: np.ndarray = field(default_factory=lambda: np.full(2, -1, np.int64))
    frames_on: np.ndarray = field(default_factory=lambda: np.zeros(2, np.int64))
    follow_due: np.ndarray = field(default_factory=lambda: np.full(2, -1, np.int64))
    started: np.ndarray = field(default_factory=lambda: np.zeros(2, bool))

    def __post_init__(self) -> None:
        r = self.rules
        self.kind = _get(r, "kind")
        if self.kind not in ("contact", "periodic"):
            raise DeployError(f"deploy.json trigger.kind {self.kind!r}: not contact or periodic")
        self.lift = int(_get(r, "lift_steps"))
        self.busy = self.lift + int(_get(r, "refractory_steps"))
        if self.kind == "contact":
            for key, supported in (
                ("window_rule", "all"),
                ("frames_before_reset", "not_over"),
                ("during_other_lift", "retry"),
                ("refractory_start", "lift_end"),
                ("tie_break.rule", "larger_force_this_frame"),
            ):
                if _get(r, key) != supported:
                    raise DeployError(
                        f"deploy.json trigger.{key} {_get(r, key)!r}: this runner "
                        f"implements {supported!r}"
                    )
            self.compare = _get(r, "compare")
            self.left_on_tie = _get(r, "tie_break.equal") == "left"
            self.threshold = float(_get(r, "threshold_n"))
            self.window = int(_get(r, "window_frames"))
            self.arm = int(_get(r, "arm_delay_steps"))
            follow = _get(r, "follow_delay_steps")
            self.follow = None if follow is None else int(follow)
        else:
            self.period, self.first = int(_get(r, "period_steps")), int(_get(r, "first_step"))
            self.first_leg = int(_get(r, "first_leg"))

    def reset(self) -> None:
        """Forget the window, lifts and pending follows (a reset)."""
        self.k = 0
        self.phase[:] = -1
        self.frames_on[:] = 0
        self.follow_due[:] = -1
        self.started[:] = False

    def lifting(self) -> np.ndarray:
        """(2,) bool: the leg is lifting."""
        return (self.phase >= 0) & (self.phase < self.lift)

    def step(self, force: np.ndarray) -> None:
        """One control step's frame of horizontal forces (2,) [N]; starts lifts."""
        self.k += 1
        self.phase[self.phase >= 0] += 1
        self.phase[self.phase >= self.busy] = -1
        if self.kind == "periodic":
            k = self.k - self.first
            due = k >= 0 and k % self.period == 0
            start = np.zeros(2, bool)
            if due:
                start[(self.first_leg + k // self.period) % 2] = True
            self._start(start)
            return
        self.follow_due[self.follow_due > 0] -= 1
        force = np.where(np.isfinite(force), force, -np.inf)
        over = force >= self.threshold if self.compare == ">=" else force > self.threshold
        self.frames_on[:] = np.where(over, np.minimum(self.frames_on + 1, self.window), 0)
        stable = self.frames_on >= self.window
        idle = self.phase < 0
        candidate = stable & idle & (self.k >= self.arm) & ~self.lifting()[::-1]
        trigger = candidate.copy()
        if candidate.all():
            if force[1] > force[0] or (force[1] == force[0] and not self.left_on_tie):
                trigger[0] = False
            else:
                trigger[1] = False
        start = trigger
        if self.follow is not None:
            self.follow_due[trigger] = -1
            self.follow_due[trigger[::-1]] = self.follow
            follow = (self.follow_due == 0) & idle & ~trigger
            self.follow_due[follow] = -1
            start = trigger | follow
        self._start(start)

    def _start(self, start: np.ndarray) -> None:
        self.phase[start] = 0
        self.started[:] = start


@dataclass
class StepRecord:
    """What one control step did (the comparison with the env reads these).

    Attributes:
        obs: The observation the actor read (float32).
        actions: The actor's raw output ``a_pi``.
        fused: The fused action ``a``.
        torques: Joint torques at the last physics step [N m], joint order.
        started: (2,) bool, lifts the trigger started after this step's physics.
    """

    obs: np.ndarray
    actions: np.ndarray
    fused: np.ndarray
    torques: np.ndarray
    started: np.ndarray


class Controller:
    """The whole deployed controller of one robot in a MuJoCo model, by the contract."""

    def __init__(self, deploy: Deploy, model: mujoco.MjModel, scene: str = "the scene") -> None:
        """Bind the contract to the model's joints, actuators and sensors.

        Raises:
            DeployError: The scene's joints, actuators, sensors or physics step do not match.
        """
        self.deploy, self.model = deploy, model
        rec = deploy.record
        joints = _get(rec, "joints")
        self.joint_names = [j["name"] for j in joints]
        order = _get(rec, "actions.order")
        if order != self.joint_names:
            raise DeployError(
                f"deploy.json actions.order {order} is not joints' {self.joint_names}"
            )
        self._bind_joints(model, scene)
        self.position = np.array([j["control"] == "position" for j in joints])
        self.default = np.array([j["default_position_rad"] for j in joints], dtype=float)
        self.kp = np.array([j["kp"] for j in joints], dtype=float)
        self.kd = np.array([j["kd"] for j in joints], dtype=float)
        self.scale = np.array([j["action_scale"] for j in joints], dtype=float)
        self.torque_limit = np.array([j["torque_limit_nm"] for j in joints], dtype=float)
        self.observed = np.array([j["observed_position"] for j in joints])
        self._bind_actuators(model, scene)
        self.dt = float(_get(rec, "control.dt_s"))
        self.decimation = int(_get(rec, "control.decimation"))
        sim_dt = float(_get(rec, "control.sim_dt_s"))
        if not math.isclose(model.opt.timestep, sim_dt, rel_tol=1e-9):
            raise DeployError(
                f"{scene}: timestep {model.opt.timestep:g} s, deploy.json control.sim_dt_s "
                f"{sim_dt:g} s"
            )
        self.delay = int(_get(rec, "latency.actuation_delay_physics_steps"))
        self.clip = float(_get(rec, "actions.policy_clip"))
        self.k_fb, self.k_ff = float(_get(rec, "actions.k_fb")), float(_get(rec, "actions.k_ff"))
        self.commands_rule = _get(rec, "commands")
        self.terms = _get(rec, "observation.terms")
        self.obs_size = int(_get(rec, "observation.size"))
        known = {"base_ang_vel", "projected_gravity", "leg_joint_pos", "joint_vel",
                 "last_actions", "commands"}  # fmt: skip
        for term in self.terms:
            if term["name"] not in known:
                raise DeployError(f"deploy.json observation term {term['name']!r} is unknown here")
        history = rec.get("history")
        self.history_length = int(history["length"]) if history else 0
        if history and history.get("flatten") != "whole_frames_oldest_first":
            raise DeployError(f"deploy.json history.flatten {history.get('flatten')!r} unknown")
        self.trigger = _Trigger(_get(rec, "trigger"), self.dt)
        self._bind_sensors(model, scene)
        self.instruction = rec.get("instruction")
        if self.instruction:
            ins = self.instruction
            if ins["interpolation"] != "linear" or ins["after_end"] != "hold_last":
                raise DeployError("deploy.json instruction: only linear with hold_last is known")
            index = {n: i for i, n in enumerate(self.joint_names)}
            self.legs = []
            for side in _get(rec, "trigger.legs"):
                leg = _get(ins, f"legs.{side}")
                self.legs.append(
                    (
                        index[leg["hip_joint"]],
                        index[leg["knee_joint"]],
                        np.asarray(leg["t_s"], dtype=float),
                        np.asarray(leg["hip_target_offset_rad"], dtype=float),
                        np.asarray(leg["knee_target_offset_rad"], dtype=float),
                    )
                )
        self.commands = np.zeros(3)
        self.fused = np.zeros(len(joints))
        self.targets = np.zeros(len(joints))
        self.frames = np.zeros((self.history_length, self.obs_size), dtype=np.float32)
        self.obs = np.zeros(self.obs_size, dtype=np.float32)

    # --- binding -----------------------------------------------------------------------------
    def _bind_joints(self, model: mujoco.MjModel, scene: str) -> None:
        hinge = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        by_joint = int(mujoco.mjtTrn.mjTRN_JOINT)
        actuated = [
            model.joint(model.actuator_trnid[a, 0]).name
            for a in range(model.nu)
            if int(model.actuator_trntype[a]) == by_joint
        ]
        scene_joints = [
            model.joint(j).name for j in range(model.njnt) if int(model.jnt_type[j]) in hinge
        ]
        missing = [n for n in self.joint_names if n not in scene_joints]
        extra = [n for n in actuated if n not in self.joint_names]
        if missing or extra:
            raise DeployError(
                f"{scene}: joints differ from deploy.json's order {self.joint_names}: "
                f"missing {missing}, actuated but not in deploy.json {extra}"
            )
        self._qadr = np.array([model.joint(n).qposadr[0] for n in self.joint_names])
        self._vadr = np.array([model.joint(n).dofadr[0] for n in self.joint_names])
        base = _get(self.deploy.record, "base.free_joint")
        try:
            free = model.joint(base)
        except KeyError:
            raise DeployError(
                f"{scene}: no free joint {base!r} (deploy.json base.free_joint)"
            ) from None
        self._base_q, self._base_v = int(free.qposadr[0]), int(free.dofadr[0])

    def _bind_actuators(self, model: mujoco.MjModel, scene: str) -> None:
        by_joint = {model.joint(model.actuator_trnid[a, 0]).name: a for a in range(model.nu)}
        missing = [n for n in self.joint_names if n not in by_joint]
        if missing:
            raise DeployError(f"{scene}: no actuator on {missing}")
        self._act = np.array([by_joint[n] for n in self.joint_names])
        gain, bias = model.actuator_gainprm[self._act], model.actuator_biasprm[self._act]
        motor = (bias[:, 1] == 0) & (bias[:, 2] == 0) & (gain[:, 0] == 1)
        if motor.all():
            self.servo = False
            return
        # Servos: position (gain kp, bias -kp, -kd) and velocity (gain kd, bias 0, -kd).
        want_gain = np.where(self.position, self.kp, self.kd)
        ok = np.isclose(gain[:, 0], want_gain) & np.isclose(bias[:, 1], -self.kp)
        ok &= np.isclose(bias[:, 2], -self.kd)
        if not ok.all():
            bad = [n for n, good in zip(self.joint_names, ok, strict=True) if not good]
            raise DeployError(
                f"{scene}: actuators of {bad} are neither motors nor the PD servos "
                "deploy.json's kp/kd give"
            )
        self.servo = True

    def _bind_sensors(self, model: mujoco.MjModel, scene: str) -> None:
        if self.trigger.kind != "contact":
            return
        force = _get(self.deploy.record, "trigger.force")
        self._contacts = int(force["contacts"])
        self._force_adr = []
        for side in _get(self.deploy.record, "trigger.legs"):
            name = force["mujoco_sensor"][side]
            try:
                sensor = model.sensor(name)
            except KeyError:
                raise DeployError(
                    f"{scene}: no sensor {name!r} (deploy.json trigger.force)"
                ) from None
            if sensor.dim[0] != 6 * self._contacts:
                raise DeployError(
                    f"{scene}: sensor {name!r} holds {sensor.dim[0]} values, "
                    f"not 6 x {self._contacts} contacts"
                )
            self._force_adr.append(int(sensor.adr[0]))

    # --- the loop ----------------------------------------------------------------------------
    def reset(self, data: mujoco.MjData) -> np.ndarray:
        """Start a trial from ``data``'s state (forward-computed): returns the first observation."""
        self.trigger.reset()
        self.fused[:] = 0.0
        self.targets[:] = np.where(self.position, self.default, 0.0)
        self._update_commands(data)
        self.obs = self.observe(data)
        self.frames[:] = self.obs
        return self.obs

    def _update_commands(self, data: mujoco.MjData) -> None:
        rule = self.commands_rule
        self.commands[0], self.commands[1] = rule["vx_mps"], rule["vy_mps"]
        if rule["mode"] == "heading":
            w, x, y, z = data.qpos[self._base_q + 3 : self._base_q + 7]
            yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            error = float(np.angle(np.exp(1j * (rule["heading_rad"] - yaw))))
            lo, hi = rule["yaw_rate_clip_rad_s"]
            self.commands[2] = min(max(rule["heading_gain_per_s"] * error, lo), hi)
        else:
            self.commands[2] = rule["yaw_rate_rad_s"]

    def observe(self, data: mujoco.MjData) -> np.ndarray:
        """The observation vector (float32) of ``data``'s state."""
        quat = data.qpos[self._base_q + 3 : self._base_q + 7]
        w, u = quat[0], quat[1:]
        down = np.array([0.0, 0.0, -1.0])
        t = 2.0 * np.cross(u, down)
        gravity = down - w * t + np.cross(u, t)
        q, qd = data.qpos[self._qadr], data.qvel[self._vadr]
        values = {
            "base_ang_vel": data.qvel[self._base_v + 3 : self._base_v + 6],
            "projected_gravity": gravity,
            "leg_joint_pos": (q - self.default)[self.observed],
            "joint_vel": qd,
            "last_actions": self.fused,
            "commands": self.commands,
        }
        obs = np.empty(self.obs_size, dtype=np.float32)
        for term in self.terms:
            start, stop = term["slice"]
            obs[start:stop] = values[term["name"]] * np.asarray(term["scale"])
        return obs

    def feedforward(self) -> np.ndarray:
        """``a_ff`` (joints,) in action units from the lifts in progress."""
        a_ff = np.zeros(len(self.joint_names))
        if not self.instruction:
            return a_ff
        trig, release = self.trigger, float(self.instruction["release_s"])
        lift_s = float(self.instruction["lift_duration_s"])
        for leg, (hip, knee, ts, hips, knees) in enumerate(self.legs):
            phase = trig.phase[leg]
            if release > 0:
                time = phase * self.dt if phase >= 0 else -1.0
                weight = min(max(1.0 - (time - lift_s) / release, 0.0), 1.0) if time >= 0 else 0.0
            else:
                lifting = 0 <= phase < trig.lift
                time, weight = (phase * self.dt, 1.0) if lifting else (-1.0, 0.0)
            a_ff[hip] = (
                weight * np.interp(time, ts, hips, left=0.0, right=hips[-1]) / self.scale[hip]
            )
            a_ff[knee] = (
                weight * np.interp(time, ts, knees, left=0.0, right=knees[-1]) / self.scale[knee]
            )
        return a_ff

    def act(self) -> np.ndarray:
        """The actor's raw action ``a_pi`` for the current observation and history."""
        feed = {"obs": self.obs[None, :]}
        if self.deploy.estimator is not None:
            history = self.frames.reshape(1, -1)
            (estimate,) = self.deploy.estimator.run(None, {"history": history})
            feed["velocity_estimate"] = estimate
        (actions,) = self.deploy.actor.run(None, feed)
        return np.asarray(actions[0], dtype=float)

    def step(self, data: mujoco.MjData, actions: np.ndarray | None = None) -> StepRecord:
        """One control step on ``data`` (``actions``: a_pi to use instead of the actor's)."""
        a_pi = self.act() if actions is None else np.asarray(actions, dtype=float)
        a = self.k_fb * np.clip(a_pi, -self.clip, self.clip) + self.k_ff * self.feedforward()
        previous = self.targets
        self.targets = np.where(self.position, self.default + self.scale * a, self.scale * a)
        self.fused = a
        for j in range(self.decimation):
            target = previous if j < self.delay else self.targets
            if self.servo:
                data.ctrl[self._act] = target
            else:
                q, qd = data.qpos[self._qadr], data.qvel[self._vadr]
                tau = np.where(
                    self.position, self.kp * (target - q) - self.kd * qd, self.kd * (target - qd)
                )
                data.ctrl[self._act] = np.clip(tau, -self.torque_limit, self.torque_limit)
            mujoco.mj_step(self.model, data)
        finite = bool(np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all())
        self.trigger.step(self.wheel_forces(data) if finite else np.zeros(2))
        self._update_commands(data)
        self.obs = self.observe(data)
        if self.history_length:
            self.frames[:-1] = self.frames[1:]
            self.frames[-1] = self.obs
        torques = np.array(data.actuator_force[self._act])
        return StepRecord(self.obs.copy(), a_pi, a.copy(), torques, self.trigger.started.copy())

    def wheel_forces(self, data: mujoco.MjData) -> np.ndarray:
        """The trigger's input (2,) [N]: each wheel's horizontal normal contact force."""
        if self.trigger.kind != "contact":
            return np.zeros(2)
        out = np.zeros(2)
        for leg, adr in enumerate(self._force_adr):
            values = data.sensordata[adr : adr + 6 * self._contacts].reshape(self._contacts, 6)
            out[leg] = float((np.abs(values[:, 0]) * np.hypot(values[:, 3], values[:, 4])).sum())
        return out


@dataclass
class Episode:
    """One trial's outcome.

    Attributes:
        success: The base passed the top edge by the margin, within the stairs' width.
        outcome: ``"success"``, ``"fell"``, ``"contact"``, ``"low"``, ``"non-finite"`` or
            ``"time-out"``.
        steps: Control steps taken.
        vx: Commanded forward speed [m/s].
        lift_steps: Control steps (1-based) at which each leg's lifts started.
        records: Every step's :class:`StepRecord` (with ``keep_records``).
    """

    success: bool
    outcome: str
    steps: int
    vx: float
    lift_steps: dict[str, list[int]]
    records: list[StepRecord] = field(default_factory=list)


def load_scene(path: str | Path) -> mujoco.MjModel:
    """The scene MJCF as a model.

    Raises:
        DeployError: No such file, or MuJoCo cannot load it.
    """
    path = Path(path)
    if not path.is_file():
        raise DeployError(
            f"--scene {path}: no such file (write it with ctbc model export --stairs)"
        )
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise DeployError(
            f"--scene {path}: MuJoCo cannot load it ({str(exc).splitlines()[0]})"
        ) from None


def run_episode(
    controller: Controller,
    trial: Trial,
    vx: float | None = None,
    keep_records: bool = False,
) -> Episode:
    """One trial from the scene's ``home`` keyframe: until success, a termination or time-out."""
    model = controller.model
    data = mujoco.MjData(model)
    key = model.key("home").id if model.nkey else None
    if key is None:
        mujoco.mj_resetData(model, data)
    else:
        mujoco.mj_resetDataKeyframe(model, data, key)
    mujoco.mj_forward(model, data)
    if vx is not None:
        controller.commands_rule = dict(controller.commands_rule, vx_mps=float(vx))
    controller.reset(data)
    steps = round(trial.time_limit / controller.dt)
    tilt_steps, outcome = 0, "time-out"
    lifts: dict[str, list[int]] = {side: [] for side in controller.deploy.record["trigger"]["legs"]}
    records = []
    for k in range(1, steps + 1):
        record = controller.step(data)
        if keep_records:
            records.append(record)
        for leg, side in enumerate(lifts):
            if record.started[leg]:
                lifts[side].append(k)
        end, tilt_steps = trial.outcome(controller, data, tilt_steps)
        if end:
            outcome = end
            break
    vx_used = float(controller.commands_rule["vx_mps"])
    return Episode(outcome == "success", outcome, k, vx_used, lifts, records)


def episode_speeds(episodes: int, vx_range: tuple[float, float]) -> list[float]:
    """Commanded speeds of ``episodes`` trials, evenly over ``vx_range`` (its centre for one)."""
    lo, hi = vx_range
    if episodes == 1:
        return [(lo + hi) / 2]
    return [lo + (hi - lo) * i / (episodes - 1) for i in range(episodes)]


def run(
    deploy_dir: str | Path,
    scene: str | Path,
    episodes: int = 1,
    vx_range: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """``ctbc deploy run``: ``episodes`` trials of the exported controller in the scene.

    Raises:
        DeployError: Bad deploy folder or scene (see :class:`Deploy`, :class:`Controller`).
    """
    deploy = Deploy.load(deploy_dir)
    model = load_scene(scene)
    trial = Trial.from_model(model, str(scene))
    controller = Controller(deploy, model, str(scene))
    if vx_range is None:
        vx = float(deploy.record["commands"]["vx_mps"])
        vx_range = (vx, vx)
    results = [run_episode(controller, trial, vx) for vx in episode_speeds(episodes, vx_range)]
    return {
        "deploy": str(deploy_dir),
        "contract_sha256": deploy.record["contract_sha256"],
        "scene": str(scene),
        "stairs": {"height_m": trial.height, "tread_m": trial.tread, "steps": trial.step_count},
        "successes": sum(e.success for e in results),
        "episodes": len(results),
        "trials": [
            {"vx_mps": e.vx, "outcome": e.outcome, "steps": e.steps, "lift_steps": e.lift_steps}
            for e in results
        ],
    }
