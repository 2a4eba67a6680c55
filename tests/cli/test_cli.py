"""The ctbc command line through its real entry point."""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import re
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import ctbc_hybrid.commands
from controllers.instruction import Instruction
from ctbc_hybrid.cli import build_parser, main
from ctbc_hybrid.lift_methods import METHODS


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _commands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def test_help_lists_every_command(capsys) -> None:
    registered = _commands(build_parser())
    # Every command module's register() adds its commands to the one parser.
    for info in pkgutil.iter_modules(ctbc_hybrid.commands.__path__):
        module = importlib.import_module(f"ctbc_hybrid.commands.{info.name}")
        if not hasattr(module, "register"):
            continue
        alone = argparse.ArgumentParser()
        module.register(alone.add_subparsers())
        mine = _commands(alone)
        assert mine and set(mine) <= set(registered), info.name
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    out = capsys.readouterr().out
    assert exit_info.value.code == 0
    # Under COMMAND, each command's name starts a line and its help follows on it.
    listing = re.findall(r"^    (\S+)\s+\S", out, flags=re.MULTILINE)
    assert listing == list(registered)
    for name in registered:
        with pytest.raises(SystemExit) as exit_info:
            main([name, "--help"])
        assert exit_info.value.code == 0, name
        assert capsys.readouterr().out.startswith(f"usage: ctbc {name}"), name


def test_command_choices_are_the_library_lists() -> None:
    # --help needs no torch, so a few commands write their choices out; they must stay the
    # library's lists (learning.train.VARIANTS, ctbc_hybrid.trials.BACKENDS).
    from ctbc_hybrid.trials import BACKENDS
    from learning.train import VARIANTS

    def choices(parser: argparse.ArgumentParser, dest: str) -> tuple[str, ...]:
        return tuple(next(a for a in parser._actions if a.dest == dest).choices)

    commands = _commands(build_parser())
    assert choices(commands["train"], "variant") == VARIANTS
    assert choices(commands["profile"], "method") == (*METHODS, "blind")
    for kind in ("ablations", "instructions"):
        assert choices(_commands(commands["compare"])[kind], "backend") == BACKENDS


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
        # 10 knots: the bisection behind "highest feasible" solves a dozen NLPs.
        (
            ["profile", "--step-height", "1.5", "--knots", "10", "--out", "x.json"],
            "highest feasible",
        ),
        # One height parser everywhere: finite numbers in (0, 1) m, lists or LO:HI:STEP ranges.
        (["eval", "--policy", "tron1", "--heights", "0.08,nan"], "--heights='0.08,nan'"),
        (["eval", "--policy", "tron1", "--heights", "0.08,1.5"], "step heights in (0, 1) m"),
        (["eval", "--policy", "tron1", "--heights", "-0.1"], "e.g. --heights 0.08,0.15"),
        (["eval", "--policy", "tron1", "--protocol", "tracking", "--speeds", "inf"], "finite"),
        (["jig", "compare", "--heights", "0.3:0.1:0.05"], "LO <= HI and STEP > 0"),
        (["jig", "compare", "--heights", "0.1,x"], "numbers or LO:HI:STEP"),
        (["profile", "table", "--heights", "0.01:0.9:0.001", "--out", "d"], "at most 200"),
        (["profile", "table", "--heights", "0.1", "--wheel-radii", "0", "--out", "d"], "radii"),
        (["deploy", "compare", "--policy", "tron1", "--heights", "2"], "step heights in (0, 1)"),
        (["deploy", "compare", "--policy", "tron1", "--vx-range", "0.4"], "2 comma-separated"),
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
        # Every comparison with NaN is false: a NaN budget would train without end.
        (["train", "--minutes", "nan", "--out", "r"], "--minutes=nan"),
        (["train", "--minutes", "inf", "--out", "r"], "a finite number > 0"),
        (["train", "--minutes=-1", "--out", "r"], "--minutes=-1.0"),
        (["train", "--minutes", "0", "--recipe", "tron1", "--out", "r"], "--minutes=0.0"),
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


def _corrupt(kind: str, path) -> None:
    """Write a checkpoint file broken in one of the ways a copied or foreign file is."""
    import os

    import torch

    real = (POLICY / "checkpoint.pt").read_bytes()
    if kind == "truncated":
        path.write_bytes(real[: len(real) // 2])
    elif kind == "random":
        path.write_bytes(os.urandom(4096))
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "code":  # a pickle that would call os.system when loaded without weights_only
        torch.save({"iter": 1, "payload": os.system}, path)
    else:
        torch.save([1, 2, 3], path)


POLICY = Path(__file__).resolve().parents[2] / "learning" / "policies" / "tron1"
CORRUPTIONS = {
    "truncated": "truncated or damaged",
    "random": "not a PyTorch checkpoint",
    "empty": "the file is empty",
    "code": "holds Python objects (posix.system)",
    "list": "holds list, not a training state",
}


@pytest.mark.parametrize("kind", CORRUPTIONS)
def test_a_corrupt_checkpoint_is_one_line_naming_the_file_and_why(tmp_path, kind) -> None:
    from learning.run_folder import load_checkpoint
    from models.errors import InvalidValueError

    path = tmp_path / "checkpoint.pt"
    _corrupt(kind, path)
    with pytest.raises(InvalidValueError) as err:
        load_checkpoint(path)
    text = str(err.value)
    assert len(text.splitlines()) == 1 and str(path) in text
    assert "a readable ctbc checkpoint" in text and CORRUPTIONS[kind] in text
    assert "weights_only" not in text  # never torch's advice to load it unsafely


def test_eval_of_a_run_with_a_corrupt_checkpoint_is_one_line(tmp_path, one_line_exit_2) -> None:
    import shutil

    run = tmp_path / "run"
    shutil.copytree(POLICY, run)
    _corrupt("random", run / "checkpoint.pt")
    one_line_exit_2(["eval", "--policy", str(run)], "not a PyTorch checkpoint", tmp_path)


def test_profile_writes_a_loadable_instruction_and_plot(tmp_path, capsys, record_figures) -> None:
    path, png = tmp_path / "lift.json", tmp_path / "lift.png"
    argv = ["profile", "--robot", "r0", "--step-height", "0.075", "--out", str(path)]
    with record_figures() as figures:
        code, out, _ = run(capsys, *argv, "--plot", str(png))
    assert code == 0
    summary = json.loads(out)
    assert summary["peak_knee_speed_rad_s"] <= 2.0 + 1e-6
    ins = Instruction.load(path)
    assert ins.method == "optimized" and ins.robot == "r0" and ins.joints["knee"] == "knee_L_Joint"
    assert png.read_bytes()[:4] == b"\x89PNG"
    # The figure: the cosine beside this profile, each a column of leg view, offsets, speeds.
    # rows: view, offsets, speeds; then each view's colour bar of the snapshots' times
    axes = np.array(figures["lift.png"].axes[:6]).reshape(3, 2)
    assert [ax.get_title().split(":")[0] for ax in axes[0]] == ["cosine", "optimized"]
    view = axes[0, 1]
    wheel = next(line for line in view.get_lines() if line.get_label().startswith("wheel centre"))
    np.testing.assert_allclose(wheel.get_xdata(), ins.wheel_x)
    np.testing.assert_allclose(wheel.get_ydata(), ins.wheel_z)
    legs = [line for line in view.get_lines() if len(line.get_xdata()) == 3]  # hip-knee-wheel
    circles = [patch for patch in view.patches if hasattr(patch, "get_radius")]
    assert len(legs) == len(circles) == 6
    assert all(c.get_radius() == pytest.approx(ins.wheel_radius) for c in circles)
    assert (view.get_xlabel(), view.get_ylabel()) == ("x [m]", "z [m]")
    speeds = axes[2, 1]
    limit = ins.limits["knee"]["velocity"]
    dashed = sorted(
        float(line.get_ydata()[0]) for line in speeds.get_lines() if line.get_linestyle() == "--"
    )
    assert pytest.approx(-limit) in dashed and pytest.approx(limit) in dashed
    assert speeds.get_xlabel() == "time since trigger [s]"
    # Every line the reader must decode is named: the limits, the base path, the offsets'
    # reference and the snapshots' times (the colour bar's ticks are the instants drawn).
    labels = [line.get_label() for line in speeds.get_lines()]
    assert any(f"±{limit:g} rad/s" in label for label in labels), labels
    assert "base frame origin" in [line.get_label() for line in view.get_lines()]
    assert axes[1, 1].get_ylabel() == "offset from default pose [rad]"
    bar = figures["lift.png"].axes[6 + 1]  # the optimized column's colour bar
    assert bar.get_ylabel() == "leg drawn at time since trigger [s]"
    ticks = bar.get_yticks()
    assert len(ticks) == len(legs) and ticks[0] == pytest.approx(0.0)
    assert ticks[-1] == pytest.approx(ins.duration)


def test_profile_table_sweeps_heights_and_radii(tmp_path, capsys, record_figures) -> None:
    argv = ["profile", "table", "--robot", "tron1", "--heights", "0.10:0.20:0.10"]
    with record_figures() as figures:
        code, out, _ = run(
            capsys, *argv, "--wheel-radii", "0.10:0.127:0.027", "--out", str(tmp_path)
        )
    assert code == 0 and "highest_feasible_step_m" in out
    table = json.loads((tmp_path / "profile_table.json").read_text())
    assert len(table["rows"]) == 2 * 2 * 3
    optimized = [r for r in table["rows"] if r["method"] == "optimized"]
    assert all(r["feasible"] for r in optimized)
    assert "optimized" in (tmp_path / "profile_table.md").read_text()
    # One panel per method; its green cells are exactly the table's feasible rows.
    axes = figures["feasible_region.png"].axes
    assert [ax.get_title() for ax in axes] == list(METHODS)
    for ax, method in zip(axes, METHODS, strict=True):
        (image,) = ax.get_images()
        cells = np.asarray(image.get_array())
        assert cells.shape == (2, 2)  # heights x radii
        expected = np.zeros((2, 2))
        for r in table["rows"]:
            if r["method"] == method and r["feasible"]:
                i = table["heights_m"].index(r["step_height_m"])
                expected[i, table["wheel_radii_m"].index(r["wheel_radius_m"])] = 1
        np.testing.assert_array_equal(cells, expected)
        assert "h = r" in [line.get_label() for line in ax.get_lines()]
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("wheel radius [m]", "step height [m]")


def test_terrain_plots(tmp_path, capsys, record_figures) -> None:
    one, grid = tmp_path / "stairs.png", tmp_path / "grid.png"
    argv = ["terrain", "plot", "--kind", "stairs", "--param", "step_height=0.15", "--out", str(one)]
    with record_figures() as figures:
        assert run(capsys, *argv)[0] == 0
        assert run(capsys, "terrain", "plot", "--grid", "--out", str(grid))[0] == 0
    assert one.read_bytes()[:4] == grid.read_bytes()[:4] == b"\x89PNG"
    # The stairs: a height map (with its colour bar) and a side profile of 15 cm risers.
    top, side, _colour_bar = figures["stairs.png"].axes
    assert top.get_title() == "stairs: height map" and side.get_title() == "profile along y = 0"
    (profile,) = side.get_lines()
    z = np.asarray(profile.get_ydata())
    assert len(z) == 8001 and z.max() >= 0.15
    np.testing.assert_allclose(z / 0.15, np.round(z / 0.15), atol=1e-9)  # whole risers only
    assert np.asarray(top.get_images()[0].get_array()).max() == pytest.approx(z.max())
    # The curriculum grid: one labelled row of tiles per terrain kind, one column per level.
    from models.terrain_grid import CurriculumGrid

    paper = CurriculumGrid()
    ax = figures["grid.png"].axes[0]
    kinds = [label.get_text() for label in ax.get_yticklabels()]
    assert kinds == [f"{c}: {k}" for c, k in enumerate(paper.columns)]
    assert len(ax.get_xticklabels()) == paper.num_rows
    assert ax.get_title().startswith(f"curriculum grid: {paper.num_rows} x {paper.num_cols} tiles")
    # Levels along x (the grid's rows), kinds along y (its columns); each level's tick gives
    # d and the stairs' riser at d in cm: 8 cm at d = 0 to 20 cm at d = 1 (paper, Sec. III-A).
    assert ax.get_xlabel().startswith("difficulty level (the grid's rows), world x")
    assert ax.get_ylabel().startswith("terrain kind (the grid's columns), world y")
    levels = [label.get_text().split("\n") for label in ax.get_xticklabels()]
    assert levels[0] == ["0", "d=0.00", "8.0 cm"] and levels[-1] == ["9", "d=1.00", "20.0 cm"]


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


def test_jig_compare_heading_rounds_derived_speeds_and_treads() -> None:
    from ctbc_hybrid.jig_compare import markdown

    report = {
        "robot": "hobby", "wheel_radius_m": 0.0425, "knee_velocity_limit_rad_s": 20.0,
        "speed_m_s": 0.5 * 0.44999999999999996, "tread_m": 0.30 / 3, "date": "2026-12-21",
        "wall_clock_s": 1.5, "methods": {},
    }  # fmt: skip
    heading = markdown(report).splitlines()[0]
    assert heading == (
        "Jig, `hobby` (r = 0.0425 m, knee limit 20 rad/s), 0.225 m/s, tread 0.1 m; "
        "2026-12-21, 1.5 s."
    )


def test_bench_profile_prints_timings_with_a_baseline(capsys) -> None:
    code, out, _ = run(capsys, "bench", "profile", "--repeats", "1")
    report = json.loads(out)
    assert code == 0 and report["cold_solve_ms"] > 0 and report["warm_over_cold"] > 0


def test_bench_train_prints_samples_per_second_with_a_baseline(bench_train_report) -> None:
    # The session's one bench train (tests/cli/conftest.py: BENCH_TRAIN_ARGV, 2 repeats), run
    # through main() with its exit code checked there.
    report = bench_train_report
    assert report["train_samples_per_s"] > 0 and report["train_wall_samples_per_s"] > 0
    assert (
        len(report["train_samples_per_s_each"])
        == len(report["collection_only_samples_per_s_each"])
        == report["repeats"]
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


def test_one_number_list_syntax_for_every_command() -> None:
    from ctbc_hybrid.value_lists import check_heights, parse_heights, parse_values
    from models.errors import InvalidValueError

    # Ranges are inclusive and mix with single values; both spellings give the same heights.
    assert parse_heights("--heights", "0.05:0.1:0.025,0.2") == (0.05, 0.075, 0.1, 0.2)
    assert parse_heights("--heights", "0.08,0.1") == parse_heights("--heights", "0.08:0.1:0.02")
    assert parse_values("--speeds", "-0.5,1.5", what="speeds") == (-0.5, 1.5)
    with pytest.raises(InvalidValueError) as info:
        parse_heights("--heights", "0.08,nan")
    error = info.value
    assert (error.field, error.value, error.valid) == ("--heights", "0.08,nan", "finite numbers")
    assert error.fix == "e.g. --heights 0.08,0.15"
    for bad in ((), (0.0,), (0.5, 1.0), (float("inf"),)):
        with pytest.raises(InvalidValueError, match=r"step heights|one step height"):
            check_heights("heights", bad)
    check_heights("heights", (0.08, 0.99))


def test_eval_prints_each_rate_with_its_95_percent_interval() -> None:
    from ctbc_hybrid.commands.evaluate import with_intervals
    from learning.evaluation import PAPER_CTBC_ROW, markdown_table, wilson_interval

    rows = []
    for height, successes in ((0.08, 20), (0.15, 16)):
        low, high = wilson_interval(successes, 20)
        rows.append(
            {"height_m": height, "successes": successes, "envs": 20, "rate": successes / 20,
             "ci95": [round(low, 3), round(high, 3)]}
        )  # fmt: skip
    result = {"rows": rows, "variant": "ctbc", "iteration": 7}
    lines = with_intervals(markdown_table(result, PAPER_CTBC_ROW[:2]), result).splitlines()
    assert lines[2].startswith("| this policy (ctbc, it 7) | 20/20 (100 %) | 16/20 (80 %) |")
    low, high = wilson_interval(16, 20)
    assert lines[3] == f"| 95 % interval (Wilson) | 84-100 % | {100 * low:.0f}-{100 * high:.0f} % |"
    assert lines[4].startswith("| paper, CTBC (%) |")
