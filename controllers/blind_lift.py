r"""Blind lift: one hip-knee profile for every step height of a range, at every speed of a range.

A robot that lifts on contact does not know the height it met. This plans one shared joint
trajectory :math:`q(t) = (q_h, q_k)` against a set of scenarios
:math:`s = (h_s, v_s)`, heights :math:`h_1 > \dots > h_J` spanning the declared range (ends
included) times speeds spanning the speed range, and checks it independently on a finer grid of
heights, speeds and times (:func:`check_blind_profile`).

Planning model (sagittal plane, world frame, base pitch 0, as :mod:`controllers.lift_optimizer`):

- At :math:`t = 0` (the trigger) the wheel touches the riser, or the edge corner when
  :math:`h < r`, at the leg's default pose :math:`\bar q`: the edge is at
  :math:`e_s = p_x(\bar q) + d_c(h_s)` (:func:`controllers.clearance.contact_offset`).
- The trigger fires a window after the first contact and the actuators act a delay later
  (``pre_trigger_time`` :math:`t_p`); meanwhile the base drove on by
  :math:`\delta_s = v_s t_p` while the riser held the wheel back and the leg's PD spring took
  up the difference. That deflection is released while the wheel rises, modelled as a base path
  :math:`x_{b,s}(t) = v_s t + \delta_s S(t / t_r)`, :math:`S` the C2 smootherstep and
  :math:`t_r` ``release_time``; :math:`z_b` is the standing height. Wheel centre
  :math:`c_s(t) = (x_{b,s}(t), z_b) + p(q(t))`, :math:`p` the leg's CasADi kinematics.
- Lift phase :math:`[0, T_L]` (``lift_knots`` intervals): for every scenario the wheel circle
  stays outside the step (separating directions, as the per-height planner), the edge corner
  is cleared by ``margin`` (ramped in from 0 over ``margin_ramp``) and the wheel centre stays
  before the second riser, :math:`c_x \le e_s + \text{tread} - r - m_2`.
- Descent phase: the wheel's height above the base falls monotonically at a bounded speed
  (:math:`-w_{max} \le \dot c_z \le 0`). Its knots are indexed by height: segment :math:`j`
  (``segment_knots`` intervals of free duration) ends where :math:`c_z = h_j + r`, so scenario
  :math:`j` touches down at a known knot :math:`K_j` at a bounded speed. Until its touchdown
  every scenario of height :math:`h_j` keeps its wheel centre over the first tread,
  :math:`e_s + m_o \le c_x \le e_s + \text{tread} - r - m_2`, and outside the step. After its
  touchdown a scenario has no constraint: the wheel rests on the tread and the rest of the
  descent presses it there (the climb is the policy's).
- End: at rest (:math:`\dot q = 0`) with the wheel at floor height below the base
  (:math:`p_z(q_N) = p_z(\bar q)`), the leg back at the default pose (``end_pose="default"``)
  or anywhere fore and aft (``"free"``). Start at rest at :math:`\bar q`.

Why the descent is bounded this way (measured reasons in the module's tests and the issue's
report): one profile cannot land "at rest on the tread" for every height with one
:math:`q(T)`; and the base carries every scenario's wheel along at its own speed, so at the
lowest height's touchdown :math:`t_J` the wheels of the slowest and the fastest scenario are
:math:`(v_{hi} - v_{lo})(t_J + t_p)` apart, which must fit the tread's landing window
:math:`\text{tread} - r - m_o - m_2`. That bounds the whole profile's duration by the speed
range, and the descent speed bound sets how fast it can come down.

Floating base: with the other wheel supporting the robot, what the lifted leg's motion does to
the balance is the pitch moment it needs about the support wheel's ground contact,
:math:`\Gamma = \sum_i m_i [(z_i - P_z) a_{x,i} - (x_i - P_x)(a_{z,i} + g)] + I_i \dot\omega_i`
(sum over the leg's bodies, base frame, :math:`P` below the default wheel centre); the cost
penalises its change from rest, :math:`\Delta\Gamma = \Gamma - \Gamma(\bar q, 0, 0)`, beside
the joint accelerations, and the first and last intervals' accelerations are bounded by
``end_acceleration_limit`` (no full-torque kick at the trigger). Every limit of the leg holds:
positions and velocities (bounds), accelerations, swing-leg torques (inverse dynamics, at both
ends of each interval).

Transcription: piecewise-constant accelerations as in :mod:`controllers.lift_optimizer`, so
velocities are piecewise linear and the joint path between knots is exactly quadratic.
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

from controllers.clearance import contact_offset, wheel_step_clearance
from controllers.defaults import (
    BLIND,
    BLIND_DESCENT_SPEED_LIMIT,
    BLIND_LIFT_KNOTS,
    BLIND_PRE_TRIGGER_TIME,
    BLIND_SCENARIO_HEIGHTS,
    BLIND_SCENARIO_SPEEDS,
    DEFAULT_SPEED_RANGE,
    PROTOCOL_TREAD,
)
from controllers.instruction import Instruction, SolverInfo, StepGeometry
from controllers.leg_kinematics import casadi_frame_placement, leg_kinematics
from controllers.lift_optimizer import (
    CHORD_SLACK,
    GRAVITY,
    PHI_SMOOTHING,
    _swing_dynamics,
    ipopt_options,
    leg_limits,
    standing_base_height,
)
from models.errors import InvalidValueError
from models.leg import Leg
from models.robot_spec import RobotSpec

#: Tolerances of :func:`check_blind_profile` beyond the NLP's own (joint limits are exact).
SPEED_SLACK = 0.05  # [m/s] on the wheel's vertical speed between knots
WINDOW_SLACK = 2e-3  # [m] on the landing window between knots
EndPose = Literal["default", "free"]
#: IPOPT statuses that count as solved (the independent check decides the rest).
SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Height range each preset's blind profile covers by default [m] (issue 21): Tron1 up to the
#: evaluation protocol's highest step, 22 cm (paper, Table of success rates: 8-22 cm); r0 up to
#: 10 cm, above the 7.5 cm steps it climbs (paper, Sec. V: "5 cm and 7.5 cm steps").
DEFAULT_HEIGHT_RANGES: dict[str, tuple[float, float]] = {"tron1": (0.0, 0.22), "r0": (0.0, 0.10)}


def default_height_range(robot: str, wheel_radius: float) -> tuple[float, float]:
    """The height range a blind profile of ``robot`` covers by default [m].

    The presets' ranges are :data:`DEFAULT_HEIGHT_RANGES`; any other robot's is 0 to twice
    its wheel radius (at most 1 m).
    """
    if robot in DEFAULT_HEIGHT_RANGES:
        return DEFAULT_HEIGHT_RANGES[robot]
    return (0.0, min(1.0, round(2.0 * wheel_radius, 4)))


def lift_reach(leg: Leg, grid: int = 61) -> float:
    """How far the wheel centre can rise above its standing height within the joint ranges [m].

    An upper bound on any riser a lift gets over with the base at its standing height (the
    wheel's centre must rise above the riser by a radius): a range with a higher top is
    unreachable without a solve. Found on a ``grid`` x ``grid`` sample of the joint box.
    """
    p0 = leg.wheel_centre_in_root(leg.q_hip_reference, leg.q_knee_reference)
    rise = max(
        float(leg.wheel_centre_in_root(a, b)[2] - p0[2])
        for a in np.linspace(*leg.hip_range, grid)
        for b in np.linspace(*leg.knee_range, grid)
    )
    return max(rise, 0.0)


#: A PD-target bound this large [rad] or [rad/s] is off (the NLP's rows never bind).
LEAD_OFF = 10.0
RATE_OFF = 1e3
#: The fields of :class:`BlindLiftProblem` that bound the PD targets.
TARGET_BOUND_FIELDS = ("hip_lead_limit", "knee_lead_limit", "target_step_limit",
                       "target_rate_limit", "hip_target_limit", "knee_target_limit")  # fmt: skip
#: The fields whose defaults depend on the robot (:data:`ROBOT_SETTINGS`).
ROBOT_FIELDS = (*TARGET_BOUND_FIELDS, "apex_weight", "release_time", "margin")
#: Per preset, the :data:`ROBOT_FIELDS` that differ from :class:`BlindLiftProblem`'s defaults
#: (which are Tron1's, measured on its free-base jig: docs/figures/blind/RESULTS-free-jig-v2.md).
#: r0 keeps the settings its profile was planned and checked with before the PD-target bounds
#: existed (docs/figures/blind/README.md): no bound, the 0.1 s release, the 4 cm corner margin;
#: no r0 policy balances a free-base jig, so nothing measured would choose others.
ROBOT_SETTINGS: dict[str, dict[str, float]] = {
    "tron1": {},
    "r0": {
        **{name: LEAD_OFF for name in TARGET_BOUND_FIELDS if name != "target_rate_limit"},
        "target_rate_limit": RATE_OFF,
        "apex_weight": 0.0,
        "release_time": 0.1,
        "margin": 0.04,
    },
}


def robot_settings(robot: str) -> dict[str, float]:
    """``robot``'s defaults of the :data:`ROBOT_FIELDS` (:data:`ROBOT_SETTINGS`).

    Every robot not listed gets :class:`BlindLiftProblem`'s defaults (Tron1's).
    """
    defaults = BlindLiftProblem()
    settings = {name: getattr(defaults, name) for name in ROBOT_FIELDS}
    settings.update(ROBOT_SETTINGS.get(robot, {}))
    return settings


def _smootherstep(u: Any) -> Any:
    """C2 ramp 0 -> 1 on [0, 1] (``6u^5 - 15u^4 + 10u^3``), held at 1 after; works on SX."""
    return u * u * u * (u * (6 * u - 15) + 10)


#: Inclusive bounds of the numeric fields of :class:`BlindLiftProblem`: (low, high, unit).
_BOUNDS: dict[str, tuple[float, float, str]] = {
    "scenario_heights": (2, 40, ""),
    "scenario_speeds": (1, 10, ""),
    "tread": (0.05, 5.0, "m"),
    "margin": (0.0, 0.5, "m"),
    "margin_ramp": (1e-3, 1.0, "s"),
    "over_tread_margin": (0.0, 1.0, "m"),
    "riser_margin": (0.0, 1.0, "m"),
    "roll_over_fraction": (0.0, 1.0, ""),
    "pre_trigger_time": (0.0, 0.5, "s"),
    "release_time": (1e-3, 1.0, "s"),
    "descent_speed_limit": (1e-3, 20.0, "m/s"),
    "acceleration_limit": (1e-3, 1e4, "rad/s^2"),
    "end_acceleration_limit": (1e-3, 1e4, "rad/s^2"),
    "jerk_limit": (1e-3, 1e6, "rad/s^3"),
    "lift_duration": (0.05, 3.0, "s"),
    "lift_knots": (4, 200, ""),
    "segment_knots": (1, 20, ""),
    "reaction_weight": (0.0, 1e6, ""),
    "effort_weight": (0.0, 1e6, ""),
    "time_weight": (0.0, 1e6, ""),
    "hip_lead_limit": (1e-3, LEAD_OFF, "rad"),
    "knee_lead_limit": (1e-3, LEAD_OFF, "rad"),
    "target_step_limit": (0.0, LEAD_OFF, "rad"),
    "target_rate_limit": (1e-2, RATE_OFF, "rad/s"),
    "hip_target_limit": (1e-3, LEAD_OFF, "rad"),
    "knee_target_limit": (1e-3, LEAD_OFF, "rad"),
    "apex_weight": (0.0, 1e6, ""),
}
_INTEGERS = ("scenario_heights", "scenario_speeds", "lift_knots", "segment_knots")


@dataclass(frozen=True)
class BlindLiftProblem:
    """Inputs of one blind lift.

    Attributes:
        height_range: (lowest, highest) riser height it must clear [m], 0 <= lo < hi.
        speed_range: (slowest, fastest) base speed at the trigger [m/s], 0 < lo <= hi. The
            default is a narrow band around the protocol's 0.5 m/s: the landing window bounds
            how wide a band one profile can serve (:meth:`spread_bound`).
        scenario_heights: Heights planned against (>= 2), ends included
            (:meth:`heights`).
        scenario_speeds: Speeds planned against, evenly over the range, ends included (>= 1;
            2 or more when the range is not one speed).
        tread: Tread depth of the staircase [m].
        margin: Edge-corner clearance while the wheel rises [m].
        margin_ramp: Time over which that clearance grows from 0 [s].
        over_tread_margin: How far past the edge the wheel centre stays while it comes down
            until it touches down [m] (``m_o``).
        riser_margin: How far before the second riser (minus the wheel radius) the wheel
            centre stays [m] (``m_2``).
        roll_over_fraction: Risers up to this fraction of the wheel radius are rolled over,
            not stepped onto: no landing window (over the tread, before the second riser)
            for them, only the step and the touchdown speed [-]. At ``h = 0`` there is no
            tread to land on; a wheel landing short of a 2 cm riser rolls up it.
        pre_trigger_time: Time from the first riser contact to the lift acting [s]: the
            trigger's window (3 frames at 50 Hz fire 40-60 ms after the first contact) plus
            the actuator delay (up to 20 ms in the training randomisation).
        release_time: Time over which the leg deflection built up during
            ``pre_trigger_time`` is released [s].
        descent_speed_limit: Largest downward speed of the wheel relative to the base while it
            comes down, hence at every touchdown [m/s].
        acceleration_limit: Joint acceleration bound [rad/s^2].
        end_acceleration_limit: Joint acceleration bound on the first and last interval
            [rad/s^2] (the torque step at the trigger and at the end).
        jerk_limit: Bound on the change of joint acceleration between intervals, per second
            [rad/s^3], from and to rest: the first interval's acceleration is also within
            ``jerk_limit * dt`` (no full-torque kick at the trigger).
        lift_duration: The trigger's lift [s] (0.6 s in the env): the motion ends at rest
            within it and the instruction holds its end pose until then, so that it is as
            long as the lift that plays it (the env requires that).
        lift_knots: Intervals of the lift phase.
        segment_knots: Intervals per descent segment (one segment per scenario height, and
            one more to the floor when the lowest height is above 0).
        end_pose: ``"default"``: the leg ends at its default pose; ``"free"``: at floor
            height, fore and aft wherever the landing windows need it.
        reaction_weight: Weight of the support moment change in the cost [1/(N^2 m^2 s)].
        effort_weight: Weight of the joint accelerations in the cost [s^3/rad^2].
        time_weight: Weight of the duration in the cost [1/s].
        hip_lead_limit: Largest ``|PD target - planned angle|`` of the hip [rad]: the lead
            ``(tau + kd qd) / kp`` the targets add to the plan (swing-leg inverse dynamics),
            i.e. the torque the PD is asked for beyond holding the plan, over ``kp``; it
            acts on the base at the hip. At every knot.
        knee_lead_limit: The same for the knee [rad].
        target_step_limit: Largest ``|PD target offset|`` at the trigger, per joint [rad]:
            the step from the policy's own target the instruction adds at once (the
            planned angle is the default pose there, so this is the lead at ``t = 0``).
        target_rate_limit: Largest speed of the PD target offsets between knots, per joint
            [rad/s] (what the env plays is linear between knots).
        hip_target_limit: Largest ``|PD target offset|`` of the hip at any knot [rad]: how
            far the instruction moves the policy's hip target in all (the plan's offset plus
            its lead). The hip's swing is what pitches a balancing robot most.
        knee_target_limit: The same for the knee [rad].
        apex_weight: Weight of the wheel's highest rise above its standing height in the
            cost [1/m]: the lowest peak that still clears the top of the height range.
    """

    height_range: tuple[float, float] = (0.0, 0.22)
    speed_range: tuple[float, float] = DEFAULT_SPEED_RANGE
    scenario_heights: int = BLIND_SCENARIO_HEIGHTS
    scenario_speeds: int = BLIND_SCENARIO_SPEEDS
    tread: float = PROTOCOL_TREAD
    margin: float = 0.02
    margin_ramp: float = 0.15
    over_tread_margin: float = 0.02
    riser_margin: float = 0.01
    roll_over_fraction: float = 0.15
    pre_trigger_time: float = BLIND_PRE_TRIGGER_TIME
    release_time: float = 0.25
    descent_speed_limit: float = BLIND_DESCENT_SPEED_LIMIT
    acceleration_limit: float = 150.0
    end_acceleration_limit: float = 60.0
    jerk_limit: float = 3000.0
    lift_duration: float = 0.6
    lift_knots: int = BLIND_LIFT_KNOTS
    segment_knots: int = 2
    end_pose: EndPose = "free"
    reaction_weight: float = 1e-3
    effort_weight: float = 1e-3
    time_weight: float = 1.0
    hip_lead_limit: float = 0.8
    knee_lead_limit: float = 0.8
    target_step_limit: float = 0.2
    target_rate_limit: float = 20.0
    hip_target_limit: float = LEAD_OFF
    knee_target_limit: float = LEAD_OFF
    apex_weight: float = 5.0

    def __post_init__(self) -> None:
        for name, (low, high, unit) in _BOUNDS.items():
            value = getattr(self, name)
            kinds = int if name in _INTEGERS else int | float
            number = isinstance(value, kinds) and not isinstance(value, bool)
            if not (number and math.isfinite(value) and low <= value <= high):
                kind = "an integer" if name in _INTEGERS else "a number"
                raise InvalidValueError(
                    name, value, f"{kind} in [{low:g}, {high:g}] {unit}".strip()
                )
        (h_lo, h_hi), (v_lo, v_hi) = self.height_range, self.speed_range
        if not all(math.isfinite(v) for v in (h_lo, h_hi)) or not 0 <= h_lo < h_hi <= 1.0:
            raise InvalidValueError(
                "height_range", list(self.height_range), "0 <= LO < HI <= 1 m", "e.g. 0,0.22"
            )
        if not all(math.isfinite(v) for v in (v_lo, v_hi)) or not 0 < v_lo <= v_hi <= 5.0:
            raise InvalidValueError(
                "speed_range", list(self.speed_range), "0 < LO <= HI <= 5 m/s", "e.g. 0.45,0.55"
            )
        if self.scenario_speeds < 2 and v_lo != v_hi:
            raise InvalidValueError(
                "scenario_speeds", self.scenario_speeds, ">= 2 for a speed range", "or LO = HI"
            )
        if self.end_acceleration_limit > self.acceleration_limit:
            raise InvalidValueError(
                "end_acceleration_limit",
                self.end_acceleration_limit,
                f"<= acceleration_limit ({self.acceleration_limit:g} rad/s^2)",
            )
        if self.end_pose not in ("default", "free"):
            raise InvalidValueError("end_pose", self.end_pose, '"default" or "free"')
        if self.tread <= self.over_tread_margin + self.riser_margin:
            raise InvalidValueError(
                "tread", self.tread, "> over_tread_margin + riser_margin + the wheel radius"
            )

    def heights(self, wheel_radius: float) -> np.ndarray:
        """Scenario heights, highest first [m], for a wheel of ``wheel_radius`` [m].

        Evenly spaced from the top of the range down to the lowest height with a landing
        window (``roll_over_fraction`` of the radius), then the bottom of the range; the
        inner height nearest the wheel radius is the radius itself.
        """
        lo, hi = self.height_range
        threshold = self.roll_over_fraction * wheel_radius
        if lo < threshold < hi:
            heights = np.r_[np.linspace(hi, threshold, self.scenario_heights - 1), lo]
        else:
            heights = np.linspace(hi, lo, self.scenario_heights)
        # A riser as high as the axle is the hardest corner (rising does not clear it): plan
        # against it, in place of the nearest inner height.
        inner = np.arange(1, len(heights) - 1)
        if inner.size and heights[-1] < wheel_radius < heights[0]:
            nearest = inner[np.argmin(np.abs(heights[inner] - wheel_radius))]
            if abs(heights[nearest] - threshold) > 1e-12 or threshold >= wheel_radius:
                heights[nearest] = wheel_radius
        return np.sort(heights)[::-1]

    @property
    def speeds(self) -> np.ndarray:
        """Scenario speeds, slowest first [m/s]."""
        lo, hi = self.speed_range
        return np.linspace(lo, hi, self.scenario_speeds)

    @property
    def floor_last(self) -> bool:
        """The lowest height is the floor: its touchdown is the end of the profile."""
        return self.height_range[0] == 0.0

    @property
    def segments(self) -> int:
        """Descent segments: one per scenario height, one more to the floor if needed."""
        return self.scenario_heights + (0 if self.floor_last else 1)

    @property
    def knots(self) -> int:
        """Intervals of the whole profile."""
        return self.lift_knots + self.segment_knots * self.segments

    def touchdown_knot(self, j: int) -> int:
        """Knot at which scenario height ``j`` (highest first) touches down."""
        return self.lift_knots + (j + 1) * self.segment_knots

    def windowed(self, height: float, wheel_radius: float) -> bool:
        """Whether the landing window applies at ``height`` [m] (not rolled over)."""
        return height >= self.roll_over_fraction * wheel_radius - 1e-12

    def landing_window(self, wheel_radius: float) -> float:
        """Width of the landing window on the tread, ``tread - r - m_o - m_2`` [m]."""
        return self.tread - wheel_radius - self.over_tread_margin - self.riser_margin

    def spread_bound(self, wheel_radius: float) -> float:
        """Longest time to the lowest touchdown the speed spread allows [s] (inf: one speed).

        ``(v_hi - v_lo)(t_J + t_p) <= window``: past it the slowest and the fastest wheel
        cannot both be over the tread.
        """
        lo, hi = self.speed_range
        if hi == lo:
            return math.inf
        return self.landing_window(wheel_radius) / (hi - lo) - self.pre_trigger_time


def _hip_reaction(leg: Leg) -> ca.Function:
    r"""(q (2,), qd (2,), qdd (2,), hip torque, P (2,)) -> :math:`\Gamma` [N m] about P.

    What the base applies to the swinging leg at the hip: the force
    :math:`F = m (\ddot c + g \hat z)` (:math:`c` the leg's centre of mass, planar, base
    frame) and the hip torque :math:`\tau_h` about the hip axis; its pitch moment about
    :math:`P` is :math:`\Gamma = \sigma_h \tau_h + (z_h - P_z) F_x - (x_h - P_x) F_z`
    (:math:`\sigma_h = \pm 1` the hip axis along world y, :math:`(x_h, z_h)` the hip axis).
    That is the rate of the leg's angular momentum about :math:`P` less the moment of its
    weight: what the rest of the robot must supply about :math:`P` to move the leg so. Taking
    :math:`\tau_h` as an input lets the NLP share it with its torque rows.
    """
    model = leg.model
    data = model.createData()
    q, qd, qdd, point = (ca.SX.sym(name, 2) for name in ("q", "qd", "qdd", "P"))
    tau_hip = ca.SX.sym("tau_hip")
    hip_id, knee_id = leg.joint_id(leg.hip_joint), leg.joint_id(leg.knee_joint)
    full = ca.SX(leg.q_reference)
    full[model.joints[hip_id].idx_q] = q[0]
    full[model.joints[knee_id].idx_q] = q[1]
    pin.computeJointJacobians(model, data, leg.q_reference)
    jac = pin.getJointJacobian(model, data, hip_id, pin.ReferenceFrame.WORLD)
    sigma = float(jac[4, model.joints[hip_id].idx_v])
    hip = data.oMi[hip_id].translation
    mass, weighted = 0.0, ca.SX.zeros(2)
    for jid in range(1, model.njoints):
        inertia = model.inertias[jid]
        pos, rot = casadi_frame_placement(model, model.names[jid])(full)
        com = pos + rot @ ca.DM(inertia.lever)
        weighted += inertia.mass * ca.vertcat(com[0], com[2])
        mass += inertia.mass
    jac_com = ca.jacobian(weighted, q)
    force = jac_com @ qdd + ca.jacobian(jac_com @ qd, q) @ qd + ca.vertcat(0, mass * GRAVITY)
    moment = sigma * tau_hip + (hip[2] - point[1]) * force[0] - (hip[0] - point[0]) * force[1]
    return ca.Function("hip_reaction", [q, qd, qdd, tau_hip, point], [moment])


def _support_moment(leg: Leg) -> ca.Function:
    r"""(q (2,), qd (2,), qdd (2,), P (2,)) -> :math:`\Gamma` [N m] (:func:`_hip_reaction`).

    The hip torque from the swing leg's inverse dynamics
    (:func:`controllers.lift_optimizer._swing_dynamics`).
    """
    q, qd, qdd, point = (ca.SX.sym(name, 2) for name in ("q", "qd", "qdd", "P"))
    tau = _swing_dynamics(leg)(q, qd, qdd)
    moment = _hip_reaction(leg)(q, qd, qdd, tau[0], point)
    return ca.Function("support_moment", [q, qd, qdd, point], [moment])


#: Names of the scalar parameters of the blind NLP, after the heights and speeds.
PARAMS = (
    "r", "tread", "margin", "ramp", "m_o", "m_2", "t_p", "t_rel", "w_max", "z_b",
    "q_h0", "q_k0", "P_x", "P_z", "w_time", "w_react", "w_effort", "j_max", "guard",
    "kp_inv", "kd", "lead_h", "lead_k", "step_max", "rate_max", "w_apex", "tgt_h", "tgt_k",
)  # fmt: skip


@dataclass
class _BlindNlp:
    """A built blind-lift NLP: solvers, variable layout and what unpacks a solution."""

    problem: dict[str, ca.SX]
    solver: ca.Function
    warm: ca.Function | None
    nw: int
    slices: dict[str, slice]
    g_bounds: tuple[np.ndarray, np.ndarray]
    rows: dict[str, slice]
    unpack: ca.Function
    build_time_s: float

    @property
    def warm_solver(self) -> ca.Function:
        """The warm-start solver, built on first use."""
        if self.warm is None:
            self.warm = ca.nlpsol("blind_lift_warm", "ipopt", self.problem, ipopt_options(True))
        return self.warm


def corner_guard(problem: BlindLiftProblem, wheel_radius: float) -> float:
    """Extra corner margin the plan keeps so that heights between its scenarios keep theirs [m].

    A centre at least ``R = r + m`` from two corners ``dh`` apart on one riser is at least
    ``sqrt(R^2 - dh^2 / 4) ~ R - dh^2 / (8 R)`` from any corner between them.
    """
    heights = problem.heights(wheel_radius)
    gap = float(np.max(-np.diff(heights)))
    return gap * gap / (8.0 * (wheel_radius + problem.margin))


def _layout(problem: BlindLiftProblem) -> tuple[int, int, int, int, bool, str]:
    """What fixes the NLP's structure (one build serves every problem with the same layout)."""
    return (
        problem.lift_knots,
        problem.segment_knots,
        problem.scenario_heights,
        problem.scenario_speeds,
        problem.floor_last,
        problem.end_pose,
    )


class _Rows:
    """Constraint rows with bounds and named slices."""

    def __init__(self) -> None:
        self.expr: list[ca.SX] = []
        self.lo: list[float] = []
        self.hi: list[float] = []
        self.slices: dict[str, slice] = {}
        self.size = 0

    def add(self, name: str, expr: ca.SX, lo: float, hi: float) -> None:
        n = int(expr.numel())
        start = self.slices[name].start if name in self.slices else self.size
        if name in self.slices and self.slices[name].stop != self.size:
            raise RuntimeError(f"rows {name!r} must be added contiguously")
        self.expr.append(expr)
        self.lo.extend([lo] * n)
        self.hi.extend([hi] * n)
        self.size += n
        self.slices[name] = slice(start, self.size)


def build_blind_problem(leg: Leg, problem: BlindLiftProblem) -> _BlindNlp:
    """Build the NLP of a blind lift for ``problem``'s layout (heights, speeds, knots, end).

    Heights, speeds, margins, times, weights and limits are parameters or bounds, so one
    build serves a sweep over ranges, radii and limits.
    """
    start = time.perf_counter()
    n_l, n_s = problem.lift_knots, problem.segment_knots
    heights_n, speeds_n = problem.scenario_heights, problem.scenario_speeds
    segments, n = problem.segments, problem.knots
    kin = leg_kinematics(leg.model, leg.hip_joint, leg.knee_joint, leg.wheel_joint, leg.q_reference)
    fk, jac_fk = kin.wheel_centre_in_root_function, kin.wheel_centre_jacobian_in_root_function
    dyn, reaction = _swing_dynamics(leg), _hip_reaction(leg)
    p = ca.SX.sym("p", 2 * heights_n + speeds_n + len(PARAMS))
    hs, es = p[:heights_n], p[heights_n : 2 * heights_n]
    vs = p[2 * heights_n : 2 * heights_n + speeds_n]
    par = {name: p[2 * heights_n + speeds_n + i] for i, name in enumerate(PARAMS)}
    q, qd = ca.SX.sym("q", 2, n + 1), ca.SX.sym("qd", 2, n + 1)
    a = ca.SX.sym("a", 2, n)
    phi = ca.SX.sym("phi", heights_n * speeds_n, n)
    dur = ca.SX.sym("dur", 1 + segments)
    apex = ca.SX.sym("apex")
    w = ca.vertcat(ca.vec(q), ca.vec(qd), ca.vec(a), ca.vec(phi), dur, apex)
    sizes = {
        "q": 2 * (n + 1),
        "qd": 2 * (n + 1),
        "a": 2 * n,
        "phi": phi.numel(),
        "dur": 1 + segments,
        "apex": 1,
    }
    slices, offset = {}, 0
    for key, size in sizes.items():
        slices[key] = slice(offset, offset + size)
        offset += size
    dts = [dur[0] / n_l] * n_l + [dur[1 + j] / n_s for j in range(segments) for _ in range(n_s)]
    times = [ca.SX(0)]
    for dt in dts:
        times.append(times[-1] + dt)
    p0 = fk(par["q_h0"], par["q_k0"])
    rel = [fk(q[0, k], q[1, k]) for k in range(n + 1)]
    rows = _Rows()
    # Swing torques at the start of each interval and at the end: shared by the torque rows
    # and the support moment of the cost.
    tau = [dyn(q[:, k], qd[:, k], a[:, k]) for k in range(n)] + [dyn(q[:, n], qd[:, n], a[:, -1])]
    _add_joint_rows(rows, problem, hs, q, qd, a, dts, par, rel, p0, jac_fk, tau)
    _add_target_rows(rows, problem, q, qd, dts, par, tau, dyn)
    rise = ca.vertcat(*[rel[k][2] - p0[2] for k in range(1, n + 1)])
    rows.add("apex", apex - rise, 0, np.inf)
    # The lift phase's interval midpoints on the exact quadratic joint path: the corner is
    # also kept there (a short, low profile passes its knots and cuts the corner between them).
    mids = [
        (
            times[k] + 0.5 * dts[k],
            fk(*ca.vertsplit(q[:, k] + 0.5 * dts[k] * qd[:, k] + 0.125 * dts[k] ** 2 * a[:, k])),
        )
        for k in range(problem.lift_knots)
    ]
    _add_scenario_rows(rows, problem, hs, es, vs, par, q, phi, times, rel, mids)
    objective = _objective(problem, a, qd, q, dts, dur, phi, par, reaction, tau, dyn)
    objective += par["w_apex"] * apex
    nlp = {"x": w, "p": p, "f": objective, "g": ca.vertcat(*rows.expr)}
    solver = ca.nlpsol("blind_lift", "ipopt", nlp, ipopt_options(warm=False))
    centre = ca.horzcat(*[ca.vertcat(r[0], r[2]) for r in rel])
    unpack = ca.Function(
        "unpack",
        [w, p],
        [q, qd, a, ca.horzcat(*times), centre],
        ["w", "p"],
        ["q", "qd", "a", "t", "centre_in_base"],
    )
    bounds = (np.array(rows.lo), np.array(rows.hi))
    return _BlindNlp(
        nlp, solver, None, int(w.numel()), slices, bounds, rows.slices, unpack,
        time.perf_counter() - start,
    )  # fmt: skip


def _add_joint_rows(
    rows: _Rows,
    problem: BlindLiftProblem,
    hs: ca.SX,
    q: ca.SX,
    qd: ca.SX,
    a: ca.SX,
    dts: list[ca.SX],
    par: dict[str, ca.SX],
    rel: list[ca.SX],
    p0: ca.SX,
    jac_fk: ca.Function,
    tau: list[ca.SX],
) -> None:
    """Scenario-independent rows: dynamics, start and end, torques, floor, descent, heights."""
    n, n_l = problem.knots, problem.lift_knots
    for k in range(n):
        dt = dts[k]
        step_q = q[:, k + 1] - (q[:, k] + dt * qd[:, k] + 0.5 * dt * dt * a[:, k])
        rows.add("dynamics", ca.vertcat(step_q, qd[:, k + 1] - (qd[:, k] + dt * a[:, k])), 0, 0)
    padded = ca.horzcat(ca.DM.zeros(2, 1), a, ca.DM.zeros(2, 1))
    jerk = [(padded[:, k + 1] - padded[:, k]) / dts[min(k, n - 1)] for k in range(n + 1)]
    rows.add("jerk", ca.vertcat(*jerk) / par["j_max"], -1.0, 1.0)
    q0 = ca.vertcat(par["q_h0"], par["q_k0"])
    rows.add("start", ca.vertcat(q[:, 0] - q0, qd[:, 0]), 0, 0)
    rows.add("end_rest", qd[:, n], 0, 0)
    if problem.end_pose == "default":
        rows.add("end_pose", q[:, n] - q0, 0, 0)
    elif not problem.floor_last:
        rows.add("end_pose", rel[n][2] - p0[2], 0, 0)
    rows.add("torque", ca.vertcat(*tau), -np.inf, np.inf)  # bounds per solve
    # The last knot's height is an equality (end pose or the floor's touchdown) when pinned.
    pinned = problem.end_pose == "default" or problem.floor_last
    last = n if pinned else n + 1
    rows.add("floor", ca.vertcat(*[rel[k][2] - p0[2] for k in range(1, last)]), 0, np.inf)
    vz = [(jac_fk(q[0, k], q[1, k]) @ qd[:, k])[2] for k in range(n_l, n)]
    rows.add("descent_speed", ca.vertcat(*vz) / par["w_max"], -1.0, 0.0)
    touch = []
    for j in range(problem.scenario_heights):
        k = problem.touchdown_knot(j)
        if k == n and problem.end_pose == "default":
            continue  # the end pose already puts the wheel on the floor
        touch.append(rel[k][2] - p0[2] - hs[j])
    rows.add("touchdown_height", ca.vertcat(*touch), 0, 0)
    rows.add("duration", ca.sum1(ca.vertcat(*dts)), 0, np.inf)  # upper bound per solve


def target_leads(q: Any, qd: Any, tau: list[Any], kp_inv: Any, kd: Any) -> list[Any]:
    """PD-target leads ``(tau_k + kd qd_k) / kp`` per knot (:meth:`BlindLiftPlanner._pd_lead`)."""
    return [(tau[k] + kd * qd[:, k]) * kp_inv for k in range(len(tau))]


def _add_target_rows(
    rows: _Rows,
    problem: BlindLiftProblem,
    q: ca.SX,
    qd: ca.SX,
    dts: list[ca.SX],
    par: dict[str, ca.SX],
    tau: list[ca.SX],
    dyn: ca.Function,
) -> None:
    """What the policy's PD is played: the lead, the step at the trigger, the target's rate.

    The targets are the plan plus ``(tau + kd qd) / kp`` (:meth:`BlindLiftPlanner._pd_lead`:
    each knot's own interval acceleration, the last knot's at rest); the offsets the env adds
    to the policy's targets are ``q - q_0`` plus that lead, linear between knots.
    """
    n = problem.knots
    torques = [*tau[:n], dyn(q[:, n], qd[:, n], ca.DM.zeros(2))]
    leads = target_leads(q, qd, torques, par["kp_inv"], par["kd"])
    limit = ca.vertcat(par["lead_h"], par["lead_k"])
    rows.add("target_lead", ca.vertcat(*[lead / limit for lead in leads]), -1.0, 1.0)
    rows.add("target_step", leads[0] / par["step_max"], -1.0, 1.0)
    q0 = ca.vertcat(par["q_h0"], par["q_k0"])
    targets = [q[:, k] - q0 + leads[k] for k in range(n + 1)]
    reach_limit = ca.vertcat(par["tgt_h"], par["tgt_k"])
    rows.add("target_offset", ca.vertcat(*[t / reach_limit for t in targets]), -1.0, 1.0)
    change = [targets[k + 1] - targets[k] for k in range(n)]
    reach = [par["rate_max"] * dts[k] for k in range(n)]
    rows.add("target_rate", ca.vertcat(*[c - d for c, d in zip(change, reach, strict=True)]),
             -np.inf, 0.0)  # fmt: skip
    rows.add("target_rate", ca.vertcat(*[c + d for c, d in zip(change, reach, strict=True)]),
             0.0, np.inf)  # fmt: skip


def _add_scenario_rows(
    rows: _Rows,
    problem: BlindLiftProblem,
    hs: ca.SX,
    es: ca.SX,
    vs: ca.SX,
    par: dict[str, ca.SX],
    q: ca.SX,
    phi: ca.SX,
    times: list[ca.SX],
    rel: list[ca.SX],
    mids: list[tuple[ca.SX, ca.SX]],
) -> None:
    """Per scenario (height j, speed i): outside the step, corner margin, landing window.

    The corner margin is kept at the knots of the lift phase and at its intervals' midpoints
    (``mids``: time and wheel centre in the base frame).

    Row groups are named per height (``box3``, ``over_tread3``, ...) so that a solve can
    switch a height's landing window off (a riser the wheel rolls over).
    """
    r, tread, n_l = par["r"], par["tread"], problem.lift_knots
    for j in range(problem.scenario_heights):
        h, edge, k_td = hs[j], es[j], problem.touchdown_knot(j)
        far = edge + tread
        vertices = [ca.vertcat(x, z) for x, z in ((edge, h), (edge, -1.0), (far, h), (far, -1.0))]
        box: list[ca.SX] = []
        corner: list[ca.SX] = []
        riser: list[ca.SX] = []
        window: list[ca.SX] = []
        for i in range(problem.scenario_speeds):
            s, v = j * problem.scenario_speeds + i, vs[i]
            for k in range(1, k_td + 1):
                release = _smootherstep(ca.fmin(times[k] / par["t_rel"], 1.0))
                base_x = v * (times[k] + par["t_p"]) * release
                c = ca.vertcat(base_x + rel[k][0], par["z_b"] + rel[k][2])
                normal = ca.vertcat(ca.cos(phi[s, k - 1]), ca.sin(phi[s, k - 1]))
                box.extend(ca.dot(normal, c - vertex) - r for vertex in vertices)
                riser.append(far - r - par["m_2"] - c[0])
                if k <= n_l:
                    margin = par["margin"] + par["guard"]
                    need = r + margin * ca.fmin(1.0, (times[k] / par["ramp"]) ** 2)
                    corner.append(ca.sumsqr(c - ca.vertcat(edge, h)) - need * need)
                if k >= n_l:
                    window.append(c[0] - edge - par["m_o"])
            for when, centre in mids:
                release = _smootherstep(ca.fmin(when / par["t_rel"], 1.0))
                base_x = v * (when + par["t_p"]) * release
                c = ca.vertcat(base_x + centre[0], par["z_b"] + centre[2])
                margin = par["margin"] + par["guard"]
                need = r + margin * ca.fmin(1.0, (when / par["ramp"]) ** 2)
                corner.append(ca.sumsqr(c - ca.vertcat(edge, h)) - need * need)
        rows.add(f"box{j}", ca.vertcat(*box), 0, np.inf)
        rows.add(f"corner{j}", ca.vertcat(*corner), 0, np.inf)
        rows.add(f"second_riser{j}", ca.vertcat(*riser), 0, np.inf)
        rows.add(f"over_tread{j}", ca.vertcat(*window), 0, np.inf)


def _objective(
    problem: BlindLiftProblem,
    a: ca.SX,
    qd: ca.SX,
    q: ca.SX,
    dts: list[ca.SX],
    dur: ca.SX,
    phi: ca.SX,
    par: dict[str, ca.SX],
    reaction: ca.Function,
    tau: list[ca.SX],
    dyn: ca.Function,
) -> ca.SX:
    r"""Effort, support-moment change, duration, and smooth separating directions.

    .. math:: w_e \sum_k \Delta t_k \lVert a_k \rVert^2
        + w_\Gamma \sum_k \Delta t_k (\Gamma_k - \Gamma_{rest})^2 + w_T T
        + \epsilon \sum \lVert \phi_{k+1} - \phi_k \rVert^2
    """
    point = ca.vertcat(par["P_x"], par["P_z"])
    q0 = ca.vertcat(par["q_h0"], par["q_k0"])
    zero = ca.DM.zeros(2)
    rest = reaction(q0, zero, zero, dyn(q0, zero, zero)[0], point)
    effort = ca.SX(0)
    support = ca.SX(0)
    for k in range(problem.knots):
        effort += dts[k] * ca.sumsqr(a[:, k])
        change = reaction(q[:, k], qd[:, k], a[:, k], tau[k][0], point) - rest
        support += dts[k] * change * change
    smooth = PHI_SMOOTHING * ca.sumsqr(phi[:, 1:] - phi[:, :-1])
    return (
        par["w_effort"] * effort + par["w_react"] * support + par["w_time"] * ca.sum1(dur) + smooth
    )


@dataclass
class BlindLiftResult:
    """Outcome of :meth:`BlindLiftPlanner.solve`.

    Attributes:
        success: IPOPT converged and the independent check passed (:attr:`check`).
        instruction: The profile (also when not successful, for plots and diagnosis).
        check: The independent check on the fine grid of heights, speeds and times.
        status: IPOPT's return status.
        iterations: IPOPT iterations.
        solve_time_s: Wall-clock time of the IPOPT call [s].
        build_time_s: Wall-clock time of building the NLP [s] (0 when it was built before).
        warm_started: Whether the solve started from a previous solution.
        violated: NLP row group -> largest violation at the returned point (only > 1e-6).
    """

    success: bool
    instruction: Instruction
    check: BlindCheck
    status: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    warm_started: bool
    violated: dict[str, float] = field(default_factory=dict)


@dataclass
class _Warm:
    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray


@dataclass
class BlindLiftPlanner:
    """Builds blind-lift NLPs once per layout and warm-starts later solves of the same layout.

    Attributes:
        leg: The leg to plan for.
        robot: Robot name stored in instructions.
        side: ``"L"`` or ``"R"``.
        kp: Leg PD stiffness [N m/rad] the profile is played through; the PD targets lead the
            plan by ``(tau + kd qd) / kp`` (swing-leg inverse dynamics). ``None``: no lead.
        kd: Leg PD damping [N m s/rad].
    """

    leg: Leg
    robot: str = "robot"
    side: str = "L"
    kp: float | None = None
    kd: float = 0.0
    _nlps: dict[tuple, _BlindNlp] = field(default_factory=dict, repr=False)
    _warm: dict[tuple, _Warm] = field(default_factory=dict, repr=False)

    @classmethod
    def for_robot(cls, spec: RobotSpec, side: str = "L") -> BlindLiftPlanner:
        """A planner for one leg of a spec, with the spec's leg PD gains for the targets."""
        from models.leg import leg_from_spec

        leg = leg_from_spec(spec, "L" if side == "L" else "R")
        return cls(leg, spec.name, side, kp=spec.leg_kp, kd=spec.leg_kd)

    def nlp(self, problem: BlindLiftProblem) -> tuple[_BlindNlp, bool]:
        """The built NLP of this problem's layout, and whether it was built by this call."""
        key = _layout(problem)
        built = key not in self._nlps
        if built:
            self._nlps[key] = build_blind_problem(self.leg, problem)
        return self._nlps[key], built

    def forget_warm_start(self) -> None:
        """Drop stored solutions so the next solve starts cold."""
        self._warm.clear()

    def solve(
        self, problem: BlindLiftProblem, wheel_radius: float | None = None, *, warm: bool = True
    ) -> BlindLiftResult:
        """Plan one blind lift.

        A stored solution of the same layout is tried first (``warm``). Otherwise, or if that
        fails, the solve goes by continuation in the speed range: from the geometric guess
        with the speeds squeezed to a tenth of their spread around the middle, then half of
        it, then all of it, each warm-started from the one before (a wide speed range from a
        cold start often ends in IPOPT's restoration phase). Only the last solve is checked.

        Args:
            problem: Ranges, margins, limits and knots.
            wheel_radius: Override the leg's wheel radius [m] (a "what if" for sweeps).
            warm: Start from the stored solution of this layout, if any.
        """
        r = self.leg.wheel_radius if wheel_radius is None else float(wheel_radius)
        if not (math.isfinite(r) and r > 0):
            raise InvalidValueError("wheel_radius", r, "> 0 m")
        nlp, built = self.nlp(problem)
        build_time = nlp.build_time_s if built else 0.0
        stored = self._warm.get(_layout(problem)) if warm else None
        if stored is not None:
            result = self._solve_once(nlp, problem, r, stored)
            if result.success:
                result.build_time_s = build_time
                return result
        lo, hi = problem.speed_range
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        fractions = (0.1, 0.5, 1.0) if half > 0 else (1.0,)
        start: _Warm | None = None
        spent, iterations = 0.0, 0
        for fraction in fractions:
            speeds = (mid - fraction * half, mid + fraction * half)
            stage = problem if fraction == 1.0 else dataclasses.replace(problem, speed_range=speeds)
            result = self._solve_once(nlp, stage, r, start, check=fraction == 1.0)
            spent += result.solve_time_s
            iterations += result.iterations
            if result.status not in SOLVED:
                break
            start = self._warm.get(_layout(problem))
        if fraction != 1.0:
            result = self._solve_once(nlp, problem, r, start)
            spent += result.solve_time_s
            iterations += result.iterations
        result.solve_time_s, result.iterations = spent, iterations
        result.build_time_s, result.warm_started = build_time, False
        return result

    def _solve_once(
        self,
        nlp: _BlindNlp,
        problem: BlindLiftProblem,
        r: float,
        start: _Warm | None,
        *,
        check: bool = True,
    ) -> BlindLiftResult:
        """One IPOPT call from ``start`` (or the geometric guess); stores the solution if solved."""
        leg = self.leg
        p = self._params(problem, r)
        lbx, ubx = self._bounds(nlp, problem)
        lbg, ubg = (b.copy() for b in nlp.g_bounds)
        n = problem.knots
        tau_max = np.tile([leg.hip_torque_limit, leg.knee_torque_limit], n + 1)
        lbg[nlp.rows["torque"]], ubg[nlp.rows["torque"]] = -tau_max, tau_max
        ubg[nlp.rows["duration"]] = problem.lift_duration
        for j, height in enumerate(problem.heights(r)):
            if not problem.windowed(height, r):
                for group in ("second_riser", "over_tread"):
                    lbg[nlp.rows[f"{group}{j}"]] = -np.inf
        args: dict[str, Any] = {"p": p, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        if start is not None:
            args.update(x0=start.x, lam_x0=start.lam_x, lam_g0=start.lam_g)
        else:
            args["x0"] = self._initial_guess(nlp, problem, r)
        solver = nlp.warm_solver if start is not None else nlp.solver
        t0 = time.perf_counter()
        sol = solver(**args)
        solve_time = time.perf_counter() - t0
        stats = solver.stats()
        x = np.array(sol["x"]).ravel()
        g = np.array(sol["g"]).ravel()
        gap = np.maximum(lbg - g, g - ubg)
        violated: dict[str, float] = {}
        for name, rows in nlp.rows.items():
            group = name.rstrip("0123456789")
            worst = float(np.max(gap[rows], initial=0.0))
            violated[group] = max(violated.get(group, 0.0), worst)
        instruction, result_check = self._instruction(
            nlp, problem, x, p, r, stats, solve_time, check=check
        )
        solved = str(stats["return_status"]) in SOLVED
        if solved:
            lam_x, lam_g = (np.array(sol[k]).ravel() for k in ("lam_x", "lam_g"))
            self._warm[_layout(problem)] = _Warm(x, lam_x, lam_g)
        return BlindLiftResult(
            solved and result_check.ok,
            instruction,
            result_check,
            str(stats["return_status"]),
            int(stats["iter_count"]),
            solve_time,
            0.0,
            start is not None,
            {k: v for k, v in violated.items() if v > 1e-6},
        )

    def _params(self, problem: BlindLiftProblem, r: float) -> np.ndarray:
        leg = self.leg
        p0 = leg.wheel_centre_in_root(leg.q_hip_reference, leg.q_knee_reference)
        values = {
            "r": r,
            "tread": problem.tread,
            "margin": problem.margin,
            "ramp": problem.margin_ramp,
            "m_o": problem.over_tread_margin,
            "m_2": problem.riser_margin,
            "t_p": problem.pre_trigger_time,
            "t_rel": problem.release_time,
            "w_max": problem.descent_speed_limit,
            "z_b": standing_base_height(leg, r),
            "q_h0": leg.q_hip_reference,
            "q_k0": leg.q_knee_reference,
            "P_x": float(p0[0]),
            "P_z": float(p0[2]) - r,
            "w_time": problem.time_weight,
            "w_react": problem.reaction_weight,
            "w_effort": problem.effort_weight,
            "j_max": problem.jerk_limit,
            "guard": corner_guard(problem, r),
            "kp_inv": 0.0 if self.kp is None else 1.0 / self.kp,
            "kd": self.kd,
            "lead_h": problem.hip_lead_limit,
            "lead_k": problem.knee_lead_limit,
            "step_max": max(problem.target_step_limit, 1e-9),
            "rate_max": problem.target_rate_limit,
            "w_apex": problem.apex_weight,
            "tgt_h": problem.hip_target_limit,
            "tgt_k": problem.knee_target_limit,
        }
        scalars = [values[name] for name in PARAMS]
        heights = problem.heights(r)
        edges = [float(p0[0]) + contact_offset(r, h) for h in heights]
        return np.concatenate([heights, edges, problem.speeds, scalars])

    def _bounds(self, nlp: _BlindNlp, problem: BlindLiftProblem) -> tuple[np.ndarray, np.ndarray]:
        leg, n = self.leg, problem.knots
        lbx, ubx = np.full(nlp.nw, -np.inf), np.full(nlp.nw, np.inf)
        lbx[nlp.slices["q"]] = np.tile([leg.hip_range[0], leg.knee_range[0]], n + 1)
        ubx[nlp.slices["q"]] = np.tile([leg.hip_range[1], leg.knee_range[1]], n + 1)
        vmax = np.tile([leg.hip_velocity_limit, leg.knee_velocity_limit], n + 1)
        lbx[nlp.slices["qd"]], ubx[nlp.slices["qd"]] = -vmax, vmax
        amax = np.full((n, 2), problem.acceleration_limit)
        amax[[0, -1]] = problem.end_acceleration_limit
        lbx[nlp.slices["a"]], ubx[nlp.slices["a"]] = -amax.ravel(), amax.ravel()
        dur = nlp.slices["dur"]
        lbx[dur] = np.r_[0.03, np.full(problem.segments, 2e-3)]
        ubx[dur] = problem.lift_duration
        return lbx, ubx

    def _initial_guess(self, nlp: _BlindNlp, problem: BlindLiftProblem, r: float) -> np.ndarray:
        """A geometric lift: up and forward over the highest step, then down over the tread.

        The wheel centre (base frame) rises on a smoothstep to the highest step's clearance,
        then comes down through the scenario heights at the segment knots while its world x
        for the middle speed stays mid-window; joint angles knot by knot by damped
        Gauss-Newton on the leg's kinematics. Separating directions point from each step
        box's nearest point to the guessed centre.
        """
        leg = self.leg
        n_l, n_s = problem.lift_knots, problem.segment_knots
        heights, speeds = problem.heights(r), problem.speeds
        p0 = leg.wheel_centre_in_root(leg.q_hip_reference, leg.q_knee_reference)
        t_lift = min(0.2, 0.35 * problem.lift_duration)
        drops = np.diff(np.r_[heights[0] + problem.margin + 0.02, heights, 0.0])
        drops = -drops[: problem.segments]
        t_down = min(0.25, 0.5 * problem.lift_duration) * (drops + 0.01) / np.sum(drops + 0.01)
        dts = np.r_[np.full(n_l, t_lift / n_l), np.repeat(t_down / n_s, n_s)]
        t = np.r_[0.0, np.cumsum(dts)]
        v_mid = float(np.mean(speeds))
        base_mid = base_path(t, v_mid, problem)
        target_x = p0[0] + contact_offset(r, heights[0]) + problem.over_tread_margin
        target_x += 0.5 * problem.landing_window(r)
        rise = heights[0] + problem.margin + 0.02
        u = _smootherstep(np.clip(t / t_lift, 0.0, 1.0))
        wz = np.where(t <= t_lift, u * rise, 0.0)
        wx = p0[0] + u * (target_x - base_mid - p0[0])
        z_knots = np.r_[rise, heights, 0.0][: problem.segments + 1]
        for j in range(problem.segments):
            k0 = n_l + j * n_s
            wz[k0 : k0 + n_s + 1] = np.linspace(z_knots[j], z_knots[j + 1], n_s + 1)
        wx[n_l:] = target_x - base_mid[n_l:]
        if problem.end_pose == "default":
            wx[-1] = p0[0]
        q = self._inverse_kinematics(wx, p0[2] + wz)
        qd = np.asarray(np.gradient(q, t, axis=1))
        qd[:, 0] = qd[:, -1] = 0.0
        a = np.diff(qd, axis=1) / dts
        x0 = np.zeros(nlp.nw)
        x0[nlp.slices["q"]] = q.T.ravel()
        x0[nlp.slices["qd"]] = qd.T.ravel()
        x0[nlp.slices["a"]] = np.clip(
            a, -problem.end_acceleration_limit, problem.end_acceleration_limit
        ).T.ravel()
        x0[nlp.slices["phi"]] = self._phi_guess(problem, r, t, wx, p0[2] + wz, p0).ravel(order="F")
        x0[nlp.slices["dur"]] = np.r_[t_lift, t_down]
        x0[nlp.slices["apex"]] = float(np.max(wz))
        return x0

    def _inverse_kinematics(self, wx: np.ndarray, wz: np.ndarray) -> np.ndarray:
        """Joint angles (2, K) putting the wheel centre at (wx, wz) (base frame), knot by knot."""
        leg = self.leg
        lo = np.array([leg.hip_range[0], leg.knee_range[0]])
        hi = np.array([leg.hip_range[1], leg.knee_range[1]])
        current = np.array([leg.q_hip_reference, leg.q_knee_reference])
        q = np.empty((2, len(wx)))
        for k, goal in enumerate(np.column_stack([wx, wz])):
            for _ in range(30):
                c = leg.wheel_centre_in_root(*current)[[0, 2]]
                err = goal - c
                if np.linalg.norm(err) < 1e-7:
                    break
                jac = np.empty((2, 2))
                for col in range(2):
                    dq = np.zeros(2)
                    dq[col] = 1e-6
                    jac[:, col] = (leg.wheel_centre_in_root(*(current + dq))[[0, 2]] - c) / 1e-6
                step = np.linalg.solve(jac.T @ jac + 1e-4 * np.eye(2), jac.T @ err)
                current = np.clip(current + step, lo, hi)
            q[:, k] = current
        q[:, 0] = [leg.q_hip_reference, leg.q_knee_reference]
        return q

    def _phi_guess(
        self,
        problem: BlindLiftProblem,
        r: float,
        t: np.ndarray,
        wx: np.ndarray,
        wz: np.ndarray,
        p0: np.ndarray,
    ) -> np.ndarray:
        """Separating directions (scenarios, knots) from each step's nearest point to the guess."""
        speeds = problem.speeds
        z_b = standing_base_height(self.leg, r)
        phi = np.empty((problem.scenario_heights * problem.scenario_speeds, problem.knots))
        for j, h in enumerate(problem.heights(r)):
            edge = p0[0] + contact_offset(r, h)
            for i, v in enumerate(speeds):
                base = base_path(t, float(v), problem)
                cx, cz = (base + wx)[1:], (z_b + wz)[1:]
                nearest_x = np.clip(cx, edge, edge + problem.tread)
                nearest_z = np.minimum(cz, h)
                angle = np.arctan2(cz - nearest_z, cx - nearest_x + 1e-9 * (cx == nearest_x))
                inside = (cx >= edge) & (cz <= h)
                angle[inside] = np.pi / 2
                phi[j * len(speeds) + i] = angle
        return phi

    def _pd_lead(self, q: np.ndarray, qd: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """How far the PD targets lead the plan, ``(tau + kd qd) / kp`` per knot [rad] (2, K).

        ``tau`` is the swing leg's inverse dynamics with each knot's interval acceleration;
        at the last knot the leg holds still (gravity only). Zero without ``kp``.
        """
        if self.kp is None:
            return np.zeros_like(q)
        acc_knots = np.concatenate([acc, np.zeros((2, 1))], axis=1)
        tau = np.column_stack(
            [swing_torque(self.leg, q[:, k], qd[:, k], acc_knots[:, k]) for k in range(q.shape[1])]
        )
        return np.asarray((tau + self.kd * qd) / self.kp)

    def _instruction(
        self,
        nlp: _BlindNlp,
        problem: BlindLiftProblem,
        x: np.ndarray,
        p: np.ndarray,
        r: float,
        stats: dict,
        solve_time: float,
        *,
        check: bool = True,
    ) -> tuple[Instruction, BlindCheck]:
        """The solution as an ``Instruction`` (design scenario: highest step, middle speed).

        ``check=False`` (a continuation stage) skips the independent check: the result then
        carries ``UNCHECKED`` and is not a success.
        """
        t, q, qd, acc, centre, motion_end = _knots_to_lift_end(nlp, problem, x, p)
        leg = self.leg
        lead = self._pd_lead(q, qd, acc)
        speed = float(np.mean(problem.speeds))
        height = float(problem.height_range[1])
        p0 = leg.wheel_centre_in_root(leg.q_hip_reference, leg.q_knee_reference)
        edge = float(p0[0] + contact_offset(r, height))
        base_x = base_path(t, speed, problem)
        base_z = standing_base_height(leg, r)
        params: dict[str, Any] = {
            "method": BLIND,
            "height_range": list(problem.height_range),
            "speed_range": list(problem.speed_range),
            "descent_start_s": float(t[problem.lift_knots]),
            "motion_end_s": motion_end,
            "lift_duration_s": float(t[-1]),
            "pd_gains": None if self.kp is None else [self.kp, self.kd],
            "knot_velocity": {"hip": qd[0].tolist(), "knee": qd[1].tolist()},
            "problem": _problem_dict(problem),
        }  # the independent check's summary is added below
        instruction = Instruction(
            robot=self.robot,
            method="optimized",
            wheel_radius=r,
            leg=self.side,
            joints={"hip": leg.hip_joint, "knee": leg.knee_joint, "wheel": leg.wheel_joint},
            step=StepGeometry(height, problem.tread, edge),
            speed=speed,
            t=t,
            hip=q[0] - leg.q_hip_reference,
            knee=q[1] - leg.q_knee_reference,
            q_hip=q[0],
            q_knee=q[1],
            base_x=base_x,
            base_z=np.full_like(t, base_z),
            wheel_x=base_x + centre[0],
            wheel_z=base_z + centre[1],
            min_clearance=0.0,
            limits=leg_limits(leg, problem.acceleration_limit),
            solver=SolverInfo(
                "ipopt", str(stats["return_status"]), int(stats["iter_count"]), solve_time
            ),
            hip_target=q[0] + lead[0] - leg.q_hip_reference,
            knee_target=q[1] + lead[1] - leg.q_knee_reference,
            params=params,
        )
        if not check:
            return instruction, UNCHECKED
        result = check_blind_profile(instruction, leg, problem)
        params["check"] = result.summary()
        instruction = dataclasses.replace(instruction, min_clearance=result.min_corner_gap)
        return instruction, result


def _knots_to_lift_end(
    nlp: _BlindNlp, problem: BlindLiftProblem, x: np.ndarray, p: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """The solution's knots, held at rest to the end of the trigger's lift.

    Returns ``(t, q, qd, a, centre_in_base, motion_end)``. ``t`` starts at exactly 0; when the
    motion ends before ``problem.lift_duration`` one knot at rest (last posture, zero velocity
    and acceleration) is appended at the lift's end, so the env plays an instruction exactly as
    long as a lift. ``motion_end`` is the motion's own end [s].
    """
    out = nlp.unpack(w=x, p=p)
    q, qd = np.array(out["q"]), np.array(out["qd"])
    acc = np.array(out["a"])
    t = np.array(out["t"]).ravel()
    t[0] = 0.0
    centre = np.array(out["centre_in_base"])
    motion_end = float(t[-1])
    if motion_end < problem.lift_duration - 1e-9:
        t = np.r_[t, problem.lift_duration]
        q, centre = np.column_stack([q, q[:, -1]]), np.column_stack([centre, centre[:, -1]])
        qd, acc = np.column_stack([qd, np.zeros(2)]), np.column_stack([acc, np.zeros(2)])
    return t, q, qd, acc, centre, motion_end


class BlindRangeError(InvalidValueError):
    """No blind profile covers the height range; carries the highest top it reaches [m].

    Attributes:
        highest_reachable: The highest top of the height range (same bottom, same speeds)
            for which a profile passed its check [m], or ``None`` when none did.
    """

    def __init__(
        self, problem: BlindLiftProblem, highest: float | None, robot: str, status: str
    ) -> None:
        self.highest_reachable = highest
        (lo, hi), (v_lo, v_hi) = problem.height_range, problem.speed_range
        speeds = f"{v_lo:g}-{v_hi:g} m/s"
        if highest is None:
            super().__init__(
                "speed_range",
                [v_lo, v_hi],
                f"speeds at which one blind profile of {robot} lifts over steps from {lo:g} m "
                f"(none found at {speeds}; last IPOPT status {status})",
                "narrow the speed range or raise --descent-speed-limit",
            )
            return
        super().__init__(
            "height_range",
            [lo, hi],
            f"a range {robot}'s blind profile lifts over at {speeds} (highest reachable: "
            f"{highest:.3f} m)",
            f"lower the top to {highest:.3f} m or below, narrow the speed range, or raise "
            "--descent-speed-limit",
        )


def highest_reachable_top(
    planner: BlindLiftPlanner,
    problem: BlindLiftProblem,
    wheel_radius: float | None = None,
    tolerance: float = 0.005,
    *,
    first: float | None = None,
    tries: list[dict[str, Any]] | None = None,
) -> tuple[float | None, BlindLiftResult | None]:
    """Bisect the top of the height range for the highest one a blind profile covers.

    The bottom, the speeds and every other setting stay; each try is a full plan and check
    (warm-started from the last success). The bracket's top is the range's top or the leg's
    reach (:func:`lift_reach`), whichever is lower; the range's top itself is not tried.

    Args:
        planner: The planner (its leg).
        problem: The problem whose ``height_range`` top is searched, below its given top.
        wheel_radius: Override the leg's wheel radius [m].
        tolerance: Stop when the bracket is this narrow [m].
        first: The first top to try [m] (default: the bracket's middle), e.g. a neighbouring
            radius's answer in a sweep.
        tries: If given, every top tried is appended to it as ``{"top", "passed", "status",
            "failed"}`` (IPOPT's status and the check's failed groups).

    Returns:
        The highest top found [m] and its result, or ``(None, None)`` when every top down to
        ``tolerance`` above the bottom failed.
    """
    lo, hi = problem.height_range
    # Above the leg's reach no profile exists: bisect below it.
    ok_top, bad_top = lo, min(hi, max(lift_reach(planner.leg), lo))
    best: BlindLiftResult | None = None
    while bad_top - ok_top > tolerance:
        top = 0.5 * (ok_top + bad_top)
        if first is not None and ok_top < first < bad_top:
            top, first = float(first), None
        trial = dataclasses.replace(problem, height_range=(lo, top))
        result = planner.solve(trial, wheel_radius)
        if tries is not None:
            failed = sorted(k for k, v in result.check.violations.items() if v > 0)
            tries.append({"top": top, "passed": result.success, "status": result.status,
                          "failed": failed})  # fmt: skip
        if result.success:
            ok_top, best = top, result
        else:
            bad_top = top
    return (ok_top, best) if best is not None else (None, None)


def plan_blind_lift(
    planner: BlindLiftPlanner, problem: BlindLiftProblem, wheel_radius: float | None = None
) -> BlindLiftResult:
    """A blind lift that passed its independent check, or a typed error.

    Raises:
        BlindRangeError: No profile covers the range; the error names the highest top of the
            height range that one reaches (a bisection, see :func:`highest_reachable_top`),
            or the speed range when none does.
    """
    status = "not solved: the top is above the leg's reach"
    if problem.height_range[1] < lift_reach(planner.leg):
        result = planner.solve(problem, wheel_radius)
        if result.success and result.check.ok:
            return result
        status = result.status
    highest, _ = highest_reachable_top(planner, problem, wheel_radius)
    raise BlindRangeError(problem, highest, planner.robot, status)


def blind_summary(result: BlindLiftResult, leg: Leg) -> dict[str, Any]:
    """What a user reads first about a blind profile, JSON-ready.

    Ranges, duration, peak joint speeds and torques beside the leg's limits, what the lift
    does to the base (the support moment change and the torque step at the trigger), the
    touchdowns, the widest speed band its landing window allows, and the check.
    """
    ins, check = result.instruction, result.check
    problem = problem_from_instruction(ins)
    r = ins.wheel_radius
    peaks = check.peaks
    windowed = [row for row in check.touchdown if problem.windowed(row["height"], r)]
    last = max((row["time"] for row in windowed), default=math.nan)
    band = problem.landing_window(r) / (last + problem.pre_trigger_time)
    return {
        "robot": ins.robot,
        "leg": ins.leg,
        "method": BLIND,
        "wheel_radius_m": r,
        "height_range_m": list(problem.height_range),
        "speed_range_m_s": list(problem.speed_range),
        "widest_speed_band_m_s": round(band, 3),
        "duration_s": round(ins.duration, 4),
        "motion_end_s": round(float(ins.params["motion_end_s"]), 4),
        "descent_start_s": round(float(ins.params["descent_start_s"]), 4),
        "peak_speed_rad_s": {
            "hip": round(peaks["hip_velocity"], 3),
            "knee": round(peaks["knee_velocity"], 3),
        },
        "speed_limit_rad_s": {"hip": leg.hip_velocity_limit, "knee": leg.knee_velocity_limit},
        "peak_torque_nm": {
            "hip": round(peaks["hip_torque"], 2),
            "knee": round(peaks["knee_torque"], 2),
        },
        "torque_limit_nm": {"hip": leg.hip_torque_limit, "knee": leg.knee_torque_limit},
        "support_moment_change_max_nm": round(peaks["support_moment_change"], 2),
        "torque_step_at_trigger_nm": {
            "hip": round(peaks["hip_torque_step"], 2),
            "knee": round(peaks["knee_torque_step"], 2),
        },
        "pd_target": _target_summary(ins, problem),
        "touchdown_speed_max_m_s": round(max(row["speed"] for row in check.touchdown), 3),
        "min_corner_gap_m": round(check.min_corner_gap, 4),
        "check": {
            "ok": check.ok,
            "heights": len(check.heights),
            "speeds": len(check.speeds),
            "worst_margin": round(max(check.violations.values()), 6),
            "failed": sorted(k for k, v in check.violations.items() if v > 0),
        },
        "solver": {
            "status": result.status,
            "iterations": result.iterations,
            "solve_s": round(result.solve_time_s, 2),
            "build_s": round(result.build_time_s, 2),
        },
    }


def _target_summary(instruction: Instruction, problem: BlindLiftProblem) -> dict[str, Any]:
    """The played PD targets (:func:`target_measures`) beside their bounds, per joint."""
    measures = target_measures(instruction)
    limits = {
        "lead": ([problem.hip_lead_limit, problem.knee_lead_limit], LEAD_OFF),
        "step": ([problem.target_step_limit] * 2, LEAD_OFF),
        "rate": ([problem.target_rate_limit] * 2, RATE_OFF),
        "offset": ([problem.hip_target_limit, problem.knee_target_limit], LEAD_OFF),
    }
    out: dict[str, Any] = {}
    for key, values in measures.items():
        out[key] = {"hip": round(float(values[0]), 3), "knee": round(float(values[1]), 3)}
        (hip, knee), off = limits[key]
        if min(hip, knee) < off:  # a bound that is on
            out[key + "_limit"] = {"hip": hip, "knee": knee}
    return out


def summary_text(summary: dict[str, Any]) -> str:
    """:func:`blind_summary` on one screen."""
    s = summary
    (h_lo, h_hi), (v_lo, v_hi) = s["height_range_m"], s["speed_range_m_s"]
    speed, limit = s["peak_speed_rad_s"], s["speed_limit_rad_s"]
    torque, t_limit = s["peak_torque_nm"], s["torque_limit_nm"]
    step, check, solver = s["torque_step_at_trigger_nm"], s["check"], s["solver"]
    verdict = "passed" if check["ok"] else "FAILED (" + ", ".join(check["failed"]) + ")"
    lines = [
        f"blind lift for {s['robot']} (leg {s['leg']}, wheel radius {s['wheel_radius_m']:g} m)",
        f"  heights      {h_lo:g}-{h_hi:g} m",
        f"  speeds       {v_lo:g}-{v_hi:g} m/s (its landing window allows a band of up to "
        f"{s['widest_speed_band_m_s']:g} m/s)",
        f"  duration     {s['duration_s']:g} s (moves until {s['motion_end_s']:g} s, comes down "
        f"from {s['descent_start_s']:g} s)",
        f"  joint speed  hip {speed['hip']:.2f} / {limit['hip']:g} rad/s, knee "
        f"{speed['knee']:.2f} / {limit['knee']:g} rad/s",
        f"  torque       hip {torque['hip']:.1f} / {t_limit['hip']:g} N m, knee "
        f"{torque['knee']:.1f} / {t_limit['knee']:g} N m",
        f"  on the base  support moment change <= {s['support_moment_change_max_nm']:.1f} N m; "
        f"torque step at the trigger hip {step['hip']:.1f}, knee {step['knee']:.1f} N m",
        _target_line(s["pd_target"]),
        f"  touchdown    <= {s['touchdown_speed_max_m_s']:.2f} m/s; corner gap >= "
        f"{s['min_corner_gap_m'] * 100:.1f} cm",
        f"  check        {verdict} on {check['heights']} heights x {check['speeds']} speeds "
        f"(worst margin {check['worst_margin']:.2g})",
        f"  solver       {solver['status']}, {solver['iterations']} iterations, "
        f"{solver['solve_s']:g} s (+ {solver['build_s']:g} s build)",
    ]
    return "\n".join(lines)


def _target_line(target: dict[str, Any]) -> str:
    """One line of the PD targets: lead, step at the trigger, rate, largest offset."""

    def pair(key: str, unit: str) -> str:
        value, limit = target[key], target.get(key + "_limit")
        text = f"{value['hip']:.2f}/{value['knee']:.2f}"
        if limit is not None:
            text += f" (<= {limit['hip']:g}/{limit['knee']:g})"
        return f"{text} {unit}"

    return (
        f"  PD targets   hip/knee lead {pair('lead', 'rad')}, at the trigger {pair('step', 'rad')}"
        f", rate {pair('rate', 'rad/s')}, offset {pair('offset', 'rad')}"
    )


def _problem_dict(problem: BlindLiftProblem) -> dict[str, Any]:
    data = dataclasses.asdict(problem)
    data["height_range"] = list(problem.height_range)
    data["speed_range"] = list(problem.speed_range)
    return data


def problem_from_instruction(instruction: Instruction) -> BlindLiftProblem:
    """The ``BlindLiftProblem`` a blind instruction was planned for (from its metadata).

    Raises:
        InvalidValueError: Not a blind instruction.
    """
    if not is_blind(instruction):
        raise InvalidValueError(
            "instruction",
            instruction.params.get("method", instruction.method),
            "a blind instruction (params.method = 'blind')",
            "make one with ctbc profile --method blind",
        )
    data = dict(instruction.params["problem"])
    # Profiles planned before the PD-target bounds existed were planned without them.
    for name in TARGET_BOUND_FIELDS:
        data.setdefault(name, RATE_OFF if name == "target_rate_limit" else LEAD_OFF)
    data.setdefault("apex_weight", 0.0)
    data["height_range"] = tuple(data["height_range"])
    data["speed_range"] = tuple(data["speed_range"])
    return BlindLiftProblem(**data)


def is_blind(instruction: Instruction) -> bool:
    """Whether ``instruction`` is a blind lift (its metadata says so)."""
    return instruction.params.get("method") == BLIND and "problem" in instruction.params


def base_path(t: np.ndarray, speed: float, problem: BlindLiftProblem) -> np.ndarray:
    """Where the base carries the wheel [m] at times ``t`` [s] for one speed [m/s].

    ``v (t + t_p) S(t / t_r)``: the base drove ``v t_p`` past the contact before the lift
    acted and goes on at ``v``; the riser holds the wheel back meanwhile (the leg's PD spring
    deflects), and the deflection is given back to the wheel over ``release_time``. Relative
    to the base's own position ``v (t + t_p)``, the wheel lags by the deflection
    ``v (t + t_p)(1 - S)``.
    """
    time = np.asarray(t, dtype=float)
    ramp = _smootherstep(np.minimum(time / problem.release_time, 1.0))
    return speed * (time + problem.pre_trigger_time) * ramp


def swing_torque(leg: Leg, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """Hip and knee torques [N m] of the swinging leg (Pinocchio RNEA, fixed base, wheel still)."""
    model = leg.model
    data = model.createData()
    v, a = np.zeros(model.nv), np.zeros(model.nv)
    idx = [model.joints[leg.joint_id(name)].idx_v for name in (leg.hip_joint, leg.knee_joint)]
    v[idx], a[idx] = qd, qdd
    return np.asarray(pin.rnea(model, data, leg.configuration(*q), v, a)[idx])


@dataclass(frozen=True)
class BlindCheck:
    """The independent check of a blind profile (:func:`check_blind_profile`).

    Attributes:
        ok: Every group's violation is <= 0.
        violations: Constraint group -> largest violation beyond its tolerance, in the
            group's unit ([m], [m/s], [rad], [rad/s], [rad/s^2], [N m], [s]); <= 0 holds.
        worst: Scenario group -> the checked ``{"height", "speed", "time"}`` of its largest
            violation.
        heights: Step heights checked [m] (a fine grid over the declared range).
        speeds: Base speeds checked [m/s].
        substeps: Time points per knot interval.
        min_corner_gap: Smallest gap between the wheel circle and the edge corner while the
            wheel is airborne after the margin ramp, over every checked scenario [m].
        touchdown: Per checked height: ``{"height", "time", "speed", "past_edge_min",
            "past_edge_max"}``: when [s] and how fast [m/s, downward] the wheel touches that
            tread, and how far past the edge its centre is over the checked speeds [m].
        peaks: Largest ``|hip/knee velocity|`` [rad/s], ``|torque|`` [N m], ``|acceleration|``
            [rad/s^2], ``|support moment change|`` [N m] and the torque step at the trigger
            ``|tau(0) - tau_rest|`` per joint [N m].
    """

    ok: bool
    violations: dict[str, float]
    worst: dict[str, dict[str, float]]
    heights: tuple[float, ...]
    speeds: tuple[float, ...]
    substeps: int
    min_corner_gap: float
    touchdown: list[dict[str, float]]
    peaks: dict[str, float]

    def summary(self) -> dict[str, Any]:
        """JSON-ready digest (no per-height rows)."""
        return {
            "ok": self.ok,
            "violations": {k: round(v, 6) for k, v in self.violations.items()},
            "worst": self.worst,
            "heights": [self.heights[0], self.heights[-1], len(self.heights)],
            "speeds": [self.speeds[0], self.speeds[-1], len(self.speeds)],
            "substeps": self.substeps,
            "min_corner_gap_m": round(self.min_corner_gap, 5),
            "max_touchdown_speed_m_s": round(max(r["speed"] for r in self.touchdown), 4),
            "peaks": {k: round(v, 4) for k, v in self.peaks.items()},
        }


@dataclass(frozen=True)
class _Fine:
    """A profile on a fine time grid (exact quadratic joint paths between knots)."""

    t: np.ndarray  # (F,) [s]
    q: np.ndarray  # (2, F) [rad]
    qd: np.ndarray  # (2, F) [rad/s]
    a: np.ndarray  # (2, F) [rad/s^2], the acceleration of the interval a point starts
    centre: np.ndarray  # (2, F) wheel centre in the base frame (x, z) [m]
    vz: np.ndarray  # (F,) d/dt of the centre's z [m/s]


def _fine_path(leg: Leg, t: np.ndarray, q: np.ndarray, qd: np.ndarray, substeps: int) -> _Fine:
    """Sample the piecewise-quadratic joint path; wheel centre and its z speed by Pinocchio."""
    dts = np.diff(t)
    acc = np.diff(qd, axis=1) / dts
    s = np.linspace(0.0, 1.0, substeps + 1)[:-1]
    tau = np.concatenate([s * dt for dt in dts])
    k = np.repeat(np.arange(len(dts)), substeps)
    tf = np.r_[t[k] + tau, t[-1]]
    af = np.column_stack([acc[:, k], acc[:, -1:]])
    qf = np.column_stack([q[:, k] + qd[:, k] * tau + 0.5 * acc[:, k] * tau**2, q[:, -1:]])
    qdf = np.column_stack([qd[:, k] + acc[:, k] * tau, qd[:, -1:]])
    centre = np.empty((2, tf.size))
    vz = np.empty(tf.size)
    eps = 1e-6
    for i in range(tf.size):
        c = leg.wheel_centre_in_root(*qf[:, i])
        centre[:, i] = c[[0, 2]]
        dz = [
            (leg.wheel_centre_in_root(*(qf[:, i] + eps * np.eye(2)[col]))[2] - c[2]) / eps
            for col in range(2)
        ]
        vz[i] = float(np.dot(dz, qdf[:, i]))
    return _Fine(tf, qf, qdf, af, centre, vz)


def check_blind_profile(
    instruction: Instruction,
    leg: Leg,
    problem: BlindLiftProblem | None = None,
    *,
    heights: np.ndarray | None = None,
    speeds: np.ndarray | None = None,
    substeps: int = 10,
) -> BlindCheck:
    """Check a blind profile on a fine grid of heights, speeds and times, apart from the NLP.

    Joint paths are rebuilt from the knots (angles in ``q_hip``/``q_knee``, velocities in
    ``params["knot_velocity"]``, piecewise-constant accelerations), the wheel centre and its
    speed with Pinocchio, torques with Pinocchio's RNEA. Per checked height and speed:
    outside the step and the floor until touchdown (``CHORD_SLACK``), the corner margin while
    rising, before the second riser and over the first tread while coming down
    (``WINDOW_SLACK``); per height the touchdown speed; for the profile the joint limits, rest
    at both ends, the end at floor height, a monotone descent within its speed limit and the
    duration.

    Args:
        instruction: A blind instruction.
        leg: The leg it is for.
        problem: Its problem (default: the one in its metadata).
        heights: Step heights to check [m] (default: every 5 mm or finer over the range).
        speeds: Speeds to check [m/s] (default: 4x finer than the scenario speeds).
        substeps: Time points per knot interval.
    """
    problem = problem or problem_from_instruction(instruction)
    (h_lo, h_hi), (v_lo, v_hi) = problem.height_range, problem.speed_range
    if heights is None:
        count = max(4 * (problem.scenario_heights - 1) + 1, math.ceil((h_hi - h_lo) / 0.005) + 1)
        heights = np.linspace(h_lo, h_hi, count)
    if speeds is None:
        speeds = np.linspace(v_lo, v_hi, 4 * (problem.scenario_speeds - 1) + 1)
    t = instruction.t
    q = np.vstack([instruction.q_hip, instruction.q_knee])
    velocity = instruction.params.get("knot_velocity", {})
    qd = np.vstack([np.asarray(velocity.get(j, np.zeros_like(t)), dtype=float)
                    for j in ("hip", "knee")])  # fmt: skip
    if qd.shape != q.shape:
        raise InvalidValueError("params.knot_velocity", qd.shape, f"shape {q.shape}")
    fine = _fine_path(leg, t, q, qd, substeps)
    violations, worst = _joint_checks(leg, problem, instruction, q, qd, fine)
    r = instruction.wheel_radius
    scene, touchdown, gap = _scenario_checks(leg, problem, instruction, fine, heights, speeds, r)
    for name, (value, where) in scene.items():
        violations[name] = value
        worst[name] = where
    return BlindCheck(
        ok=all(v <= 0 for v in violations.values()),
        violations=violations,
        worst=worst,
        heights=tuple(float(h) for h in heights),
        speeds=tuple(float(v) for v in speeds),
        substeps=substeps,
        min_corner_gap=gap,
        touchdown=touchdown,
        peaks=_peaks(leg, fine, r),
    )


def _joint_checks(
    leg: Leg,
    problem: BlindLiftProblem,
    instruction: Instruction,
    q: np.ndarray,
    qd: np.ndarray,
    fine: _Fine,
) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
    """Scenario-independent groups: limits, rest at both ends, end height, descent, duration."""
    t, r = instruction.t, instruction.wheel_radius
    dts = np.diff(t)
    acc = np.diff(qd, axis=1) / dts
    predicted = q[:, :-1] + qd[:, :-1] * dts + 0.5 * acc * dts**2
    out: dict[str, float] = {"continuity": float(np.max(np.abs(predicted - q[:, 1:]))) - 1e-6}
    ranges = (leg.hip_range, leg.knee_range)
    vmax = (leg.hip_velocity_limit, leg.knee_velocity_limit)
    tmax = (leg.hip_torque_limit, leg.knee_torque_limit)
    pos = max(float(np.max(np.maximum(lo - fine.q[i], fine.q[i] - hi)))
              for i, (lo, hi) in enumerate(ranges))  # fmt: skip
    out["position"] = pos - 1e-6
    out["velocity"] = max(float(np.max(np.abs(qd[i])) - vmax[i]) for i in range(2)) - 1e-6
    a_lim = np.full(acc.shape[1], problem.acceleration_limit)
    # The motion's intervals (a held end, if any, is the last interval and is at rest).
    motion = int(np.searchsorted(t, float(instruction.params["motion_end_s"]) - 1e-9))
    a_lim[[0, motion - 1]] = problem.end_acceleration_limit
    out["acceleration"] = float(np.max(np.abs(acc) - a_lim)) - 1e-6
    padded = np.column_stack([np.zeros(2), acc[:, :motion], np.zeros(2)])
    jerk = np.diff(padded, axis=1) / np.r_[dts[:motion], dts[motion - 1]]
    out["jerk"] = float(np.max(np.abs(jerk))) - problem.jerk_limit * (1 + 1e-6)
    both_ends = [(q[:, k + e], qd[:, k + e], acc[:, k]) for k in range(len(dts)) for e in (0, 1)]
    points = [(fine.q[:, i], fine.qd[:, i], fine.a[:, i]) for i in range(fine.t.size)]
    torque = np.array([swing_torque(leg, *p) for p in points + both_ends])
    out["torque"] = float(np.max(np.abs(torque) - np.array(tmax))) - 1e-3
    q0 = np.array([leg.q_hip_reference, leg.q_knee_reference])
    out["start"] = float(np.max(np.abs(np.r_[q[:, 0] - q0, qd[:, 0]]))) - 1e-6
    out["end_rest"] = float(np.max(np.abs(qd[:, -1]))) - 1e-6
    p0 = leg.wheel_centre_in_root(*q0)
    out["end_height"] = abs(float(fine.centre[1, -1] - p0[2])) - 1e-5
    if problem.end_pose == "default":
        out["end_pose"] = float(np.max(np.abs(q[:, -1] - q0))) - 1e-6
    out["floor"] = float(np.max(p0[2] - fine.centre[1])) - CHORD_SLACK
    descent = fine.t >= float(instruction.params["descent_start_s"]) - 1e-12
    out["descent_up"] = float(np.max(fine.vz[descent])) - SPEED_SLACK
    out["descent_speed"] = float(np.max(-fine.vz[descent])) - problem.descent_speed_limit
    out["descent_speed"] -= SPEED_SLACK
    out["duration"] = abs(instruction.duration - problem.lift_duration) - 1e-6
    out.update(_target_checks(leg, problem, instruction, q, qd, acc))
    del r
    return out, {}


def played_targets(instruction: Instruction) -> np.ndarray:
    """The PD-target offsets an instruction plays (2, K) [rad]: hip, knee."""
    assert instruction.hip_target is not None and instruction.knee_target is not None
    return np.vstack([instruction.hip_target, instruction.knee_target])


def target_measures(instruction: Instruction) -> dict[str, np.ndarray]:
    """What the PD targets do, per joint (hip, knee), from the instruction's own arrays.

    ``lead``: largest ``|target - planned offset|`` [rad] over the knots; ``step``: ``|target|``
    at the trigger [rad]; ``rate``: largest ``|d target / dt|`` between knots [rad/s];
    ``offset``: largest ``|target|`` [rad].
    """
    targets = played_targets(instruction)
    planned = np.vstack([instruction.hip, instruction.knee])
    rate = np.diff(targets, axis=1) / np.diff(instruction.t)
    return {
        "lead": np.max(np.abs(targets - planned), axis=1),
        "step": np.abs(targets[:, 0]),
        "rate": np.max(np.abs(rate), axis=1),
        "offset": np.max(np.abs(targets), axis=1),
    }


def _target_checks(
    leg: Leg,
    problem: BlindLiftProblem,
    instruction: Instruction,
    q: np.ndarray,
    qd: np.ndarray,
    acc: np.ndarray,
) -> dict[str, float]:
    """The played PD targets: their lead, step and rate bounds, and that they are the plan's.

    ``target_model``: the targets equal the plan plus ``(tau + kd qd) / kp`` recomputed here
    with Pinocchio's RNEA (each knot's own interval acceleration, rest at the last), so the
    bounds checked on the file are the ones the plan was solved under.
    """
    measures = target_measures(instruction)
    leads = np.array([problem.hip_lead_limit, problem.knee_lead_limit])
    offsets = np.array([problem.hip_target_limit, problem.knee_target_limit])
    gains = instruction.params.get("pd_gains")
    acc_knots = np.column_stack([acc, np.zeros(2)])
    if gains is None:
        lead = np.zeros_like(q)
    else:
        kp, kd = float(gains[0]), float(gains[1])
        tau = np.column_stack([swing_torque(leg, q[:, k], qd[:, k], acc_knots[:, k])
                               for k in range(q.shape[1])])  # fmt: skip
        lead = (tau + kd * qd) / kp
    q0 = np.array([[leg.q_hip_reference], [leg.q_knee_reference]])
    model = q - q0 + lead
    return {
        "target_lead": float(np.max(measures["lead"] - leads)) - 1e-6,
        "target_step": float(np.max(measures["step"])) - problem.target_step_limit - 1e-6,
        "target_offset": float(np.max(measures["offset"] - offsets)) - 1e-6,
        "target_rate": float(np.max(measures["rate"])) - problem.target_rate_limit * (1 + 1e-6),
        "target_model": float(np.max(np.abs(played_targets(instruction) - model))) - 1e-6,
    }


def _scenario_checks(
    leg: Leg,
    problem: BlindLiftProblem,
    instruction: Instruction,
    fine: _Fine,
    heights: np.ndarray,
    speeds: np.ndarray,
    r: float,
) -> tuple[dict[str, tuple[float, dict[str, float]]], list[dict[str, float]], float]:
    """Per checked height and speed: the step, the corner, the risers and the landing."""
    t, tread = fine.t, problem.tread
    p0 = leg.wheel_centre_in_root(leg.q_hip_reference, leg.q_knee_reference)
    cz = standing_base_height(leg, r) + fine.centre[1]
    lift_end = float(instruction.params["descent_start_s"])
    descent = np.flatnonzero(t >= lift_end - 1e-12)
    groups = ("apex", "box", "corner", "second_riser", "over_tread", "touchdown_speed")
    found: dict[str, tuple[float, dict[str, float]]] = {g: (-math.inf, {}) for g in groups}

    def note(group: str, value: float, h: float, v: float, when: float) -> None:
        if value > found[group][0]:
            found[group] = (float(value), {"height": float(h), "speed": float(v),
                                           "time": float(when)})  # fmt: skip

    rows: list[dict[str, float]] = []
    gap = math.inf
    for h in map(float, heights):
        level, edge = h + r, float(p0[0] + contact_offset(r, h))
        start = descent[0]
        note("apex", level - cz[start] - 1e-6, h, float(speeds[0]), lift_end)
        below = descent[cz[descent] <= level + 1e-6]
        i = int(below[0]) if below.size else int(descent[-1])
        frac = 0.0 if i == start else (cz[i - 1] - level) / max(cz[i - 1] - cz[i], 1e-12)
        frac = float(np.clip(frac, 0.0, 1.0))
        j = i - 1 if i > start else i

        def at_touchdown(values: np.ndarray, i: int = i, j: int = j, frac: float = frac) -> float:
            return float(values[j] + frac * (values[i] - values[j]))

        t_td = at_touchdown(t)
        speed_td = max(0.0, -at_touchdown(fine.vz))
        note("touchdown_speed", speed_td - problem.descent_speed_limit - SPEED_SLACK, h, 0, t_td)
        air = (t > 0) & (t < t_td)
        rising, landing = air & (t <= lift_end), air & (t >= lift_end - 1e-12)
        past: list[float] = []
        for v in map(float, speeds):
            cx = base_path(t, v, problem) + fine.centre[0]
            x_td = at_touchdown(cx)
            past.append(x_td - edge)
            clear = wheel_step_clearance(cx[air], cz[air], r, h, edge, tread)
            if clear.size:
                k = int(np.argmin(clear))
                note("box", -clear[k] - CHORD_SLACK, h, v, t[air][k])
            corner = np.hypot(cx - edge, cz - h) - r
            need = problem.margin * np.minimum(1.0, (t / problem.margin_ramp) ** 2)
            if rising.any():
                k = int(np.argmax((need - corner)[rising]))
                note("corner", (need - corner)[rising][k] - CHORD_SLACK, h, v, t[rising][k])
            late = air & (t >= problem.margin_ramp)
            gap = min(gap, float(corner[late].min(initial=math.inf)))
            if not problem.windowed(h, r):
                continue
            limit = edge + tread - r - problem.riser_margin
            ahead = np.r_[cx[air], x_td] - limit
            note("second_riser", float(ahead.max()) - WINDOW_SLACK, h, v, t_td)
            start_x = edge + problem.over_tread_margin
            short = np.r_[start_x - cx[landing], start_x - x_td]
            note("over_tread", float(short.max()) - WINDOW_SLACK, h, v, t_td)
        rows.append({"height": h, "time": t_td, "speed": speed_td,
                     "past_edge_min": min(past), "past_edge_max": max(past)})  # fmt: skip
    return found, rows, gap


def _peaks(leg: Leg, fine: _Fine, r: float) -> dict[str, float]:
    """Largest joint speeds, torques, accelerations, support-moment change, torque step."""
    torque = np.array([swing_torque(leg, fine.q[:, i], fine.qd[:, i], fine.a[:, i])
                       for i in range(fine.t.size)])  # fmt: skip
    q0 = np.array([leg.q_hip_reference, leg.q_knee_reference])
    rest = swing_torque(leg, q0, np.zeros(2), np.zeros(2))
    moment = _support_moment(leg)
    p0 = leg.wheel_centre_in_root(*q0)
    point = np.array([p0[0], p0[2] - r])
    gamma = np.array(
        moment.map(fine.t.size)(fine.q, fine.qd, fine.a, np.tile(point, (fine.t.size, 1)).T)
    ).ravel()
    gamma_rest = float(moment(q0, np.zeros(2), np.zeros(2), point))
    return {
        "hip_velocity": float(np.max(np.abs(fine.qd[0]))),
        "knee_velocity": float(np.max(np.abs(fine.qd[1]))),
        "hip_torque": float(np.max(np.abs(torque[:, 0]))),
        "knee_torque": float(np.max(np.abs(torque[:, 1]))),
        "hip_acceleration": float(np.max(np.abs(fine.a[0]))),
        "knee_acceleration": float(np.max(np.abs(fine.a[1]))),
        "support_moment_change": float(np.max(np.abs(gamma - gamma_rest))),
        "hip_torque_step": float(abs(torque[0, 0] - rest[0])),
        "knee_torque_step": float(abs(torque[0, 1] - rest[1])),
    }


#: The check of a continuation stage that was not checked: never a success.
UNCHECKED = BlindCheck(
    ok=False,
    violations={"not_checked": math.inf},
    worst={},
    heights=(),
    speeds=(),
    substeps=0,
    min_corner_gap=math.nan,
    touchdown=[],
    peaks={},
)
