"""``ctbc compare``: tiny equal-budget comparisons through the real CLI.

One instruction comparison (1 iteration, 8 envs, 4 eval envs, one height, one seed) is trained
once for the module and shared; the tests after it only reuse it or fail fast.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from ctbc_hybrid.cli import main
from ctbc_hybrid.compare import (
    PAPER_ABLATION_ROWS,
    PAPER_TABLE_SOURCE,
    VARIANT_LABELS,
    terrain_curve,
)
from learning.train import VARIANTS

TINY = [
    "--seeds",
    "1",
    "--iterations",
    "1",
    "--envs",
    "8",
    "--eval-envs",
    "4",
    "--heights",
    "0.08",
    "--no-progress",
]


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def instructions_dir(tmp_path_factory, record_figures) -> tuple[Path, str, Figure]:
    """A finished tiny ``compare instructions``, the Markdown it printed, the figure it drew."""
    out = tmp_path_factory.mktemp("cmp")
    stdout, stderr = io.StringIO(), io.StringIO()
    with (
        contextlib.redirect_stdout(stdout),
        contextlib.redirect_stderr(stderr),
        record_figures() as figures,
    ):
        code = main(["compare", "instructions", *TINY, "--out", str(out)])
    assert code == 0, stderr.getvalue()
    return out, stdout.getvalue(), figures["compare_instructions.png"]


def assert_figure_shows(figure: Figure, report: dict) -> None:
    """The comparison figure shows the report: a level curve per group, a bar per group and height.

    Each curve runs over its runs' iterations; each bar stands at the mean success rate [%].
    """
    level, success = figure.axes
    groups = list(report["groups"])
    labels = {line.get_label(): line for line in level.get_lines()}
    for group in groups:
        runs = [r for r in report["runs"] if r["group"] == group]
        label = VARIANT_LABELS.get(group, group) if report["kind"] == "ablations" else group
        line = labels[f"{label} (n={len(runs)})"]
        assert list(line.get_xdata()) == runs[0]["curve"]["iteration"]
    heights = report["heights_m"]
    bars = [patch.get_height() for patch in success.patches]
    means = [100 * v for g in groups for v in report["groups"][g]["mean_success_rate"]]
    assert bars == pytest.approx(means) and len(bars) == len(groups) * len(heights)
    assert (level.get_xlabel(), success.get_xlabel()) == ("iteration", "step height [cm]")
    assert success.get_ylabel() == "success rate [%]"


def test_outputs_have_a_row_per_run_and_height_and_a_point_per_iteration(
    instructions_dir, success_rows
) -> None:
    out, stdout, figure = instructions_dir
    for ext in ("json", "md", "png"):
        assert (out / f"compare_instructions.{ext}").is_file()
    assert (out / "compare_instructions.png").read_bytes()[:4] == b"\x89PNG"
    report = json.loads((out / "compare_instructions.json").read_text())
    assert [r["name"] for r in report["runs"]] == ["cosine-s1", "optimized-s1"]
    for run in report["runs"]:
        assert run["variant"] == "ctbc" and run["status"] == "trained"
        assert run["iterations"] == 1 and run["samples"] == 1 * 24 * 8
        assert run["wall_clock_s"] >= 0 and run["final_level"] is not None
        assert [row["height_m"] for row in run["success"]] == [0.08]
        success_rows(run["success"], 4)
        # The TensorBoard curve: one point per iteration, as read from the run's events.
        assert run["curve"]["iteration"] == list(range(run["iterations"]))
        assert terrain_curve(Path(run["run_dir"]) / "tb")[0] == run["curve"]["iteration"]
        marker = json.loads((Path(run["run_dir"]) / "compare.json").read_text())
        assert marker["finished"] and marker["budget"] == {"iterations": 1, "minutes": None}
    for group in ("cosine", "optimized"):
        summary = report["groups"][group]
        # One seed per group: its mean is that run's rate, and its count that run's.
        (run,) = [r for r in report["runs"] if r["group"] == group]
        assert summary["mean_success_rate"] == [round(run["success"][0]["rate"], 4)]
        assert summary["successes"] == run["success"][0]["successes"]
    assert set(report["jig"]["methods"]) == {"optimized", "cosine"}
    assert_figure_shows(figure, report)
    markdown = (out / "compare_instructions.md").read_text()
    assert markdown.strip() == stdout.strip()
    assert "| cosine | " in markdown and "| optimized | " in markdown
    assert "8 cm" in markdown and "highest cleared" in markdown


def test_second_invocation_reuses_runs_and_refuses_overwrite_without_force(
    instructions_dir, capsys
) -> None:
    out, _, _ = instructions_dir
    outputs = [out / f"compare_instructions.{ext}" for ext in ("json", "md", "png")]
    checkpoints = sorted((out / "runs").glob("*/checkpoint.pt"))
    assert len(checkpoints) == 2
    before = {p: p.stat().st_mtime_ns for p in outputs + checkpoints}
    code, _, err = _run(capsys, "compare", "instructions", *TINY, "--out", str(out))
    assert code == 2 and "--force" in err and len(err.strip().splitlines()) == 1
    assert {p: p.stat().st_mtime_ns for p in outputs} == {p: before[p] for p in outputs}
    code, stdout, err = _run(capsys, "compare", "instructions", *TINY, "--out", str(out), "--force")
    assert code == 0 and "reusing the finished run" in err and "training" not in err
    assert {p: p.stat().st_mtime_ns for p in checkpoints} == {p: before[p] for p in checkpoints}
    report = json.loads(outputs[0].read_text())
    assert [r["status"] for r in report["runs"]] == ["reused", "reused"]
    assert "| optimized | " in stdout


def test_a_run_made_with_other_settings_is_refused_before_training(
    instructions_dir, capsys
) -> None:
    out, _, _ = instructions_dir
    argv = [*TINY[:4], "--envs", "16", *TINY[6:]]
    code, _, err = _run(capsys, "compare", "instructions", *argv, "--out", str(out), "--force")
    assert code == 2 and "--envs 16 (it has 8)" in err and len(err.strip().splitlines()) == 1
    assert "training" not in err
    # A smaller budget than the finished runs' cannot be kept equal either.
    argv = [*TINY[:2], "--minutes", "0.0001", *TINY[4:]]
    code, _, err = _run(capsys, "compare", "instructions", *argv, "--out", str(out), "--force")
    assert code == 2 and "--minutes" in err


def test_ablations_print_the_paper_rows_and_resume_to_a_larger_budget(
    tmp_path, capsys, record_figures
) -> None:
    out = tmp_path / "abl"
    with record_figures() as figures:
        code, stdout, _ = _run(capsys, "compare", "ablations", *TINY, "--out", str(out))
    assert code == 0
    report = json.loads((out / "compare_ablations.json").read_text())
    assert [r["variant"] for r in report["runs"]] == list(VARIANTS)
    assert report["paper"]["source"] == PAPER_TABLE_SOURCE
    assert_figure_shows(figures["compare_ablations.png"], report)
    # The paper's row of each variant under ours, at the heights the paper has.
    assert "| CTBC (ours) | " in stdout and "| CTBC (paper) | 100 |" in stdout
    for label, variant in (("CTBC w/o feedforward", "no-ff"), ("CTBC w/o both", "none")):
        assert f"| {label} (paper) | {PAPER_ABLATION_ROWS[variant][0]} |" in stdout
    assert PAPER_TABLE_SOURCE in stdout
    # An interrupted run (checkpoint, no marker) and finished ones all resume to 2 iterations.
    (out / "runs" / "none-s1" / "compare.json").unlink()
    argv = [*TINY[:3], "2", *TINY[4:]]
    code, _, err = _run(capsys, "compare", "ablations", *argv, "--out", str(out), "--force")
    assert code == 0 and err.count("resuming for 1 iteration") == 4
    report = json.loads((out / "compare_ablations.json").read_text())
    for run in report["runs"]:
        assert run["status"] == "resumed" and run["iterations"] == 2
        assert run["curve"]["iteration"] == [0, 1]


def test_bad_seeds_exit_2_with_one_line_naming_the_option(tmp_path, one_line_exit_2) -> None:
    argv = ["compare", "instructions", "--seeds", "a", "--iterations", "1", "--out", "x"]
    one_line_exit_2(argv, "ctbc compare: error: --seeds='a'", tmp_path)
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(
    ("option", "value", "needle"),
    [
        ("--seeds", "1,1", "distinct"),
        ("--heights", "0.08,x", "--heights"),
        ("--heights", "0.08,inf", "finite numbers"),
        ("--heights", "0.08,1.5", "step heights in (0, 1) m"),
        ("--iterations", "0", "--iterations"),
        ("--eval-envs", "0", "--eval-envs"),
    ],
)
def test_bad_values_are_one_line_and_exit_2(tmp_path, capsys, option, value, needle) -> None:
    argv = {"--seeds": "1", "--iterations": "1", "--out": str(tmp_path / "x")}
    argv[option] = value
    flat = [item for pair in argv.items() for item in pair]
    code, _, err = _run(capsys, "compare", "instructions", *flat)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_init_from_and_overrides_reach_every_run_and_a_changed_override_is_refused(
    instructions_dir, tmp_path, capsys
) -> None:
    source = str(instructions_dir[0] / "runs" / "cosine-s1")
    out = tmp_path / "staged"
    staged = [
        *TINY,
        "--out",
        str(out),
        "--init-from",
        source,
        "--reward",
        "yaw_tracking_sharpness=4",
    ]
    code, _, err = _run(capsys, "compare", "instructions", *staged, "--env", "commands.vx=0.3,0.7")
    assert code == 0, err
    for name in ("cosine-s1", "optimized-s1"):
        record = json.loads((out / "runs" / name / "config.json").read_text())
        assert record["init_from"] == source
        assert record["env"]["commands"]["vx"] == [0.3, 0.7]
        assert record["env"]["rewards"]["yaw_tracking_sharpness"] == 4.0
    report = json.loads((out / "compare_instructions.json").read_text())
    assert report["init_from"] == source
    assert report["env_overrides"] == ["commands.vx=0.3,0.7"]
    again = [*staged, "--force"]
    code, _, err = _run(capsys, "compare", "instructions", *again, "--env", "commands.vx=0.3,0.7")
    assert code == 0 and err.count("reusing the finished run") == 2, err
    code, _, err = _run(capsys, "compare", "instructions", *again, "--env", "commands.vx=0.2,0.7")
    assert code == 2 and "--env/--reward" in err and len(err.strip().splitlines()) == 1, err


def test_init_from_without_a_checkpoint_and_unknown_overrides_exit_2(tmp_path, capsys) -> None:
    base = ["compare", "instructions", *TINY, "--out", str(tmp_path / "c")]
    code, _, err = _run(capsys, *base, "--init-from", str(tmp_path))
    assert code == 2 and "--init-from" in err and "checkpoint.pt" in err
    code, _, err = _run(capsys, *base, "--env", "commands.nope=1")
    assert code == 2 and "nope" in err
    code, _, err = _run(capsys, *base, "--reward", "yaw_sharpness=4")
    assert code == 2 and "--reward" in err
    assert not (tmp_path / "c" / "runs").exists()


def test_seed_band_stops_where_the_shortest_seed_ends() -> None:
    from ctbc_hybrid.compare import seed_band

    long = {0: 0.0, 1: 1.0, 2: 2.0, 3: 3.0}
    short = {0: 2.0, 1: 3.0}
    steps, mean, std = seed_band([long, short])
    assert steps == [0, 1]  # not 2, 3: there only one seed would be "the mean"
    np.testing.assert_allclose(mean, [1.0, 2.0])
    np.testing.assert_allclose(std, [1.0, 1.0])
    steps, mean, std = seed_band([long])
    assert steps == [0, 1, 2, 3] and np.all(std == 0)
    assert seed_band([])[0] == []


def test_a_cached_evaluation_is_reused(tmp_path, monkeypatch, mini_policy) -> None:
    # The cache key goes through JSON (tuples become lists); it must still match on a re-run.
    import shutil

    import learning.evaluation
    from ctbc_hybrid.compare import Budget, CompareSettings, evaluate_run
    from models.presets import get_robot

    run = tmp_path / "run"
    shutil.copytree(mini_policy, run)
    settings = CompareSettings(
        spec=get_robot("tron1"), seeds=(1,), budget=Budget(iterations=1), heights=(0.08,),
        eval_envs=2,
    )  # fmt: skip
    first = evaluate_run(run, settings, log=lambda _: None)
    calls = []
    monkeypatch.setattr(learning.evaluation, "evaluate", lambda *a, **k: calls.append(a))
    assert evaluate_run(run, settings, log=lambda _: None) == first
    assert calls == []  # read from compare_eval.json, not evaluated again
    # Another seed is a cache miss: evaluate is called.
    evaluate_run(run, dataclasses.replace(settings, eval_seed=3), log=lambda _: None)
    assert len(calls) == 1
