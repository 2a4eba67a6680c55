"""Recipes: the declared files, their checks, and a miniature run killed and resumed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from learning.recipe import REPORTING_SEEDS, load_recipe, parse_recipe, recipe_names, scaled
from learning.recipe_run import PROVENANCE, RECORD, sha256_file
from learning.run_folder import CHECKPOINT, load_checkpoint, snapshot_path
from models.errors import InvalidValueError, UnknownNameError


def test_every_shipped_recipe_resolves_with_budgets_in_iterations() -> None:
    assert {"tron1"} <= set(recipe_names())
    for name in recipe_names():
        recipe = load_recipe(name)
        assert recipe.name == name
        names = [s.name for s in recipe.stages]
        for stage in recipe.stages:
            assert stage.why and stage.iterations >= 1
            assert stage.parent is None or names.index(stage.parent) < names.index(stage.name)
            setup = recipe.resolve(stage, seed=3)
            assert setup.env.seed == setup.train.seed == 3
            if stage.select.rule == "best":
                assert not set(stage.select.seeds) & set(REPORTING_SEEDS)
                assert stage.select.every % setup.train.snapshot_interval == 0


def test_a_stage_inherits_its_parents_settings_and_extra_settings_come_last() -> None:
    recipe = load_recipe("tron1")
    refine = recipe.resolve(recipe.stage("stairs-refine"))
    curriculum = recipe.resolve(recipe.stage("stairs-curriculum"))
    # Its own change, and the curriculum's settings it does not restate.
    assert refine.env.randomization.friction_range == (0.2, 1.0)
    assert curriculum.env.randomization.friction_range == (0.2, 1.0)
    flat_env = recipe.resolve(recipe.stage("flat-drive")).env
    assert flat_env.randomization.friction_range == (0.2, 1.6)
    assert refine.env.terrain == curriculum.env.terrain
    assert refine.train.desired_kl == 0.003 and curriculum.train.desired_kl == 0.01
    # Shared settings reach every stage; --cfg applies after the recipe's.
    flat = recipe.resolve(recipe.stage("flat-drive"), extra=("env.terrain.width=7",))
    assert flat.train.k_ff_schedule == "constant" and flat.env.trigger.follow_delay is None
    assert flat.instruction.source == "cosine" and flat.env.terrain.width == 7.0
    # Reward parameters are fitted to the robot before the recipe's settings.
    assert flat.env.rewards.yaw_tracking_sharpness == 4.0
    assert flat.env.rewards.feet_contact_force_max == pytest.approx(220.0)


def test_the_hash_follows_the_declarations_not_the_comments(tmp_path) -> None:
    text = load_recipe("tron1").text
    recipe = parse_recipe(__import__("tomllib").loads(text), tmp_path / "a.toml", text)
    commented = "# a new comment\n" + text
    same = parse_recipe(__import__("tomllib").loads(commented), tmp_path / "b.toml", commented)
    changed_text = text.replace("iterations = 900", "iterations = 901")
    changed = parse_recipe(
        __import__("tomllib").loads(changed_text), tmp_path / "c.toml", changed_text
    )
    assert recipe.sha256 == same.sha256 != changed.sha256


BASE = """
[recipe]
name = "t"
robot = "tron1"
[[stage]]
name = "a"
why = "first"
iterations = 4
"""


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        ('[[stage]]\nname = "b"\nwhy = "x"\niterations = 2\nparent = "zz"\n', "an earlier stage"),
        ('[[stage]]\nname = "a"\nwhy = "x"\niterations = 2\n', "a name no other stage has"),
        ('[[stage]]\nname = "b"\nwhy = "x"\niterations = 0\nparent = "a"\n', ">= 1"),
        ('[[stage]]\nname = "b"\nwhy = "x"\niterations = 2\ninit_levels = true\n', "a parent"),
        ('[[stage]]\nname = "b"\nwhy = "x"\niterations = 2\nbudget_minutes = 3\n', "one of"),
        (
            '[[stage]]\nname = "b"\nwhy = "x"\niterations = 2\n[stage.select]\nrule = "best"\n'
            "every = 100\nseeds = [0, 5]\nheights = [0.1]\n",
            "disjoint from the reporting seeds",
        ),
        ('[[stage]]\nname = "b"\nwhy = "x"\niterations = 2\n[stage.cfg]\nenv.nope = 1\n', "nope"),
        ('[[stage]]\nname = "b"\nwhy = "x"\niterations = 2\n[stage.cfg]\nppo.x = 1\n', "ROOT"),
        (
            '[[stage]]\nname = "b"\nwhy = "x"\niterations = 2\nparent = "a"\ninit_from = "tron1"\n',
            "only on a stage without a parent",
        ),
        ('[[stage]]\nname = "b"\nwhy = "x"\niterations = 2\ninit_from = "nope"\n', "tron1-flat"),
    ],
)
def test_a_broken_recipe_names_the_key(tmp_path, extra, needle) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(BASE + extra)
    with pytest.raises(InvalidValueError, match=needle):
        load_recipe(path)


TWO = BASE + '[[stage]]\nname = "b"\nwhy = "x"\niterations = 2\nparent = "a"\n'


def test_arms_apply_from_their_stage_and_stay_out_of_the_hash(tmp_path) -> None:
    arms = (
        '[compare]\nfrom_stage = "b"\n[compare.ablations]\nctbc = []\n'
        'no-ff = ["train.variant=no-ff"]\n'
    )
    plain, armed = tmp_path / "plain.toml", tmp_path / "armed.toml"
    plain.write_text(TWO)
    armed.write_text(TWO + arms)
    recipe = load_recipe(armed)
    assert recipe.sha256 == load_recipe(plain).sha256
    reference, no_ff = recipe.arms_of("ablations")
    assert reference.is_reference and no_ff.name == "no-ff"
    first, second = recipe.stages
    assert recipe.shared_stages() == (first,)
    assert recipe.arm_cfg(first, no_ff) == () and recipe.arm_cfg(second, no_ff) == no_ff.cfg
    assert recipe.resolve(second, 0, recipe.arm_cfg(second, no_ff)).train.variant == "no-ff"
    with pytest.raises(UnknownNameError, match="no-ff"):
        recipe.arm("nope")
    with pytest.raises(InvalidValueError, match=r"compare\.instructions"):
        recipe.arms_of("instructions")
    # The shipped recipe's arms keep the hash its runs recorded.
    tron1 = load_recipe("tron1")
    assert {a.name for a in tron1.arms_of("ablations")} == {"ctbc", "no-ff", "no-trigger", "none"}
    assert tron1.arms_from == "stairs-curriculum"


@pytest.mark.parametrize(
    ("table", "needle"),
    [
        ('[compare]\nfrom_stage = "zz"\n', "a stage"),
        ('[compare.ablations]\nno-ff = ["train.variant=no-ff"]\n', "exactly one arm"),
        ('[compare.ablations]\nctbc = []\nx = ["train.variant=bogus"]\n', "variant"),
        ('[compare.ablations]\nctbc = []\nx = "train.variant=none"\n', "a list"),
        ("[compare.sideways]\nctbc = []\n", "a table of one of"),
    ],
)
def test_a_broken_compare_table_names_the_key(tmp_path, table, needle) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(TWO + table)
    with pytest.raises(InvalidValueError, match=needle):
        load_recipe(path)


def test_unknown_recipe_and_stage_name_the_choices() -> None:
    with pytest.raises(UnknownNameError, match="tron1"):
        load_recipe("tron2")
    with pytest.raises(UnknownNameError, match="stairs-refine"):
        load_recipe("tron1").stages_until("stairs")


def test_the_budget_scale_shrinks_iterations_intervals_and_validation_together() -> None:
    recipe = load_recipe("tron1")
    stage = recipe.stage("stairs-refine")
    setup = recipe.resolve(stage)
    iterations, small, select = scaled(stage, setup, 0.01)
    assert iterations == round(stage.iterations * 0.01)
    assert small.train.snapshot_interval % small.train.save_interval == 0
    assert select.every % small.train.snapshot_interval == 0 and select.envs == 2
    assert scaled(stage, setup, 1.0) == (stage.iterations, setup, stage.select)
    with pytest.raises(InvalidValueError, match="budget-scale"):
        scaled(stage, setup, 0.0)


def test_the_killed_and_resumed_miniature_finished_every_stage(mini_run) -> None:
    recipe = load_recipe("tron1")
    provenance = json.loads((mini_run.path / PROVENANCE).read_text())
    record = json.loads((mini_run.path / RECORD).read_text())
    assert provenance["complete"] and record["recipe_sha256"] == recipe.sha256
    assert record["budget_scale"] == 0.01 and record["extra"] == [
        "env.num_envs=16",
        "train.snapshot_interval=400",
        "train.num_learning_epochs=1",
    ]
    stages = provenance["stages"]
    assert [s["name"] for s in stages] == [s.name for s in recipe.stages]
    for stage, declared in zip(stages, recipe.stages, strict=True):
        # The budget is iterations; env steps follow from the batch.
        assert (
            stage["iterations"] == stage["budget_iterations"] == round(declared.iterations * 0.01)
        )
        assert stage["env_steps"] == stage["iterations"] * 16 * 24
        run = mini_run.path / "stages" / declared.name / "run"
        config = json.loads((run / "config.json").read_text())
        assert config["env"]["num_envs"] == 16
        assert load_checkpoint(run / CHECKPOINT)["iter"] == stage["iterations"] - 1
        # The parent's checksum is the kept checkpoint it started from.
        if declared.parent:
            parent = next(s for s in stages if s["name"] == declared.parent)
            assert stage["parent_checkpoint_sha256"] == parent["kept_sha256"]
            assert config["init_from"].endswith(f"stages/{declared.parent}/kept")
        assert sha256_file(mini_run.path / stage["kept_dir"] / CHECKPOINT) == stage["kept_sha256"]
    assert provenance["env_steps"] == sum(s["env_steps"] for s in stages)
    assert provenance["wall_clock_s"] == pytest.approx(
        sum(s["wall_clock_s"] for s in stages), abs=0.2
    )
    # Resumed where it was killed: at most one checkpoint interval (1 iteration here) lost,
    # and the iterations before the kill were not trained again.
    console = (mini_run.path / "stages" / mini_run.killed_stage / "run" / "console.log").read_text()
    assert f"Learning iteration {mini_run.killed_at + 1}/" in console


def test_every_stage_has_one_curve_per_iteration_across_the_kill(mini_run) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    for name in ("flat-drive", "stairs-curriculum", "stairs-refine"):
        stage = json.loads((mini_run.path / "stages" / name / "stage.json").read_text())
        tb = mini_run.path / "stages" / name / "run" / "tb"
        # One event file per training process: the killed stage's two, the others' one.
        files = list(tb.glob("events.out.tfevents.*"))
        assert len(files) == (2 if name == mini_run.killed_stage else 1), name
        events = EventAccumulator(str(tb), size_guidance={"scalars": 0})
        events.Reload()
        # Each iteration once: the resume hid what the killed process logged after its last
        # checkpoint, and that checkpoint's iterations had reached the disk.
        for tag in ("/terrain/level", "Loss/value"):
            steps = [e.step for e in events.Scalars(tag)]
            assert steps == list(range(stage["iterations"])), (name, tag)


def test_the_best_rule_keeps_the_best_scored_candidate(mini_run) -> None:
    stage = json.loads((mini_run.path / "stages" / "stairs-refine" / "stage.json").read_text())
    selection = stage["selection"]
    candidates = selection["candidates"]
    last = stage["iterations"] - 1
    assert selection["rule"] == "best" and candidates[-1]["iteration"] == last
    assert len(candidates) >= 3
    best = max(candidates, key=lambda c: (c["successes"], c["iteration"]))
    assert stage["kept_iteration"] == best["iteration"]
    for c in candidates:
        assert sorted(c["per_seed"]) == ["1000", "1001"]
        assert c["successes"] == sum(sum(v) for v in c["per_seed"].values())
    # The kept checkpoint is that snapshot, byte for byte.
    run = mini_run.path / "stages" / "stairs-refine" / "run"
    source = (
        run / CHECKPOINT if best["iteration"] == last else snapshot_path(run, best["iteration"])
    )
    kept = mini_run.path / stage["kept_dir"] / CHECKPOINT
    assert kept.read_bytes() == source.read_bytes()
    state = torch.load(kept, weights_only=True)
    assert int(state["iter"]) == best["iteration"]


def test_init_levels_carries_the_parents_terrain_levels(mini_run) -> None:
    parent = mini_run.path / "stages" / "stairs-curriculum" / "kept" / CHECKPOINT
    config = json.loads(
        (mini_run.path / "stages" / "stairs-refine" / "run" / "config.json").read_text()
    )
    assert config["init_levels"] is True
    assert load_checkpoint(parent)["terrain_level"].shape == (16,)


def test_a_recipe_run_is_a_policy_for_eval(mini_run) -> None:
    from learning.evaluation import resolve_policy

    last = load_recipe("tron1").stages[-1].name
    assert resolve_policy(mini_run.path) == mini_run.path / "stages" / last / "kept"
    assert resolve_policy(Path(mini_run.path / "stages" / "flat-drive" / "run")).name == "run"


def test_a_first_stage_starts_from_a_shipped_policys_weights(tmp_path) -> None:
    """init_from: r0 from tron1-flat's weights (the r0 recipe's flat-drive), recorded by hash."""
    from ctbc_hybrid.cli import main
    from learning.policies import policy_dir
    from learning.run_folder import CHECKPOINT, load_checkpoint

    path = tmp_path / "r.toml"
    text = BASE.replace('robot = "tron1"', 'robot = "r0"').replace(
        "iterations = 4", 'iterations = 1\ninit_from = "tron1-flat"\n[stage.cfg]\nenv.num_envs = 4'
    )
    path.write_text(text)
    run = tmp_path / "run"
    assert main(["train", "--recipe", str(path), "--out", str(run), "--no-progress"]) == 0
    record = json.loads((run / "stages" / "a" / "stage.json").read_text())
    source = policy_dir("tron1-flat")
    assert source is not None and record["init_from"] == "tron1-flat"
    assert record["parent_checkpoint_sha256"] == sha256_file(source / CHECKPOINT)
    # The run started from those weights: one PPO iteration moves them only a little.
    ours = load_checkpoint(run / "stages" / "a" / "run" / CHECKPOINT)["actor_state_dict"]
    theirs = load_checkpoint(source / CHECKPOINT)["actor_state_dict"]
    key = next(k for k in theirs if k.endswith("weight") and "estimator" not in k)
    assert (ours[key] - theirs[key]).abs().max() < 0.05
