"""The optimized lift: constraints hold along the whole trajectory, checked independently."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from controllers.clearance import wheel_step_clearance
from controllers.instruction import Instruction
from controllers.instruction_builders import (
    cosine_instruction,
    default_amplitude,
    highest_feasible_step,
    lift_height,
    optimized_instruction,
    projected_cosine_instruction,
)
from controllers.lift_optimizer import (
    CHORD_SLACK,
    OVER_TREAD_MARGIN,
    InfeasibleStepError,
    LiftPlanner,
    LiftProblem,
    _swing_dynamics,
    check_profile,
    knot_motion,
    standing_base_height,
)
from models.leg import Leg, leg_from_spec, leg_from_urdf
from models.presets import get_robot
from models.robot_data import example_robot_urdf


@pytest.fixture(scope="module")
def tron1_planner() -> LiftPlanner:
    return LiftPlanner(leg_from_spec(get_robot("tron1"), "L"), "tron1", "L")


@pytest.fixture(scope="module")
def r0_planner() -> LiftPlanner:
    return LiftPlanner(leg_from_spec(get_robot("r0"), "L"), "r0", "L")


def _rnea(leg: Leg, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    model, data = leg.model, leg.model.createData()
    v, a = np.zeros(model.nv), np.zeros(model.nv)
    idx = [model.joints[leg.joint_id(n)].idx_v for n in (leg.hip_joint, leg.knee_joint)]
    v[idx], a[idx] = qd, qdd
    return pin.rnea(model, data, leg.configuration(*q), v, a)[idx]


@pytest.mark.parametrize("source", ["tron1", "centauro"])
def test_swing_dynamics_equal_pinocchio_rnea(source: str) -> None:
    if source == "tron1":
        leg = leg_from_spec(get_robot("tron1"), "R")
    else:
        path = example_robot_urdf("centauro_description/urdf/centauro.urdf")
        leg = leg_from_urdf(path, "hip_pitch_1", "knee_pitch_1", "j_wheel_1", 0.124)
    dynamics = _swing_dynamics(leg)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-0.6, 0.6, 2), rng.uniform(-4, 4, 2), rng.uniform(-80, 80, 2)
        expected = _rnea(leg, q, qd, qdd)
        np.testing.assert_allclose(np.array(dynamics(q, qd, qdd)).ravel(), expected, atol=1e-9)


def _assert_lift_is_valid(ins: Instruction, leg: Leg, problem: LiftProblem) -> None:
    """Every promise of the optimized lift, recomputed without the NLP's expressions."""
    t = ins.t
    dt = np.diff(t)
    for name, rng, vmax, tmax in (
        ("q_hip", leg.hip_range, leg.hip_velocity_limit, leg.hip_torque_limit),
        ("q_knee", leg.knee_range, leg.knee_velocity_limit, leg.knee_torque_limit),
    ):
        q = getattr(ins, name)
        assert q.min() >= rng[0] - 1e-9 and q.max() <= rng[1] + 1e-9
        assert np.abs(np.diff(q) / dt).max() <= vmax + 1e-6
        del tmax
    # Start at the default pose; the wheel rests on the tread at the end.
    assert ins.hip[0] == pytest.approx(0.0, abs=1e-8)
    assert ins.knee[0] == pytest.approx(0.0, abs=1e-8)
    r, step = ins.wheel_radius, ins.step
    assert ins.wheel_z[-1] == pytest.approx(step.height + r, abs=1e-6)
    assert ins.wheel_x[-1] > step.edge_x
    # The wheel centre recomputed with Pinocchio on every knot equals the planned path.
    base_z = standing_base_height(leg, r)
    for k in range(len(t)):
        c = leg.wheel_centre_in_root(ins.q_hip[k], ins.q_knee[k])
        assert ins.wheel_x[k] == pytest.approx(problem.speed * t[k] + c[0], abs=1e-9)
        assert ins.wheel_z[k] == pytest.approx(base_z + c[2], abs=1e-9)
    # No penetration of floor or steps after contact, on a 20x finer grid (linear interpolation
    # of the joint angles between knots: CHORD_SLACK for the chord).
    fine = np.linspace(0, ins.duration, 20 * (len(t) - 1) + 1)[1:]
    qh, qk = np.interp(fine, t, ins.q_hip), np.interp(fine, t, ins.q_knee)
    centres = np.array([leg.wheel_centre_in_root(a, b) for a, b in zip(qh, qk, strict=True)])
    cx, cz = problem.speed * fine + centres[:, 0], base_z + centres[:, 2]
    clearance = wheel_step_clearance(cx, cz, r, step.height, step.edge_x, step.tread)
    assert clearance.min() >= -CHORD_SLACK
    # The edge corner is cleared by the margin once the ramp is over.
    late = fine >= problem.margin_ramp
    corner = np.hypot(cx[late] - step.edge_x, cz[late] - step.height) - r
    assert corner.min() >= problem.margin - CHORD_SLACK
    assert ins.min_clearance == pytest.approx(problem.margin, abs=1e-4)


@pytest.mark.parametrize("height", [0.08, 0.15, 0.20])
def test_tron1_lift_meets_every_constraint(tron1_planner: LiftPlanner, height: float) -> None:
    problem = LiftProblem(step_height=height)
    result = tron1_planner.solve(problem)
    assert result.success, (result.status, result.violated)
    _assert_lift_is_valid(result.instruction, tron1_planner.leg, problem)


def test_velocity_is_zero_at_both_ends_and_torque_within_limits(tron1_planner) -> None:
    problem = LiftProblem(step_height=0.18)
    result = tron1_planner.solve(problem, warm=False)
    assert result.success
    nlp = tron1_planner.nlp(problem)
    x = tron1_planner._warm[(problem.knots, problem.cost, False)].x
    qd = x[nlp.slices["qd"]].reshape(-1, 2)
    a = x[nlp.slices["a"]].reshape(-1, 2)
    q = x[nlp.slices["q"]].reshape(-1, 2)
    np.testing.assert_allclose(qd[0], 0, atol=1e-8)
    np.testing.assert_allclose(qd[-1], 0, atol=1e-8)
    # check_profile's knot motion, rebuilt from the instruction's angles alone, is the NLP's.
    ins = result.instruction
    for column, name in enumerate(("q_hip", "q_knee")):
        velocity, acceleration = knot_motion(ins.t, getattr(ins, name))
        np.testing.assert_allclose(velocity, qd[:, column], atol=1e-6)
        np.testing.assert_allclose(acceleration, a[:, column], atol=1e-4)
    leg = tron1_planner.leg
    limits = np.array([leg.hip_torque_limit, leg.knee_torque_limit])
    for k in range(len(a)):
        assert np.all(np.abs(_rnea(leg, q[k], qd[k], a[k])) <= limits + 1e-6)
    assert np.abs(a).max() <= problem.acceleration_limit + 1e-6


def test_r0_knee_stays_within_2_rad_s_where_the_cosine_does_not(r0_planner) -> None:
    problem = LiftProblem(step_height=0.075)
    ins = optimized_instruction(r0_planner, problem)
    assert ins.peak_velocity()["knee"] <= 2.0 + 1e-6
    _assert_lift_is_valid(ins, r0_planner.leg, problem)
    cosine = cosine_instruction(r0_planner.leg, step_height=0.075)
    assert cosine.peak_velocity()["knee"] > 2.0
    projected = projected_cosine_instruction(r0_planner.leg, step_height=0.075)
    assert projected.peak_velocity()["knee"] <= 2.0 + 1e-6


def test_warm_start_takes_fewer_iterations(tron1_planner) -> None:
    problem = LiftProblem(step_height=0.16)
    cold = tron1_planner.solve(problem, warm=False)
    warm = tron1_planner.solve(dataclasses.replace(problem, step_height=0.163))
    assert cold.success and warm.success and warm.warm_started
    assert warm.iterations < cold.iterations


def test_infeasible_step_names_the_highest_feasible_one(tron1_planner) -> None:
    with pytest.raises(InfeasibleStepError) as info:
        optimized_instruction(tron1_planner, LiftProblem(step_height=1.0))
    highest = info.value.highest_feasible
    # The planning model keeps the base at standing height; with the wheel required to end over
    # the tread (not swung behind the hip, issue 21), Tron1 reaches about 0.29 m at 0.5 m/s.
    assert highest is not None and 0.2 < highest < 0.6
    assert "highest feasible" in str(info.value) and info.value.field == "step_height"
    # Found by warm-started bisection; the same route (warm, then cold) plans it again.
    assert optimized_instruction(tron1_planner, LiftProblem(step_height=highest)).step.height


def test_infeasible_step_message_shows_derived_values_rounded() -> None:
    # The hobby biped's speed is Tron1's 0.5 m/s x its speed ratio: 0.22499999999999998.
    err = InfeasibleStepError(0.05 * 3, 0.0235, "hobby", 0.22499999999999998)
    text = str(err)
    assert text.startswith("step_height=0.15 is invalid") and "at 0.225 m/s" in text
    assert "0.2249999" not in text and "0.15000000" not in text
    assert err.value == 0.05 * 3 and err.highest_feasible == 0.0235  # exact for callers


def test_free_duration_is_shorter_than_the_paper_period(tron1_planner) -> None:
    ins = optimized_instruction(tron1_planner, LiftProblem(step_height=0.10, duration=None))
    assert 0.1 <= ins.duration < 0.6
    assert ins.params["duration"] == "free"


def test_external_centauro_leg_gets_a_valid_lift() -> None:
    path = example_robot_urdf("centauro_description/urdf/centauro.urdf")
    leg = leg_from_urdf(path, "hip_pitch_1", "knee_pitch_1", "j_wheel_1", 0.124)
    planner = LiftPlanner(leg, "centauro", "L")
    problem = LiftProblem(step_height=0.12)
    result = planner.solve(problem)
    assert result.success, result.violated
    _assert_lift_is_valid(result.instruction, leg, problem)


def test_cosine_amplitude_is_sized_for_the_papers_10_cm(tron1_planner) -> None:
    leg = tron1_planner.leg
    assert lift_height(leg, default_amplitude(leg)) == pytest.approx(0.10, abs=1e-6)
    ins = cosine_instruction(leg, step_height=0.15)
    assert ins.hip.max() == pytest.approx(2 * ins.params["amplitude"], rel=1e-9)
    np.testing.assert_allclose(ins.knee, 2 * ins.hip)  # Tron1 left: both signs +1


def test_instruction_json_round_trip(tmp_path, tron1_planner) -> None:
    ins = tron1_planner.solve(LiftProblem(step_height=0.15)).instruction
    path = tmp_path / "lift.json"
    ins.save(path)
    back = Instruction.load(path)
    for name in ("t", "hip", "knee", "q_hip", "q_knee", "wheel_x", "wheel_z"):
        np.testing.assert_array_equal(getattr(back, name), getattr(ins, name))
    assert back.step == ins.step and back.solver == ins.solver and back.joints == ins.joints
    hip, knee = back.offsets_at(np.array([-1.0, 0.3, 99.0]))
    assert hip[0] == 0.0 and hip[-1] == ins.hip[-1] and knee[-1] == ins.knee[-1]


def test_safety_pass_keeps_a_valid_lift_and_fixes_a_fast_one(tron1_planner, r0_planner) -> None:
    from controllers.instruction_builders import safety_project

    ins = tron1_planner.solve(LiftProblem(step_height=0.15)).instruction
    _, change = safety_project(ins, tron1_planner.leg)
    assert change < 1e-3  # already within limits: (almost) unchanged
    cosine = cosine_instruction(r0_planner.leg, step_height=0.075)
    fixed, change = safety_project(cosine, r0_planner.leg)
    assert change > 0.01
    assert np.abs(np.diff(fixed.q_knee) / np.diff(fixed.t)).max() <= 2.0 + 1e-5


def test_a_feasible_plan_ends_with_the_wheel_over_the_tread(tron1_planner) -> None:
    # Issue 21: a 60 cm "step" had a plan meeting every other row with the wheel swung behind
    # and above the hip, never over the tread; the jig failed it.
    assert not tron1_planner.solve(LiftProblem(step_height=0.6), warm=False).success
    ins = tron1_planner.solve(LiftProblem(step_height=0.15)).instruction
    past = ins.wheel_x[-1] - ins.step.edge_x
    assert OVER_TREAD_MARGIN - 1e-6 <= past <= ins.step.tread


def test_check_profile_finds_a_lift_that_lands_moving_or_accelerates_too_hard(
    tron1_planner,
) -> None:
    problem = LiftProblem(step_height=0.15)
    ins = tron1_planner.solve(problem).instruction
    leg = tron1_planner.leg
    assert check_profile(ins, leg, problem) <= 1e-5
    # The hip's last knot 1 mrad on: the lift, rebuilt from rest, touches down at about
    # 2 x 1 mrad / dt (and its last interval accelerates harder, still within 150 rad/s^2).
    dt = float(ins.t[-1] - ins.t[-2])
    q_hip = ins.q_hip.copy()
    q_hip[-1] += 1e-3
    moving = dataclasses.replace(ins, q_hip=q_hip)
    assert check_profile(moving, leg, problem) == pytest.approx(2e-3 / dt, rel=0.05)
    # The same plan against a tenth of the acceleration it was planned for: the first interval
    # (from rest) already needs 2 (q_1 - q_0) / dt^2.
    slow = dataclasses.replace(problem, acceleration_limit=problem.acceleration_limit / 10)
    first = 2 * np.abs([ins.q_hip[1] - ins.q_hip[0], ins.q_knee[1] - ins.q_knee[0]]) / dt**2
    assert first.max() > slow.acceleration_limit
    assert check_profile(ins, leg, slow) >= 0.5 * dt**2 * (first.max() - slow.acceleration_limit)


@pytest.fixture(scope="module")
def hobby_lift() -> tuple[LiftPlanner, LiftProblem]:
    """The hobby biped's left leg at its own tread, speed and margin (as `ctbc profile` sets)."""
    from pathlib import Path

    from learning.robot_settings import lift_settings

    spec = get_robot(str(Path(__file__).parents[2] / "docs" / "robots" / "hobby_hkw.json"))
    s = lift_settings(spec)
    problem = LiftProblem(0.02, tread=s.tread, speed=s.speed, margin=s.margin)
    return LiftPlanner.for_robot(spec, "L"), problem


def test_hobby_feasibility_is_monotone_in_height(hobby_lift) -> None:
    # Cold IPOPT from the geometric guess alone failed at 2.0, 2.9-3.1 cm (max iterations, or a
    # point of local infeasibility a fraction of a mm short on the corner row) between heights
    # it planned; the retries (cosine path, continuation) plan every height of the grid.
    planner, problem = hobby_lift
    heights = np.round(np.arange(0.010, 0.0301, 0.002), 4)
    for h in heights:
        trial = dataclasses.replace(problem, step_height=float(h))
        result = planner.solve(trial, warm=False)
        assert result.success, (h, result.status, result.violated)
        assert check_profile(result.instruction, planner.leg, trial) <= 1e-5
    # With no failure below a success, the bisection's highest is a real bound of the grid.
    highest = highest_feasible_step(planner, dataclasses.replace(problem, step_height=0.03))
    assert highest is not None and highest >= 0.03 - 0.005
