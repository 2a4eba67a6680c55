r"""Optimized lift instructions: a CasADi + IPOPT program over hip and knee trajectories.

Planning model (sagittal plane, world frame, x forward, z up, base pitch zero):

- The trigger fires when the wheel, rolling on the floor, touches the step: the leg is at its
  default pose :math:`\bar q`, the wheel centre at height :math:`r` and a horizontal distance
  :math:`d_c` from the riser (:math:`d_c = r` for :math:`h \ge r`, else
  :math:`\sqrt{r^2 - (r-h)^2}`, touching the edge corner). That fixes the edge
  :math:`x_e = c_x(0) + d_c`.
- The base keeps moving at the commanded speed: :math:`x_b(t) = v t`, :math:`z_b = ` the standing
  height on the floor (the other leg supports it; its dynamics are not modelled). The base frame
  is inertial, so the lifted leg's swing dynamics are those of a fixed-base chain.
- Wheel centre :math:`c(t) = (x_b(t), z_b) + P_{xz}\, p(q_h(t), q_k(t))` with :math:`p` the
  leg's CasADi forward kinematics (:mod:`controllers.leg_kinematics`).
- Touchdown: at :math:`T` the wheel rests on the tread (:math:`c_z(T) = h + r`) with zero joint
  velocity, its centre over the tread (:math:`x_e + m_o \le c_x(T) \le x_e + \text{tread}`,
  ``OVER_TREAD_MARGIN``, as the jig scores a landing), so it rolls on with the base; what happens
  after (the base climbing) is the policy's. Without the over-the-tread row a 60 cm "step" had
  a plan that met every other row with the wheel swung behind and above the hip.

Transcription: :math:`N` intervals of :math:`\Delta t = T/N`, states :math:`(q_k, \dot q_k)`,
piecewise-constant accelerations :math:`a_k`:
:math:`q_{k+1} = q_k + \Delta t \dot q_k + \tfrac12 \Delta t^2 a_k`,
:math:`\dot q_{k+1} = \dot q_k + \Delta t a_k`. Velocity is then piecewise linear, so its
bounds at the knots hold along the whole trajectory.

.. math::

    \min_{q, \dot q, a, \phi, (T)} \; w_T T + \Delta t \sum_k \lVert a_k \rVert^2
    \quad(\text{effort}) \quad\text{or}\quad \sum_k \lVert a_{k+1} - a_k \rVert^2 / \Delta t
    \quad(\text{jerk})

subject to :math:`q_0 = \bar q`, :math:`\dot q_0 = \dot q_N = 0`, :math:`c_z(T) = h + r`;
position, velocity, acceleration bounds; swing-leg inverse dynamics
:math:`|\tau_k| = |M(q_k) a_k + C(q_k, \dot q_k)\dot q_k + g(q_k)| \le \tau_{max}`;
floor :math:`c_z \ge r`; for :math:`k \ge 1` the wheel circle outside both step boxes (it may
touch the riser face and the tread), written with a separating direction
:math:`n(\phi_{j,k}) = (\cos\phi, \sin\phi)` per box and knot,
:math:`n^\top (c_k - v) \ge r` for every vertex :math:`v` of box :math:`j`; and the edge
corner cleared by the margin,
:math:`\lVert c_k - (x_e, h) \rVert \ge r + m \min(1, (t_k / t_{ramp})^2)`. The margin grows
quadratically from 0 at contact within ``margin_ramp``, as fast as a leg starting at rest can
move away (:math:`\tfrac12 \ddot x t^2`); at full speed the base carries the wheel 1 cm closer to
the step every 20 ms, which a linear ramp would also have to beat.

The result is checked independently of the solver status (:func:`check_profile`): every
constraint on the knots and the clearance on a 10x finer grid.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import casadi as ca
import numpy as np
import pinocchio as pin

from controllers.clearance import FAR, contact_offset, edge_clearance, wheel_step_clearance
from controllers.cosine import PAPER_PERIOD, cosine_hip_knee
from controllers.defaults import DEFAULT_ACCELERATION_LIMIT as DEFAULT_ACCELERATION_LIMIT
from controllers.defaults import (
    LIFT_KNOTS,
    LIFT_MARGIN,
    PAPER_LIFT_HEIGHT,
    PROTOCOL_SPEED,
    PROTOCOL_TREAD,
)
from controllers.instruction import Instruction, SolverInfo, StepGeometry
from controllers.leg_kinematics import casadi_frame_placement, leg_kinematics
from models.errors import InvalidValueError
from models.leg import Leg
from models.robot_spec import RobotSpec

GRAVITY = 9.81
Cost = Literal["effort", "jerk"]
PHI_SMOOTHING = 0.1
#: Penetration allowed between knots by :func:`check_profile` [m] (the chord of a 30-knot lift
#: of R0's 5.5 cm wheel cuts up to 1.5 mm into a corner the knots clear).
CHORD_SLACK = 2e-3
#: How far past the riser the wheel centre must end [m]: on the tread, as the jig checks it.
OVER_TREAD_MARGIN = 0.01
#: Initial points :meth:`LiftPlanner.solve` tries, in order, after a failed first attempt:
#: the paper's cosine path (its 10 cm lift), the cosine with a peak lift of
#: ``STEP_SIZED_LIFT`` x the step, and a continuation in step height from half the step.
RETRY_GUESSES = ("cosine", "step-sized cosine", "continuation")
STEP_SIZED_LIFT = 1.5
#: Most IPOPT solves of one continuation (the cold half-height ones included).
CONTINUATION_SOLVES = 4
#: Smallest height increment of a continuation, as a fraction of the step.
CONTINUATION_MIN_STEP = 0.1


@dataclass(frozen=True)
class LiftProblem:
    """Inputs of one optimized lift.

    Attributes:
        step_height: Riser height [m], > 0.
        tread: Tread depth [m] (``inf`` for a single step); by default the success protocol's
            (``controllers.defaults.PROTOCOL_TREAD``, as ``learning.evaluation.Protocol``).
        speed: Forward base speed [m/s], >= 0; by default the protocol's
            (``controllers.defaults.PROTOCOL_SPEED``).
        margin: Clearance from the step's edge corner [m], >= 0. The default, 4 cm, covers the
            tracking error of a PD-played lift: on the jig, Tron1 (kp = 42) cleared 10-18 cm
            steps with 2 cm and 5-27.5 cm with 4 cm.
        duration: Lift duration [s], by default the paper's ``T`` (:data:`PAPER_PERIOD`, the
            trigger's lift); ``None`` = free (minimum time).
        knots: Number of intervals N.
        cost: ``"effort"`` or ``"jerk"``.
        acceleration_limit: Joint acceleration bound [rad/s^2].
        margin_ramp: Time over which the required edge margin grows from 0 [s].
        max_duration: Upper bound of a free duration [s].
        min_duration: Lower bound of a free duration [s].
        time_weight: Weight of T in the cost when the duration is free [1/s].
    """

    step_height: float
    tread: float = PROTOCOL_TREAD
    speed: float = PROTOCOL_SPEED
    margin: float = LIFT_MARGIN
    duration: float | None = PAPER_PERIOD
    knots: int = LIFT_KNOTS
    cost: Cost = "effort"
    acceleration_limit: float = DEFAULT_ACCELERATION_LIMIT
    margin_ramp: float = 0.15
    max_duration: float = 3.0
    min_duration: float = 0.1
    time_weight: float = 100.0

    def __post_init__(self) -> None:
        checks = [
            ("step_height", self.step_height, self.step_height > 0, "> 0 m"),
            ("tread", self.tread, self.tread > 0, "> 0 m (inf for a single step)"),
            ("speed", self.speed, self.speed >= 0, ">= 0 m/s"),
            ("margin", self.margin, self.margin >= 0, ">= 0 m"),
            ("knots", self.knots, 4 <= self.knots <= 400, "4..400"),
            ("acceleration_limit", self.acceleration_limit, self.acceleration_limit > 0, "> 0"),
            ("margin_ramp", self.margin_ramp, self.margin_ramp > 0, "> 0 s"),
        ]
        if self.duration is not None:
            checks.append(("duration", self.duration, 0 < self.duration <= 10, "0 < T <= 10 s"))
        for name, value, ok, valid in checks:
            if not ok or (isinstance(value, float) and math.isnan(value)):
                raise InvalidValueError(name, value, valid)
        if self.cost not in ("effort", "jerk"):
            raise InvalidValueError("cost", self.cost, '"effort" or "jerk"')


@dataclass
class LiftResult:
    """Outcome of :meth:`LiftPlanner.solve`.

    Attributes:
        success: The profile satisfies every constraint (checked, not only the IPOPT status).
        instruction: The profile as an ``Instruction`` (also when not successful, for plots).
        status: IPOPT's return status.
        iterations: IPOPT iterations.
        solve_time_s: Wall-clock time of the IPOPT calls [s] (all attempts).
        max_violation: Largest constraint violation found by :func:`check_profile`.
        warm_started: Whether the solve started from a previous solution.
        violated: Constraint group -> largest violation at the returned point (only > 1e-6).
        attempts: IPOPT calls made (more than 1 when the first failed and others were tried).
        initial_guess: Where the returned point's solve started: ``"first"`` (the stored
            solution or the geometric guess), else one of :data:`RETRY_GUESSES` or
            ``"geometric"`` (a cold retry after a failed warm start).
    """

    success: bool
    instruction: Instruction
    status: str
    iterations: int
    solve_time_s: float
    max_violation: float
    warm_started: bool
    violated: dict[str, float] = field(default_factory=dict)
    attempts: int = 1
    initial_guess: str = "first"


class InfeasibleStepError(InvalidValueError):
    """No lift exists for this step; carries the highest feasible step height [m]."""

    def __init__(self, height: float, highest: float | None, robot: str, speed: float) -> None:
        self.highest_feasible = highest
        best = "none" if highest is None else f"{highest:.3f} m"
        super().__init__(
            "step_height",
            float(f"{height:.6g}"),  # a derived height reads 0.15, not 0.15000000000000002
            f"a step {robot} can lift its wheel onto at {speed:.6g} m/s (highest feasible: {best})",
            "lower the step or the speed, lengthen or free the duration (--duration free)",
        )
        self.value = height  # the exact value for a caller; the message shows it rounded


def _swing_dynamics(leg: Leg) -> ca.Function:
    """(q (2,), qd (2,), qdd (2,)) -> joint torques (2,) [N m] of the swing leg (fixed base).

    Planar Lagrangian of the bodies carried by the hip (thigh, shank, wheel): hip and knee axes
    are parallel to world y (a planar leg, checked by :mod:`models.leg`), so each body turns
    about y at ``sigma_i . qd`` with constant ``sigma_i`` and a constant moment of inertia
    ``I_i = y^T R_i I R_i^T y``. With CoM Jacobians ``J_i`` (x and z rows only),
    ``M = sum m_i J_i^T J_i + I_i sigma_i sigma_i^T``,
    ``tau = M qdd + d/dq(M qd) qd - 1/2 d/dq(qd^T M qd) + sum m_i g dz_i/dq``.
    The wheel's spin is its own joint, taken at constant speed. Matches Pinocchio's RNEA
    (tests/controllers/test_lift_optimizer.py).
    """
    model = leg.model
    data = model.createData()
    q = ca.SX.sym("q", 2)
    qd = ca.SX.sym("qd", 2)
    qdd = ca.SX.sym("qdd", 2)
    hip_id, knee_id = leg.joint_id(leg.hip_joint), leg.joint_id(leg.knee_joint)
    full = ca.SX(leg.q_reference)
    full[model.joints[hip_id].idx_q] = q[0]
    full[model.joints[knee_id].idx_q] = q[1]
    pin.computeJointJacobians(model, data, leg.q_reference)
    y_axis = np.array([0.0, 1.0, 0.0])
    axis_sign = {}
    for jid in (hip_id, knee_id):
        # Angular velocity about world y of the child body per unit joint speed.
        jac = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.WORLD)
        axis_sign[jid] = float(jac[3:, model.joints[jid].idx_v] @ y_axis)
    mass_matrix = ca.SX.zeros(2, 2)
    potential = ca.SX(0)
    for jid in range(1, model.njoints):
        inertia = model.inertias[jid]
        if inertia.mass <= 0:
            continue
        sigma = np.array([axis_sign[hip_id], axis_sign[knee_id] if jid != hip_id else 0.0])
        placement = casadi_frame_placement(model, model.names[jid])
        pos, rot = placement(full)
        com = pos + rot @ ca.DM(inertia.lever)
        planar = ca.vertcat(com[0], com[2])
        jac = ca.jacobian(planar, q)
        rot0 = data.oMi[jid].rotation
        i_yy = float(y_axis @ rot0 @ inertia.inertia @ rot0.T @ y_axis)
        mass_matrix += inertia.mass * (jac.T @ jac) + i_yy * ca.DM(np.outer(sigma, sigma))
        potential += inertia.mass * GRAVITY * com[2]
    momentum = mass_matrix @ qd
    tau = (
        mass_matrix @ qdd
        + ca.jacobian(momentum, q) @ qd
        - 0.5 * ca.gradient(ca.dot(qd, momentum), q)
        + ca.gradient(potential, q)
    )
    return ca.Function("swing_dynamics", [q, qd, qdd], [tau])


def ipopt_options(warm: bool) -> dict:
    """IPOPT settings; a warm solve starts near the old solution with a small barrier."""
    ipopt: dict[str, object] = {
        "print_level": 0,
        "sb": "yes",
        "max_iter": 300,
        # Optimality to 1e-5 (the cost is a preference); feasibility to 1e-8 (it is a
        # promise), and re-checked independently by check_profile.
        "tol": 1e-5,
        "constr_viol_tol": 1e-8,
        "acceptable_iter": 0,
        "mu_strategy": "adaptive",
    }
    if warm:
        ipopt.update(
            warm_start_init_point="yes",
            mu_init=1e-6,
            warm_start_bound_push=1e-6,
            warm_start_slack_bound_push=1e-6,
            warm_start_mult_bound_push=1e-6,
            mu_strategy="monotone",
        )
    return {"expand": True, "print_time": False, "ipopt": ipopt}


@dataclass
class _Nlp:
    """A built (not yet solved) lift NLP with its variable layout."""

    solver: ca.Function
    warm_solver: ca.Function
    n: int
    free_time: bool
    nw: int
    ng: int
    slices: dict[str, slice]
    g_bounds: tuple[np.ndarray, np.ndarray]
    g_dynamic_bounds: dict[str, slice]
    unpack: ca.Function
    build_time_s: float
    dynamics: ca.Function


PARAMS = ("r", "h", "tread", "v", "margin", "T", "z_base", "ramp", "q_h0", "q_k0", "w_time")


class _Constraints:
    """The NLP's constraint rows in order, with bounds and each named block's slice."""

    def __init__(self) -> None:
        self.g: list[ca.SX] = []
        self.lbg: list[float] = []
        self.ubg: list[float] = []
        self.slices: dict[str, slice] = {}

    def add(self, name: str, expr: ca.SX, lo: float, hi: float) -> None:
        start_g = int(sum(x.numel() for x in self.g))
        self.g.append(expr)
        self.lbg.extend([lo] * int(expr.numel()))
        self.ubg.extend([hi] * int(expr.numel()))
        self.slices[name] = slice(start_g, start_g + int(expr.numel()))


def _add_motion_constraints(
    cons: _Constraints, q: ca.SX, qd: ca.SX, a: ca.SX, dt: ca.SX, par: dict[str, ca.SX]
) -> None:
    """Constant-acceleration integration between knots; start at the pose at rest, end at rest."""
    n = a.shape[1]
    for k in range(n):
        step = q[:, k + 1] - (q[:, k] + dt * qd[:, k] + 0.5 * dt * dt * a[:, k])
        cons.add(f"dyn_q{k}", step, 0.0, 0.0)
        cons.add(f"dyn_qd{k}", qd[:, k + 1] - (qd[:, k] + dt * a[:, k]), 0.0, 0.0)
    cons.add("start_q", q[:, 0] - ca.vertcat(par["q_h0"], par["q_k0"]), 0.0, 0.0)
    cons.add("start_qd", qd[:, 0], 0.0, 0.0)
    cons.add("end_qd", qd[:, n], 0.0, 0.0)


def _add_clearance_constraints(
    cons: _Constraints,
    centre: list[ca.SX],
    phi: ca.SX,
    boxes: list[list[tuple[Any, Any]]],
    edge: ca.SX,
    dt: ca.SX,
    par: dict[str, ca.SX],
) -> None:
    """The wheel clear of the floor, of the step's boxes and of its corner.

    Outside each box along a separating direction; the corner margin ramps in over ``ramp`` s.
    """
    r, h = par["r"], par["h"]
    n = len(centre) - 1
    floor = ca.vertcat(*[centre[k][1] - r for k in range(1, n + 1)])
    cons.add("floor", floor, 0.0, np.inf)
    for j, box in enumerate(boxes):
        rows = []
        for k in range(1, n + 1):
            normal = ca.vertcat(ca.cos(phi[j, k - 1]), ca.sin(phi[j, k - 1]))
            for vx, vz in box:
                vertex = ca.vertcat(vx, vz)
                rows.append(ca.dot(normal, centre[k] - vertex) - r)
        cons.add(f"box{j + 1}", ca.vertcat(*rows), 0.0, np.inf)
    corner = []
    for k in range(1, n + 1):
        need = r + par["margin"] * ca.fmin(1.0, (k * dt / par["ramp"]) ** 2)
        corner.append(ca.sumsqr(centre[k] - ca.vertcat(edge, h)) - need * need)
    cons.add("corner", ca.vertcat(*corner), 0.0, np.inf)


def _objective(
    cost: Cost,
    free_time: bool,
    a: ca.SX,
    phi: ca.SX,
    dt: ca.SX,
    t_var: ca.SX,
    par: dict[str, ca.SX],
) -> ca.SX:
    """Effort or jerk (plus time when the duration is free), and the directions' smoothing."""
    if cost == "effort":
        objective = dt * ca.sumsqr(a)
    else:
        objective = ca.sumsqr(a[:, 1:] - a[:, :-1]) / dt
    if free_time:
        objective = par["w_time"] * t_var + 1e-3 * objective
    # The separating directions are free wherever the wheel is far from a box; a small smoothness
    # term makes them unique, which keeps the KKT system regular and warm starts short.
    return objective + PHI_SMOOTHING * ca.sumsqr(phi[:, 1:] - phi[:, :-1])


def _decision_slices(n: int, free_time: bool) -> dict[str, slice]:
    """Where each decision block lies in the vector ``w`` of an ``n``-interval problem.

    The blocks are ``q``, ``qd``, ``a``, ``phi`` and ``T`` (empty when the duration is fixed).
    """
    sizes = {"q": 2 * (n + 1), "qd": 2 * (n + 1), "a": 2 * n, "phi": 2 * n, "T": int(free_time)}
    slices, offset = {}, 0
    for key, size in sizes.items():
        slices[key] = slice(offset, offset + size)
        offset += size
    return slices


def _wheel_centres(fk: ca.Function, q: ca.SX, dt: Any, par: dict[str, Any]) -> list[ca.SX]:
    """The wheel centre ``(x, z)`` in the world at each knot.

    The root's forward drive at speed ``v`` plus the leg's forward kinematics, over a root at
    height ``z_base``.
    """
    centre = []
    for k in range(q.shape[1]):
        pk = fk(q[0, k], q[1, k])
        centre.append(ca.vertcat(par["v"] * k * dt + pk[0], par["z_base"] + pk[2]))
    return centre


def _step_boxes(fk: ca.Function, par: dict[str, Any]) -> tuple[Any, list[list[tuple[Any, Any]]]]:
    """The step's edge ``x`` and the corners of the two obstacle boxes the wheel keeps clear of.

    The edge is where a wheel of radius ``r`` at the reference posture first touches a riser of
    height ``h``; the boxes are the first step, and the one above it (``2 h``) from the end of
    the tread on.
    """
    r, h = par["r"], par["h"]
    c0_root = fk(par["q_h0"], par["q_k0"])
    edge = c0_root[0] + ca.sqrt(r * r - (r - ca.fmin(h, r)) ** 2)
    end1 = edge + par["tread"]
    boxes: list[list[tuple[Any, Any]]] = [
        [(edge, h), (edge, -1.0), (end1, h), (end1, -1.0)],
        [(end1, 2 * h), (end1, -1.0), (end1 + FAR, 2 * h), (end1 + FAR, -1.0)],
    ]
    return edge, boxes


def build_lift_problem(leg: Leg, knots: int, cost: Cost, free_time: bool) -> _Nlp:
    """Build the NLP for a leg, a knot count, a cost and fixed or free duration.

    Everything that varies between neighbouring problems (radius, height, tread, speed, margin,
    duration, limits) is a parameter or a bound, so one build serves a whole sweep.
    """
    start = time.perf_counter()
    n = knots
    kin = leg_kinematics(leg.model, leg.hip_joint, leg.knee_joint, leg.wheel_joint, leg.q_reference)
    fk = kin.wheel_centre_in_root_function
    dyn = _swing_dynamics(leg)
    p = ca.SX.sym("p", len(PARAMS))
    par = {name: p[i] for i, name in enumerate(PARAMS)}
    q = ca.SX.sym("q", 2, n + 1)
    qd = ca.SX.sym("qd", 2, n + 1)
    a = ca.SX.sym("a", 2, n)
    phi = ca.SX.sym("phi", 2, n)
    t_var = ca.SX.sym("T") if free_time else par["T"]
    parts = [ca.vec(q), ca.vec(qd), ca.vec(a), ca.vec(phi)] + ([t_var] if free_time else [])
    w = ca.vertcat(*parts)
    slices = _decision_slices(n, free_time)
    dt = t_var / n
    r, h = par["r"], par["h"]
    centre = _wheel_centres(fk, q, dt, par)
    edge, boxes = _step_boxes(fk, par)

    cons = _Constraints()
    _add_motion_constraints(cons, q, qd, a, dt, par)
    cons.add("touchdown", centre[n][1] - (h + r), 0.0, 0.0)
    cons.add("over_tread", centre[n][0] - edge - OVER_TREAD_MARGIN, 0.0, np.inf)
    cons.add("on_first_tread", edge + par["tread"] - centre[n][0], 0.0, np.inf)
    torques = ca.vertcat(*[dyn(q[:, k], qd[:, k], a[:, k]) for k in range(n)])
    cons.add("torque", torques, -np.inf, np.inf)  # bounds set per solve from the leg's limits
    _add_clearance_constraints(cons, centre, phi, boxes, edge, dt, par)
    objective = _objective(cost, free_time, a, phi, dt, t_var, par)
    g, lbg, ubg, dyn_slices = cons.g, cons.lbg, cons.ubg, cons.slices
    nlp = {"x": w, "p": p, "f": objective, "g": ca.vertcat(*g)}
    solver = ca.nlpsol("lift", "ipopt", nlp, ipopt_options(warm=False))
    warm_solver = ca.nlpsol("lift_warm", "ipopt", nlp, ipopt_options(warm=True))
    unpack = ca.Function(
        "unpack",
        [w, p],
        [
            q,
            qd,
            a,
            ca.horzcat(*centre),
            edge,
            t_var,
        ],
        ["w", "p"],
        ["q", "qd", "a", "centre", "edge", "T"],
    )
    return _Nlp(
        solver,
        warm_solver,
        n,
        free_time,
        int(w.numel()),
        len(lbg),
        slices,
        (np.array(lbg), np.array(ubg)),
        dyn_slices,
        unpack,
        time.perf_counter() - start,
        dyn,
    )


@dataclass
class _Warm:
    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray


def standing_base_height(leg: Leg, wheel_radius: float | None = None) -> float:
    """Base height above the floor with the wheel on it at the leg's reference pose [m]."""
    r = leg.wheel_radius if wheel_radius is None else wheel_radius
    return float(r - leg.wheel_centre_in_root(leg.q_hip_reference, leg.q_knee_reference)[2])


def _structure(problem: LiftProblem) -> tuple[int, Cost, bool]:
    """A problem's NLP structure (knots, cost, free duration): its NLP's and warm start's key."""
    return (problem.knots, problem.cost, problem.duration is None)


@dataclass
class LiftPlanner:
    """Builds lift NLPs once per (knots, cost, free time) and warm-starts every later solve.

    Attributes:
        leg: The leg to plan for (its wheel radius is the default radius).
        robot: Robot name stored in instructions.
        side: ``"L"`` or ``"R"``.
        kp: Leg PD stiffness [N m/rad] the instruction will be played through; with it the
            instruction's PD targets lead the plan by ``(tau + kd qd) / kp`` so the PD law
            produces the planned swing torques. ``None``: targets equal the plan.
        kd: Leg PD damping [N m s/rad].
    """

    leg: Leg
    robot: str = "robot"
    side: str = "L"
    kp: float | None = None
    kd: float = 0.0
    _nlps: dict[tuple[int, str, bool], _Nlp] = field(default_factory=dict, repr=False)
    _warm: dict[tuple[int, str, bool], _Warm] = field(default_factory=dict, repr=False)

    @classmethod
    def for_robot(cls, spec: RobotSpec, side: str = "L") -> LiftPlanner:
        """A planner for one leg of a spec, with the spec's leg PD gains for the targets."""
        from models.leg import leg_from_spec

        return cls(
            leg_from_spec(spec, "L" if side == "L" else "R"),
            spec.name,
            side,
            kp=spec.leg_kp,
            kd=spec.leg_kd,
        )

    def nlp(self, problem: LiftProblem) -> _Nlp:
        """The built NLP for this problem's structure (built on first use)."""
        key = _structure(problem)
        if key not in self._nlps:
            self._nlps[key] = build_lift_problem(self.leg, *key)
        return self._nlps[key]

    def forget_warm_start(self) -> None:
        """Drop stored solutions so the next solve starts cold."""
        self._warm.clear()

    def solve(
        self,
        problem: LiftProblem,
        wheel_radius: float | None = None,
        *,
        warm: bool = True,
        retry: bool = True,
    ) -> LiftResult:
        """Solve one lift; warm-started from the last success of the same structure.

        IPOPT converges locally: from one initial point it may stop at a point of local
        infeasibility (``Infeasible_Problem_Detected``, the corner row a fraction of a mm short)
        or run out of iterations on a step it plans from another point (the hobby biped's 2 cm
        failed cold where 1.9 and 2.1 cm solved). So when the first attempt fails and ``retry``
        is set, it tries in turn (:data:`RETRY_GUESSES`): cold from the geometric guess (if the
        first was warm), cold from the paper's cosine path (its 10 cm lift, then a lift sized
        to the step), and a continuation in step height from a cold solve of half the step.
        Every attempt's point is checked by :func:`check_profile`; the first that passes is
        returned, else the first attempt's (failed) result.

        Args:
            problem: The step and options.
            wheel_radius: Override the leg's wheel radius [m] (a "what if" for sweeps).
            warm: Use the stored solution (if any) as the first initial point.
            retry: On failure, try the other initial points before giving up.
        """
        leg = self.leg
        r = leg.wheel_radius if wheel_radius is None else float(wheel_radius)
        if not (math.isfinite(r) and r > 0):
            raise InvalidValueError("wheel_radius", r, "> 0 m")
        key = _structure(problem)
        stored = self._warm.get(key) if warm else None
        first = self._attempt(problem, r, stored, None)
        if first.success or not retry:
            return first
        spent, attempts = first.solve_time_s, 1
        guesses: list[str] = (["geometric"] if stored is not None else []) + list(RETRY_GUESSES)
        for guess in guesses:
            if guess == "continuation":
                result, n_solves, seconds = self._continuation(problem, r)
            else:
                x0 = self._guess(problem, r, guess)
                result = None if x0 is None else self._attempt(problem, r, None, x0)
                n_solves = 0 if result is None else 1
                seconds = 0.0 if result is None else result.solve_time_s
            spent, attempts = spent + seconds, attempts + n_solves
            if result is not None and result.success:
                result.solve_time_s, result.attempts, result.initial_guess = spent, attempts, guess
                return result
        first.solve_time_s, first.attempts = spent, attempts
        return first

    def _params(self, problem: LiftProblem, r: float) -> dict[str, float]:
        leg = self.leg
        # A free duration starts from the paper's.
        duration = problem.duration if problem.duration is not None else PAPER_PERIOD
        return {
            "r": r,
            "h": problem.step_height,
            "tread": problem.tread if math.isfinite(problem.tread) else FAR,
            "v": problem.speed,
            "margin": problem.margin,
            "T": duration,
            "z_base": standing_base_height(leg, r),
            "ramp": problem.margin_ramp,
            "q_h0": leg.q_hip_reference,
            "q_k0": leg.q_knee_reference,
            "w_time": problem.time_weight,
        }

    def _guess(self, problem: LiftProblem, r: float, guess: str) -> np.ndarray | None:
        """The initial point named ``guess`` (see :data:`RETRY_GUESSES`), ``None`` if none."""
        nlp = self.nlp(problem)
        params = self._params(problem, r)
        if guess == "geometric":
            return self._initial_guess(nlp, problem, params)
        from controllers.instruction_builders import default_amplitude

        lift = PAPER_LIFT_HEIGHT if guess == "cosine" else STEP_SIZED_LIFT * problem.step_height
        try:
            amplitude = default_amplitude(self.leg, lift)
        except InvalidValueError:
            return None  # the leg's cosine cannot lift that high
        return self._cosine_guess(nlp, problem, params, amplitude)

    def _continuation(self, problem: LiftProblem, r: float) -> tuple[LiftResult | None, int, float]:
        """Homotopy in step height: cold at half the step, then warm steps up to it.

        The half-height solve starts from the geometric guess, else the cosine's. The step
        grows (x2) after a success and halves after a failure, within ``CONTINUATION_SOLVES``
        solves and down to ``CONTINUATION_MIN_STEP`` of the height. Returns the target's
        result (``None`` if not reached), the solves made and their time.
        """
        target = problem.step_height
        height = 0.5 * target
        half = dataclasses.replace(problem, step_height=height)
        solves, seconds = 0, 0.0
        for guess in ("geometric", "cosine"):
            x0 = self._guess(half, r, guess)
            if x0 is None:
                continue
            current = self._attempt(half, r, None, x0)
            solves, seconds = solves + 1, seconds + current.solve_time_s
            if current.success:
                break
        else:
            return None, solves, seconds
        key = _structure(problem)
        step = target - height
        while solves < CONTINUATION_SOLVES and step >= CONTINUATION_MIN_STEP * target:
            trial = min(target, height + step)
            at = problem if trial >= target else dataclasses.replace(problem, step_height=trial)
            current = self._attempt(at, r, self._warm[key], None)
            solves, seconds = solves + 1, seconds + current.solve_time_s
            if current.success:
                if trial >= target:
                    return current, solves, seconds
                height, step = trial, 2 * step
            else:
                step = 0.5 * step
        return None, solves, seconds

    def _attempt(
        self, problem: LiftProblem, r: float, stored: _Warm | None, x0: np.ndarray | None
    ) -> LiftResult:
        """One IPOPT call from ``stored`` (warm), ``x0`` (cold) or the geometric guess."""
        leg = self.leg
        nlp = self.nlp(problem)
        key = _structure(problem)
        params = self._params(problem, r)
        p = np.array([params[name] for name in PARAMS])
        lbx, ubx = self._bounds(nlp, problem)
        lbg, ubg = (b.copy() for b in nlp.g_bounds)
        torque_rows = nlp.g_dynamic_bounds["torque"]
        tau_max = np.tile([leg.hip_torque_limit, leg.knee_torque_limit], nlp.n)
        lbg[torque_rows], ubg[torque_rows] = -tau_max, tau_max
        args = {"p": p, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        if stored is not None:
            args.update(x0=stored.x, lam_x0=stored.lam_x, lam_g0=stored.lam_g)
        else:
            args["x0"] = self._initial_guess(nlp, problem, params) if x0 is None else x0
        solver = nlp.warm_solver if stored is not None else nlp.solver
        t0 = time.perf_counter()
        sol = solver(**args)
        solve_time = time.perf_counter() - t0
        stats = solver.stats()
        x = np.array(sol["x"]).ravel()
        g = np.array(sol["g"]).ravel()
        gap = np.maximum(lbg - g, g - ubg)
        groups: dict[str, float] = {}
        for name, rows in nlp.g_dynamic_bounds.items():
            group = name.rstrip("0123456789")
            groups[group] = max(groups.get(group, 0.0), float(np.max(gap[rows], initial=0.0)))
        instruction, violation = self._instruction(nlp, problem, x, p, r, stats, solve_time)
        ok = stats["success"] and violation <= 1e-5
        if ok:
            self._warm[key] = _Warm(
                x, np.array(sol["lam_x"]).ravel(), np.array(sol["lam_g"]).ravel()
            )
        return LiftResult(
            ok,
            instruction,
            str(stats["return_status"]),
            int(stats["iter_count"]),
            solve_time,
            violation,
            stored is not None,
            {k: v for k, v in groups.items() if v > 1e-6},
        )

    def _bounds(self, nlp: _Nlp, problem: LiftProblem) -> tuple[np.ndarray, np.ndarray]:
        leg = self.leg
        lbx = np.full(nlp.nw, -np.inf)
        ubx = np.full(nlp.nw, np.inf)
        n = nlp.n
        lo = np.tile([leg.hip_range[0], leg.knee_range[0]], n + 1)
        hi = np.tile([leg.hip_range[1], leg.knee_range[1]], n + 1)
        lbx[nlp.slices["q"]], ubx[nlp.slices["q"]] = lo, hi
        vmax = np.tile([leg.hip_velocity_limit, leg.knee_velocity_limit], n + 1)
        lbx[nlp.slices["qd"]], ubx[nlp.slices["qd"]] = -vmax, vmax
        amax = problem.acceleration_limit
        lbx[nlp.slices["a"]], ubx[nlp.slices["a"]] = -amax, amax
        if nlp.free_time:
            lbx[nlp.slices["T"]] = problem.min_duration
            ubx[nlp.slices["T"]] = problem.max_duration
        return lbx, ubx

    def _initial_guess(
        self, nlp: _Nlp, problem: LiftProblem, params: dict[str, float]
    ) -> np.ndarray:
        """A geometric lift: up beside the riser, over the edge, down onto the tread.

        Wheel-centre waypoints in the world, minus the base's motion, turned into joint angles
        knot by knot (damped Gauss-Newton on the leg's Pinocchio kinematics, from the previous
        knot), smoothed by a smoothstep in time; separating directions point from each box's
        nearest point to the guessed centre.
        """
        leg, n = self.leg, nlp.n
        r, h, v, m = params["r"], params["h"], params["v"], problem.margin
        duration = params["T"]
        t = np.linspace(0.0, duration, n + 1)
        q0 = np.array([leg.q_hip_reference, leg.q_knee_reference])
        c0 = leg.wheel_centre_in_root(*q0)
        base_z = params["z_base"]
        edge = float(c0[0] + contact_offset(r, h))
        land = edge + np.sqrt((r + m) ** 2 - r * r) + 0.02
        top = h + r + m
        way_t = np.array([0.0, 0.4, 0.75, 1.0]) * duration
        way_x = np.array([c0[0], edge - r - 0.3 * m, land, land])
        way_z = np.array([base_z + c0[2], top, top, h + r])
        smooth = lambda u: u * u * (3 - 2 * u)  # noqa: E731 - a local easing curve
        seg = np.clip(np.searchsorted(way_t, t, side="right") - 1, 0, len(way_t) - 2)
        u = smooth((t - way_t[seg]) / (way_t[seg + 1] - way_t[seg]))
        wx = way_x[seg] + u * (way_x[seg + 1] - way_x[seg]) - v * t
        wz = way_z[seg] + u * (way_z[seg + 1] - way_z[seg]) - base_z
        lo = np.array([leg.hip_range[0], leg.knee_range[0]])
        hi = np.array([leg.hip_range[1], leg.knee_range[1]])
        q = np.empty((2, n + 1))
        current = q0.copy()
        for k in range(n + 1):
            goal = np.array([wx[k], wz[k]])
            for _ in range(20):
                c = leg.wheel_centre_in_root(*current)[[0, 2]]
                err = goal - c
                if np.linalg.norm(err) < 1e-6:
                    break
                jac = np.empty((2, 2))
                for col in range(2):
                    dq = np.zeros(2)
                    dq[col] = 1e-6
                    jac[:, col] = (leg.wheel_centre_in_root(*(current + dq))[[0, 2]] - c) / 1e-6
                step = np.linalg.solve(jac.T @ jac + 1e-4 * np.eye(2), jac.T @ err)
                current = np.clip(current + step, lo, hi)
            q[:, k] = current
        q[:, 0] = q0
        return self._path_point(
            nlp, problem, q, wx[1:] + v * t[1:], wz[1:] + base_z, edge, duration
        )

    def _cosine_guess(
        self, nlp: _Nlp, problem: LiftProblem, params: dict[str, float], amplitude: float
    ) -> np.ndarray:
        """The paper's cosine (hip amplitude ``amplitude`` [rad], hip:knee 1:2) as a point."""
        leg, n = self.leg, nlp.n
        r, h, duration = params["r"], params["h"], params["T"]
        t = np.linspace(0.0, duration, n + 1)
        sh, sk = leg.lift_signs()
        offsets = cosine_hip_knee(t, amplitude, duration, hip_sign=sh, knee_sign=sk)
        lo = np.array([[leg.hip_range[0]], [leg.knee_range[0]]])
        hi = np.array([[leg.hip_range[1]], [leg.knee_range[1]]])
        q0 = np.array([[leg.q_hip_reference], [leg.q_knee_reference]])
        q = np.clip(q0 + np.vstack([offsets.hip, offsets.knee]), lo, hi)
        centre = np.array([leg.wheel_centre_in_root(a, b) for a, b in q.T])
        c0 = leg.wheel_centre_in_root(*q0.ravel())
        edge = float(c0[0] + contact_offset(r, h))
        cx = centre[1:, 0] + params["v"] * t[1:]
        cz = centre[1:, 2] + params["z_base"]
        return self._path_point(nlp, problem, q, cx, cz, edge, duration)

    def _path_point(
        self,
        nlp: _Nlp,
        problem: LiftProblem,
        q: np.ndarray,
        cx: np.ndarray,
        cz: np.ndarray,
        edge: float,
        duration: float,
    ) -> np.ndarray:
        """The NLP point of knot angles ``q`` (2, N+1) with wheel centres ``cx, cz`` (knots 1..N).

        Velocities by central differences (zero at both ends), accelerations their differences
        (clipped to the bound); separating directions from each box's nearest point to the centre.
        """
        n = nlp.n
        h = problem.step_height
        qd = np.asarray(np.gradient(q, duration / n, axis=1))
        qd[:, 0] = qd[:, -1] = 0.0
        a = np.diff(qd, axis=1) / (duration / n)
        x0 = np.zeros(nlp.nw)
        x0[nlp.slices["q"]] = q.T.ravel()
        x0[nlp.slices["qd"]] = qd.T.ravel()
        x0[nlp.slices["a"]] = np.clip(
            a, -problem.acceleration_limit, problem.acceleration_limit
        ).T.ravel()
        end1 = edge + (problem.tread if math.isfinite(problem.tread) else FAR)
        phi = np.empty((2, n))
        for j, (x0_box, top_box) in enumerate(((edge, h), (end1, 2 * h))):
            nearest_x = np.maximum(cx, x0_box)
            nearest_z = np.minimum(cz, top_box)
            phi[j] = np.arctan2(cz - nearest_z, cx - nearest_x + 1e-9 * (cx == nearest_x))
            inside = (cx >= x0_box) & (cz <= top_box)
            phi[j][inside] = np.pi / 2
        x0[nlp.slices["phi"]] = phi.T.ravel()
        if nlp.free_time:
            x0[nlp.slices["T"]] = duration
        return x0

    def _instruction(
        self,
        nlp: _Nlp,
        problem: LiftProblem,
        x: np.ndarray,
        p: np.ndarray,
        r: float,
        stats: dict,
        solve_time: float,
    ) -> tuple[Instruction, float]:
        out = nlp.unpack(w=x, p=p)
        q = np.array(out["q"])
        qd = np.array(out["qd"])
        acc = np.array(out["a"])
        lead = np.zeros_like(q)
        if self.kp is not None:
            # At the last knot the leg holds still: gravity only, no inertial lead.
            acc_knots = np.concatenate([acc, np.zeros((2, 1))], axis=1)
            tau = np.column_stack(
                [
                    np.array(nlp.dynamics(q[:, k], qd[:, k], acc_knots[:, k])).ravel()
                    for k in range(q.shape[1])
                ]
            )
            lead = (tau + self.kd * qd) / self.kp
        duration = float(out["T"])
        edge = float(out["edge"])
        centre = np.array(out["centre"])
        t = np.linspace(0.0, duration, nlp.n + 1)
        leg = self.leg
        step = StepGeometry(problem.step_height, problem.tread, edge)
        base_z = standing_base_height(leg, r)
        instruction = Instruction(
            robot=self.robot,
            method="optimized",
            wheel_radius=r,
            leg=self.side,
            joints={"hip": leg.hip_joint, "knee": leg.knee_joint, "wheel": leg.wheel_joint},
            step=step,
            speed=problem.speed,
            t=t,
            hip=q[0] - leg.q_hip_reference,
            knee=q[1] - leg.q_knee_reference,
            q_hip=q[0],
            q_knee=q[1],
            base_x=problem.speed * t,
            base_z=np.full_like(t, base_z),
            wheel_x=centre[0],
            wheel_z=centre[1],
            min_clearance=edge_clearance(
                t, centre[0], centre[1], r, problem.step_height, edge, problem.tread
            ),
            limits=leg_limits(leg, problem.acceleration_limit),
            solver=SolverInfo(
                "ipopt", str(stats["return_status"]), int(stats["iter_count"]), solve_time
            ),
            hip_target=q[0] + lead[0] - leg.q_hip_reference,
            knee_target=q[1] + lead[1] - leg.q_knee_reference,
            params={
                "pd_gains": None if self.kp is None else [self.kp, self.kd],
                "margin": problem.margin,
                "cost": problem.cost,
                "duration": "free" if problem.duration is None else problem.duration,
                "knots": problem.knots,
            },
        )
        violation = check_profile(instruction, leg, problem)
        return instruction, violation


def leg_limits(leg: Leg, acceleration_limit: float) -> dict[str, dict[str, object]]:
    """The limits an instruction honours, per joint role, as stored in the artefact."""
    return {
        "hip": {
            "position": list(leg.hip_range),
            "velocity": leg.hip_velocity_limit,
            "acceleration": acceleration_limit,
            "torque": leg.hip_torque_limit,
        },
        "knee": {
            "position": list(leg.knee_range),
            "velocity": leg.knee_velocity_limit,
            "acceleration": acceleration_limit,
            "torque": leg.knee_torque_limit,
        },
    }


def knot_motion(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knot velocities (n + 1,) and interval accelerations (n,) of knot angles ``q`` at ``t``.

    The motion of the lift NLP between knots: constant acceleration per interval, from rest at
    ``t[0]``, so ``a_k = 2 (q_{k+1} - q_k - dt_k qd_k) / dt_k^2`` and ``qd_{k+1} = qd_k + dt_k
    a_k``.
    """
    dt = np.diff(t)
    velocity = np.zeros(len(q))
    acceleration = np.empty(len(dt))
    for k, step in enumerate(dt):
        acceleration[k] = 2.0 * (q[k + 1] - q[k] - step * velocity[k]) / (step * step)
        velocity[k + 1] = velocity[k] + step * acceleration[k]
    return velocity, acceleration


def check_profile(instruction: Instruction, leg: Leg, problem: LiftProblem) -> float:
    """Largest violation [m or rad or rad/s] of the lift's constraints, evaluated independently.

    The knot velocities and accelerations are rebuilt from the knot angles alone, by the NLP's
    own integration (constant acceleration per interval, ``q_{k+1} = q_k + dt qd_k + dt^2 a_k /
    2``, ``qd_{k+1} = qd_k + dt a_k``) from rest at the start (:func:`knot_motion`). Checks the
    joint positions on the knots against the leg's position limits, the knot velocities against
    the speed limits (the velocity is linear in each interval, so that bounds it everywhere),
    the accelerations against ``problem.acceleration_limit`` (as the angle their excess adds
    over one interval, ``dt^2 / 2`` times it [rad]), zero velocity at touchdown, the touchdown
    height, the wheel centre ending over the first tread, and the wheel-step clearance (>= 0
    everywhere after contact, corner margin after the ramp) on a grid 10x finer than the
    knots, interpolating joint angles and recomputing the wheel centre with Pinocchio (not the
    NLP's expressions). The torques are not checked (the instruction holds no dynamics).
    """
    t = instruction.t
    dt = np.diff(t)
    violations = [0.0]
    for name, rng, vmax in (
        ("q_hip", leg.hip_range, leg.hip_velocity_limit),
        ("q_knee", leg.knee_range, leg.knee_velocity_limit),
    ):
        values = getattr(instruction, name)
        violations.append(float(np.max(np.maximum(rng[0] - values, values - rng[1]))))
        velocity, acceleration = knot_motion(t, values)
        violations.append(float(np.max(np.abs(velocity)) - vmax))
        violations.append(abs(float(velocity[-1])))
        excess = np.abs(acceleration) - problem.acceleration_limit
        violations.append(float(np.max(0.5 * dt * dt * excess)))
    fine = np.linspace(0.0, instruction.duration, 10 * (len(t) - 1) + 1)
    qh = np.interp(fine, t, instruction.q_hip)
    qk = np.interp(fine, t, instruction.q_knee)
    r = instruction.wheel_radius
    base_z = float(instruction.base_z[0])
    cx = np.empty_like(fine)
    cz = np.empty_like(fine)
    for i, (a, b) in enumerate(zip(qh, qk, strict=True)):
        c = leg.wheel_centre_in_root(float(a), float(b))
        cx[i] = instruction.speed * fine[i] + c[0]
        cz[i] = base_z + c[2]
    step = instruction.step
    clearance = wheel_step_clearance(cx, cz, r, step.height, step.edge_x, step.tread)
    after_contact = fine > t[1] * 0.5
    # Linear interpolation of angles between knots cuts corners of the true (quadratic) path;
    # allow CHORD_SLACK for that, the knots themselves are held to the solver tolerance.
    violations.append(float(-clearance[after_contact].min()) - CHORD_SLACK)
    corner = np.hypot(cx - step.edge_x, cz - step.height) - r
    ramp = problem.margin * np.minimum(1.0, (fine / problem.margin_ramp) ** 2)
    violations.append(float(np.max((ramp - corner)[after_contact])) - CHORD_SLACK)
    violations.append(abs(float(instruction.wheel_z[-1]) - (step.height + r)))
    past_edge = cx[-1] - step.edge_x
    violations.append(OVER_TREAD_MARGIN - past_edge)
    if math.isfinite(step.tread):
        violations.append(past_edge - step.tread)
    return max(violations)
