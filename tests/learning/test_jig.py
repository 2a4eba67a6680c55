import dataclasses
import json

import numpy as np
import pytest

from controllers.blind_lift import BlindLiftProblem
from controllers.instruction import Instruction
from controllers.instruction_builders import cosine_instruction
from controllers.lift_optimizer import LiftPlanner, LiftProblem
from learning.evaluation import load_policy
from learning.free_jig import FreeJigConfig, markdown, run_free_jig
from learning.jig import (
    at_step,
    build_jig_model,
    highest_cleared_step,
    run_jig,
    sweep_heights,
    sweep_markdown,
)
from models.errors import InvalidValueError
from models.presets import get_robot

SPEED = 0.5


@pytest.fixture(scope="module")
def spec():
    return get_robot("tron1")


@pytest.fixture(scope="module")
def planner(spec):
    return LiftPlanner.for_robot(spec, "L")


@pytest.fixture(scope="module")
def optimized(planner):
    result = planner.solve(LiftProblem(0.15, 0.30, SPEED))
    assert result.success
    return result.instruction


def zero_lift(base: Instruction) -> Instruction:
    """``base`` with every offset and target zero: the leg holds its default pose."""
    zero = 0 * base.hip
    return dataclasses.replace(
        base, hip=zero, knee=zero, hip_target=zero.copy(), knee_target=zero.copy()
    )


def test_riser_is_reached_after_the_approach_time(spec, optimized):
    model, edge_x = build_jig_model(spec, optimized, approach_time=0.3)
    # Planning frame: the wheel touches the riser at edge_x when the base is at 0.
    assert edge_x == pytest.approx(optimized.step.edge_x + SPEED * 0.3, abs=1e-9)
    assert model.nq == 1 + 8  # the base slide joint and the 8 robot joints


@pytest.mark.parametrize("height", [0.10, 0.15, 0.20, 0.25])
def test_optimized_lift_clears_steps_up_to_twice_the_wheel_radius(spec, planner, height):
    instruction = planner.solve(LiftProblem(height, 0.30, SPEED)).instruction
    result = run_jig(spec, instruction)
    assert result.triggered and result.cleared, result.to_dict()
    # Contact at about 0.3 s; the trigger needs 3 frames over the threshold after it.
    assert 0.3 <= result.trigger_time <= 0.3 + 0.1
    assert result.final_wheel_height == pytest.approx(height, abs=0.005)
    assert result.final_wheel_x_past_edge > 0
    assert result.max_riser_force <= 20.0
    assert result.max_torque["knee"] <= spec.knee_torque_limit + 1e-9
    assert result.max_torque["hip"] <= spec.hip_torque_limit + 1e-9
    for role in ("hip", "knee"):
        assert 0 < result.max_joint_speed[role] < getattr(spec, f"{role}_velocity_limit")


def test_the_papers_cosine_alone_does_not_clear(spec, planner):
    cosine = cosine_instruction(planner.leg, step_height=0.15, robot="tron1")
    result = run_jig(spec, cosine)
    assert result.triggered and not result.cleared
    assert result.max_riser_force > 20.0


def test_right_leg_mirrors_the_left(spec, optimized):
    right_planner = LiftPlanner.for_robot(spec, "R")
    right_instruction = right_planner.solve(LiftProblem(0.15, 0.30, SPEED)).instruction
    np.testing.assert_allclose(right_instruction.hip, -optimized.hip, atol=1e-6)
    left = run_jig(spec, optimized)
    right = run_jig(spec, right_instruction)
    assert right.cleared and left.cleared
    assert right.trigger_time == pytest.approx(left.trigger_time)
    assert right.final_wheel_height == pytest.approx(left.final_wheel_height, abs=1e-3)


def test_zero_instruction_is_blocked_by_the_riser(spec, optimized):
    result = run_jig(spec, zero_lift(optimized))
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
        return planner.solve(LiftProblem(height, 0.30, SPEED)).instruction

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


def test_one_profile_played_at_another_height_reports_its_landing(spec, optimized):
    own = run_jig(spec, optimized)
    assert own.cleared and own.on_tread
    # A wheel dropped onto the tread from the plan's rest height: a bounded touchdown speed.
    assert own.touchdown_speed is not None and 0.0 <= own.touchdown_speed < 1.5
    lower = run_jig(spec, at_step(optimized, 0.10))
    assert lower.step_height == 0.10 and lower.triggered
    with pytest.raises(InvalidValueError, match="step_height"):
        at_step(optimized, -0.1)


# --- the blind profile on the jig, and the free-base jig ------------------------------------

BLIND = BlindLiftProblem(
    height_range=(0.0, 0.15),
    speed_range=(0.45, 0.55),
    scenario_heights=5,
    scenario_speeds=2,
    lift_knots=10,
    segment_knots=2,
)


@pytest.fixture(scope="module")
def blind():
    from tests.controllers.test_blind_lift import SMALL, shared_small

    assert SMALL == BLIND  # the same problem: one solve per test process
    return shared_small()[1].instruction


def test_one_blind_profile_clears_every_height_of_its_range(spec, blind):
    heights = [0.03, 0.07, 0.11, 0.15]
    sweep = sweep_heights(spec, blind, heights, speeds=list(BLIND.speed_range))
    assert sweep["runs"] == 8 and sweep["cleared"] == 8, sweep_markdown(sweep)
    window = BLIND.tread - spec.wheel_radius
    for row in sweep["rows"]:
        assert row["on_tread"] and row["max_riser_force"] <= 20.0, row
        # Over the tread when it touches down, whatever height it met, and not struck hard.
        assert 0.0 < row["touchdown_past_edge"] < window, row
        assert row["touchdown_speed"] <= BLIND.descent_speed_limit + 0.5, row
        # The jig's trigger fires within what the profile was planned for, or close to it.
        assert 0.0 < row["trigger_delay"] <= 2 * BLIND.pre_trigger_time, row
    assert sweep["planned_trigger_delay"] == BLIND.pre_trigger_time
    text = sweep_markdown(sweep)
    assert "8 of 8 runs cleared" in text and "planned for a trigger 0.08 s after" in text


def test_the_blind_profile_at_a_much_higher_step_does_not_clear(spec, blind):
    # Above its range it swings into the riser: the sweep tells the range from the rest.
    sweep = sweep_heights(spec, blind, [0.24])
    assert sweep["cleared"] == 0


@pytest.fixture(scope="module")
def flat_policy():
    return load_policy("tron1-flat")


def test_free_jig_reports_triggers_falls_and_landing(flat_policy, blind):
    config = FreeJigConfig(envs_per_height=1, seconds=2.6, randomization=False)
    zero = zero_lift(blind)
    result = run_free_jig(flat_policy, zero, [0.04, 0.15], config)
    low, high = result["rows"]
    assert low["height_m"] == 0.04 and high["height_m"] == 0.15
    assert low["triggered"] == high["triggered"] == 1
    # Without a lift the wheel does not get onto a 15 cm tread.
    assert high["onto_tread"] == 0
    assert high["pitch_excursion_max_rad"] > 0
    assert json.loads(json.dumps(result)) == result
    # No randomisation: the same run twice.
    assert run_free_jig(flat_policy, zero, [0.04, 0.15], config)["rows"] == result["rows"]
    table = markdown({"zero": result})
    assert "| 0.15 | zero | 1/1 |" in table


def test_free_jig_bad_input(flat_policy, blind):
    with pytest.raises(InvalidValueError, match="heights"):
        run_free_jig(flat_policy, blind, [0.0])
    with pytest.raises(InvalidValueError, match="envs_per_height"):
        FreeJigConfig(envs_per_height=0)


def test_ctbc_jig_plays_one_instruction_against_each_height(blind, tmp_path):
    from ctbc_hybrid.cli import main

    path = tmp_path / "blind.json"
    blind.save(path)
    argv = ["jig", "--robot", "tron1", "--instruction", str(path), "--heights", "0.05,0.13"]
    argv += ["--speeds", "0.45,0.55", "--out", str(tmp_path / "sweep")]
    assert main(argv) == 0
    sweep = json.loads((tmp_path / "sweep" / "jig_sweep.json").read_text())
    assert [(r["height"], r["speed"]) for r in sweep["rows"]] == [
        (0.05, 0.45),
        (0.13, 0.45),
        (0.05, 0.55),
        (0.13, 0.55),
    ]
    assert sweep["cleared"] == 4
    assert "4 of 4 runs cleared" in (tmp_path / "sweep" / "jig_sweep.md").read_text()
