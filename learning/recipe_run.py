"""Running a recipe (:mod:`learning.recipe`) unattended into one run folder, resumably.

Layout of ``RUN`` (``ctbc train --recipe NAME --out RUN``)::

    RUN/recipe.json              the recipe's name, text and hash, seed, budget scale, extra
                                 --cfg settings, package version, machine, start time
    RUN/stages/NAME/run/         the stage's training run (a learning.run_folder run directory:
                                 config.json, instructions/, checkpoint.pt, snapshots/, tb/)
    RUN/stages/NAME/selection.json   every candidate's validation scores (written as they come)
    RUN/stages/NAME/kept/        the kept snapshot as a run directory of its own (config,
                                 instructions, checkpoint.pt): the next stage's parent, and
                                 what ``ctbc eval --policy RUN`` and ``ctbc ship`` read for the
                                 last stage
    RUN/stages/NAME/stage.json   written when the stage is done: resolved settings, parent
                                 checksum, iterations, env steps, wall-clock, samples/s, the
                                 selection rule and every candidate's score, kept checksum
    RUN/provenance.json          everything above in one record, rewritten after each stage

After a ``kill -9`` anywhere, ``--resume`` skips the finished stages, continues the stage it was
in from its last checkpoint (at most ``train.save_interval`` iterations lost), and re-scores only
the candidates whose scores were not written yet.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import platform
import shutil
import sys
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

from learning.recipe import ANY_ROBOT, Arm, Recipe, Selection, Stage, StageSetup, scaled
from models.errors import InvalidValueError

RECORD = "recipe.json"
PROVENANCE = "provenance.json"
#: ``ctbc recipe progress``'s cache of protocol evaluations in the run folder
#: (``ctbc_hybrid.recipe_report.CACHE``, which does not import this torch-loading module).
PROGRESS_CACHE = "progress.json"
STAGES = "stages"
#: Format of ``RECORD``; a run of another format does not resume.
RUN_FORMAT = 1
#: ``--cfg`` settings that change how fast a run goes, not what it learns: they may differ on
#: ``--resume``.
RUNTIME_SETTINGS = ("train.update_threads", "env.nthread")

Log = Callable[[str], None]


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def package_version() -> str:
    """The installed ctbc-hybrid version."""
    try:
        return metadata.version("ctbc-hybrid")
    except metadata.PackageNotFoundError:  # pragma: no cover - a source tree without install
        return "unknown"


def machine() -> dict[str, Any]:
    """Platform, Python, CPU model (``/proc/cpuinfo``), logical cores, torch and mujoco."""
    import mujoco
    import torch

    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu or platform.processor() or "unknown",
        "logical_cores": os.cpu_count(),
        "torch": torch.__version__,
        "mujoco": mujoco.__version__,
    }


def sha256_file(path: Path) -> str:
    """SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, path)


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        return dict(json.loads(path.read_text()))
    except (OSError, ValueError):
        return None


def stage_dir(run: Path, stage: str) -> Path:
    """Folder of one stage of a recipe run."""
    return Path(run) / STAGES / stage


def kept_dir(run: Path, stage: str) -> Path:
    """The kept snapshot of one stage, as a run directory."""
    return stage_dir(run, stage) / "kept"


def is_recipe_run(path: Path) -> bool:
    """Whether ``path`` is a recipe run folder."""
    return (Path(path) / RECORD).is_file()


def final_policy(run: Path) -> Path | None:
    """The kept snapshot of the last finished stage of a recipe run, or None."""
    record = _read_json(Path(run) / PROVENANCE)
    if record is None or not record.get("stages"):
        return None
    path = Path(run) / record["stages"][-1]["kept_dir"]
    return path if (path / "checkpoint.pt").is_file() else None


def recorded_recipe(run: Path) -> Recipe:
    """The recipe a run was made by, from the text its record keeps (not today's file).

    A run outlives its recipe file: the file may have changed or gone since (the tron1-annealed
    recipe folded into tron1). Parsed for the robot the run recorded.

    Raises:
        InvalidValueError: ``run`` is not a recipe run.
    """
    import tomllib

    from learning.recipe import parse_recipe

    record = _read_json(Path(run) / RECORD)
    if record is None or "recipe_text" not in record:
        raise InvalidValueError("RUN", str(run), "a recipe run folder (ctbc train --recipe)")
    text = str(record["recipe_text"])
    path = Path(str(record.get("recipe_path", record["recipe"])))
    robot = record.get("robot")
    return parse_recipe(tomllib.loads(text), path, text, robot=robot)


def _run_record(
    recipe: Recipe, seed: int, budget_scale: float, extra: tuple[str, ...], arm: Arm | None
) -> dict[str, Any]:
    record = {
        "format": RUN_FORMAT,
        "recipe": recipe.name,
        "recipe_path": str(recipe.path),
        "recipe_sha256": recipe.sha256,
        "recipe_text": recipe.text,
        "seed": seed,
        "budget_scale": budget_scale,
        "extra": list(extra),
        "arm": None if arm is None else arm.to_dict(),
        "package_version": package_version(),
        "machine": machine(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    if recipe.any_robot:  # the text does not say which robot: the record does
        record.update(robot=recipe.robot, robot_spec=_robot_spec(recipe))
    return record


def _robot_spec(recipe: Recipe) -> dict[str, Any]:
    """The spec (as a dict) an any-robot recipe trains, as its first stage resolves it."""
    return recipe.resolve(recipe.stages[0]).spec.to_dict()


def learning_settings(extra: tuple[str, ...] | list[str]) -> list[str]:
    """The assignments of ``extra`` that change what is learned (not :data:`RUNTIME_SETTINGS`)."""
    return [item for item in extra if item.partition("=")[0] not in RUNTIME_SETTINGS]


def _check_resumable(
    run: Path,
    recipe: Recipe,
    seed: int | None,
    budget_scale: float | None,
    extra: tuple[str, ...],
    arm: Arm | None = None,
) -> dict[str, Any]:
    """The run's record, if ``--resume`` may continue it with these arguments.

    Raises:
        InvalidValueError: No record, or one made by another recipe, recipe text, package
            version or format, or with another seed, budget scale or learning settings.
    """
    record = _read_json(run / RECORD)
    if record is None:
        raise InvalidValueError(
            "--resume", str(run), f"a recipe run folder ({RECORD})", "start it without --resume"
        )
    made = f"made by recipe {record.get('recipe')!r} ({str(record.get('recipe_sha256'))[:12]})"
    if record.get("format") != RUN_FORMAT or record.get("recipe") != recipe.name:
        raise InvalidValueError(
            "--resume", str(run), f"a run of recipe {recipe.name!r}", f"it was {made}"
        )
    if record.get("recipe_sha256") != recipe.sha256:
        raise InvalidValueError(
            "--resume",
            str(run),
            f"a run of this text of recipe {recipe.name!r} ({recipe.sha256[:12]})",
            f"it was {made}; the recipe file changed since: start a new --out",
        )
    if recipe.any_robot and record.get("robot_spec") != _robot_spec(recipe):
        raise InvalidValueError(
            "--robot",
            recipe.robot,
            f"the robot the run was started for ({record.get('robot')}), as it was then",
            "resume with that --robot (its spec file unchanged), or start a new --out",
        )
    if record.get("package_version") != package_version():
        raise InvalidValueError(
            "--resume",
            str(run),
            f"a run made by ctbc-hybrid {package_version()}",
            f"it was made by {record.get('package_version')}: start a new --out",
        )
    for name, given, saved in (
        ("--seed", seed, record.get("seed")),
        ("--budget-scale", budget_scale, record.get("budget_scale")),
    ):
        if given is not None and given != saved:
            raise InvalidValueError(name, given, f"the run's own {saved} with --resume")
    saved_arm = record.get("arm")
    if arm is not None and arm.to_dict() != saved_arm:
        raise InvalidValueError(
            "--arm", arm.name, f"the run's own arm {saved_arm and saved_arm['name']} with --resume"
        )
    learning = learning_settings(extra)
    if learning and learning != learning_settings(record.get("extra", [])):
        raise InvalidValueError(
            "--cfg",
            list(extra),
            f"the run's own settings {record.get('extra', [])} with --resume "
            f"(only {', '.join(RUNTIME_SETTINGS)} may change)",
        )
    return record


def run_recipe(
    recipe: Recipe,
    out: Path,
    *,
    seed: int | None = None,
    resume: bool = False,
    until: str | None = None,
    budget_scale: float | None = None,
    extra: tuple[str, ...] = (),
    progress: bool = True,
    reuse: Path | None = None,
    arm: str | None = None,
    log: Log = _stderr,
) -> dict[str, Any]:
    """Train every stage of ``recipe`` (up to ``until``) into ``out``; returns the provenance.

    ``reuse`` names another recipe run whose finished stages are taken over, from the first
    stage on, as long as each one trained exactly what this run's stage would (the same
    resolved settings, seed, budget and parent): e.g. the flat stage several variants share.

    ``extra`` (``--cfg`` assignments) apply to every stage and are recorded; on ``--resume``
    the run's recorded seed, scale, settings and arm are used (the runtime ones of
    :data:`RUNTIME_SETTINGS` may be given anew). ``arm`` names one of the recipe's comparison
    arms (``[compare]``): its assignments apply from the recipe's ``arms_from`` stage on, before
    ``extra``.

    Raises:
        InvalidValueError: An any-robot recipe loaded for no robot (``load_recipe(name,
            robot=...)``); ``out`` holds something and ``resume`` is false; ``resume`` on a run
            that is not of this recipe text, version, seed, scale or settings; a budget scale
            <= 0; an unknown ``until`` stage.
    """
    out = Path(out)
    _refuse_unbound(recipe)
    stages = recipe.stages_until(until)
    chosen_arm = None if arm is None else recipe.arm(arm)
    if budget_scale is not None and not budget_scale > 0:
        raise InvalidValueError("--budget-scale", budget_scale, "> 0", "e.g. 0.01 for a miniature")
    runtime = tuple(i for i in extra if i.partition("=")[0] in RUNTIME_SETTINGS)
    if resume:
        record = _check_resumable(out, recipe, seed, budget_scale, extra, chosen_arm)
        settings = tuple(record.get("extra", ()))
        runtime_now = runtime or tuple(
            i for i in settings if i.partition("=")[0] in RUNTIME_SETTINGS
        )
        extra = (*learning_settings(settings), *runtime_now)
        saved_arm = record.get("arm")
        chosen_arm = None if saved_arm is None else recipe.arm(saved_arm["name"])
        if chosen_arm is not None and chosen_arm.to_dict() != saved_arm:
            raise InvalidValueError(
                "--resume", str(out), f"a run of arm {saved_arm}", f"the recipe's is {chosen_arm}"
            )
    else:
        if out.exists() and any(out.iterdir()):
            raise InvalidValueError(
                "--out", str(out), "a new or empty folder", "pass --resume to continue this run"
            )
        recipe.resolve(recipe.stages[0], 0, extra)  # bad --cfg fails before anything is made
        record = _run_record(recipe, seed or 0, budget_scale or 1.0, extra, chosen_arm)
        out.mkdir(parents=True, exist_ok=True)
        _write_json(out / RECORD, record)
    seed, scale = int(record["seed"]), float(record["budget_scale"])
    # Everything a stage calls, loaded now: a run lasts hours, and a module first imported at a
    # stage's selection would come from the code on disk then, beside the training's modules
    # loaded at the start (session 18: an edit of the tree mid-run broke a selection's import).
    import learning.evaluation
    import learning.train  # noqa: F401

    done: list[dict[str, Any]] = []
    reusing = reuse is not None
    for stage in stages:
        settings_now = (*recipe.arm_cfg(stage, chosen_arm), *extra)
        finished = _read_json(stage_dir(out, stage.name) / "stage.json")
        if finished is not None:
            log(f"recipe {recipe.name}: stage {stage.name} done already")
        elif reusing:
            source = Path(str(reuse))
            finished = _reuse_stage(recipe, stage, out, source, seed, scale, settings_now, log)
            reusing = finished is not None  # a stage after one trained anew is trained anew
        if finished is None:
            finished = _run_stage(recipe, stage, out, seed, scale, settings_now, progress, log)
        done.append(finished)
        provenance = _provenance(record, done, recipe)
        _write_json(out / PROVENANCE, provenance)
    return _provenance(record, done, recipe)


def _refuse_unbound(recipe: Recipe) -> None:
    """Refuse an any-robot recipe loaded for no robot (it would train the example robot)."""
    if recipe.robot == ANY_ROBOT:
        raise InvalidValueError(
            "--robot",
            None,
            f"the robot to train (recipe {recipe.name} is for any robot)",
            "pass --robot tron1, r0 or FILE.json (ctbc model import writes one)",
        )


def _reuse_stage(
    recipe: Recipe,
    stage: Stage,
    out: Path,
    source: Path,
    seed: int,
    scale: float,
    extra: tuple[str, ...],
    log: Log,
) -> dict[str, Any] | None:
    """Copy ``source``'s finished ``stage`` into ``out`` if it trained what this one would."""
    from learning.run_folder import CHECKPOINT

    theirs = _read_json(stage_dir(source, stage.name) / "stage.json")
    record = _read_json(source / RECORD)
    if theirs is None or record is None:
        return None
    iterations, setup, _ = _stage_setup(recipe, stage, seed, scale, extra)
    same = (
        record.get("seed") == seed
        and record.get("budget_scale") == scale
        and learning_settings(theirs.get("settings", [])) == learning_settings(setup.assignments)
        and theirs.get("budget_iterations") == iterations
        and theirs.get("parent") == stage.parent
        and theirs.get("init_from") == stage.init_from
        and theirs.get("init_levels") == stage.init_levels
    )
    kept = stage_dir(source, stage.name) / "kept" / CHECKPOINT
    # A packed run keeps no snapshot of a stage whose children finished (``pack``): its record
    # still chains it to them, and a child trained anew from it fails, naming the parent.
    intact = not kept.is_file() or sha256_file(kept) == theirs.get("kept_sha256")
    if not same or not theirs.get("kept_sha256") or not intact:
        log(f"recipe {recipe.name}: stage {stage.name} differs from {source}'s: trained anew")
        return None
    if stage.parent is not None:
        ours = _read_json(stage_dir(out, stage.parent) / "stage.json") or {}
        if ours.get("kept_sha256") != theirs.get("parent_checkpoint_sha256"):
            return None
    folder = stage_dir(out, stage.name)
    shutil.copytree(stage_dir(source, stage.name), folder, dirs_exist_ok=True)
    reused = {**theirs, "reused_from": str(stage_dir(source, stage.name))}
    _write_json(folder / "stage.json", reused)
    _take_over_progress(source, out, stage.name)
    log(f"recipe {recipe.name}: stage {stage.name} reused from {source}")
    return reused


def _take_over_progress(source: Path, out: Path, stage: str) -> None:
    """Copy ``source``'s cached protocol evaluations of a reused ``stage`` into ``out``'s.

    The stage is the same files (its kept snapshot's checksum matched), at the same env steps
    (its ancestors were reused too), so ``ctbc recipe progress`` need not evaluate its
    snapshots again; a packed source keeps no snapshot to evaluate anyway. Entries ``out``
    holds already win.
    """
    theirs = _read_json(source / PROGRESS_CACHE)
    if not theirs:
        return
    ours = _read_json(out / PROGRESS_CACHE) or {}
    points = ours.setdefault("points", {})
    for budget, point in dict(theirs.get("points", {})).items():
        if point.get("stage") == stage:
            points.setdefault(budget, point)
    for key, value in theirs.items():
        if key.startswith(f"{stage}/"):
            ours.setdefault(key, value)
    _write_json(out / PROGRESS_CACHE, ours)


def _provenance(
    record: dict[str, Any], stages: list[dict[str, Any]], recipe: Recipe
) -> dict[str, Any]:
    lineage = [s.name for s in recipe.lineage(recipe.stage(stages[-1]["name"]))]
    by_name = {s["name"]: s for s in stages}
    return {
        "what_it_is": f"recipe {record['recipe']} run by ctbc train --recipe",
        "recipe": {k: v for k, v in record.items() if k != "machine"},
        "machine": record["machine"],
        "stages": stages,
        "complete": len(stages) == len(recipe.stages),
        "policy": stages[-1]["kept_dir"],
        "env_steps": sum(s["env_steps"] for s in stages),
        "wall_clock_s": round(sum(s["wall_clock_s"] for s in stages), 1),
        # Env steps on the way to the kept policy: each ancestor up to its kept snapshot.
        "env_steps_to_policy": sum(by_name[n]["kept_env_steps"] for n in lineage),
    }


def _stage_setup(
    recipe: Recipe, stage: Stage, seed: int, scale: float, extra: tuple[str, ...]
) -> tuple[int, StageSetup, Selection]:
    setup = recipe.resolve(stage, seed, extra)
    return scaled(stage, setup, scale)


def _run_stage(
    recipe: Recipe,
    stage: Stage,
    out: Path,
    seed: int,
    scale: float,
    extra: tuple[str, ...],
    progress: bool,
    log: Log,
) -> dict[str, Any]:
    from learning.run_folder import CHECKPOINT, load_checkpoint

    iterations, setup, select = _stage_setup(recipe, stage, seed, scale, extra)
    folder = stage_dir(out, stage.name)
    run_dir = folder / "run"
    parent = kept_dir(out, stage.parent) if stage.parent else _shipped(stage.init_from)
    if parent is not None and not (parent / CHECKPOINT).is_file():
        raise InvalidValueError(
            f"stage {stage.name!r}.parent",
            stage.parent,
            "a finished stage with a kept snapshot",
            f"{parent} is missing (a packed run keeps only what its own next stage needs): "
            "reuse a run that keeps it, or train without --reuse",
        )
    folder.mkdir(parents=True, exist_ok=True)
    checkpoint = run_dir / CHECKPOINT
    if run_dir.exists() and not checkpoint.is_file():
        # Killed before its first checkpoint: nothing of it can be continued.
        shutil.rmtree(run_dir)
    completed = int(load_checkpoint(checkpoint)["iter"]) + 1 if checkpoint.is_file() else 0
    remaining = iterations - completed
    samples = setup.samples_per_iteration
    log(
        f"recipe {recipe.name}: stage {stage.name} ({iterations} iterations, "
        f"{iterations * samples / 1e6:.1f}M env steps"
        + (f", from iteration {completed}" if completed else "")
        + ")"
    )
    if remaining > 0:
        _train_stage(setup, run_dir, remaining, completed > 0, parent, stage, progress)
    state = load_checkpoint(checkpoint)
    last = int(state["iter"])
    seconds = float(state.get("train_seconds", 0.0))
    selection = _select(run_dir, select, last, folder / "selection.json", log)
    chosen = selection["chosen_iteration"]
    _keep(run_dir, chosen, last, kept_dir(out, stage.name))
    kept_checkpoint = kept_dir(out, stage.name) / CHECKPOINT
    record = {
        "name": stage.name,
        "why": stage.why,
        "parent": stage.parent,
        "init_from": stage.init_from,
        "parent_checkpoint_sha256": None if parent is None else sha256_file(parent / CHECKPOINT),
        "init_levels": stage.init_levels,
        "settings": list(setup.assignments),
        "config": str((run_dir / "config.json").relative_to(out)),
        "budget_iterations": iterations,
        "iterations": last + 1,
        "samples_per_iteration": samples,
        "env_steps": (last + 1) * samples,
        "wall_clock_s": round(seconds, 1),
        "samples_per_s": round((last + 1) * samples / max(seconds, 1e-9), 1),
        "terrain_level_mean": float(state["terrain_level"].float().mean())
        if "terrain_level" in state
        else None,
        "selection": selection,
        "kept_iteration": chosen,
        "kept_env_steps": (chosen + 1) * samples,
        "kept_dir": str(kept_dir(out, stage.name).relative_to(out)),
        "kept_sha256": sha256_file(kept_checkpoint),
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    _write_json(folder / "stage.json", record)
    log(
        f"recipe {recipe.name}: stage {stage.name} done: {record['iterations']} iterations, "
        f"{record['env_steps'] / 1e6:.1f}M env steps, {record['wall_clock_s']:.0f} s "
        f"({record['samples_per_s']:.0f} samples/s), kept iteration {chosen}"
    )
    return record


def _shipped(name: str | None) -> Path | None:
    """The folder of the shipped policy a first stage starts from (``init_from``), if any."""
    from learning.policies import policy_dir

    return None if name is None else policy_dir(name)


def _train_stage(
    setup: StageSetup,
    run_dir: Path,
    iterations: int,
    resume: bool,
    parent: Path | None,
    stage: Stage,
    progress: bool,
) -> None:
    from learning.run_folder import load_run_folder
    from learning.train import train

    if resume:
        # The run's exact configuration, with this call's runtime settings.
        saved = load_run_folder(run_dir)
        train(
            saved.spec,
            dataclasses.replace(saved.env_config, nthread=setup.env.nthread),
            dataclasses.replace(saved.train_config, update_threads=setup.train.update_threads),
            saved.instructions,
            run_dir,
            iterations=iterations,
            resume=True,
            progress=progress,
        )
        return
    instructions = setup.instructions()
    train(
        setup.spec,
        setup.env,
        setup.train,
        instructions,
        run_dir,
        iterations=iterations,
        init_from=parent,
        init_levels=stage.init_levels,
        progress=progress,
    )


def _select(run_dir: Path, select: Selection, last: int, cache: Path, log: Log) -> dict[str, Any]:
    """The stage's kept iteration by its rule, every candidate's score recorded in ``cache``."""
    if select.rule == "last":
        return {"rule": "last", "chosen_iteration": last, "candidates": []}
    from learning.evaluation import Protocol, evaluate, load_policy
    from learning.run_folder import kept_snapshots

    candidates = [i for i in kept_snapshots(run_dir) if i % select.every == 0 and i < last]
    candidates.append(last)
    record = _read_json(cache) or {}
    if record.get("select") != select.to_dict():
        record = {"select": select.to_dict(), "scores": {}}
    scores: dict[str, dict[str, Any]] = record["scores"]
    protocol = Protocol(envs=select.envs, time_limit=select.time_limit)
    for iteration in candidates:
        for seed in select.seeds:
            key = f"{iteration}/{seed}"
            if key in scores:
                continue
            policy = load_policy(run_dir, None if iteration == last else iteration)
            result = evaluate(policy, select.heights, protocol.for_robot(policy.spec), seed=seed)
            scores[key] = {
                "iteration": iteration,
                "seed": seed,
                "successes": [row["successes"] for row in result["rows"]],
            }
            _write_json(cache, record)
        total = sum(sum(scores[f"{iteration}/{s}"]["successes"]) for s in select.seeds)
        log(f"  candidate iteration {iteration}: {total} successes")
    totals = {
        i: sum(sum(scores[f"{i}/{s}"]["successes"]) for s in select.seeds) for i in candidates
    }
    chosen = max(candidates, key=lambda i: (totals[i], i))
    return {
        "rule": "best",
        "rule_text": "most successes summed over the validation heights and seeds "
        "(the paper protocol, DR on); the later iteration on a tie",
        "select": select.to_dict(),
        "candidates": [
            {
                "iteration": i,
                "successes": totals[i],
                "of": len(select.heights) * len(select.seeds) * select.envs,
                "per_seed": {str(s): scores[f"{i}/{s}"]["successes"] for s in select.seeds},
            }
            for i in candidates
        ],
        "chosen_iteration": chosen,
    }


def _keep(run_dir: Path, iteration: int, last: int, target: Path) -> None:
    """Write the snapshot of ``iteration`` (the last checkpoint for ``last``) as a run directory."""
    from learning.run_folder import CHECKPOINT, CONFIG, INSTRUCTIONS, snapshot_path

    source = run_dir / CHECKPOINT if iteration == last else snapshot_path(run_dir, iteration)
    staging = target.with_name(f".{target.name}.tmp")
    shutil.rmtree(staging, ignore_errors=True)
    shutil.copytree(run_dir / INSTRUCTIONS, staging / INSTRUCTIONS)
    shutil.copy2(run_dir / CONFIG, staging / CONFIG)
    shutil.copy2(source, staging / CHECKPOINT)
    if target.exists():
        shutil.rmtree(target)
    os.replace(staging, target)


#: Evaluation seeds of the shipped policies' paper-protocol tables (pooled in the report).
SHIP_SEEDS = (0, 1)


def ship_run(
    run: Path,
    name: str,
    *,
    force: bool = False,
    envs: int = 100,
    seeds: tuple[int, ...] = SHIP_SEEDS,
    root: Path | None = None,
    log: Log = _stderr,
) -> Path:
    """Install a finished recipe run's policy in the package as ``name`` with its provenance.

    The provenance is the run's own (recipe and hash, every stage's settings, parent
    checksums, iterations, env steps, wall-clock, machine, version, selection scores) plus the
    paper protocol at 8-22 cm on ``seeds`` (``envs`` per height; 0: no evaluation), each seed's
    table and the pooled counts with 95 % intervals.

    Raises:
        InvalidValueError: Not a recipe run, a run whose stages are not all done, or ``name``
            shipped already without ``force``.
    """
    from learning.evaluation import (
        PAPER_HEIGHTS,
        Protocol,
        evaluate,
        load_policy,
        pooled_rows,
    )
    from learning.policies import ship

    run = Path(run)
    provenance = _read_json(run / PROVENANCE)
    if not is_recipe_run(run) or provenance is None:
        raise InvalidValueError("RUN", str(run), "a recipe run folder (ctbc train --recipe)")
    if not provenance.get("complete"):
        done = [s["name"] for s in provenance.get("stages", [])]
        raise InvalidValueError(
            "RUN",
            str(run),
            "a recipe run whose every stage is done",
            f"done: {', '.join(done) or 'none'}; continue it with ctbc train --recipe "
            f"{provenance['recipe']['recipe']} --out {run} --resume",
        )
    policy_dir = run / provenance["policy"]
    from learning.policies import POLICY_ROOT

    target = (root or POLICY_ROOT) / name
    if target.exists() and not force:  # before the evaluations, which take minutes
        raise InvalidValueError("--name", name, "a policy name not shipped yet", "pass --force")
    evaluations: dict[str, Any] = {}
    if envs > 0:
        policy = load_policy(policy_dir)
        per_seed = []
        for seed in seeds:
            log(f"ship {name}: paper protocol, seed {seed}, {envs} envs per height")
            result = evaluate(policy, PAPER_HEIGHTS, Protocol(envs=envs), seed=seed)
            evaluations[f"paper_seed{seed}"] = result
            per_seed.append([row["successes"] for row in result["rows"]])
        rows = pooled_rows(PAPER_HEIGHTS, per_seed, envs)
        evaluations["paper_pooled"] = {
            "seeds": list(seeds),
            "rows": rows,
            "successes": sum(row["successes"] for row in rows),
            "of": envs * len(seeds) * len(PAPER_HEIGHTS),
        }
    record = {
        **provenance,
        "shipped_from": str(policy_dir),
        "shipped": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "evaluations": evaluations,
    }
    return ship(policy_dir, name, record, force=force, root=root)


def pack(run: Path, dest: Path, recipe: Recipe, *, records_only: bool = False) -> list[Path]:
    """Copy what ``--resume`` and ``ctbc recipe progress`` need of a recipe run to ``dest``.

    Kept: the run's records (``recipe.json``, ``provenance.json``, the progress cache and
    report), every stage's ``stage.json``, ``selection.json``, config, instructions and
    TensorBoard curves; the kept snapshot of each finished stage another stage starts from
    (whether that stage is done or not: a recipe that branches there reuses it), of
    the last one, and of the last stage a comparison's arms share (``[compare]``'s
    ``from_stage``'s parent, what ``ctbc compare --use`` trains the other arms from); the latest
    checkpoint of a stage in progress, with the snapshots its selection will score. Left out:
    console logs, the other snapshots and checkpoints. With ``records_only`` (a finished run's
    record once its policy is shipped: what ``ctbc results --recipe-run`` and a reader need, a
    few hundred kB) only the records, the progress report and each stage's ``stage.json``,
    ``selection.json``, config and instructions: no checkpoint, snapshot or curve, so the copy
    cannot resume. Returns the files written.

    Raises:
        InvalidValueError: ``run`` is not a recipe run, or ``dest`` exists and is not empty.
    """
    from learning.run_folder import CHECKPOINT, CONFIG, SNAPSHOTS

    run, dest = Path(run), Path(dest)
    if not is_recipe_run(run):
        raise InvalidValueError("RUN", str(run), "a recipe run folder (ctbc train --recipe)")
    if dest.exists() and any(dest.iterdir()):
        raise InvalidValueError("--out", str(dest), "a new or empty folder")
    record = _read_json(run / RECORD) or {}
    # The progress cache and the report made from it (ctbc results --recipe-run reads it).
    progress = (PROGRESS_CACHE, "progress_report.json", "progress.md", "progress.png")
    wanted: list[Path] = [Path(RECORD), Path(PROVENANCE), *map(Path, progress)]
    finished = [s.name for s in recipe.stages if (stage_dir(run, s.name) / "stage.json").is_file()]
    # Every stage another starts from, finished or not: ``--reuse`` from another recipe that
    # branches there (tron1 v6's stairs-anneal from v5's stairs-polish) needs its kept snapshot.
    parents = {s.parent for s in recipe.stages if s.parent}
    # The last stage a comparison's arms share: ``ctbc compare --use`` trains the other arms
    # from its kept snapshot.
    shared = recipe.shared_stages()
    if shared:
        parents.add(shared[-1].name)
    for stage in recipe.stages:
        folder = stage_dir(run, stage.name).relative_to(run)
        if not (run / folder).is_dir():
            continue
        wanted += [folder / "stage.json", folder / "selection.json", folder / "run" / CONFIG]
        wanted += [folder / "run" / "instructions" / f"{s}.json" for s in ("L", "R")]
        if records_only:
            continue
        wanted += [p.relative_to(run) for p in (run / folder / "run" / "tb").glob("*")]
        if stage.name in finished:
            if stage.name in parents or stage.name == finished[-1]:
                wanted += [p.relative_to(run) for p in (run / folder / "kept").rglob("*")]
            continue
        wanted.append(folder / "run" / CHECKPOINT)
        _, _, select = _stage_setup(
            recipe, stage, int(record["seed"]), float(record["budget_scale"]),
            tuple(record.get("extra", ())),
        )  # fmt: skip
        if select.rule == "best":
            for snap in (run / folder / "run" / SNAPSHOTS).glob("model_*.pt"):
                if int(snap.stem.split("_")[1]) % select.every == 0:
                    wanted.append(snap.relative_to(run))
    written = []
    for rel in wanted:
        source = run / rel
        if source.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, dest / rel)
            written.append(dest / rel)
    return written
