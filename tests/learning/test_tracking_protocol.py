"""The flat-ground tracking protocol: its rows' consistency, and the shipped flat policy tracks."""

from __future__ import annotations

import json

from ctbc_hybrid.cli import main
from learning.evaluation import evaluate_tracking, load_policy


def test_tracking_rows_are_consistent(mini_policy) -> None:
    policy = load_policy(mini_policy)
    result = evaluate_tracking(policy, (0.3, 0.8), envs=6, seconds=1.5, settle=0.5)
    assert [r["command_mps"] for r in result["rows"]] == [0.3, 0.8]
    for row in result["rows"]:
        assert 0 <= row["falls"] <= row["envs"] == 6
        if row["mean_vx"] is not None:
            # Jensen: the mean of |cmd - v| is at least |cmd - mean v|.
            assert row["mean_abs_error"] >= abs(row["command_mps"] - row["mean_vx"]) - 1e-9
            assert row["vx_std_over_envs"] >= 0 and row["mean_abs_yaw_rate"] >= 0


def test_the_shipped_flat_policy_holds_the_commanded_speed_without_falling() -> None:
    # The shipped flat-driving policy measured 0.307 / 0.818 m/s here, no falls, no lifts.
    policy = load_policy("tron1-flat")
    result = evaluate_tracking(policy, (0.3, 0.8), envs=6, seconds=3.0, settle=1.5)
    for row in result["rows"]:
        assert row["falls"] == 0 and row["lift_starts_per_env_s"] == 0.0
        assert abs(row["mean_vx"] - row["command_mps"]) < 0.1
        assert row["mean_abs_error"] < 0.15 and row["mean_abs_yaw_rate"] < 0.1


def test_eval_cli_tracking_writes_json(tmp_path, capsys, mini_policy) -> None:
    out = tmp_path / "t.json"
    argv = ["eval", "--policy", str(mini_policy), "--protocol", "tracking", "--speeds", "0.5"]
    assert main([*argv, "--envs", "3", "--json", str(out)]) == 0
    assert "| 0.5 |" in capsys.readouterr().out
    assert json.loads(out.read_text())["rows"][0]["envs"] == 3
    assert main([*argv[:-1], "fast", "--envs", "3"]) == 2


def test_eval_on_another_robot_is_labelled_zero_shot(tmp_path, capsys, mini_policy) -> None:
    out = tmp_path / "r0.json"
    argv = [
        "eval",
        "--policy",
        str(mini_policy),
        "--robot",
        "r0",
        "--heights",
        "0.05",
        "--envs",
        "2",
    ]
    assert main([*argv, "--json", str(out)]) == 0
    assert "tron1 policy on r0" in capsys.readouterr().out
    result = json.loads(out.read_text())
    assert result["robot"] == "r0" and result["trained_on"] == "tron1"
    assert main([*argv[:5], "--set", "wheel_radius=-1", "--envs", "2"]) == 2
