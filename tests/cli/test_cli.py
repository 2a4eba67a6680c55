"""The ctbc command line through its real entry point."""

from __future__ import annotations

import json
import subprocess
import sys

import mujoco
import pinocchio as pin
import pytest

from controllers.instruction import Instruction
from ctbc_hybrid.cli import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_help_lists_every_command() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "ctbc_hybrid.cli", "--help"], capture_output=True, text=True
    )
    assert out.returncode == 0
    for command in ("model", "profile", "terrain", "demo"):
        assert command in out.stdout


@pytest.mark.parametrize("robot", ["tron1", "r0"])
def test_model_export_loads_in_both_simulators_and_they_agree(tmp_path, capsys, robot) -> None:
    code, out, _ = run(capsys, "model", "export", "--robot", robot, "--out", str(tmp_path))
    assert code == 0
    files = json.loads(out)["files"]
    model = pin.buildModelFromUrdf(files["urdf"], pin.JointModelFreeFlyer())
    mj = mujoco.MjModel.from_xml_path(files["xml"])
    assert model.nv == mj.nv == 14
    assert json.loads(open(files["json"]).read())["name"] == robot
    code, out, _ = run(capsys, "model", "check", "--robot", robot, "--from", str(tmp_path))
    report = json.loads(out)
    assert code == 0 and report["max_fk_error_m"] < 1e-6 and report["joint_limits_equal"]
    assert report["total_mass_pinocchio_kg"] == pytest.approx(report["total_mass_mujoco_kg"])


def test_export_refuses_to_overwrite_without_force(tmp_path, capsys) -> None:
    assert run(capsys, "model", "export", "--out", str(tmp_path))[0] == 0
    code, _, err = run(capsys, "model", "export", "--out", str(tmp_path))
    assert code == 2 and "--force" in err
    assert run(capsys, "model", "export", "--out", str(tmp_path), "--force")[0] == 0


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["model", "export", "--robot", "tron2", "--out", "x"], "unknown robot 'tron2'"),
        (["model", "export", "--set", "wheel_radius=-0.1", "--out", "x"], "wheel_radius=-0.1"),
        (["model", "export", "--set", "knee_range=1,-1", "--out", "x"], "knee_range"),
        (["model", "export", "--set", "wheel_radus=0.1", "--out", "x"], "did you mean"),
        (
            ["terrain", "plot", "--kind", "stairs", "--param", "step_height=-1", "--out", "x.png"],
            "step_height",
        ),
        (["profile", "--step-height", "1.5", "--out", "x.json"], "highest feasible"),
        (["profile", "--out", "x.json"], "--step-height"),
        (["train", "--terrain", "lava=1", "--iterations", "1", "--out", "r"], "--terrain='lava'"),
        (["train", "--terrain", "flat=-1", "--iterations", "1", "--out", "r"], "weight >= 0"),
        (["train", "--history-length", "0", "--iterations", "1", "--out", "r"], "history_length"),
        (["train", "--reward", "yaw_sharpness=4", "--iterations", "1", "--out", "r"], "did you"),
        (["train", "--env", "commands.vz=1", "--iterations", "1", "--out", "r"], "heading_gain"),
        (["train", "--reward", "base_height=high", "--iterations", "1", "--out", "r"], "numbers"),
        (["train", "--ppo", "desird_kl=0.1", "--iterations", "1", "--out", "r"], "desired_kl"),
        (["train", "--ppo", "num_mini_batches=2.5", "--iterations", "1", "--out", "r"], "INTEGER"),
        (["train", "--ppo", "seed=3", "--iterations", "1", "--out", "r"], "--ppo='seed'"),
        (["train", "--ppo", "gamma=1.5", "--iterations", "1", "--out", "r"], "gamma=1.5"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, argv, needle, one_line_exit_2) -> None:
    one_line_exit_2(argv, needle, tmp_path)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["eval", "--policy", "tron1", "--terrain", "lava"], "invalid choice: 'lava'"),
        (["train", "--ppo", "gamma=1.5", "--iterations", "1", "--out", "r"], "gamma=1.5"),
    ],
)
def test_a_real_process_prints_one_line_and_exits_2(
    tmp_path, argv, needle, one_line_exit_2
) -> None:
    # The other bad-input cases call main() in this process; these go through the interpreter
    # (an argparse usage error and a typed error from a command's handler).
    one_line_exit_2(argv, needle, tmp_path, real_process=True)


def test_profile_writes_a_loadable_instruction_and_plot(tmp_path, capsys) -> None:
    path, png = tmp_path / "lift.json", tmp_path / "lift.png"
    code, out, _ = run(
        capsys,
        "profile",
        "--robot",
        "r0",
        "--step-height",
        "0.075",
        "--out",
        str(path),
        "--plot",
        str(png),
    )
    assert code == 0
    summary = json.loads(out)
    assert summary["peak_knee_speed_rad_s"] <= 2.0 + 1e-6
    ins = Instruction.load(path)
    assert ins.method == "optimized" and ins.robot == "r0" and ins.joints["knee"] == "knee_L_Joint"
    assert png.stat().st_size > 10_000


def test_profile_table_sweeps_heights_and_radii(tmp_path, capsys) -> None:
    code, out, _ = run(
        capsys,
        "profile",
        "table",
        "--robot",
        "tron1",
        "--heights",
        "0.10:0.20:0.10",
        "--wheel-radii",
        "0.10:0.127:0.027",
        "--out",
        str(tmp_path),
    )
    assert code == 0 and "highest_feasible_step_m" in out
    table = json.loads((tmp_path / "profile_table.json").read_text())
    assert len(table["rows"]) == 2 * 2 * 3
    optimized = [r for r in table["rows"] if r["method"] == "optimized"]
    assert all(r["feasible"] for r in optimized)
    assert (tmp_path / "feasible_region.png").stat().st_size > 5_000
    assert "optimized" in (tmp_path / "profile_table.md").read_text()


def test_terrain_plots(tmp_path, capsys) -> None:
    one = tmp_path / "stairs.png"
    assert (
        run(
            capsys,
            "terrain",
            "plot",
            "--kind",
            "stairs",
            "--param",
            "step_height=0.15",
            "--out",
            str(one),
        )[0]
        == 0
    )
    grid = tmp_path / "grid.png"
    assert run(capsys, "terrain", "plot", "--grid", "--out", str(grid))[0] == 0
    assert one.stat().st_size > 5_000 and grid.stat().st_size > 5_000


def test_jig_scores_a_profile_and_compares_methods(tmp_path, capsys) -> None:
    lift = tmp_path / "lift.json"
    assert run(capsys, "profile", "--step-height", "0.2", "--out", str(lift))[0] == 0
    code, out, _ = run(capsys, "jig", "--robot", "tron1", "--instruction", str(lift))
    result = json.loads(out)
    assert code == 0 and result["triggered"] and result["cleared"]
    code, out, _ = run(
        capsys, "jig", "compare", "--heights", "0.15:0.20:0.05", "--out", str(tmp_path / "cmp")
    )
    report = json.loads((tmp_path / "cmp" / "jig_compare.json").read_text())
    assert code == 0 and "| optimized |" in out
    assert report["methods"]["optimized"]["highest_cleared"] == 0.2
    assert report["methods"]["cosine"]["highest_cleared"] is None


def test_bench_profile_prints_timings_with_a_baseline(capsys) -> None:
    code, out, _ = run(capsys, "bench", "profile", "--repeats", "1")
    report = json.loads(out)
    assert code == 0 and report["cold_solve_ms"] > 0 and report["warm_over_cold"] > 0


def test_bench_train_prints_samples_per_second_with_a_baseline(capsys) -> None:
    # 3 iterations: a save interval that does not divide the default snapshot interval.
    argv = ["bench", "train", "--envs", "16", "--iterations", "3", "--repeats", "2"]
    code, out, _ = run(capsys, *argv)
    report = json.loads(out[out.index("{") :])
    assert (
        code == 0 and report["train_samples_per_s"] > 0 and report["train_wall_samples_per_s"] > 0
    )
    assert (
        len(report["train_samples_per_s_each"])
        == len(report["collection_only_samples_per_s_each"])
        == 2
    )
    # The ratio is of the two medians (each of two values: their mean).
    each = report["train_samples_per_s_each"], report["collection_only_samples_per_s_each"]
    assert report["ratio"] == pytest.approx(sum(each[0]) / sum(each[1]), abs=2e-3)


def test_bench_train_names_a_bad_repeat_count(capsys) -> None:
    code, _, err = run(capsys, "bench", "train", "--repeats", "0")
    assert code == 2 and "--repeats" in err and ">= 1" in err


def test_bench_env_replays_the_envs_own_physics_as_its_baseline(capsys) -> None:
    code, out, _ = run(capsys, "bench", "env", "--envs", "8", "--steps", "30", "--threads", "1")
    report = json.loads(out)
    assert code == 0 and report["threads"] == 1 and report["decimation"] == 4
    expected = report["env_steps_per_s"] * 4 / report["raw_physics_steps_per_s"]
    assert abs(report["ratio"] - expected) < 2e-3
    # The env step contains the same physics plus more, so it cannot be much faster.
    assert 0 < report["ratio"] < 1.5 and report["free_run_physics_steps_per_s"] > 0
    # The benchmark's own state copies are timed apart and left out of the env's time.
    assert report["recording_s_excluded"] > 0


def test_bench_env_can_drive_the_shipped_policys_training_env(capsys) -> None:
    argv = ["bench", "env", "--envs", "8", "--steps", "60", "--threads", "1", "--actions", "policy"]
    code, out, _ = run(capsys, *argv)
    report = json.loads(out)
    assert code == 0 and report["actions"] == "policy" and 0 < report["ratio"] < 1.5
    # The shipped policy balances: over 480 env steps from random points of their 20 s
    # episodes, the envs that end are the few whose time ran out (about 480 / 1000), not falls.
    assert report["episode_ends_per_env_step"] < 0.01


def test_physics_recorder_replays_a_call_to_the_same_state() -> None:
    import numpy as np

    from ctbc_hybrid.commands.bench import PhysicsRecorder
    from learning.env import make_env
    from learning.env_config import EnvConfig
    from models.presets import get_robot

    env = make_env(get_robot("tron1"), EnvConfig(num_envs=3, nthread=1))
    recorder = PhysicsRecorder(env.batch)
    env.batch = recorder
    env.step(np.full((3, 8), 0.3))
    after = env.qpos.copy(), env.qvel.copy()
    env.step(np.zeros((3, 8)))  # moves on
    env.batch = recorder.batch
    recorder._calls = recorder._calls[:1]
    recorder.replay()
    np.testing.assert_array_equal(env.qpos, after[0])
    np.testing.assert_array_equal(env.qvel, after[1])
