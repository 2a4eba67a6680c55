"""A recipe run's progress by cumulative budget: ``ctbc recipe progress RUN``.

For every ``every`` million env steps the run has trained (all its stages in order, each stage's
env steps counted whole), the latest snapshot at or below that budget is evaluated with the
paper protocol at 8-22 cm on the reporting seeds (0 and 1 by default, 100 envs per height and
seed), pooled, with 95 % Wilson intervals; beside it the paper's row and a baseline policy's
(the shipped ``tron1`` by default) on the same draws. A finished run's kept policy is the last
row. Evaluations are cached in ``RUN/progress.json`` (keyed by stage, iteration, seed and envs),
so a run in progress can be re-reported as it goes. The terrain level against cumulative env
steps, over every stage, is drawn in ``RUN/progress.png``; samples/s and wall-clock per stage
come from the run's own records.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ctbc_hybrid.files import read_json_object, write_json_atomic
from models.errors import InvalidValueError

CACHE = "progress.json"


@dataclass(frozen=True)
class Point:
    """A checkpoint of a recipe run placed on its cumulative budget."""

    stage: str
    iteration: int
    env_steps: int
    path: Path
    snapshot: int | None  # the snapshot's iteration, None for the stage's latest checkpoint


def stage_runs(run: Path) -> list[dict[str, Any]]:
    """The run's stages that have trained, in recipe order, with their env-step offsets.

    Raises:
        InvalidValueError: Not a recipe run.
    """
    from learning.recipe_run import RECORD, stage_dir
    from learning.train import CHECKPOINT, CONFIG, load_checkpoint

    record = read_json_object(Path(run) / RECORD)
    if record is None:
        raise InvalidValueError("RUN", str(run), "a recipe run folder (ctbc train --recipe)")
    import tomllib

    stages = [s["name"] for s in tomllib.loads(record["recipe_text"])["stage"]]
    out, offset = [], 0
    for name in stages:
        run_dir = stage_dir(run, name) / "run"
        done = read_json_object(stage_dir(run, name) / "stage.json")
        if done is not None:  # a packed run keeps a finished stage's record, not its checkpoint
            iterations, seconds = int(done["iterations"]), float(done["wall_clock_s"])
        elif (run_dir / CHECKPOINT).is_file():
            state = load_checkpoint(run_dir / CHECKPOINT)
            iterations, seconds = int(state["iter"]) + 1, float(state.get("train_seconds", 0.0))
        else:
            break
        config = json.loads((run_dir / CONFIG).read_text())
        per = int(config["env"]["num_envs"]) * int(config["train"]["num_steps_per_env"])
        out.append(
            {
                "name": name,
                "run_dir": run_dir,
                "samples_per_iteration": per,
                "offset": offset,
                "iterations": iterations,
                "wall_clock_s": seconds,
                "done": done,
            }
        )
        offset += iterations * per
    return out


def budget_points(stages: list[dict[str, Any]], every: float) -> list[tuple[float, Point]]:
    """``(budget, point)``: the latest snapshot at or below each multiple of ``every`` env steps."""
    from learning.evaluation import kept_snapshots
    from learning.train import CHECKPOINT, snapshot_path

    points: list[Point] = []
    for s in stages:
        for it in kept_snapshots(s["run_dir"]):
            steps = s["offset"] + (it + 1) * s["samples_per_iteration"]
            points.append(Point(s["name"], it, steps, snapshot_path(s["run_dir"], it), it))
        last = s["iterations"] - 1
        points.append(
            Point(
                s["name"],
                last,
                s["offset"] + s["iterations"] * s["samples_per_iteration"],
                s["run_dir"] / CHECKPOINT,
                None,
            )
        )
    points.sort(key=lambda p: p.env_steps)
    total = points[-1].env_steps if points else 0
    out: list[tuple[float, Point]] = []
    k = 1
    while k * every <= total:
        below = [p for p in points if p.env_steps <= k * every]
        if below:
            out.append((k * every, below[-1]))
        k += 1
    return out


def _evaluate_cached(
    cache: dict[str, Any],
    key: str,
    policy_dir: Path,
    iteration: int | None,
    seed: int,
    envs: int,
    heights: tuple[float, ...],
) -> list[int]:
    from learning.evaluation import Protocol, evaluate, load_policy

    if key not in cache:
        policy = load_policy(policy_dir, iteration)
        result = evaluate(policy, heights, Protocol(envs=envs), seed=seed)
        cache[key] = [row["successes"] for row in result["rows"]]
    return list(cache[key])


def run_robot(run: Path) -> str:
    """The robot a recipe run trains (its recipe's ``robot``)."""
    import tomllib

    from learning.recipe_run import RECORD

    record = read_json_object(Path(run) / RECORD) or {}
    return str(tomllib.loads(record.get("recipe_text", ""))["recipe"].get("robot", "tron1"))


def default_heights(run: Path) -> tuple[float, ...]:
    """The step heights a run's progress is evaluated at by default [m].

    The paper protocol's 8-22 cm for Tron1 (the paper's robot, Table IV); for another robot the
    heights its recipe's last selection scores (r0: 5, 7.5 and 10 cm).
    """
    import tomllib

    from learning.evaluation import PAPER_HEIGHTS
    from learning.recipe_run import RECORD

    if run_robot(run) == "tron1":
        return tuple(PAPER_HEIGHTS)
    record = read_json_object(Path(run) / RECORD) or {}
    stages = tomllib.loads(record.get("recipe_text", "")).get("stage", [])
    selected = [s["select"]["heights"] for s in stages if "heights" in s.get("select", {})]
    return tuple(float(h) for h in selected[-1]) if selected else tuple(PAPER_HEIGHTS)


@dataclass
class _Rows:
    """Paper-protocol rows of a run's policies on the reporting seeds, cached in the run."""

    cache_path: Path
    cache: dict[str, Any]
    seeds: tuple[int, ...]
    envs: int
    log: Any
    heights: tuple[float, ...]

    def row(
        self, label: str, policy_dir: Path, iteration: int | None, key: str, steps: int | None
    ) -> dict[str, Any]:
        from learning.evaluation import PAPER_HEIGHTS, pooled_rows

        # The paper's heights keep the keys they always had; other heights are in the key.
        at = (
            ""
            if self.heights == tuple(PAPER_HEIGHTS)
            else "/h" + ",".join(f"{h:g}" for h in self.heights)
        )
        per_seed = {}
        for seed in self.seeds:
            k = f"{key}/seed{seed}/envs{self.envs}{at}"
            if k not in self.cache:
                self.log(f"progress: evaluating {label}, seed {seed}")
            per_seed[seed] = _evaluate_cached(
                self.cache, k, policy_dir, iteration, seed, self.envs, self.heights
            )
            write_json_atomic(self.cache_path, self.cache)
        pooled = pooled_rows(self.heights, list(per_seed.values()), self.envs)
        return {
            "label": label,
            "env_steps": steps,
            "successes": [r["successes"] for r in pooled],
            "total": sum(r["successes"] for r in pooled),
            "of": self.envs * len(self.seeds) * len(self.heights),
            "ci95": [r["ci95"] for r in pooled],
            "per_seed": {str(s): v for s, v in per_seed.items()},
        }


def _budget_rows(
    run: Path, stages: list[dict[str, Any]], every: float, rows: _Rows
) -> tuple[list[dict[str, Any]], list[str]]:
    """One row per budget point, and the points whose snapshot was packed away unevaluated.

    A budget's point, once evaluated, is kept in the cache: the snapshot file may be gone since
    (a run in progress is committed without the snapshots it no longer needs).
    """
    chosen: dict[str, Any] = rows.cache.setdefault("points", {})
    skipped: list[str] = []
    out = []
    fresh = {f"{b:g}": p for b, p in budget_points(stages, every)}
    for name in sorted(set(chosen) | set(fresh), key=float):
        if float(name) % every and name not in fresh:
            continue  # recorded for another spacing
        if name in chosen and float(name) % every == 0:
            stage, iteration, steps, snapshot = (
                chosen[name]["stage"], chosen[name]["iteration"], chosen[name]["env_steps"],
                chosen[name]["snapshot"],
            )  # fmt: skip
        else:
            p = fresh[name]
            stage, iteration, steps, snapshot = p.stage, p.iteration, p.env_steps, p.snapshot
            if not p.path.is_file():  # packed away before it was evaluated
                skipped.append(f"{float(name) / 1e6:g}M ({stage} @ {iteration})")
                continue
        budget = float(name)
        label = f"{budget / 1e6:g}M: {stage} @ {iteration}"
        run_dir = run / "stages" / stage / "run"
        row_ = rows.row(label, run_dir, snapshot, f"{stage}/{iteration}", steps)
        chosen[name] = {"stage": stage, "iteration": iteration, "env_steps": steps,
                        "snapshot": snapshot}  # fmt: skip
        write_json_atomic(rows.cache_path, rows.cache)
        out.append({**row_, "budget": budget})
    return out, skipped


def _stage_summary(s: dict[str, Any]) -> dict[str, Any]:
    steps = s["iterations"] * s["samples_per_iteration"]
    return {
        "name": s["name"],
        "iterations": s["iterations"],
        "env_steps": steps,
        "wall_clock_s": round(s["wall_clock_s"], 1),
        "samples_per_s": round(steps / max(s["wall_clock_s"], 1e-9), 1),
        "done": s["done"] is not None,
    }


def progress(
    run: Path,
    *,
    every: float = 25e6,
    seeds: tuple[int, ...] = (0, 1),
    envs: int = 100,
    baseline: str | None = "auto",
    log: Any = print,
    heights: tuple[float, ...] | None = None,
) -> dict[str, Any]:
    """The progress report of a recipe run (see the module docstring); cached evaluations.

    ``heights`` None: :func:`default_heights`; ``baseline`` "auto": the shipped policy of the
    run's robot (``tron1``, ``r0``), None for none. The paper's row is given at its heights only.

    Raises:
        InvalidValueError: Not a recipe run, ``every`` <= 0, ``envs`` < 1, no seeds.
    """
    from learning.evaluation import PAPER_CTBC_ROW, PAPER_HEIGHTS
    from learning.recipe_run import final_policy

    if not every > 0:
        raise InvalidValueError("--every", every, "> 0 million env steps")
    if envs < 1 or not seeds:
        raise InvalidValueError("--envs/--seeds", (envs, seeds), "envs >= 1 and a seed or more")
    run = Path(run)
    stages = stage_runs(run)
    heights = tuple(heights) if heights else default_heights(run)
    if baseline == "auto":
        from learning.policies import policy_dir

        robot = run_robot(run)
        baseline = robot if policy_dir(robot) is not None else None
    cache_path = run / CACHE
    rows = _Rows(cache_path, read_json_object(cache_path) or {}, seeds, envs, log, heights)
    table, skipped = _budget_rows(run, stages, every, rows)
    final = final_policy(run)
    provenance = read_json_object(run / "provenance.json") or {}
    if final is not None and provenance.get("complete"):
        last = provenance["stages"][-1]
        label = f"kept: {last['name']} @ {last['kept_iteration']}"
        # The run's env steps when the kept snapshot was written, not at the run's end.
        before = provenance["env_steps"] - last["env_steps"]
        at = before + last.get("kept_env_steps", last["env_steps"])
        kept = rows.row(label, final, None, f"kept/{last['name']}", at)
        table.append({**kept, "budget": None})
    base = None
    if baseline:
        base = rows.row(f"shipped {baseline}", Path(baseline), None, f"baseline/{baseline}", None)
    n = envs * len(seeds)
    paper = heights == tuple(PAPER_HEIGHTS) and run_robot(run) == "tron1"
    return {
        "run": str(run),
        "every": every,
        "seeds": list(seeds),
        "envs": envs,
        "heights_m": list(heights),
        "rows": table,
        "baseline": base,
        "paper_row": list(PAPER_CTBC_ROW) if paper else None,
        "skipped": skipped,
        "paper_pooled": round(sum(PAPER_CTBC_ROW) / 100 * n) if paper else None,
        "stages": [_stage_summary(s) for s in stages],
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def markdown(report: dict[str, Any]) -> str:
    """The progress table, the stages' throughput, beside the paper's row and the baseline."""
    heights = " | ".join(f"{h * 100:g} cm" for h in report["heights_m"])
    n = report["envs"] * len(report["seeds"])
    seeds = ", ".join(map(str, report["seeds"]))
    lines = [
        f"Paper protocol (DR on, {report['envs']} envs per height and seed), evaluation seeds "
        f"{seeds} pooled: successes of {n} per height; total of {n * len(report['heights_m'])}.",
        "",
        f"| policy | env steps | {heights} | total |",
        "|---|---|" + "---|" * len(report["heights_m"]) + "---|",
    ]
    for r in [*report["rows"], *([report["baseline"]] if report["baseline"] else [])]:
        steps = "" if r["env_steps"] is None else f"{r['env_steps'] / 1e6:.1f}M"
        cells = " | ".join(str(k) for k in r["successes"])
        lines.append(f"| {r['label']} | {steps} | {cells} | {r['total']} |")
    if report.get("paper_row"):
        paper = " | ".join(f"{p} %" for p in report["paper_row"])
        lines.append(f"| paper, CTBC | | {paper} | ~{report['paper_pooled']} |")
    skipped = report.get("skipped") or []
    if len(skipped) > 3:  # the budgets only: the snapshot each stood for is in the JSON
        first, last = skipped[0].split()[0], skipped[-1].split()[0]
        lines.append(
            f"\nNot evaluated: {len(skipped)} budget points from {first} to {last} (their "
            "snapshots were packed away before they were evaluated)."
        )
    elif skipped:
        lines.append(f"\nNot evaluated (their checkpoints were packed away): {', '.join(skipped)}.")
    lines += ["", "| stage | iterations | env steps | wall-clock | samples/s | done |",
              "|---|---|---|---|---|---|"]  # fmt: skip
    for s in report["stages"]:
        lines.append(
            f"| {s['name']} | {s['iterations']} | {s['env_steps'] / 1e6:.1f}M | "
            f"{s['wall_clock_s'] / 60:.0f} min | {s['samples_per_s']:.0f} | "
            f"{'yes' if s['done'] else 'in progress'} |"
        )
    return "\n".join(lines) + "\n"


def plot(run: Path, path: Path) -> None:
    """Terrain level against cumulative env steps over every stage, stage boundaries marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ctbc_hybrid.compare import terrain_curve

    fig, ax = plt.subplots(figsize=(8, 4))
    for s in stage_runs(run):
        iterations, levels = terrain_curve(s["run_dir"] / "tb")
        steps = [(s["offset"] + (i + 1) * s["samples_per_iteration"]) / 1e6 for i in iterations]
        ax.plot(steps, levels, label=s["name"])
        ax.axvline(s["offset"] / 1e6, color="0.8", lw=0.8)
    ax.set_xlabel("cumulative env steps [M]")
    ax.set_ylabel("mean terrain level")
    ax.set_title(f"recipe run {Path(run).name}: terrain level over its stages")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
