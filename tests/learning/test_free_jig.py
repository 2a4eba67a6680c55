"""``ctbc jig free``: instructions played at the trigger on the free robot, per height."""

from __future__ import annotations

import json

import pytest

from controllers.instruction import Instruction
from learning.evaluation import load_policy
from learning.free_jig import free_instructions
from models.errors import InvalidValueError


@pytest.fixture(scope="module")
def flat_policy():
    return load_policy("tron1-flat")


def test_free_instructions_by_name(flat_policy, tmp_path):
    cosine = free_instructions(flat_policy, [], ["cosine"])["cosine"]
    # The paper's cosine as the policy's env builds it: one trigger lift long, from rest.
    assert cosine.method == "cosine" and cosine.leg == "L"
    assert cosine.duration == pytest.approx(flat_policy.env_config.trigger.lift_duration)
    assert cosine.hip[0] == pytest.approx(0.0, abs=1e-9)
    path = tmp_path / "own.json"
    flat_policy.instructions["L"].save(path)
    named = free_instructions(flat_policy, [path], ["policy"])
    assert list(named) == ["own", "policy"]
    assert isinstance(named["own"], Instruction)
    with pytest.raises(InvalidValueError, match="--method"):
        free_instructions(flat_policy, [], ["sine"])
    with pytest.raises(InvalidValueError, match="instructions"):
        free_instructions(flat_policy, [], [])


def test_jig_free_rows_per_height_and_instruction_add_up(flat_policy, tmp_path, monkeypatch):
    import learning.evaluation as evaluation
    from ctbc_hybrid.cli import main

    monkeypatch.setattr(evaluation, "load_policy", lambda name, iteration=None: flat_policy)
    out = tmp_path / "free"
    argv = ["jig", "free", "--method", "cosine", "--heights", "0.04,0.15"]
    argv += ["--envs", "1", "--seconds", "2.4", "--out", str(out)]
    assert main(argv) == 0
    report = json.loads((out / "free_jig.json").read_text())
    assert report["command"].startswith("ctbc jig free")
    # What made it: date, machine, commit and times, in the file and atop its table.
    assert report["date_utc"].endswith("UTC") and "CPU" in report["machine"]
    assert report["commit"] and report["wall_s"] > 0 and report["cpu_s"] > 0
    assert list(report["policies"]) == ["tron1-flat"]
    results = report["results"]
    assert list(results) == ["cosine"]
    for result in results.values():
        rows = result["rows"]
        assert [r["height_m"] for r in rows] == [0.04, 0.15]
        for r in rows:
            assert r["envs"] == 1
            assert 0 <= r["fell"] <= r["triggered"] <= r["envs"]
            assert 0 <= r["onto_tread"] <= r["triggered"]
            if r["triggered"]:
                assert 0 <= r["pitch_excursion_mean_rad"] <= r["pitch_excursion_max_rad"]
                assert 0 <= r["roll_excursion_mean_rad"] < 3.2
            fell_after = r["fall_time_median_s"]
            assert (fell_after is None) == (r["fell"] == 0)
            assert fell_after is None or 0 < fell_after <= 2.4
        assert sum(r["envs"] for r in rows) == result["config"]["envs_per_height"] * len(rows)
    table = (out / "free_jig.md").read_text()
    assert table.count("| cosine |") == 3 and "| 0.15 | cosine | " in table  # 2 heights, 1 profile
    assert f"Written by `{report['command']}` on {report['date_utc']}" in table
    assert "## free-base jig: tron1-flat" in table and "roll excursion" in table
    # What the cosine asks of the leg: its 10 cm kinematic lift, from rest, no lead.
    profile = results["cosine"]["profile"]
    assert profile["peak_rise_m"] == pytest.approx(0.10, abs=2e-3)
    assert profile["hip_target_at_trigger_rad"] == pytest.approx(0.0, abs=1e-9)
    assert profile["hip_lead_max_rad"] == 0.0 and "| cosine | 0.100 |" in table


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--method", "cosine"], "--heights"),
        (["--heights", "0.1"], "--instruction"),
        (["--method", "cosine", "--heights", "0.1", "--envs", "0"], "envs_per_height"),
        (["--method", "sine", "--heights", "0.1"], "--method"),
        (["--instruction", "a/x.json", "--instruction", "b/x.json", "--heights", "0.1"], "names"),
    ],
)
def test_jig_free_bad_input_exits_2_with_one_line(argv, needle, capsys):
    from ctbc_hybrid.cli import main

    try:
        code = main(["jig", "free", *argv])
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0], err


class _Captured(Exception):
    """Raised by the stand-in simulation: the jig's settings were seen, nothing ran."""


def test_jig_free_runs_a_small_robot_on_its_own_staircase(flat_policy, monkeypatch):
    """A policy of a robot that is not a preset gets its own riser distance, speed, tread and
    on-tread tolerance (``FreeJigConfig.for_robot``); a given --speed/--tread still wins."""
    import dataclasses
    from pathlib import Path

    import learning.evaluation as evaluation
    import learning.free_jig as free_jig
    from ctbc_hybrid.cli import main
    from learning.free_jig import FreeJigConfig
    from models.presets import get_robot

    hobby = get_robot(str(Path(__file__).parents[2] / "docs" / "robots" / "hobby_hkw.json"))
    policy = dataclasses.replace(flat_policy, spec=hobby)
    seen: list[FreeJigConfig] = []

    def simulate(policy, instructions, heights, config):
        seen.append(config)
        raise _Captured

    monkeypatch.setattr(evaluation, "load_policy", lambda name, iteration=None: policy)
    monkeypatch.setattr(free_jig, "free_instructions", lambda *args: {"cosine": None})
    monkeypatch.setattr(free_jig, "compare_instructions", simulate)
    argv = ["jig", "free", "--method", "cosine", "--heights", "0.015", "--envs", "2"]
    with pytest.raises(_Captured):
        main(argv)
    with pytest.raises(_Captured):
        main([*argv, "--speed", "0.3", "--tread", "0.2"])
    own, given = seen
    expected = FreeJigConfig(envs_per_height=2).for_robot(hobby)
    assert own == expected and own.start_x == pytest.approx(0.405)
    assert own.start_x < FreeJigConfig().start_x and own.on_tread_tolerance < 0.01
    assert given == dataclasses.replace(expected, speed=0.3, tread=0.2)
