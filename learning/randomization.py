"""Domain randomisation of the paper's Table III, per env of a ``mujoco.batch.Batch``.

Three kinds of randomisation (every range: paper, Table III):

- model fields, written per simulation through ``Batch.expand``, then ``Batch.set_const`` for the
  inertial ones that ``mj_setConst`` reads: base mass + payload (``body_mass``), base CoM shift
  (``body_ipos``), every robot link's principal inertia x a factor (``body_inertia``), the wheels'
  sliding friction (``geom_friction``) and restitution (``geom_solref``, see
  :func:`restitution_to_solref`; by default only while a wheel meets the ground faster than
  PhysX's bounce threshold, :meth:`DomainRandomizer.gate_restitution`); the wheel geoms have
  contact priority, so theirs decide;
- per-env arrays the env applies itself, (num_envs, J) in the robot's joint order (LimX's 8:
  abad, hip, knee, wheel x (L, R); ``spec.layout``): ``kp_factor``, ``kd_factor``,
  ``torque_factor``, ``default_offset`` (0 for the wheels), plus ``delay_steps`` (num_envs,)
  and ``imu_rotation`` (num_envs, 3, 3);
- pushes: :meth:`DomainRandomizer.push` adds an xy velocity to the base's free joint.

With them, physics substep k (0-based) of a policy step applies (``delayed`` gives the target)::

    target_k = previous_target if k < delay_steps else target
    tau_leg = kp_factor kp (target_k + default_offset - q) - kd_factor kd qd
    tau_wheel = kd_factor kd_w (wheel_speed_k - qd)
    tau = clip(torque_factor tau, -limit, limit)

Every sample starts from the nominal model kept at construction, so resampling never accumulates.
Each row draws its numbers whether it is on or not, so switching one row off leaves the others'
samples unchanged for a seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import mujoco
import mujoco.batch
import numpy as np
from scipy.spatial.transform import Rotation

from models.errors import InvalidValueError

Range = tuple[float, float]
#: ``mj_setConst`` outputs that come from geometry alone, kept at their compiled values
#: (:meth:`DomainRandomizer.sample`).
GEOMETRY_BOUNDS = ("geom_aabb", "geom_rbound", "bvh_aabb")
#: Damping-ratio bounds of the restitution mapping: 0.02 keeps e -> 1 finite (measured e ~ 0.94),
#: 1 (critical) is where the linear spring-damper stops bouncing (e = 0).
MIN_DAMPING_RATIO = 0.02
MAX_DAMPING_RATIO = 1.0
#: Rows of Table III with a ``<row>_range`` field; ``push`` covers the last two rows.
ROWS = (
    "payload_mass",
    "com_shift",
    "kp_factor",
    "kd_factor",
    "friction",
    "restitution",
    "inertia",
    "motor_torque",
    "imu_offset",
    "default_dof_pos",
    "step_delay",
)
#: Rows that :attr:`RandomizationConfig.hard_share` can draw from their ``hard_<row>_range``.
HARD_ROWS = ("friction", "restitution")
#: What an airborne wheel's restitution gate reads (RandomizationConfig.airborne_gate).
AIRBORNE_GATES = ("surface", "speed")
#: Physical limits of the ranges: a factor, friction or delay below 0 and a restitution above 1
#: mean nothing.
_LIMITS = {row: (0.0, np.inf) for row in ("kp_factor", "kd_factor", "friction", "inertia")}
_LIMITS |= {"motor_torque": (0.0, np.inf), "step_delay": (0.0, np.inf), "restitution": (0.0, 1.0)}
#: Wheel columns of the (num_envs, 8) LimX-order arrays (the default layout's).
WHEEL_COLUMNS = (3, 7)


@dataclass(frozen=True)
class RandomizationConfig:
    """Table III of the paper (paper, Table III): one on/off flag and one range per row.

    Attributes:
        enabled: Master switch; False leaves every env at the nominal model.
        payload_mass: Randomise the payload; ``payload_mass_range`` is added to the base [kg].
        com_shift: Shift the base CoM by ``com_shift_range`` ((x), (y), (z)) [m] (the paper's
            [-3, 3] x [-2, 2] x [-3, 3] cm), in the base frame.
        kp_factor: Scale each joint's stiffness kp by ``kp_factor_range`` [-].
        kd_factor: Scale each joint's damping kd (the table's "Ka Factor", N s/rad) and the wheels'
            velocity gain by ``kd_factor_range`` [-].
        friction: Set the wheels' sliding friction to ``friction_range`` [-].
        restitution: Set the wheel contacts' coefficient of restitution to ``restitution_range``
            [-], through the contact damping ratio (:func:`restitution_to_solref`).
        bounce_threshold: With a value [m/s], the sampled restitution acts only while a wheel
            meets the ground faster than this (:meth:`DomainRandomizer.gate_restitution`, as
            PhysX's ``bounce_threshold_velocity``: 0.5 m/s in LimX's Tron1 Isaac Gym config, the
            paper's simulator, ``sim.physx.bounce_threshold_velocity``); rolling and resting contact
            keep the nominal damping. None: the restitution's damping ratio acts on every
            contact, at every speed (this library before 2026-12-13).
        airborne_gate: The speed a wheel without contact is gated on. ``"surface"``: its
            centre's approach speed along the normal of the nearest terrain surface (the tread
            below, a riser ahead or its edge; :meth:`ClimbEnv.wheel_normal_speed`), PhysX's
            relative normal velocity at the contact it is about to make. ``"speed"``: its whole
            speed (this library before 2026-12-14), which a wheel driving at 0.5 m/s exceeds
            however gently it lands (77 % of the shipped policy's touchdowns at 8 cm got their
            sampled restitution, against 34 % under ``"surface"``; docs/EXPERIMENTS.md run 18).
        inertia: Scale every robot link's principal inertia by ``inertia_range`` [-], one factor
            per env and link.
        motor_torque: Scale each motor's torque by ``motor_torque_range`` [-] (before clipping).
        imu_offset: Tilt the IMU mounting by ``imu_offset_range`` about each of x, y, z [deg]
            (the table's unitless [-1.2, 1.2] read as degrees).
        default_dof_pos: Offset the legs' default joint angles by ``default_dof_pos_range`` [rad].
        step_delay: Delay actions by ``step_delay_range`` [s], in whole physics steps.
        push: Push every ``push_interval`` [s] since reset with an xy velocity of up to
            ``push_velocity`` [m/s] in norm.
        hard_share: Share of draws [0, 1] whose wheel friction and restitution come from
            ``hard_friction_range`` and ``hard_restitution_range`` instead (a training option
            that oversamples the corner where climbing fails: slippery, bouncy wheels; not in
            the paper). 0, the default, is the table's uniform draw and draws nothing extra, so
            every seed's samples stay as they were.
        hard_friction_range: Friction of the oversampled draws [-].
        hard_restitution_range: Restitution of the oversampled draws [-].
    """

    enabled: bool = True
    payload_mass: bool = True
    payload_mass_range: Range = (-0.5, 2.0)
    com_shift: bool = True
    com_shift_range: tuple[Range, Range, Range] = ((-0.03, 0.03), (-0.02, 0.02), (-0.03, 0.03))
    kp_factor: bool = True
    kp_factor_range: Range = (0.8, 1.2)
    kd_factor: bool = True
    kd_factor_range: Range = (0.8, 1.2)
    friction: bool = True
    friction_range: Range = (0.2, 1.6)
    restitution: bool = True
    restitution_range: Range = (0.0, 1.0)
    bounce_threshold: float | None = 0.5
    airborne_gate: str = "surface"
    inertia: bool = True
    inertia_range: Range = (0.8, 1.2)
    motor_torque: bool = True
    motor_torque_range: Range = (0.8, 1.2)
    imu_offset: bool = True
    imu_offset_range: Range = (-1.2, 1.2)
    default_dof_pos: bool = True
    default_dof_pos_range: Range = (-0.05, 0.05)
    step_delay: bool = True
    step_delay_range: Range = (0.0, 0.020)
    push: bool = True
    push_interval: float = 8.0
    push_velocity: float = 1.0
    hard_share: float = 0.0
    hard_friction_range: Range = (0.2, 0.5)
    hard_restitution_range: Range = (0.0, 1.0)

    #: A config saved before a field existed loads with these (see ``dataclass_from_dict``).
    LEGACY_DEFAULTS: ClassVar[dict[str, Any]] = {"airborne_gate": "speed"}

    def __post_init__(self) -> None:
        ranges = {row: getattr(self, f"{row}_range") for row in ROWS if row != "com_shift"}
        ranges |= {f"com_shift[{i}]": r for i, r in enumerate(self.com_shift_range)}
        ranges |= {f"hard_{row}": getattr(self, f"hard_{row}_range") for row in HARD_ROWS}
        for row, (low, high) in ranges.items():
            lo, hi = _LIMITS.get(row.removeprefix("hard_"), (-np.inf, np.inf))
            if not lo <= low <= high <= hi:
                raise InvalidValueError(f"{row}_range", (low, high), f"{lo} <= low <= high <= {hi}")
        if self.bounce_threshold is not None and not self.bounce_threshold >= 0:
            raise InvalidValueError("bounce_threshold", self.bounce_threshold, ">= 0 m/s or None")
        if self.airborne_gate not in AIRBORNE_GATES:
            raise InvalidValueError(
                "airborne_gate", self.airborne_gate, " or ".join(map(repr, AIRBORNE_GATES))
            )
        if not 0.0 <= self.hard_share <= 1.0:
            raise InvalidValueError("hard_share", self.hard_share, "0 <= share <= 1 (0: off)")
        if self.push_interval <= 0 or self.push_velocity < 0:
            raise InvalidValueError("push", (self.push_interval, self.push_velocity), "> 0 s, >= 0")

    @classmethod
    def off(cls) -> RandomizationConfig:
        """Every row off and the master switch off: the nominal model."""
        flags: dict[str, Any] = {row: False for row in ROWS}
        return cls(enabled=False, push=False, **flags)

    def on(self, row: str) -> bool:
        """Whether ``row`` (a name of :data:`ROWS` or ``"push"``) is in force."""
        return self.enabled and bool(getattr(self, row))


def restitution_damping_ratio(restitution: np.ndarray) -> np.ndarray:
    """Damping ratio of a linear spring-damper whose bounce has restitution ``restitution``.

    A linear spring-damper contact of damping ratio zeta < 1 rebounds with
    ``e = exp(-pi zeta / sqrt(1 - zeta^2))``; inverted, ``zeta = -ln e / sqrt(pi^2 + ln^2 e)``,
    clipped to [``MIN_DAMPING_RATIO``, ``MAX_DAMPING_RATIO``]. Decreasing in e.

    Args:
        restitution: Coefficients of restitution in [0, 1], any shape.

    Returns:
        Damping ratios, same shape.
    """
    log_e = np.log(np.clip(restitution, 1e-300, 1.0))
    zeta = -log_e / np.sqrt(np.pi**2 + log_e**2)
    return np.clip(zeta, MIN_DAMPING_RATIO, MAX_DAMPING_RATIO)


def restitution_to_solref(
    restitution: np.ndarray, timeconst: np.ndarray, dampratio: np.ndarray
) -> np.ndarray:
    """MuJoCo ``solref`` giving restitution ``restitution`` at the nominal contact stiffness.

    MuJoCo's contact reference acceleration is ``-b v - k r`` with ``b = 2 / (d timeconst)`` and
    ``k = 1 / (d timeconst dampratio)^2``: lowering ``dampratio`` at a fixed ``timeconst`` would
    also stiffen the contact (unstable at 5 ms steps below zeta ~ 0.1). So the product
    ``timeconst dampratio`` (hence k) is kept nominal and ``dampratio`` becomes
    :func:`restitution_damping_ratio`. Dropping a wheel cylinder at 5 ms steps, e = 0.3, 0.5, 0.7,
    0.9 rebounded at 0.37, 0.53, 0.70, 0.90; e = 0 at about 0.1 (time discretisation).

    Args:
        restitution: (...) coefficients of restitution in [0, 1].
        timeconst: Nominal ``solref[0]`` [s], broadcast against ``restitution``.
        dampratio: Nominal ``solref[1]`` [-], broadcast likewise.

    Returns:
        (..., 2) ``(timeconst, dampratio)`` pairs.
    """
    zeta = restitution_damping_ratio(np.asarray(restitution, dtype=float))
    return np.stack(np.broadcast_arrays(timeconst * dampratio / zeta, zeta), axis=-1)


class DomainRandomizer:
    """Per-env randomisation of a batch; see the module docstring.

    Attributes:
        config: The ranges.
        num_envs: Batch size N.
        kp_factor: (N, J) stiffness factors [-] (J joints, the robot's order).
        kd_factor: (N, J) damping / wheel velocity-gain factors [-].
        torque_factor: (N, J) motor torque factors [-].
        default_offset: (N, J) default joint angle offsets [rad], 0 for the wheels.
        delay_steps: (N,) action delay [physics steps].
        imu_rotation: (N, 3, 3) IMU mounting rotation: observed ``v' = imu_rotation @ v``.
        payload: (N,) payload on the base [kg]; ``com_shift`` (N, 3) [m], ``friction`` (N,),
            ``restitution`` (N,): the privileged values, for a critic or logging.
    """

    def __init__(
        self,
        config: RandomizationConfig,
        model: mujoco.MjModel,
        batch: mujoco.batch.Batch,
        rng: np.random.Generator,
        sim_dt: float,
        base_body: str = "base_Link",
        wheel_geoms: tuple[str, ...] = ("wheel_L_Link_geom", "wheel_R_Link_geom"),
        num_joints: int = 8,
        wheel_columns: tuple[int, ...] = WHEEL_COLUMNS,
    ) -> None:
        """Keep the nominal model and set every env to nominal (call :meth:`sample` next).

        Args:
            config: The ranges.
            model: The batch's model (nominal values).
            batch: The batch whose per-simulation fields are written.
            rng: Random generator (the env's).
            sim_dt: Physics step [s].
            base_body: The floating base (free joint), carrying payload, CoM shift and pushes.
            wheel_geoms: Geoms whose friction and restitution are randomised.
            num_joints: Columns of the per-joint arrays (the robot's actuated joints; LimX's 8).
            wheel_columns: Their wheel columns (no default-pose offset; LimX's (3, 7)).
        """
        self.config, self.model, self.batch, self.rng = config, model, batch, rng
        self.num_envs = n = batch.nsim
        self._base = model.body(base_body).id
        joint = model.body_jntadr[self._base]
        if joint < 0 or model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_FREE:
            raise InvalidValueError("base_body", base_body, "a body with a free joint")
        self._dof = int(model.jnt_dofadr[joint])
        self._links = np.flatnonzero(model.body_rootid == model.body_rootid[self._base])
        self._wheels = np.array([model.geom(g).id for g in wheel_geoms])
        solref = model.geom_solref[self._wheels]
        if np.any(solref <= 0):
            raise InvalidValueError("geom_solref", solref.tolist(), "(timeconst, dampratio) > 0")
        self._nominal = {
            name: getattr(model, name).copy()
            for name in ("body_mass", "body_ipos", "body_inertia", "geom_friction", "geom_solref")
        }
        low, high = config.step_delay_range
        self.delay_range = (int(np.ceil(low / sim_dt - 1e-9)), int(np.floor(high / sim_dt + 1e-9)))
        self.qvel = batch.bind("qvel")
        self.num_joints, self.wheel_columns = num_joints, tuple(wheel_columns)
        nj = num_joints
        self.kp_factor, self.kd_factor, self.torque_factor = (np.ones((n, nj)) for _ in range(3))
        self.default_offset = np.zeros((n, nj))
        self.delay_steps = np.zeros(n, dtype=np.int64)
        self.imu_rotation = np.tile(np.eye(3), (n, 1, 1))
        self.payload, self.com_shift = np.zeros(n), np.zeros((n, 3))
        self.friction = np.full(n, model.geom_friction[self._wheels[0], 0])
        zeta = np.minimum(solref[0, 1], 1.0 - 1e-12)
        self.restitution = np.full(n, np.exp(-np.pi * zeta / np.sqrt(1.0 - zeta**2)))
        #: Each env's wheel solref at its sampled restitution (N, wheels, 2).
        self.bounce_solref = np.tile(solref, (n, 1, 1))
        self.bouncing = np.zeros((n, self._wheels.size), dtype=bool)

    def _row(self, row: str, low: Any, high: Any, shape: tuple[int, ...], neutral: float) -> Any:
        """Uniform draws in [low, high) of ``shape``, or ``neutral`` where ``row`` is off."""
        draw = self.rng.uniform(low, high, shape)
        return draw if self.config.on(row) else np.full(shape, neutral)

    def sample(self, ids: np.ndarray | None = None) -> None:
        """Resample envs ``ids`` (sorted unique, (k,); None: all) from the nominal model.

        Writes the per-simulation model fields of the rows in force and the per-env arrays; call
        before the envs' ``batch.reset``.
        """
        ids = np.arange(self.num_envs) if ids is None else np.asarray(ids, dtype=np.int64)
        cfg, k, b, nominal = self.config, ids.size, self.batch, self._nominal
        nj = self.num_joints
        self.payload[ids] = self._row("payload_mass", *cfg.payload_mass_range, (k,), 0.0)
        com = np.array(cfg.com_shift_range)
        self.com_shift[ids] = self._row("com_shift", com[:, 0], com[:, 1], (k, 3), 0.0)
        self.kp_factor[ids] = self._row("kp_factor", *cfg.kp_factor_range, (k, nj), 1.0)
        self.kd_factor[ids] = self._row("kd_factor", *cfg.kd_factor_range, (k, nj), 1.0)
        friction = self._row("friction", *cfg.friction_range, (k,), np.nan)
        restitution = self._row("restitution", *cfg.restitution_range, (k,), np.nan)
        if cfg.hard_share > 0.0 and k:
            hard = self.rng.random(k) < cfg.hard_share
            drawn = {"friction": friction, "restitution": restitution}
            for row in HARD_ROWS:
                low, high = getattr(cfg, f"hard_{row}_range")
                draw = self.rng.uniform(low, high, k)
                if cfg.on(row):
                    drawn[row][hard] = draw[hard]
        inertia = self._row("inertia", *cfg.inertia_range, (k, self._links.size), 1.0)
        self.torque_factor[ids] = self._row("motor_torque", *cfg.motor_torque_range, (k, nj), 1.0)
        tilt = self._row("imu_offset", *cfg.imu_offset_range, (k, 3), 0.0)
        self.imu_rotation[ids] = Rotation.from_euler("xyz", tilt, degrees=True).as_matrix()
        offset = self._row("default_dof_pos", *cfg.default_dof_pos_range, (k, nj), 0.0)
        offset[:, self.wheel_columns] = 0.0
        self.default_offset[ids] = offset
        low, high = self.delay_range
        delay = self.rng.integers(low, high + 1, k)
        self.delay_steps[ids] = delay if cfg.on("step_delay") else 0
        if cfg.on("payload_mass"):
            mass = nominal["body_mass"][self._base] + self.payload[ids]
            b.expand("body_mass")[ids, self._base] = mass
        if cfg.on("com_shift"):
            ipos = nominal["body_ipos"][self._base] + self.com_shift[ids]
            b.expand("body_ipos")[ids, self._base] = ipos
        if cfg.on("inertia"):
            links = nominal["body_inertia"][self._links] * inertia[:, :, None]
            b.expand("body_inertia")[ids[:, None], self._links] = links
        if cfg.on("friction"):
            self.friction[ids] = friction
            b.expand("geom_friction")[ids[:, None], self._wheels, 0] = friction[:, None]
        if cfg.on("restitution"):
            self.restitution[ids] = restitution
            ref = nominal["geom_solref"][self._wheels]
            solref = restitution_to_solref(restitution[:, None], ref[:, 0], ref[:, 1])
            self.bounce_solref[ids] = solref
            gated = cfg.bounce_threshold is not None
            self.bouncing[ids] = False
            b.expand("geom_solref")[ids[:, None], self._wheels] = ref if gated else solref
        if any(cfg.on(row) for row in ("payload_mass", "com_shift", "inertia")) and k:
            b.set_const(ids)
            # mj_setConst also recomputes the collision bounds from the geoms where they are
            # now; the terrain's boxes move after this (a protocol's staircase is placed after
            # the reset), and MuJoCo's broadphase would then miss them (measured: with the
            # inertia row on at factor 1, robots fell through the protocol's stairs and 8 cm
            # success fell from 50/50 to 22/50). No row here changes geometry: the compiled
            # bounds go back, and the env's terrain fits its own right after
            # (BatchTerrain.refresh_bounds).
            for name in GEOMETRY_BOUNDS:
                b.expand(name)[ids] = getattr(self.model, name)

    def delayed(self, substep: int, previous: np.ndarray, current: np.ndarray) -> np.ndarray:
        """Target in force at physics ``substep`` of a policy step, (N, J).

        ``previous`` (the last policy step's targets) until ``delay_steps`` substeps have passed,
        then ``current``; a delay of at least ``decimation`` substeps holds ``previous`` all step.
        """
        return np.where((substep < self.delay_steps)[:, None], previous, current)

    def imu(self, vectors: np.ndarray) -> np.ndarray:
        """Observed IMU vectors (projected gravity, angular velocity) of (N, 3) true ones."""
        return np.einsum("nij,nj->ni", self.imu_rotation, vectors)

    def push(self, step_index_per_env: np.ndarray, dt: float) -> np.ndarray:
        """Push the envs due a push this policy step: every ``push_interval`` since their reset.

        Adds ``v (cos th, sin th)``, ``v ~ U[0, push_velocity]``, ``th ~ U[0, 2 pi)``, to the base's
        world xy velocity (free-joint qvel), so a push changes it by at most ``push_velocity``.

        Args:
            step_index_per_env: (N,) policy steps since each env's reset.
            dt: Policy step [s].

        Returns:
            (N,) bool: the envs pushed.
        """
        steps = np.asarray(step_index_per_env)
        if steps.shape != (self.num_envs,):
            raise InvalidValueError("step_index_per_env", steps.shape, f"({self.num_envs},)")
        interval = max(1, round(self.config.push_interval / dt))
        due = (steps > 0) & (steps % interval == 0) & self.config.on("push")
        ids = np.flatnonzero(due)
        speed = self.rng.uniform(0.0, self.config.push_velocity, ids.size)
        angle = self.rng.uniform(0.0, 2 * np.pi, ids.size)
        dv = speed[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
        self.qvel[ids, self._dof : self._dof + 2] += dv
        return due

    def gate_restitution(self, normal_speed: np.ndarray) -> np.ndarray:
        """Give each wheel its sampled restitution only while it meets the ground fast.

        PhysX (the paper's Isaac Gym) applies restitution to contacts whose normal speed exceeds
        ``bounce_threshold_velocity`` and treats slower ones as resting. MuJoCo's soft contact
        has no such threshold: at e = 0.9 the damping ratio is 0.03 on every contact, so a
        rolling wheel rings on its contact spring (measured: with only this row on, the shipped
        policy climbed 10 cm in 8/50 attempts, against 42/50 with it off). Called before each
        policy step's physics with the wheels' speeds along their contact normals; a wheel
        faster than ``bounce_threshold`` gets its sampled ``solref`` for the step, the others
        the nominal one. No-op unless the row is on and ``bounce_threshold`` is set.

        Args:
            normal_speed: (N, wheels) speed of each wheel centre along its contact normals, or
                while airborne the speed ``airborne_gate`` names [m/s].

        Returns:
            (N, wheels) bool: the wheels given their sampled restitution.
        """
        cfg = self.config
        if not cfg.on("restitution") or cfg.bounce_threshold is None:
            return self.bouncing
        speed = np.asarray(normal_speed, dtype=float)
        if speed.shape != self.bouncing.shape:
            raise InvalidValueError("normal_speed", speed.shape, str(self.bouncing.shape))
        bouncing = speed > cfg.bounce_threshold
        if np.any(bouncing != self.bouncing):
            nominal = self._nominal["geom_solref"][self._wheels]
            solref = np.where(bouncing[..., None], self.bounce_solref, nominal)
            self.batch.expand("geom_solref")[:, self._wheels] = solref
            self.bouncing = bouncing
        return self.bouncing

    def to_dict(self) -> dict[str, Any]:
        """The ranges in force, for logging: ``{row: range or None when off}``."""
        cfg = self.config
        out: dict[str, Any] = {"enabled": cfg.enabled}
        for row in ROWS:
            out[row] = getattr(cfg, f"{row}_range") if cfg.on(row) else None
        out["step_delay_steps"] = self.delay_range if cfg.on("step_delay") else None
        if cfg.on("restitution"):
            zeta = restitution_damping_ratio(np.array(cfg.restitution_range[::-1]))
            out["restitution_damping_ratio"] = tuple(float(z) for z in zeta)
            out["bounce_threshold"] = cfg.bounce_threshold
            out["airborne_gate"] = cfg.airborne_gate
        on = cfg.on("push")
        out["push_interval"] = cfg.push_interval if on else None
        out["push_velocity"] = cfg.push_velocity if on else None
        if cfg.hard_share > 0.0:
            out["hard_share"] = cfg.hard_share
            for row in HARD_ROWS:
                out[f"hard_{row}"] = getattr(cfg, f"hard_{row}_range") if cfg.on(row) else None
        return out
