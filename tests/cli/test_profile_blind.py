"""``ctbc profile --method blind`` and ``ctbc profile table --method blind``.

The plans come from the planner that solved tests/controllers/test_blind_lift.py's SMALL
problem once per test process (``shared_small``): the command's own solve is then a warm
start and its independent check, a few seconds.
"""

from __future__ import annotations

import dataclasses
import json

import pytest

from controllers.blind_lift import (
    BlindLiftPlanner,
    BlindLiftProblem,
    check_blind_profile,
    is_blind,
    problem_from_instruction,
    robot_settings,
)
from controllers.instruction import Instruction
from ctbc_hybrid.cli import main
from ctbc_hybrid.profile_table import blind_markdown, blind_table
from models.leg import leg_from_spec
from models.presets import get_robot

#: The flags that make the command's problem SMALL (0-15 cm, 0.45-0.55 m/s, coarse knots).
SMALL_FLAGS = [
    "--height-range", "0,0.15", "--speed-range", "0.45,0.55", "--scenario-heights", "5",
    "--scenario-speeds", "2", "--lift-knots", "10",
]  # fmt: skip


@pytest.fixture
def shared(monkeypatch):
    """The shared SMALL planner stands in for the one the command builds."""
    from tests.controllers.test_blind_lift import SMALL, shared_small

    planner, result = shared_small()
    monkeypatch.setattr(BlindLiftPlanner, "for_robot", classmethod(lambda cls, *a, **k: planner))
    return planner, result, SMALL


def test_profile_blind_writes_a_file_that_passes_its_check(shared, tmp_path, capsys):
    _, _, small = shared
    out = tmp_path / "blind.json"
    argv = ["profile", "--robot", "tron1", "--method", "blind", *SMALL_FLAGS, "--out", str(out)]
    assert main(argv) == 0
    loaded = Instruction.load(out)
    assert is_blind(loaded) and problem_from_instruction(loaded) == small
    # The file alone passes the independent check again (a fresh leg, the default grid).
    assert check_blind_profile(loaded, preset_leg()).ok
    text = capsys.readouterr().out
    for needle in ("heights      0-0.15 m", "speeds       0.45-0.55 m/s", "knee", "/ 15 rad/s",
                   "support moment change", "check        passed", str(out)):  # fmt: skip
        assert needle in text, text
    assert len(text.splitlines()) <= 14  # one screen
    # Never overwritten without --force.
    mtime = out.stat().st_mtime_ns
    assert main(argv) == 2 and out.stat().st_mtime_ns == mtime


class _Reach:
    """A planner whose solves pass when the top is at most ``reach(r)`` [m] (Tron1's leg)."""

    robot = "tron1"
    side = "L"

    def __init__(self, reach, result):
        self.reach, self.result, self.tops = reach, result, []
        self.leg = preset_leg()

    def solve(self, problem, wheel_radius=None):
        r = self.leg.wheel_radius if wheel_radius is None else wheel_radius
        top = problem.height_range[1]
        self.tops.append((r, top))
        ok = top <= self.reach(r)
        check = self.result.check
        if not ok:
            check = dataclasses.replace(check, ok=False, violations={"corner": 0.01, "box": -1})
        return dataclasses.replace(self.result, success=ok, check=check)


def preset_leg():
    """Tron1's left leg, built from the preset (not the patched planner)."""
    return leg_from_spec(get_robot("tron1"), "L")


def test_an_unreachable_range_exits_2_naming_the_highest_height(
    shared, tmp_path, monkeypatch, one_line_exit_2
):
    _, result, _ = shared
    fake = _Reach(lambda r: 0.173, result)
    monkeypatch.setattr(BlindLiftPlanner, "for_robot", classmethod(lambda cls, *a, **k: fake))
    out = tmp_path / "never.json"
    argv = ["profile", "--method", "blind", "--height-range", "0,0.6", "--out", str(out)]
    one_line_exit_2(argv, "(highest reachable: 0.1", tmp_path)
    assert not out.exists()  # nothing written
    # Above the leg's reach (0.674 m for Tron1) the first solve is skipped: every try is lower.
    fake.tops.clear()
    one_line_exit_2([*argv[:4], "0,0.9", *argv[5:]], "(highest reachable: 0.1", tmp_path)
    assert max(top for _, top in fake.tops) < 0.674


def test_the_table_has_one_row_per_radius_and_says_what_bounds_it(shared, tmp_path):
    _, result, small = shared
    # Reach grows with the radius up to 0.10 m, then the narrower landing window costs it.
    fake = _Reach(lambda r: 0.2 + (r - 0.08) if r <= 0.10 else 0.2 - (r - 0.10), result)
    problem = dataclasses.replace(small, height_range=(0.0, 0.4))
    radii = (0.08, 0.10, 0.127)
    table = blind_table(fake, problem, radii, tolerance=0.005)  # type: ignore[arg-type]
    rows = table["rows"]
    assert [r["wheel_radius_m"] for r in rows] == list(radii)
    tops = [r["highest_top_m"] for r in rows]
    for radius, top in zip(radii, tops, strict=True):
        assert fake.reach(radius) - 0.005 <= top <= fake.reach(radius)
    # The second radius starts at the first radius's answer.
    first_tries = [top for r, top in fake.tops if r == 0.10]
    assert first_tries[0] == pytest.approx(tops[0])
    for r in rows:
        assert r["limited_by"] == "corner" and r["tries"][-1]["top"] > 0
    text = blind_markdown(table)
    assert text.count("\n| 0.") == 3 and "| corner |" in text
    json.dumps(table)


def test_the_table_of_the_real_planner_for_the_legs_own_radius(shared, tmp_path, capsys):
    planner, _, _ = shared
    argv = ["profile", "table", "--robot", "tron1", "--method", "blind", *SMALL_FLAGS]
    argv += ["--tolerance", "0.08", "--out", str(tmp_path / "table")]
    assert main(argv) == 0
    table = json.loads((tmp_path / "table" / "blind_table.json").read_text())
    (row,) = table["rows"]
    assert row["wheel_radius_m"] == planner.leg.wheel_radius
    # One warm-started try in the 0-0.15 m bracket: 7.5 cm, inside SMALL's range.
    assert row["highest_top_m"] is not None and row["highest_top_m"] >= 0.075
    assert row["peak_knee_speed_rad_s"] <= planner.leg.knee_velocity_limit
    assert "| 0.127 | 0-" in capsys.readouterr().out


def test_bad_blind_input_exits_2(tmp_path, one_line_exit_2):
    base = ["profile", "--method", "blind", "--out", str(tmp_path / "x.json")]
    one_line_exit_2([*base, "--height-range", "0.2,0.1"], "height_range", tmp_path)
    one_line_exit_2([*base, "--height-range", "0.1"], "--height-range", tmp_path)
    one_line_exit_2([*base, "--speed-range", "0,0.5"], "speed_range", tmp_path)
    one_line_exit_2([*base, "--step-height", "0.1"], "--step-height", tmp_path)
    one_line_exit_2([*base, "--pre-trigger-time", "0.9"], "pre_trigger_time", tmp_path)
    one_line_exit_2([*base, "--hip-lead-limit", "0"], "hip_lead_limit", tmp_path)
    one_line_exit_2([*base, "--target-rate-limit", "-1"], "target_rate_limit", tmp_path)
    assert BlindLiftProblem().speed_range == (0.45, 0.55)


def test_the_pd_target_bounds_come_from_the_flags_or_the_robot(shared):
    from ctbc_hybrid.cli import build_parser
    from ctbc_hybrid.commands.profile import blind_problem_from_args

    planner, _, _ = shared
    base = ["profile", "--robot", "tron1", "--method", "blind", "--out", "x.json"]
    args = build_parser().parse_args(base)
    problem = blind_problem_from_args(args, planner)
    for name, value in robot_settings("tron1").items():
        assert getattr(problem, name) == value, name
    flags = ["--hip-lead-limit", "0.7", "--knee-lead-limit", "0.9", "--target-step-limit",
             "0.25", "--target-rate-limit", "12", "--apex-weight", "3", "--release-time", "0.3",
             "--hip-target-limit", "0.6"]  # fmt: skip
    problem = blind_problem_from_args(build_parser().parse_args([*base, *flags]), planner)
    assert (problem.hip_lead_limit, problem.knee_lead_limit) == (0.7, 0.9)
    assert (problem.target_step_limit, problem.target_rate_limit) == (0.25, 12.0)
    assert (problem.apex_weight, problem.release_time) == (3.0, 0.3)
    knee = robot_settings("tron1")["knee_target_limit"]  # not given: the robot's
    assert (problem.hip_target_limit, problem.knee_target_limit) == (0.6, knee)
