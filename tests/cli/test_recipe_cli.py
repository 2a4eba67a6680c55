"""``ctbc recipe``, ``ctbc train --recipe`` bad input, ``ctbc ship`` and the progress report."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from ctbc_hybrid.cli import main
from learning.recipe import load_recipe

#: The tron1 recipe's stages, and its last (whose kept snapshot is the run's policy) and parent.
STAGES = [stage.name for stage in load_recipe("tron1").stages]
LAST, PARENT = STAGES[-1], STAGES[-2]


def test_recipe_list_and_show_print_stages_budgets_and_settings(capsys) -> None:
    assert main(["recipe", "list"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("tron1:"))
    assert "flat-drive -> stairs-curriculum -> stairs-refine" in line
    assert main(["recipe", "show", "tron1"]) == 0
    out = capsys.readouterr().out
    assert "stage stairs-refine: from stairs-curriculum, at its terrain levels" in out
    assert "900 iterations x 512 envs x 24 steps = 11.06M env steps" in out
    assert "total: " in out and "why: " in out
    assert main(["recipe", "show", "tron1", "--full", "--cfg", "env.terrain.width=9"]) == 0
    full = json.loads(capsys.readouterr().out)
    assert full["flat-drive"]["env"]["terrain"]["width"] == 9.0
    assert full["stairs-refine"]["train"]["desired_kl"] == 0.003


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--recipe", "tron2"], "tron1"),
        (["--recipe", "tron1", "--until", "stairs"], "stairs-refine"),
        (["--recipe", "tron1", "--budget-scale", "0"], "--budget-scale"),
        (["--recipe", "tron1", "--iterations", "5"], "not with --recipe"),
        (["--recipe", "tron1", "--robot", "r0"], "the recipe's robot"),
        (["--recipe", "tron1", "--cfg", "ppo.lr=1"], "ROOT.FIELD=VALUE"),
        (["--recipe", "tron1", "--cfg", "env.terrain.wide=1"], "a field of env.terrain"),
        (["--until", "flat-drive"], "only with --recipe"),
        (["--stage", "flat-drive", "--iterations", "1"], "only with --recipe"),
        (["--recipe", "tron1", "--stage", "stairs"], "stairs-curriculum"),
        (["--recipe", "tron1", "--stage", "flat-drive", "--budget-scale", "0.5"], "--stage"),
        ([], "--iterations/--minutes"),
    ],
)
def test_bad_recipe_input_is_one_line_and_exit_2(tmp_path, capsys, argv, needle) -> None:
    out = tmp_path / "run"
    assert exit_code(["train", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert not out.exists()


def exit_code(argv: list[str]) -> int:
    """``main(argv)``, or the status of argparse's own exit."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def test_bad_recipe_input_from_a_real_process(tmp_path, one_line_exit_2) -> None:
    one_line_exit_2(["train", "--recipe", "tron2", "--out", str(tmp_path / "r")], "tron1", tmp_path)


def refused(capsys, argv: list[str], needle: str) -> None:
    """``ctbc ARGV`` exits 2 with one stderr line containing ``needle``."""
    assert exit_code(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_resume_refuses_another_recipe_seed_or_settings_and_overwrites_nothing(
    tmp_path, mini_run, capsys
) -> None:
    run = tmp_path / "run"
    shutil.copytree(mini_run.path, run)
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    base = ["train", "--recipe", "tron1", "--out", str(run), "--resume"]
    refused(capsys, [*base, "--seed", "5"], "--seed")
    refused(capsys, [*base, "--cfg", "env.num_envs=32"], "with --resume")
    refused(capsys, ["train", "--recipe", "tron1", "--out", str(run)], "--resume")
    record = json.loads((run / "recipe.json").read_text())
    record["recipe_sha256"] = "0" * 64
    (run / "recipe.json").write_text(json.dumps(record))
    before[run / "recipe.json"] = (run / "recipe.json").read_bytes()
    refused(capsys, base, "the recipe file changed")
    refused(capsys, ["train", "--recipe", "tron1", "--out", str(tmp_path), "--resume"],
            "a recipe run folder")  # fmt: skip
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before


def test_a_finished_run_resumes_to_nothing_to_do(tmp_path, mini_run, capsys) -> None:
    run = tmp_path / "run"
    shutil.copytree(mini_run.path, run)
    argv = ["train", "--recipe", "tron1", "--out", str(run), "--resume", "--no-progress"]
    assert main([*argv, "--update-threads", "1"]) == 0  # a runtime setting may change
    summary = json.loads(capsys.readouterr().out)
    assert summary["complete"] and summary["policy"] == f"stages/{LAST}/kept"


def test_ship_installs_the_kept_policy_with_provenance_and_pooled_evaluations(
    tmp_path, mini_run
) -> None:
    from learning.evaluation import PAPER_HEIGHTS
    from learning.recipe_run import ship_run
    from models.errors import InvalidValueError

    target = ship_run(mini_run.path, "mini", envs=1, seeds=(0, 1), root=tmp_path, log=print)
    kept = mini_run.path / "stages" / LAST / "kept"
    assert (target / "checkpoint.pt").read_bytes() == (kept / "checkpoint.pt").read_bytes()
    provenance = json.loads((target / "provenance.json").read_text())
    assert provenance["recipe"]["recipe"] == "tron1" and provenance["complete"]
    assert [s["name"] for s in provenance["stages"]] == STAGES
    pooled = provenance["evaluations"]["paper_pooled"]
    seeds = [provenance["evaluations"][f"paper_seed{s}"] for s in (0, 1)]
    for i in range(len(PAPER_HEIGHTS)):
        assert pooled["rows"][i]["successes"] == sum(e["rows"][i]["successes"] for e in seeds)
    assert pooled["of"] == 2 * len(PAPER_HEIGHTS)
    with pytest.raises(InvalidValueError, match="not shipped yet"):
        ship_run(mini_run.path, "mini", envs=0, root=tmp_path)


def test_ship_refuses_an_unfinished_run(tmp_path, mini_run, capsys) -> None:
    run = tmp_path / "run"
    shutil.copytree(mini_run.path, run)
    provenance = json.loads((run / "provenance.json").read_text())
    provenance["complete"] = False
    (run / "provenance.json").write_text(json.dumps(provenance))
    refused(capsys, ["ship", str(run), "--name", "x", "--eval-envs", "0"], "--resume")


def test_progress_evaluates_the_latest_snapshot_at_each_budget_and_caches(
    tmp_path, mini_run, monkeypatch
) -> None:
    import learning.evaluation
    from ctbc_hybrid.recipe_report import budget_points, markdown, progress, stage_runs

    run = tmp_path / "run"
    shutil.copytree(mini_run.path, run)
    stages = stage_runs(run)
    total = sum(s["iterations"] * s["samples_per_iteration"] for s in stages)
    every = total / 3
    points = budget_points(stages, every)
    assert [b for b, _ in points] == [every, 2 * every, 3 * every]
    for budget, point in points:
        assert point.env_steps <= budget
    provenance = json.loads((run / "provenance.json").read_text())
    last = provenance["stages"][-1]  # as if the kept snapshot were halfway through its stage
    last["kept_env_steps"] = last["env_steps"] // 2
    (run / "provenance.json").write_text(json.dumps(provenance))
    report = progress(run, every=every, seeds=(1,), envs=1, baseline=None, log=lambda _: None)
    assert [r["budget"] for r in report["rows"]] == [every, 2 * every, 3 * every, None]
    assert f"| kept: {LAST} @" in markdown(report)
    # The kept row stands at the run's env steps when its snapshot was written.
    assert report["rows"][-1]["env_steps"] == total - last["env_steps"] + last["env_steps"] // 2
    calls = []
    monkeypatch.setattr(learning.evaluation, "evaluate", lambda *a, **k: calls.append(a))
    again = progress(run, every=every, seeds=(1,), envs=1, baseline=None, log=lambda _: None)
    assert calls == [] and again["rows"] == report["rows"]


def test_train_help_states_the_config_defaults_it_does_not_set(capsys) -> None:
    # A flag not given keeps the config's default; the help text names that default.
    import re

    from learning.env_config import EnvConfig
    from learning.recipe import InstructionConfig
    from learning.train import TrainConfig

    assert exit_code(["train", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    env, train, ins = EnvConfig(), TrainConfig(), InstructionConfig()
    for path, value in {
        "env.num_envs": env.num_envs,
        "train.variant": train.variant,
        "train.k_ff_schedule": train.k_ff_schedule,
        "train.anneal_iterations": train.anneal_iterations,
        "train.history_length": train.history_length,
        "train.update_threads": train.update_threads,
        "instruction.source": ins.source,
        "instruction.design_step": ins.design_step,
    }.items():
        assert re.search(rf"\({re.escape(path)}; default {re.escape(str(value))}[;)]", text), path
    assert f"(default {train.seed};" in text


def test_a_packed_run_in_progress_resumes_and_selects_from_what_was_packed(
    tmp_path, mini_run, capsys
) -> None:
    run = tmp_path / "run"
    shutil.copytree(mini_run.path, run)
    # The last stage as if killed after its last checkpoint, before its selection.
    shutil.rmtree(run / "stages" / LAST / "kept")
    (run / "stages" / LAST / "stage.json").unlink()
    (run / "stages" / LAST / "selection.json").unlink()
    (run / "progress_report.json").write_text("{}")  # what ctbc recipe progress writes
    packed = tmp_path / "packed"
    assert main(["recipe", "pack", str(run), "--out", str(packed)]) == 0
    files = {p.relative_to(packed).as_posix() for p in packed.rglob("*") if p.is_file()}
    assert not any(f.endswith("console.log") for f in files)
    assert "progress_report.json" in files  # ctbc results --recipe-run reads it
    assert f"stages/{LAST}/run/checkpoint.pt" in files
    assert f"stages/{PARENT}/kept/checkpoint.pt" in files  # the last stage's parent
    # Every stage another starts from keeps its snapshot, done or not (a recipe branching
    # there reuses it); the comparison's arms start from flat-drive.
    for stage in load_recipe("tron1").stages:
        assert (f"stages/{stage.parent}/kept/checkpoint.pt" in files) == bool(stage.parent)
    assert "stages/flat-drive/kept/checkpoint.pt" in files
    assert f"stages/{PARENT}/run/checkpoint.pt" not in files
    candidates = json.loads((mini_run.path / "stages" / LAST / "stage.json").read_text())
    snapshots = {f for f in files if "/snapshots/" in f}
    assert len(snapshots) == len(candidates["selection"]["candidates"]) - 1
    capsys.readouterr()
    argv = ["train", "--recipe", "tron1", "--out", str(packed), "--resume", "--no-progress"]
    assert main(argv) == 0
    stage = json.loads((packed / "stages" / LAST / "stage.json").read_text())
    assert stage["selection"] == candidates["selection"]
    assert stage["kept_sha256"] == candidates["kept_sha256"]
    assert main(["recipe", "pack", str(run), "--out", str(packed)]) == 2  # not empty


def test_a_records_only_pack_keeps_the_records_and_no_weights(tmp_path, mini_run) -> None:
    run = tmp_path / "run"
    shutil.copytree(mini_run.path, run)
    (run / "progress_report.json").write_text('{"date": "d"}')  # what ctbc recipe progress writes
    packed = tmp_path / "records"
    argv = ["recipe", "pack", str(run), "--out", str(packed), "--records-only"]
    assert main(argv) == 0
    files = {p.relative_to(packed).as_posix() for p in packed.rglob("*") if p.is_file()}
    assert not [f for f in files if f.endswith(".pt") or "/tb/" in f or f.endswith("console.log")]
    assert {"recipe.json", "provenance.json", "progress_report.json"} <= files
    for stage in load_recipe("tron1").stages:  # every stage's record and selection scores
        assert f"stages/{stage.name}/stage.json" in files
        assert f"stages/{stage.name}/run/config.json" in files
    size = sum((packed / f).stat().st_size for f in files)
    assert size < 0.05 * sum(p.stat().st_size for p in run.rglob("*") if p.is_file())
    from ctbc_hybrid.results import _recipe_runs

    assert _recipe_runs([packed]) == [(packed, "records")]  # what ctbc results --recipe-run takes


def test_reuse_takes_over_the_stages_that_trained_the_same(tmp_path, mini_run, capsys) -> None:
    # The shared miniature's scale and settings (tests/conftest.py).
    MINI_CFG = [
        "--cfg", "env.num_envs=16",
        "--cfg", "train.snapshot_interval=400",
        "--cfg", "train.num_learning_epochs=1",
    ]  # fmt: skip
    base = ["train", "--recipe", "tron1", "--no-progress", "--budget-scale", "0.01"]
    from ctbc_hybrid.recipe_report import CACHE
    from learning.recipe_run import PROGRESS_CACHE

    assert CACHE == PROGRESS_CACHE
    source = tmp_path / "source"  # the miniature with a progress cache of its own
    shutil.copytree(mini_run.path, source)
    cache = {
        "points": {"1e+06": {"stage": "flat-drive"}, "2e+06": {"stage": "stairs-refine"}},
        "flat-drive/2/seed0/envs100": [1, 2],
        "stairs-refine/2/seed0/envs100": [3, 4],
        "kept/stairs-polish/seed0/envs100": [5, 6],
    }
    (source / CACHE).write_text(json.dumps(cache))
    same = tmp_path / "same"
    argv = [*base, *MINI_CFG, "--out", str(same), "--reuse", str(source)]
    assert main([*argv, "--until", "stairs-curriculum", "--update-threads", "1"]) == 0
    for name in ("flat-drive", "stairs-curriculum"):
        stage = json.loads((same / "stages" / name / "stage.json").read_text())
        theirs = json.loads((mini_run.path / "stages" / name / "stage.json").read_text())
        assert stage["reused_from"].endswith(f"stages/{name}")
        assert stage["kept_sha256"] == theirs["kept_sha256"]
    # The reused stages' cached evaluations come along; the others' (not reused) do not.
    assert json.loads((same / CACHE).read_text()) == {
        "points": {"1e+06": {"stage": "flat-drive"}},
        "flat-drive/2/seed0/envs100": [1, 2],
    }
    other = tmp_path / "other"  # another setting in every stage: nothing is taken over
    argv = [*base, *MINI_CFG, "--cfg", "env.rewards.base_height=-19", "--out", str(other)]
    assert main([*argv, "--reuse", str(mini_run.path), "--until", "flat-drive"]) == 0
    stage = json.loads((other / "stages" / "flat-drive" / "stage.json").read_text())
    assert "reused_from" not in stage
    capsys.readouterr()


def test_a_stage_screen_trains_the_stage_settings_from_another_start(
    tmp_path, mini_run, capsys
) -> None:
    # --recipe --stage: one plain run with the stage's resolved settings (the recipe's, its
    # ancestors', its own, then --cfg), from --init-from: what the recipe's own stage trained.
    from learning.train import CHECKPOINT, load_checkpoint

    stages = mini_run.path / "stages"
    out = tmp_path / "screen"
    argv = ["train", "--recipe", "tron1", "--stage", "stairs-curriculum", "--out", str(out)]
    source = stages / "flat-drive" / "kept"
    cfg = json.loads((mini_run.path / "recipe.json").read_text())["extra"]  # the run's --cfg
    extra = [f"--cfg={item}" for item in cfg]
    extra += ["--init-from", str(source), "--iterations", "2", "--no-progress"]
    assert main([*argv, *extra]) == 0
    capsys.readouterr()
    screen = json.loads((out / "config.json").read_text())
    recipe_stage = json.loads((stages / "stairs-curriculum" / "run" / "config.json").read_text())
    assert screen["env"] == recipe_stage["env"] and screen["robot"] == recipe_stage["robot"]
    scaled = {"save_interval", "snapshot_interval"}  # --budget-scale changes only these
    for key, value in recipe_stage["train"].items():
        if key not in scaled:
            assert screen["train"][key] == value, key
    assert (
        screen["init_from"] == str(source) and load_checkpoint(out / CHECKPOINT)["iter"] == 1
    )  # the last of 2, from 0


def test_progress_defaults_to_the_robots_own_heights_and_shipped_policy(tmp_path) -> None:
    from ctbc_hybrid.recipe_report import default_heights, run_robot
    from learning.evaluation import PAPER_HEIGHTS
    from learning.recipe import load_recipe
    from learning.recipe_run import RECORD

    for name, heights in (("tron1", tuple(PAPER_HEIGHTS)), ("r0", (0.05, 0.075, 0.10))):
        run = tmp_path / name
        run.mkdir()
        (run / RECORD).write_text(json.dumps({"recipe_text": load_recipe(name).text}))
        assert run_robot(run) == name and default_heights(run) == heights


def test_recipe_show_resolves_an_any_robot_recipe_for_a_spec_file(capsys) -> None:
    # The hobby biped the project did not make (docs/robots/README.md), as ctbc train takes it.
    spec = Path(__file__).parents[2] / "docs" / "robots" / "hobby_hkw.json"
    assert main(["recipe", "show", "generic", "--robot", str(spec)]) == 0
    out = capsys.readouterr().out
    assert f"robot {spec}:" in out
    assert "by successes at 1.5, 3, 4.5 cm" in out  # 0.5, 1.0, 1.5 x its 0.03 m wheel
    assert "by successes at 6.35, 12.7, 19.05 cm" not in out  # not Tron1's
    assert main(["recipe", "show", "tron1", "--robot", "r0"]) == 2  # a one-robot recipe
    assert "the recipe's robot 'tron1'" in capsys.readouterr().err
