import dataclasses
import json

import numpy as np
import pytest

from controllers.instruction import Instruction
from controllers.lift_optimizer import LiftPlanner, LiftProblem
from learning.jig import build_jig_model, highest_cleared_step, run_jig
from models import names
from models.errors import InvalidValueError
from models.leg import leg_from_spec
from models.presets import get_robot

SPEED = 0.5


@pytest.fixture(scope="module")
def spec():
    return get_robot("tron1")


@pytest.fixture(scope="module")
def planner(spec):
    return LiftPlanner(leg_from_spec(spec, "L"), "tron1", "L")


@pytest.fixture(scope="module")
def optimized(planner):
    result = planner.solve(LiftProblem(0.15, 0.30, SPEED))
    assert result.success
    return result.instruction


def with_offsets(base: Instruction, t, hip, knee) -> Instruction:
    """A copy of ``base`` playing other offsets (the planned paths are not used by the jig)."""
    t, hip, knee = (np.asarray(a, dtype=float) for a in (t, hip, knee))
    paths = {k: t for k in ("base_x", "base_z", "wheel_x", "wheel_z")}
    return dataclasses.replace(base, t=t, hip=hip, knee=knee, q_hip=hip, q_knee=knee, **paths)


def fold_and_place(base: Instruction) -> Instruction:
    """Hand-made lift: fold the leg at once (wheel up and back), then move to ``base``'s final
    pose, the optimized landing on the tread. Fast enough for the 42 N m/rad PD to leave the
    riser, which the smooth optimized profile is not (see the jig results)."""
    hip_end, knee_end = base.hip[-1], base.knee[-1]
    return with_offsets(
        base,
        [0.0, 0.02, 0.15, 0.30, 0.50],
        [0.0, 0.6, 0.6, hip_end, hip_end],
        [0.0, 1.1, 1.1, knee_end, knee_end],
    )


def mirrored(instruction: Instruction) -> Instruction:
    """The same lift on the right leg (Tron1's hip and knee axes are mirrored)."""
    joints = {k: names.joint_name(k, "R") for k in ("hip", "knee", "wheel")}
    sign = names.MIRROR_SIGN["hip"], names.MIRROR_SIGN["knee"]
    return dataclasses.replace(
        instruction,
        leg="R",
        joints=joints,
        hip=sign[0] * instruction.hip,
        knee=sign[1] * instruction.knee,
        q_hip=sign[0] * instruction.q_hip,
        q_knee=sign[1] * instruction.q_knee,
    )


def test_riser_is_reached_after_the_approach_time(spec, optimized):
    model, edge_x = build_jig_model(spec, optimized, approach_time=0.3)
    # Planning frame: the wheel touches the riser at edge_x when the base is at 0.
    assert edge_x == pytest.approx(optimized.step.edge_x + SPEED * 0.3, abs=1e-9)
    assert model.nq == 1 + 8  # the base slide joint and the 8 robot joints


def test_fast_lift_triggers_and_clears(spec, optimized):
    result = run_jig(spec, fold_and_place(optimized))
    assert result.triggered and result.cleared
    # First contact at 0.3 s; the trigger needs 3 frames over 30 N after that.
    assert result.trigger_time > 0.3 + 0.04
    assert result.final_wheel_height == pytest.approx(0.15, abs=0.005)
    assert result.final_wheel_x_past_edge > 0
    assert result.max_riser_force <= 20.0
    assert result.min_clearance > -0.005
    assert result.max_torque["knee"] <= spec.knee_torque_limit + 1e-9
    assert result.max_torque["hip"] <= spec.hip_torque_limit + 1e-9


def test_right_leg_mirrors_the_left(spec, optimized):
    left = run_jig(spec, fold_and_place(optimized))
    right = run_jig(spec, mirrored(fold_and_place(optimized)))
    assert right.cleared
    assert right.trigger_time == pytest.approx(left.trigger_time)
    assert right.final_wheel_height == pytest.approx(left.final_wheel_height, abs=1e-3)


def test_optimized_instruction_triggers_and_lands_on_the_tread(spec, optimized):
    result = run_jig(spec, optimized)
    assert result.triggered
    assert result.final_wheel_height == pytest.approx(0.15, abs=0.005)
    assert result.final_wheel_x_past_edge > 0
    for role in ("hip", "knee"):
        assert 0 < result.max_joint_speed[role] < getattr(spec, f"{role}_velocity_limit")


def test_zero_instruction_is_blocked_by_the_riser(spec, optimized):
    zero = dataclasses.replace(optimized, hip=0 * optimized.hip, knee=0 * optimized.knee)
    result = run_jig(spec, zero)
    assert result.triggered
    assert not result.cleared
    assert result.max_riser_force > 30.0  # dragged up the riser, not lifted over it


def test_no_trigger_on_flat_ground(spec, optimized):
    result = run_jig(spec, optimized, approach_time=20.0, time_limit=1.0)
    assert not result.triggered and not result.cleared
    assert result.trigger_time is None and result.min_clearance is None
    assert result.end_reason == "time limit"
    assert result.max_force_before_trigger < 10.0
    assert result.sim_time == pytest.approx(1.0, abs=0.006)


def test_deterministic_and_json(spec, optimized):
    first = run_jig(spec, optimized).to_dict()
    second = run_jig(spec, optimized).to_dict()
    assert first == second
    assert json.loads(json.dumps(first)) == first


def test_highest_cleared_step_records_results_and_errors(spec, planner):
    def make(height: float) -> Instruction:
        if height > 0.3:
            raise InvalidValueError("step_height", height, "<= 0.3 m")
        return fold_and_place(planner.solve(LiftProblem(height, 0.30, SPEED)).instruction)

    report = highest_cleared_step(spec, make, [0.15, 0.20, 0.35])
    assert [r["height"] for r in report["results"]] == [0.15, 0.20, 0.35]
    assert "error" in report["results"][2]
    assert report["cleared"] == [0.15, 0.20]
    assert report["highest_cleared"] == 0.20
    json.dumps(report)


def test_bad_inputs_raise_typed_errors(spec, optimized):
    with pytest.raises(InvalidValueError, match="speed"):
        run_jig(spec, dataclasses.replace(optimized, speed=0.0))
    with pytest.raises(InvalidValueError, match="wheel_radius"):
        run_jig(spec.replace(wheel_radius=0.10), optimized)
    with pytest.raises(InvalidValueError, match="trigger_frames"):
        run_jig(spec, optimized, trigger_frames=0)
