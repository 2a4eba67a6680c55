"""Comparisons through a recipe: every arm of a recipe's ``[compare]`` table, per training seed.

``ctbc compare ablations --recipe tron1 --seeds 0,1 --out DIR`` (or ``instructions``) trains
each (arm, seed) as an ordinary resumable recipe run (:mod:`ctbc_hybrid.trials`), evaluates
each run's kept policy with the paper protocol on the reporting seeds (0 and 1 by default, pooled,
95 % Wilson intervals), reads each run's terrain level against cumulative env steps over its
stages, and writes ``compare_<kind>.{json,md,png}``.

Every arm trains the same recipe at the same budget scale, so the same iterations and env steps
per stage; an arm differs only by its assignments, which apply from the recipe's ``arms_from``
stage on. The stages before it are trained once per seed (by the reference arm, the recipe
itself) and taken over by the other arms of that seed (``reuse``). The reference arm's runs may be
the recipe's own runs made before (``--use SEED=RUN``): they are read, never written.

Layout of ``DIR``::

    DIR/runs/<arm>-s<seed>/          a recipe run folder (ctbc train --recipe ... --arm ARM)
    DIR/runs/<arm>-s<seed>.log       its trial's messages
    DIR/evals/<arm>-s<seed>.json     the protocol's result of its kept policy (cached by the
                                     checkpoint's hash, heights, envs and seeds)
    DIR/compare_<kind>.{json,md,png}

Rerunning the command resumes every unfinished trial and re-evaluates only what changed.
"""

from __future__ import annotations

import dataclasses
import json
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from ctbc_hybrid.files import read_json_object, write_json_atomic
from ctbc_hybrid.trials import Trial, run_trials
from learning.evaluation import (
    PAPER_CTBC_ROW,
    PAPER_HEIGHTS,
    Protocol,
    pooled_rows,
    wilson_interval,
)
from learning.recipe import Arm, Recipe
from models.errors import InvalidValueError

Log = Callable[[str], None]
#: The reporting seeds the protocol pools by default (the paper protocol's 0 and 1).
EVAL_SEEDS = (0, 1)
#: Where the paper's rows come from.
PAPER_TABLE_SOURCE = "paper, Table (success rate on stairs)"
#: The paper's success rates [%] at :data:`learning.evaluation.PAPER_HEIGHTS` per variant
#: (paper, Table "Success rate (%) on stairs of increasing height"; 100 envs, DR on).
PAPER_ABLATION_ROWS: dict[str, tuple[int, ...]] = {
    "ctbc": PAPER_CTBC_ROW,
    "no-ff": (96, 96, 96, 92, 80, 58, 38),
    "no-trigger": (62, 60, 56, 46, 18, 2, 0),
    "none": (46, 34, 28, 8, 4, 0, 0),
}
#: The paper's names of the variants.
VARIANT_LABELS = {
    "ctbc": "CTBC",
    "no-ff": "CTBC w/o feedforward",
    "no-trigger": "CTBC w/o contact-trigger",
    "none": "CTBC w/o both",
}
#: The env's TensorBoard tag of the mean terrain level (rsl-rl writes it as ``/terrain/level``).
LEVEL_TAG = "terrain/level"
#: rsl-rl's per-iteration timings [s]; their sum is a run's training time.
TIME_TAGS = ("Perf/collection_time", "Perf/learning_time")


@dataclass(frozen=True)
class StudySettings:
    """What a comparison trains and how it evaluates.

    Attributes:
        recipe: The recipe whose arms are compared.
        kind: ``ablations`` or ``instructions`` (a table of the recipe's ``[compare]``).
        seeds: Training seeds (distinct).
        budget_scale: The recipe's budget scale for every trial (0.01: a miniature).
        until: Last stage every trial trains (None: all).
        heights: Evaluated step heights [m].
        eval_seeds: Evaluation seeds, pooled.
        eval_envs: Envs per height and evaluation seed.
        use: ``{seed: run}``: the reference arm's run of that seed, made before (read only).
        extra: ``--cfg`` assignments of every trial (e.g. ``train.update_threads=1``).
    """

    recipe: Recipe
    kind: str
    seeds: tuple[int, ...]
    budget_scale: float = 1.0
    until: str | None = None
    heights: tuple[float, ...] = PAPER_HEIGHTS
    eval_seeds: tuple[int, ...] = EVAL_SEEDS
    eval_envs: int = 100
    use: dict[int, Path] = field(default_factory=dict)
    extra: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.recipe.arms_of(self.kind)  # the kind and its arms exist
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise InvalidValueError("--seeds", list(self.seeds), "distinct seeds, one or more")
        if not self.budget_scale > 0:
            raise InvalidValueError("--budget-scale", self.budget_scale, "> 0")
        if self.until is not None:
            self.recipe.stage(self.until)
        if self.eval_envs < 1:
            raise InvalidValueError("--eval-envs", self.eval_envs, ">= 1")
        if not self.eval_seeds or len(set(self.eval_seeds)) != len(self.eval_seeds):
            raise InvalidValueError("--eval-seeds", list(self.eval_seeds), "distinct seeds")
        for seed in self.use:
            if seed not in self.seeds:
                raise InvalidValueError("--use", seed, f"one of the --seeds {list(self.seeds)}")

    @property
    def arms(self) -> tuple[Arm, ...]:
        """The compared arms, the reference (the recipe itself) first."""
        return self.recipe.arms_of(self.kind)

    def protocol(self) -> Protocol:
        """The paper protocol with this study's envs."""
        return Protocol(envs=self.eval_envs)


def run_name(arm: Arm, seed: int) -> str:
    """A trial's name and folder name: ``<arm>-s<seed>``."""
    return f"{arm.name}-s{seed}"


def run_dirs(settings: StudySettings, out_dir: Path) -> dict[tuple[str, int], Path]:
    """Each (arm, seed)'s run folder: the study's own, or the reference's ``--use`` run."""
    runs = Path(out_dir) / "runs"
    dirs = {}
    for arm in settings.arms:
        for seed in settings.seeds:
            if arm.is_reference and seed in settings.use:
                dirs[arm.name, seed] = Path(settings.use[seed])
            else:
                dirs[arm.name, seed] = runs / run_name(arm, seed)
    return dirs


def check_used_run(settings: StudySettings, seed: int, run: Path) -> None:
    """A ``--use`` run must be the reference arm of this recipe text, seed and scale, finished.

    Raises:
        InvalidValueError: It is not (naming what differs).
    """
    from learning.recipe_run import PROVENANCE, RECORD

    record = read_json_object(Path(run) / RECORD)
    if record is None:
        raise InvalidValueError("--use", str(run), "a recipe run folder (ctbc train --recipe)")
    recipe = settings.recipe
    from learning.recipe_run import learning_settings

    wanted = {
        "recipe": recipe.name,
        "recipe_sha256": recipe.sha256,
        "seed": seed,
        "budget_scale": settings.budget_scale,
        "arm": None,
    }
    theirs = learning_settings(record.get("extra", []))
    if theirs != learning_settings(settings.extra):
        raise InvalidValueError(
            f"--use {seed}=",
            str(run),
            f"a run with the study's settings {learning_settings(settings.extra)}",
            f"it was made with {theirs}: give the same --cfg",
        )
    for key, value in wanted.items():
        if record.get(key) != value:
            raise InvalidValueError(
                f"--use {seed}=",
                str(run),
                f"a run with {key} {value!r}",
                f"it has {record.get(key)!r}",
            )
    provenance = read_json_object(Path(run) / PROVENANCE) or {}
    done = {s["name"] for s in provenance.get("stages", [])}
    needed = [s.name for s in recipe.stages_until(settings.until)]
    missing = [name for name in needed if name not in done]
    if missing:
        raise InvalidValueError(
            f"--use {seed}=",
            str(run),
            f"a run that finished {', '.join(needed)}",
            f"it lacks {', '.join(missing)}: finish it (ctbc train --recipe {recipe.name} "
            f"--out {run} --resume) or leave --use out",
        )


def trial_waves(settings: StudySettings, out_dir: Path) -> list[list[Trial]]:
    """The trials in two waves: the shared stages per seed, then every (arm, seed) run.

    Trials whose runs are finished already are left out; a ``--use`` run is never a trial.
    """
    from learning.recipe_run import PROVENANCE

    recipe, dirs = settings.recipe, run_dirs(settings, out_dir)
    reference = settings.arms[0]
    stages = recipe.stages_until(settings.until)
    shared = [s for s in recipe.shared_stages() if s in stages]

    def finished(run: Path, last: str) -> bool:
        provenance = read_json_object(run / PROVENANCE) or {}
        return last in {s["name"] for s in provenance.get("stages", [])}

    def trial(arm: Arm, seed: int, until: str | None, reuse: Path | None) -> Trial:
        return Trial(
            name=run_name(arm, seed),
            recipe=str(Path(recipe.path).resolve()),
            out=str(dirs[arm.name, seed].resolve()),  # a Ray worker's cwd may be elsewhere
            seed=seed,
            arm=None if arm.is_reference else arm.name,
            until=until,
            budget_scale=settings.budget_scale,
            reuse=None if reuse is None else str(reuse.resolve()),
            extra=settings.extra,
        )

    first: list[Trial] = []
    second: list[Trial] = []
    for seed in settings.seeds:
        ref_dir = dirs[reference.name, seed]
        if seed not in settings.use and shared and not finished(ref_dir, shared[-1].name):
            first.append(trial(reference, seed, shared[-1].name, None))
        for arm in settings.arms:
            if arm.is_reference and seed in settings.use:
                continue
            if finished(dirs[arm.name, seed], stages[-1].name):
                continue
            reuse = None if arm.is_reference or not shared else ref_dir
            second.append(trial(arm, seed, settings.until, reuse))
    return [wave for wave in (first, second) if wave]


def evaluate_run(
    run: Path, settings: StudySettings, cache_path: Path, log: Log
) -> dict[str, Any] | None:
    """The protocol on a run's kept policy, pooled over the evaluation seeds (cached).

    None when the run has no kept policy yet.
    """
    from learning.evaluation import evaluate, load_policy
    from learning.recipe_run import kept_dir, sha256_file
    from learning.run_folder import CHECKPOINT

    policy_dir = kept_dir(run, settings.recipe.stages_until(settings.until)[-1].name)
    if not (policy_dir / CHECKPOINT).is_file():
        return None
    protocol = settings.protocol()
    key = json.loads(
        json.dumps(
            {
                "checkpoint_sha256": sha256_file(policy_dir / CHECKPOINT),
                "heights_m": list(settings.heights),
                "protocol": dataclasses.asdict(protocol),
                "randomization": dataclasses.asdict(protocol.randomization_config()),
                "seeds": list(settings.eval_seeds),
            }
        )
    )
    cached = read_json_object(cache_path)
    if cached is not None and cached.get("key") == key:
        return dict(cached["result"])
    log(f"compare: {cache_path.stem}: evaluating {policy_dir} ({protocol.envs} envs per height)")
    policy = load_policy(policy_dir)
    per_seed = {}
    for seed in settings.eval_seeds:
        rows = evaluate(policy, settings.heights, protocol, seed)["rows"]
        per_seed[str(seed)] = [int(row["successes"]) for row in rows]
    result = {
        "policy": str(policy_dir),
        "iteration": policy.iteration,
        "k_ff": policy.k_ff,
        "variant": policy.train_config.variant,
        "per_eval_seed": per_seed,
        "pooled": pooled_rows(list(settings.heights), list(per_seed.values()), protocol.envs),
    }
    cache_path.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(cache_path, {"key": key, "result": result})
    return result


# --- TensorBoard ------------------------------------------------------------------------------


def _scalars(tb_dir: Path) -> dict[str, dict[int, float]]:
    """Every scalar tag of a TensorBoard folder as ``{tag: {step: value}}``.

    All event files of the folder are read (``train`` opens a new one per chunk and per
    resume); where a resumed run rewrote steps after its last checkpoint, the later write wins.
    """
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    if not Path(tb_dir).is_dir():
        return {}
    accumulator = EventAccumulator(str(tb_dir), size_guidance={"scalars": 0})
    accumulator.Reload()
    out: dict[str, dict[int, float]] = {}
    for tag in accumulator.Tags().get("scalars", []):
        events = sorted(accumulator.Scalars(tag), key=lambda e: e.wall_time)
        out[tag] = {int(e.step): float(e.value) for e in events}
    return out


def _level_tag(tags: Sequence[str]) -> str | None:
    for tag in tags:
        if tag.strip("/") == LEVEL_TAG or tag.endswith("/" + LEVEL_TAG):
            return tag
    return None


def _curve(scalars: dict[str, dict[int, float]]) -> tuple[list[int], list[float]]:
    tag = _level_tag(list(scalars))
    if tag is None:
        return [], []
    steps = sorted(scalars[tag])
    return steps, [scalars[tag][s] for s in steps]


def _time_s(scalars: dict[str, dict[int, float]]) -> float:
    return float(sum(sum(scalars.get(tag, {}).values()) for tag in TIME_TAGS))


def terrain_curve(tb_dir: Path) -> tuple[list[int], list[float]]:
    """Mean terrain level per iteration of a run: ``(iterations, levels)``, sorted by iteration.

    The tag is the env's ``terrain/level`` whatever prefix rsl-rl put before it; a folder
    without it gives empty lists.
    """
    return _curve(_scalars(tb_dir))


def train_time_s(tb_dir: Path) -> float:
    """Sum of rsl-rl's per-iteration collection and learning times of a run [s]."""
    return _time_s(_scalars(tb_dir))


def run_curve(run: Path, stages: Sequence[str] | None = None) -> dict[str, list[float]]:
    """Terrain level against cumulative env steps over the run's stages (its TensorBoard).

    ``stages`` limits it to those stages' names (all by default).
    """
    from ctbc_hybrid.recipe_report import stage_runs

    steps: list[float] = []
    levels: list[float] = []
    for stage in stage_runs(run):
        if stages is not None and stage["name"] not in stages:
            continue
        iterations, values = terrain_curve(stage["run_dir"] / "tb")
        steps += [stage["offset"] + (i + 1) * stage["samples_per_iteration"] for i in iterations]
        levels += values
    return {"env_steps": steps, "level": levels}


def _run_entry(
    arm: Arm,
    seed: int,
    run: Path,
    settings: StudySettings,
    out_dir: Path,
    trial: dict[str, Any] | None,
    log: Log,
) -> dict[str, Any]:
    from learning.recipe_run import PROVENANCE

    name = run_name(arm, seed)
    provenance = read_json_object(run / PROVENANCE) or {}
    names = [s.name for s in settings.recipe.stages_until(settings.until)]
    stages = [s for s in provenance.get("stages", []) if s["name"] in names]
    entry: dict[str, Any] = {
        "name": name,
        "arm": arm.name,
        "seed": seed,
        "run_dir": str(run),
        "used": arm.is_reference and seed in settings.use,
        "error": None if trial is None or trial["ok"] else trial["error"],
        "stages": [
            {
                k: s.get(k)
                for k in ("name", "env_steps", "wall_clock_s", "samples_per_s", "kept_iteration")
            }
            | {"reused_from": s.get("reused_from")}
            for s in stages
        ],
        "env_steps": int(sum(s["env_steps"] for s in stages)),
        "wall_clock_s": round(sum(float(s["wall_clock_s"]) for s in stages), 1),
    }
    last = settings.recipe.stages_until(settings.until)[-1].name
    entry["finished"] = any(s["name"] == last for s in stages)
    entry["evaluation"] = (
        evaluate_run(run, settings, out_dir / "evals" / f"{name}.json", log)
        if entry["finished"]
        else None
    )
    entry["curve"] = run_curve(run, names) if (run / "stages").is_dir() else {}
    return entry


def arm_summary(runs: list[dict[str, Any]], settings: StudySettings) -> dict[str, Any]:
    """One arm's evaluated runs pooled over training and evaluation seeds, per height."""
    evaluated = [r for r in runs if r["evaluation"] is not None]
    per = [list(r["evaluation"]["per_eval_seed"].values()) for r in evaluated]
    flat = [row for seeds in per for row in seeds]
    n_envs = settings.eval_envs
    rows = pooled_rows(list(settings.heights), flat, n_envs) if flat else []
    total = int(sum(row["successes"] for row in rows))
    of = len(flat) * n_envs * len(settings.heights)
    lo, hi = wilson_interval(total, of) if of else (0.0, 1.0)
    return {
        "seeds": [r["seed"] for r in evaluated],
        "missing_seeds": [r["seed"] for r in runs if r["evaluation"] is None],
        "pooled": rows,
        "total": total,
        "of": of,
        "total_ci95": [round(lo, 3), round(hi, 3)],
        "per_seed_total": {
            str(r["seed"]): int(sum(row["successes"] for row in r["evaluation"]["pooled"]))
            for r in evaluated
        },
    }


def training_aids(settings: StudySettings) -> dict[str, Any]:
    """What every arm trains with beside the paper's method, from the resolved last stage.

    The table's caption lists these: aids the arms keep, and what the ablations switch.
    """
    recipe = settings.recipe
    stage = recipe.stages_until(settings.until)[-1]
    setup = recipe.resolve(stage)
    env, train = setup.env, setup.train
    return {
        "stage": stage.name,
        "instruction": setup.instruction.source,
        "k_ff_schedule": train.k_ff_schedule,
        "practice_lift_rate_per_s": env.practice_lift_rate,
        "instruction_release_s": env.instruction_release,
        "trigger_follow_delay": env.trigger.follow_delay,
        "periodic": dataclasses.asdict(env.periodic),
        "terrain_levels": env.terrain.num_levels,
        "arms_from": recipe.arms_from,
        "shared_stages": [s.name for s in recipe.shared_stages()],
    }


def _train_waves(
    waves: list[list[Trial]],
    backend: str,
    cpus_per_trial: float,
    address: str | None,
    log: Log,
) -> dict[str, dict[str, Any]]:
    """Run the trials wave by wave; each trial's result by name (a failed one says why)."""
    trial_results: dict[str, dict[str, Any]] = {}
    for index, wave in enumerate(waves):
        if index:  # the second wave: a seed whose shared stages failed cannot take them over
            failed = {n for n, r in trial_results.items() if not r["ok"]}
            skipped = [t for t in wave if t.reuse and Path(t.reuse).name in failed]
            for t in skipped:
                trial_results[t.name] = {
                    "ok": False,
                    "error": f"its seed's shared stages failed ({Path(t.reuse or '').name})",
                }
            wave = [t for t in wave if t not in skipped]
        log(f"compare: wave {index + 1}: {', '.join(t.name for t in wave) or 'nothing'}")
        results = run_trials(
            wave, backend=backend, cpus_per_trial=cpus_per_trial, address=address, log=log
        )
        for name, result in results.items():
            if name in trial_results and trial_results[name]["ok"] and result["ok"]:
                continue
            trial_results[name] = result
            if not result["ok"]:
                log(f"compare: trial {name} failed: {result['error']}")
    return trial_results


def _paper_ablations() -> dict[str, Any]:
    return {
        "source": PAPER_TABLE_SOURCE,
        "heights_m": list(PAPER_HEIGHTS),
        "success_percent": {k: list(v) for k, v in PAPER_ABLATION_ROWS.items()},
    }


def run_study(
    settings: StudySettings,
    out_dir: Path,
    *,
    backend: str = "auto",
    cpus_per_trial: float = 2.0,
    address: str | None = None,
    command: str = "",
    log: Log = lambda message: None,
    train: bool = True,
) -> dict[str, Any]:
    """Train what is missing, evaluate, gather; returns the report (JSON-ready).

    With ``train`` false nothing is trained: the report covers what the folders hold.

    Raises:
        InvalidValueError: A bad ``--use`` run, backend or cluster (before any trial starts).
    """
    out_dir = Path(out_dir)
    for seed, run in settings.use.items():
        check_used_run(settings, seed, Path(run))
    start = time.monotonic()
    waves = trial_waves(settings, out_dir) if train else []
    trial_results = _train_waves(waves, backend, cpus_per_trial, address, log)
    dirs = run_dirs(settings, out_dir)
    runs = [
        _run_entry(
            arm,
            seed,
            dirs[arm.name, seed],
            settings,
            out_dir,
            trial_results.get(run_name(arm, seed)),
            log,
        )
        for arm in settings.arms
        for seed in settings.seeds
    ]
    budgets = {r["env_steps"] for r in runs if r["finished"]}
    report: dict[str, Any] = {
        "kind": settings.kind,
        "recipe": settings.recipe.name,
        "recipe_path": str(settings.recipe.path),
        "recipe_sha256": settings.recipe.sha256,
        "arms": [a.to_dict() for a in settings.arms],
        "seeds": list(settings.seeds),
        "budget_scale": settings.budget_scale,
        "until": settings.until,
        "equal_budget": len(budgets) <= 1,
        "env_steps_per_run": sorted(budgets),
        "heights_m": list(settings.heights),
        "eval_seeds": list(settings.eval_seeds),
        "protocol": dataclasses.asdict(settings.protocol()),
        "aids": training_aids(settings),
        "runs": runs,
        "summary": {
            arm.name: arm_summary([r for r in runs if r["arm"] == arm.name], settings)
            for arm in settings.arms
        },
        "trials": {
            name: {k: v for k, v in result.items() if k != "provenance"}
            for name, result in trial_results.items()
        },
        "backend": backend,
        "cpus_per_trial": cpus_per_trial,
        "address": address,
        "wall_clock_s": round(time.monotonic() - start, 1),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": platform.node() or platform.machine(),
        "command": command,
    }
    if settings.kind == "ablations":
        report["paper"] = _paper_ablations()
    return report


# --- tables and figure ------------------------------------------------------------------------


def _cm(height: float) -> str:
    return f"{100 * height:g} cm"


def _label(report: dict[str, Any], arm: str) -> str:
    return VARIANT_LABELS.get(arm, arm) if report["kind"] == "ablations" else arm


def _paper_cells(report: dict[str, Any], arm: str) -> list[str] | None:
    paper = report.get("paper", {}).get("success_percent", {}).get(arm)
    if paper is None:
        return None
    by_height = dict(zip(report["paper"]["heights_m"], paper, strict=True))
    cells = []
    for h in report["heights_m"]:
        match = [v for k, v in by_height.items() if abs(k - h) < 1e-6]
        cells.append(f"{match[0]}" if match else "-")
    return cells


def success_table(report: dict[str, Any]) -> str:
    """Per arm: pooled success (%) with 95 % interval per height, the total, per-seed totals."""
    heights = report["heights_m"]
    n_heights = len(heights)
    lines = [
        "| arm | " + " | ".join(_cm(h) for h in heights) + " | total | per training seed |",
        "|---" * (n_heights + 3) + "|",
    ]
    for arm in report["arms"]:
        name = arm["name"]
        summary = report["summary"][name]
        if summary["pooled"]:
            cells = [
                f"{100 * row['rate']:.0f} [{100 * row['ci95'][0]:.0f}-{100 * row['ci95'][1]:.0f}]"
                for row in summary["pooled"]
            ]
            of = summary["of"]
            lo, hi = (round(v * of) for v in summary["total_ci95"])
            total = f"**{summary['total']} of {of}** [{lo}-{hi}]"
            per_seed = ", ".join(f"s{s} {k}" for s, k in summary["per_seed_total"].items())
        else:
            cells, total, per_seed = ["-"] * n_heights, "-", "not evaluated"
        if summary["missing_seeds"]:
            per_seed += f" (not finished: seeds {summary['missing_seeds']})"
        lines.append(
            f"| {_label(report, name)} | " + " | ".join(cells) + f" | {total} | {per_seed} |"
        )
        paper = _paper_cells(report, name)
        if paper is not None:
            lines.append(f"| {_label(report, name)} (paper) | " + " | ".join(paper) + " | | |")
    return "\n".join(lines) + "\n"


def runs_table(report: dict[str, Any]) -> str:
    """Per run: status, env steps, wall-clock and samples/s per stage."""
    lines = [
        "| run | status | env steps | wall-clock [s] | stages (env steps, samples/s) |",
        "|---|---|---|---|---|",
    ]
    for run in report["runs"]:
        if run["error"]:
            status = f"failed: {run['error']}"
        elif run["finished"]:
            status = "finished" + (" (--use)" if run["used"] else "")
        else:
            status = "not finished"
        stages = "; ".join(
            f"{s['name']} {s['env_steps'] / 1e6:.2f}M, {s['samples_per_s']:.0f}/s"
            + (" (shared)" if s.get("reused_from") else "")
            for s in run["stages"]
        )
        lines.append(
            f"| {run['name']} | {status} | {run['env_steps']} | {run['wall_clock_s']} | {stages} |"
        )
    return "\n".join(lines) + "\n"


def caption(report: dict[str, Any]) -> str:
    """What every arm keeps and what each switches, from the recipe's resolved settings."""
    aids = report["aids"]
    periodic = aids["periodic"]
    follow = aids["trigger_follow_delay"] or "none (each leg lifts on its own contact)"
    arms = "; ".join(
        f"{_label(report, a['name'])}: " + (", ".join(a["cfg"]) or "the recipe itself")
        for a in report["arms"]
    )
    text = (
        f"Every arm: recipe `{report['recipe']}` ({report['recipe_sha256'][:12]}) at budget "
        f"scale {report['budget_scale']:g}, the same iterations and env steps per stage"
        + ("" if report["equal_budget"] else " (**budgets differ: runs not all finished**)")
        + f"; stages {', '.join(aids['shared_stages']) or 'none'} trained once per seed and "
        f"shared, the arms' settings from `{aids['arms_from']}` on. Training aids kept in every "
        f"arm: instruction `{aids['instruction']}` with k_ff `{aids['k_ff_schedule']}`, "
        f"practice lifts on open ground at {aids['practice_lift_rate_per_s']:g}/s (with the "
        f"trigger only), the instruction released over {aids['instruction_release_s']:g} s, "
        f"the other leg's follow delay {follow}, a {aids['terrain_levels']}-level terrain "
        f"curriculum. Arms: {arms}."
    )
    if report["kind"] == "ablations":
        text += (
            f" Without the contact trigger, legs lift on a clock: every {periodic['period']:g} s "
            f"alternating, {periodic['lift_duration']:g} s each, from {periodic['arm_delay']:g} s "
            "after a reset."
        )
    return text


def markdown(report: dict[str, Any]) -> str:
    """The comparison's Markdown: caption, success table, paper rows, runs."""
    protocol = report["protocol"]
    seeds = ",".join(str(s) for s in report["seeds"])
    eval_seeds = ",".join(str(s) for s in report["eval_seeds"])
    title = {"ablations": "Ablations", "instructions": "Instructions"}[report["kind"]]
    lines = [
        f"## {title} through recipe `{report['recipe']}`",
        "",
        f"Command: `{report['command']}`; {report['date']} on {report['machine']}; "
        f"{len(report['trials'])} trials this call ({report['backend']} backend, "
        f"{report['cpus_per_trial']:g} CPUs each), {report['wall_clock_s']:.0f} s.",
        "",
        caption(report),
        "",
        f"Success rate (%) with 95 % Wilson interval, paper protocol: {protocol['envs']} envs per "
        f"height and evaluation seed, evaluation seeds {eval_seeds} and training seeds {seeds} "
        f"pooled, DR {'on' if protocol['randomization'] else 'off'}, {protocol['step_count']} "
        f"steps, tread {protocol['tread']:g} m, {protocol['speed']:g} m/s, "
        f"{protocol['time_limit']:g} s. Total: successes over every height.",
        "",
        success_table(report),
    ]
    if "paper" in report:
        lines += [
            f"Paper rows: {report['paper']['source']} (100 envs, 3 seeds).",
            "",
        ]
    lines += ["Runs.", "", runs_table(report)]
    return "\n".join(lines)


def seed_band(curves: Sequence[dict[int, float]]) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Mean and std over seeds at the iterations every seed reached (``iteration -> level``).

    With a wall-clock budget the seeds end at different iterations; a mean taken past the
    shortest would silently become fewer seeds' mean (and jump where one ends), so the band
    stops at the last iteration all of them have. :func:`plot` draws the rest per seed.
    """
    if not curves:
        return [], np.zeros(0), np.zeros(0)
    common = set(curves[0]).intersection(*curves[1:])
    steps = sorted(common)
    values = np.array([[c[s] for c in curves] for s in steps]).reshape(len(steps), len(curves))
    return steps, values.mean(axis=1), values.std(axis=1)


def level_band(
    runs: Sequence[dict[str, Any]],
) -> tuple[list[float], np.ndarray, np.ndarray]:
    """Mean and std of the terrain level over runs at the env steps all of them reached."""
    curves = [
        dict(zip(r["curve"].get("env_steps", []), r["curve"].get("level", []), strict=True))
        for r in runs
    ]
    curves = [c for c in curves if c]
    steps, mean, std = seed_band(curves)
    return [float(s) for s in steps], mean, std


def plot(report: dict[str, Any], path: Path) -> None:
    """Terrain level vs env steps (mean ± std over seeds per arm) beside pooled success."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ctbc_hybrid.files import save_figure_atomic

    fig, (ax, ax_success) = plt.subplots(1, 2, figsize=(11, 4.2))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    heights = 100 * np.array(report["heights_m"])
    width = 0.8 * float(np.min(np.diff(heights))) if len(heights) > 1 else 1.0
    arms = [a["name"] for a in report["arms"]]
    for k, arm in enumerate(arms):
        color = colors[k % len(colors)]
        mine = [r for r in report["runs"] if r["arm"] == arm]
        steps, mean, std = level_band(mine)
        if steps:
            x = np.array(steps) / 1e6
            ax.plot(x, mean, color=color, label=f"{_label(report, arm)} (n={len(mine)})")
            if len(mine) > 1:
                ax.fill_between(x, mean - std, mean + std, color=color, alpha=0.25, lw=0)
        summary = report["summary"][arm]
        if summary["pooled"]:
            offset = (k - (len(arms) - 1) / 2) * width / max(len(arms), 1)
            rates = 100 * np.array([row["rate"] for row in summary["pooled"]])
            lo = 100 * np.array([row["ci95"][0] for row in summary["pooled"]])
            hi = 100 * np.array([row["ci95"][1] for row in summary["pooled"]])
            ax_success.bar(
                heights + offset,
                rates,
                width / max(len(arms), 1),
                color=color,
                yerr=[rates - lo, hi - rates],
                capsize=2,
                label=_label(report, arm),
            )
    ax.set_xlabel("cumulative env steps [M]")
    ax.set_ylabel("terrain level (mean over envs)")
    ax.set_title("terrain level (mean ± std over training seeds)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax_success.set_xlabel("step height [cm]")
    ax_success.set_ylabel("success rate [%] (95 % interval)")
    ax_success.set_ylim(0, 105)
    ax_success.set_xticks(heights)
    ax_success.set_title("paper protocol, seeds pooled")
    ax_success.grid(alpha=0.3, axis="y")
    fig.suptitle(
        f"{report['recipe']}: compare {report['kind']} (budget scale {report['budget_scale']:g})"
    )
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=120)
    plt.close(fig)


def output_paths(out_dir: Path, kind: str) -> dict[str, Path]:
    """``compare_<kind>.{json,md,png}`` in ``out_dir``."""
    return {ext: Path(out_dir) / f"compare_{kind}.{ext}" for ext in ("json", "md", "png")}


def write_outputs(report: dict[str, Any], out_dir: Path) -> dict[str, Path]:
    """Write ``compare_<kind>.{json,md,png}`` (each through a rename); returns the paths."""
    from ctbc_hybrid.files import write_text_atomic

    paths = output_paths(out_dir, report["kind"])
    write_json_atomic(paths["json"], report)
    write_text_atomic(paths["md"], markdown(report))
    plot(report, paths["png"])
    return paths
