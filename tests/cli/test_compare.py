"""``ctbc compare`` through a recipe: arms share the flat stage, budgets equal, reruns resume.

The miniature study (``mini_study``, tests/cli/conftest.py) takes the miniature recipe run
(``mini_run``) as the reference arm of seed 0 (``--use``) and trains the ``no-ff`` arm up to
stairs-curriculum from that run's flat-drive stage.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ctbc_hybrid.cli import main


def test_arms_share_the_flat_stage_and_train_the_same_budget(
    mini_study, mini_run, file_times
) -> None:
    _, report, before = mini_study
    runs = {r["arm"]: r for r in report["runs"]}
    assert set(runs) == {"ctbc", "no-ff"}
    assert runs["ctbc"]["used"] and runs["ctbc"]["run_dir"] == str(mini_run.path)
    assert all(r["finished"] and r["error"] is None for r in runs.values())
    assert report["equal_budget"] and len(report["env_steps_per_run"]) == 1
    flat = runs["no-ff"]["stages"][0]
    assert flat["name"] == "flat-drive"
    assert (
        Path(flat["reused_from"]).resolve() == (mini_run.path / "stages" / "flat-drive").resolve()
    )
    # The arm's switch applies from stairs-curriculum on, not to the shared stage.
    stages = Path(runs["no-ff"]["run_dir"]) / "stages"
    flat_cfg = json.loads((stages / "flat-drive" / "run" / "config.json").read_text())
    stairs_cfg = json.loads((stages / "stairs-curriculum" / "run" / "config.json").read_text())
    assert flat_cfg["train"]["variant"] == "ctbc"
    assert stairs_cfg["train"]["variant"] == "no-ff"
    # Each run's curve spans its stages in cumulative env steps.
    curve = runs["no-ff"]["curve"]
    assert curve["env_steps"] == sorted(curve["env_steps"])
    assert curve["env_steps"][-1] == runs["no-ff"]["env_steps"]
    # The reference run is read, never written.
    assert file_times(mini_run.path) == before


def test_counts_pool_over_evaluation_seeds(mini_study) -> None:
    _, report, _ = mini_study
    heights = report["heights_m"]
    assert heights == [0.08, 0.12]
    for arm, summary in report["summary"].items():
        run = next(r for r in report["runs"] if r["arm"] == arm)
        per_seed = run["evaluation"]["per_eval_seed"]
        assert set(per_seed) == {"0", "1"}
        pooled = [row["successes"] for row in summary["pooled"]]
        assert pooled == [per_seed["0"][i] + per_seed["1"][i] for i in range(len(heights))]
        assert [row["envs"] for row in summary["pooled"]] == [4, 4]
        assert summary["of"] == 2 * 2 * len(heights)
        assert summary["total"] == sum(pooled) == summary["per_seed_total"]["0"]
        lo, hi = summary["total_ci95"]
        assert lo <= summary["total"] / summary["of"] <= hi


def test_tables_name_the_aids_and_the_paper_rows(mini_study) -> None:
    out, report, _ = mini_study
    text = (out / "compare_ablations.md").read_text()
    assert (
        "| CTBC w/o feedforward | " in text and "| CTBC w/o feedforward (paper) | 96 | 96 |" in text
    )
    # The caption comes from the resolved recipe: stairs-curriculum's practice-lift rate.
    assert report["aids"]["practice_lift_rate_per_s"] == 0.3
    assert "practice lifts on open ground at 0.3/s" in text
    assert "CTBC w/o feedforward: train.variant=no-ff" in text
    assert report["paper"]["success_percent"]["no-ff"] == [96, 96, 96, 92, 80, 58, 38]
    assert (out / "compare_ablations.png").read_bytes()[:4] == b"\x89PNG"


def test_the_figure_draws_the_curves_and_the_pooled_rates(
    mini_study, record_figures, tmp_path
) -> None:
    from ctbc_hybrid.compare import plot

    _, report, _ = mini_study
    with record_figures() as figures:
        plot(report, tmp_path / "cmp.png")
    level, success = figures["cmp.png"].axes
    labels = {line.get_label() for line in level.get_lines()}
    assert labels == {"CTBC (n=1)", "CTBC w/o feedforward (n=1)"}
    assert level.get_xlabel() == "cumulative env steps [M]"
    run = next(r for r in report["runs"] if r["arm"] == "no-ff")
    line = next(x for x in level.get_lines() if x.get_label().startswith("CTBC w/o"))
    assert list(line.get_xdata()) == pytest.approx([s / 1e6 for s in run["curve"]["env_steps"]])
    rates = [
        100 * row["rate"] for arm in ("ctbc", "no-ff") for row in report["summary"][arm]["pooled"]
    ]
    assert [patch.get_height() for patch in success.patches] == pytest.approx(rates)


def test_a_rerun_trains_and_evaluates_nothing_again(
    mini_study, mini_run, study_argv, file_times, tmp_path, capsys
) -> None:
    import shutil

    study, report, _ = mini_study
    out = tmp_path / "again"
    shutil.copytree(study, out)
    evals = file_times(out / "evals")
    assert main(study_argv(mini_run.path, out)) == 0
    again = json.loads((out / "compare_ablations.json").read_text())
    assert again["trials"] == {}
    assert file_times(out / "evals") == evals
    assert again["summary"] == report["summary"]
    assert "| CTBC |" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("flag", "value", "needle"),
    [
        ("--seeds", "0,0", "--seeds"),
        ("--arms", "no-such", "no-such"),
        ("--arms", "optimized", "--arms"),
        ("--use", "1=x", "--use"),
        ("--budget-scale", "0", "--budget-scale"),
        ("env.num_envs=16", "env.num_envs=32", "--use"),
        ("--backend", "local", "--address"),
    ],
)
def test_bad_input_is_one_line_exit_2_before_any_trial(
    mini_run, study_argv, one_line_exit_2, tmp_path, flag, value, needle
) -> None:
    out = tmp_path / "cmp"
    argv = study_argv(mini_run.path, out)
    if flag == "--backend":
        argv += ["--address", "10.0.0.1:6379"]
    index = argv.index(flag)
    argv[index + (0 if "=" in flag else 1)] = value
    one_line_exit_2(argv, needle, tmp_path)
    assert not (out / "runs").exists()
