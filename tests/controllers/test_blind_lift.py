"""The blind lift: one profile for a range of heights and speeds, checked between scenarios."""

from __future__ import annotations

import dataclasses
import json
import sys
import types

import numpy as np
import pinocchio as pin
import pytest

from controllers.blind_lift import (
    LEAD_OFF,
    RATE_OFF,
    TARGET_BOUND_FIELDS,
    BlindLiftPlanner,
    BlindLiftProblem,
    BlindLiftResult,
    BlindRangeError,
    _support_moment,
    base_path,
    blind_summary,
    check_blind_profile,
    highest_reachable_top,
    is_blind,
    plan_blind_lift,
    problem_from_instruction,
    robot_settings,
    target_measures,
)
from controllers.clearance import contact_offset, wheel_step_clearance
from controllers.instruction import Instruction
from controllers.lift_optimizer import standing_base_height
from models.errors import InvalidValueError
from models.leg import Leg
from models.presets import get_robot

#: A small problem: few heights, speeds and knots, so the NLP builds and solves in seconds.
SMALL = BlindLiftProblem(
    height_range=(0.0, 0.15),
    speed_range=(0.45, 0.55),
    scenario_heights=5,
    scenario_speeds=2,
    lift_knots=10,
    segment_knots=2,
)


#: One solve of SMALL per test process, shared by every module that calls shared_small()
#: (tests/learning/test_jig.py, tests/cli/test_profile_blind.py): kept in sys.modules because
#: pytest's importlib mode may load this file under more than one module name.
_SHARED = sys.modules.setdefault("_ctbc_tests_blind_small", types.ModuleType("blind_small"))


def shared_small() -> tuple[BlindLiftPlanner, BlindLiftResult]:
    """Tron1's left-leg planner and its solve of SMALL (the planner keeps the warm start)."""
    if not hasattr(_SHARED, "result"):
        planner = BlindLiftPlanner.for_robot(get_robot("tron1"), "L")
        result = planner.solve(SMALL)
        assert result.success, (result.status, result.check.violations)
        _SHARED.planner, _SHARED.result = planner, result
    return _SHARED.planner, _SHARED.result


@pytest.fixture(scope="session")
def planner() -> BlindLiftPlanner:
    return shared_small()[0]


@pytest.fixture(scope="session")
def solved() -> BlindLiftResult:
    return shared_small()[1]


def _wheel_path(leg: Leg, ins: Instruction, speed: float, factor: int = 7) -> tuple:
    """Times, world wheel-centre x and z of ``ins`` at ``speed``: angles linearly interpolated
    (not the check's quadratic path) on a grid ``factor`` times finer than the knots."""
    pieces = [np.linspace(a, b, factor + 1) for a, b in zip(ins.t, ins.t[1:], strict=False)]
    t = np.unique(np.concatenate(pieces))
    qh, qk = np.interp(t, ins.t, ins.q_hip), np.interp(t, ins.t, ins.q_knee)
    centre = np.array([leg.wheel_centre_in_root(a, b) for a, b in zip(qh, qk, strict=True)])
    problem = problem_from_instruction(ins)
    z_b = standing_base_height(leg, ins.wheel_radius)
    return t, base_path(t, speed, problem) + centre[:, 0], z_b + centre[:, 2]


def test_constraints_hold_between_the_planned_heights_and_speeds(planner, solved):
    ins, leg, r = solved.instruction, planner.leg, planner.leg.wheel_radius
    problem = SMALL
    planned = problem.heights(r)
    # Heights and speeds none of the scenarios had: midpoints between planned ones.
    heights = 0.5 * (planned[1:] + planned[:-1])
    speeds = [0.47, 0.5, 0.53]
    lift_end = ins.params["descent_start_s"]
    edge0 = leg.wheel_centre_in_root(leg.q_hip_reference, leg.q_knee_reference)[0]
    for speed in speeds:
        t, x, z = _wheel_path(leg, ins, speed)
        assert z.min() >= r - 3e-3  # never below the floor
        for h in heights:
            edge = edge0 + contact_offset(r, h)
            down = t >= lift_end
            touch = np.flatnonzero(down & (z <= h + r + 1e-6))[0]
            air = (t > 0) & (np.arange(t.size) < touch)
            clearance = wheel_step_clearance(x[air], z[air], r, h, edge, problem.tread)
            assert clearance.min() > -3e-3, (h, speed)
            if problem.windowed(h, r):
                past = x[touch] - edge
                assert problem.over_tread_margin - 3e-3 < past, (h, speed, past)
                assert past < problem.tread - r - problem.riser_margin + 3e-3, (h, speed, past)
    check = solved.check
    assert check.ok and len(check.heights) > 4 * problem.scenario_heights
    assert len(check.speeds) > problem.scenario_speeds
    assert max(row["speed"] for row in check.touchdown) <= problem.descent_speed_limit + 0.05


def test_limits_rest_and_timing_hold(planner, solved):
    ins, leg = solved.instruction, planner.leg
    qd = np.array([ins.params["knot_velocity"][j] for j in ("hip", "knee")])
    assert np.all(np.abs(qd[0]) <= leg.hip_velocity_limit + 1e-6)
    assert np.all(np.abs(qd[1]) <= leg.knee_velocity_limit + 1e-6)
    assert np.allclose(qd[:, 0], 0, atol=1e-7) and np.allclose(qd[:, -1], 0, atol=1e-7)
    acc = np.diff(qd, axis=1) / np.diff(ins.t)
    assert np.abs(acc).max() <= SMALL.acceleration_limit + 1e-6
    assert np.abs(acc[:, [0, -1]]).max() <= SMALL.end_acceleration_limit + 1e-6
    peaks = solved.check.peaks
    assert (
        peaks["hip_torque"] <= leg.hip_torque_limit
        and peaks["knee_torque"] <= leg.knee_torque_limit
    )
    assert ins.hip[0] == pytest.approx(0, abs=1e-7) and ins.knee[0] == pytest.approx(0, abs=1e-7)
    # As long as the trigger's lift (the env requires it): the motion, then its end held.
    assert ins.duration == pytest.approx(SMALL.lift_duration)
    assert ins.params["motion_end_s"] <= ins.duration
    assert ins.params["lift_duration_s"] == pytest.approx(ins.duration)


def test_metadata_round_trips_through_json(solved):
    ins = solved.instruction
    loaded = Instruction.from_dict(json.loads(json.dumps(ins.to_dict())))
    assert is_blind(loaded) and loaded.params["method"] == "blind"
    assert problem_from_instruction(loaded) == SMALL
    assert loaded.params["height_range"] == [0.0, 0.15]
    assert loaded.params["speed_range"] == [0.45, 0.55]
    assert loaded.params["check"]["ok"] is True
    # The file alone is enough to re-check it.
    leg = BlindLiftPlanner.for_robot(get_robot("tron1")).leg
    assert check_blind_profile(loaded, leg).ok


def test_the_check_catches_a_broken_profile(planner, solved):
    ins = solved.instruction
    # Played 40 % slower (velocities scaled to match, so the joint path is consistent): the
    # base now carries the wheel into the riser before it is up.
    slow = dataclasses.replace(
        ins,
        t=1.4 * ins.t,
        params={
            **ins.params,
            "descent_start_s": 1.4 * ins.params["descent_start_s"],
            "motion_end_s": 1.4 * ins.params["motion_end_s"],
            "knot_velocity": {
                j: (np.asarray(v) / 1.4).tolist() for j, v in ins.params["knot_velocity"].items()
            },
        },
    )
    problem = dataclasses.replace(SMALL, lift_duration=1.4 * SMALL.lift_duration)
    check = check_blind_profile(slow, planner.leg, problem)
    assert not check.ok
    assert check.violations["box"] > 0 or check.violations["corner"] > 0
    # Angles edited without their velocities: the path no longer integrates.
    bent = dataclasses.replace(ins, q_hip=ins.q_hip + 0.05 * np.sin(np.pi * ins.t / ins.duration))
    assert check_blind_profile(bent, planner.leg).violations["continuity"] > 0


def test_a_second_solve_of_the_same_layout_reuses_the_nlp(planner, solved):
    lower = dataclasses.replace(SMALL, height_range=(0.0, 0.13))
    result = planner.solve(lower)
    assert result.success and result.build_time_s == 0.0 and result.warm_started


def test_support_moment_equals_pinocchio(planner):
    leg = planner.leg
    moment = _support_moment(leg)
    model, data = leg.model, leg.model.createData()
    hip_id = leg.joint_id(leg.hip_joint)
    idx = [model.joints[leg.joint_id(n)].idx_v for n in (leg.hip_joint, leg.knee_joint)]
    rng = np.random.default_rng(1)
    point = np.array([0.03, -0.9])
    for _ in range(3):
        q = np.array([leg.q_hip_reference, leg.q_knee_reference]) + rng.uniform(-0.5, 0.5, 2)
        qd, qdd = rng.uniform(-5, 5, 2), rng.uniform(-50, 50, 2)
        v, a = np.zeros(model.nv), np.zeros(model.nv)
        v[idx], a[idx] = qd, qdd
        config = leg.configuration(*q)
        pin.rnea(model, data, config, v, a)
        pin.forwardKinematics(model, data, config)  # rnea leaves data.oMi as it was
        # What the base applies at the hip, moved to the point: n_P = n_O - P x f.
        force = data.oMi[hip_id].act(data.f[hip_id])
        p3 = np.array([point[0], 0.0, point[1]])
        n_p = force.angular - np.cross(p3, force.linear)
        assert float(moment(q, qd, qdd, point)) == pytest.approx(n_p[1], rel=1e-6, abs=1e-6)


def test_bad_input_names_the_field():
    with pytest.raises(InvalidValueError, match="height_range"):
        BlindLiftProblem(height_range=(0.2, 0.1))
    with pytest.raises(InvalidValueError, match="speed_range"):
        BlindLiftProblem(speed_range=(0.0, 0.5))
    with pytest.raises(InvalidValueError, match="scenario_speeds"):
        BlindLiftProblem(speed_range=(0.4, 0.6), scenario_speeds=1)
    with pytest.raises(InvalidValueError, match="end_pose"):
        BlindLiftProblem(end_pose="folded")  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="end_acceleration_limit"):
        BlindLiftProblem(end_acceleration_limit=500.0)


class _FakePlanner:
    """Solves succeed when the top of the height range is at most ``reach`` [m] (Tron1's leg)."""

    robot = "fake"

    def __init__(self, reach: float) -> None:
        self.reach, self.tops = reach, []
        self.leg = BlindLiftPlanner.for_robot(get_robot("tron1")).leg

    def solve(self, problem, wheel_radius=None):
        top = problem.height_range[1]
        self.tops.append(top)
        return dataclasses.replace(_OK, success=top <= self.reach)


_OK = BlindLiftResult(True, None, None, "Solve_Succeeded", 0, 0.0, 0.0, False)  # type: ignore[arg-type]


def test_an_unreachable_range_names_the_highest_top():
    fake = _FakePlanner(0.173)
    with pytest.raises(BlindRangeError, match=r"highest reachable: 0\.1[67]\d m") as info:
        plan_blind_lift(fake, BlindLiftProblem(height_range=(0.0, 0.6)))  # type: ignore[arg-type]
    assert info.value.field == "height_range"
    assert 0.168 <= info.value.highest_reachable <= 0.173
    top, _ = highest_reachable_top(_FakePlanner(0.0), BlindLiftProblem())  # type: ignore[arg-type]
    assert top is None
    with pytest.raises(BlindRangeError, match="speed_range"):
        plan_blind_lift(_FakePlanner(0.0), BlindLiftProblem())  # type: ignore[arg-type]


def test_the_pd_targets_keep_their_bounds(planner, solved):
    ins, problem = solved.instruction, SMALL
    measures = target_measures(ins)
    # What the policy's PD is played: the lead over the plan, the step at the trigger, the rate.
    leads = np.array([problem.hip_lead_limit, problem.knee_lead_limit])
    assert np.all(measures["lead"] <= leads + 1e-5), measures
    assert np.all(measures["step"] <= problem.target_step_limit + 1e-5), measures
    assert np.all(measures["rate"] <= problem.target_rate_limit * (1 + 1e-5)), measures
    # The bounds bind: without them the targets lead the plan by more (section 25: 1.78 rad).
    assert np.max(measures["lead"] / leads) > 0.9 or np.max(measures["rate"]) > 0.9 * (
        problem.target_rate_limit
    )
    # The targets are the plan plus (tau + kd qd) / kp, recomputed by the check with RNEA.
    check = solved.check
    for group in ("target_lead", "target_step", "target_rate", "target_offset", "target_model"):
        assert check.violations[group] <= 0, (group, check.violations[group])
    summary = blind_summary(solved, planner.leg)["pd_target"]
    assert summary["lead_limit"] == {"hip": problem.hip_lead_limit, "knee": problem.knee_lead_limit}
    assert summary["step"]["hip"] == pytest.approx(measures["step"][0], abs=1e-3)


def test_the_check_catches_targets_out_of_bounds(planner, solved):
    ins = solved.instruction
    # A kick at the trigger: the target starts 0.3 rad above what the plan asks for.
    kick = np.zeros_like(ins.t)
    kick[0] = 0.3
    kicked = dataclasses.replace(ins, hip_target=ins.hip_target + kick)
    check = check_blind_profile(kicked, planner.leg)
    assert check.violations["target_model"] > 0.29 and check.violations["target_step"] > 0
    assert not check.ok
    # Bounds below what the file plays fail on the same file, each in its own group.
    m = target_measures(ins)
    tight = dataclasses.replace(
        SMALL,
        hip_lead_limit=0.9 * m["lead"][0],
        target_rate_limit=0.9 * m["rate"].max(),
        knee_target_limit=0.9 * m["offset"][1],
    )
    violations = check_blind_profile(ins, planner.leg, tight).violations
    for group in ("target_lead", "target_rate", "target_offset"):
        assert violations[group] > 0, group
    assert violations["target_step"] <= 0 and violations["target_model"] <= 0


def test_a_profile_planned_before_the_target_bounds_reads_as_unbounded(solved):
    data = solved.instruction.to_dict()
    for name in (*TARGET_BOUND_FIELDS, "apex_weight"):
        del data["params"]["problem"][name]
    old = problem_from_instruction(Instruction.from_dict(data))
    assert old.hip_lead_limit == old.knee_lead_limit == old.target_step_limit == LEAD_OFF
    assert old.hip_target_limit == old.knee_target_limit == LEAD_OFF
    assert old.target_rate_limit == RATE_OFF and old.apex_weight == 0.0
    # Such a file passes its check without bounds (the section-25 profile is one).
    assert check_blind_profile(Instruction.from_dict(data), leg_of_tron1()).ok


def leg_of_tron1() -> Leg:
    return BlindLiftPlanner.for_robot(get_robot("tron1")).leg


def test_bad_target_bounds_name_the_field():
    for name, value in (("hip_lead_limit", 0.0), ("knee_lead_limit", -1.0),
                        ("target_step_limit", float("nan")), ("target_rate_limit", 1e9),
                        ("apex_weight", -1.0)):  # fmt: skip
        with pytest.raises(InvalidValueError, match=name):
            BlindLiftProblem(**{name: value})
    assert set(robot_settings("tron1")) == {*TARGET_BOUND_FIELDS, "apex_weight", "release_time",
                                            "margin"}  # fmt: skip
    assert robot_settings("my-robot") == robot_settings("tron1")
    # r0 keeps what its checked profile was planned with (no bound; nothing measured on r0).
    assert robot_settings("r0")["hip_lead_limit"] == LEAD_OFF
