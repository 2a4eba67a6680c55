"""Comparisons at an equal training budget: instructions (cosine vs optimized) and ablations.

``ctbc compare instructions`` trains one run per instruction and seed (variant ``ctbc``);
``ctbc compare ablations`` one per variant (``ctbc``, ``no-ff``, ``no-trigger``, ``none``) and
seed. Every run gets the same budget (iterations or wall-clock minutes). Then each run is
evaluated with the paper protocol (:mod:`learning.evaluation`), its terrain level per iteration
is read from its TensorBoard events, and one report (JSON), one figure (terrain level vs
iteration, mean and ±std over seeds, as the paper's figure) and one Markdown table come out.

Layout of the output folder::

    DIR/runs/<group>-s<seed>/            a ``ctbc train`` run directory (config.json,
                                         instructions/, checkpoint.pt, tb/)
    DIR/runs/<group>-s<seed>/compare.json   marker written when the run finished its budget
    DIR/runs/<group>-s<seed>/compare_eval.json  cached protocol result for its checkpoint
    DIR/compare_<kind>.{json,md,png}

Re-running the same command reuses every run whose marker records the same budget (no
retraining) and every cached evaluation of the same checkpoint, heights and protocol; a run with
a checkpoint but no marker (interrupted) is resumed for the rest of its budget. A run directory
made with other settings (robot, envs, seed, variant, instruction, schedule, terrain) is refused
rather than mixed in.
"""

from __future__ import annotations

import dataclasses
import json
import math
import platform
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from controllers.instruction import Instruction
from ctbc_hybrid.files import (
    log_to_stderr,
    read_json_object,
    save_figure_atomic,
    write_json_atomic,
    write_text_atomic,
)
from ctbc_hybrid.value_lists import check_heights
from learning.evaluation import PAPER_CTBC_ROW, PAPER_HEIGHTS, Protocol
from learning.rewards import RewardConfig
from learning.run_folder import CHECKPOINT, load_checkpoint, load_run_folder
from learning.train import VARIANTS
from models.errors import InvalidValueError
from models.robot_spec import RobotSpec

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
#: The instructions ``compare instructions`` trains with, and ablations may play.
INSTRUCTION_METHODS = ("cosine", "optimized")
KINDS = ("instructions", "ablations")
#: Marker a finished run gets (its budget and training summaries).
MARKER = "compare.json"
#: Cached protocol result of a run's checkpoint.
EVAL_CACHE = "compare_eval.json"
#: The env's TensorBoard tag of the mean terrain level (rsl-rl writes it as ``/terrain/level``).
LEVEL_TAG = "terrain/level"
#: rsl-rl's per-iteration timings [s]; their sum is a run's training time.
TIME_TAGS = ("Perf/collection_time", "Perf/learning_time")
#: Run-directory entries a failed start (no checkpoint yet) may leave; such a run is restarted.
_START_FILES = {"config.json", "instructions", "tb", "console.log", MARKER, EVAL_CACHE}

Log = Callable[[str], None]


@dataclass(frozen=True)
class Budget:
    """Training budget of every run: exactly one of ``iterations`` and ``minutes``.

    Attributes:
        iterations: PPO iterations per run.
        minutes: Wall-clock minutes per run [min] (``learning.train.train`` checks it between
            checkpoints, so a run may overshoot by up to ``save_interval`` iterations).
    """

    iterations: int | None = None
    minutes: float | None = None

    def __post_init__(self) -> None:
        if (self.iterations is None) == (self.minutes is None):
            raise InvalidValueError(
                "--iterations/--minutes", (self.iterations, self.minutes), "exactly one of them"
            )
        if self.iterations is not None and self.iterations < 1:
            raise InvalidValueError("--iterations", self.iterations, "an integer >= 1")
        if self.minutes is not None and not (self.minutes > 0 and math.isfinite(self.minutes)):
            raise InvalidValueError("--minutes", self.minutes, "> 0 min")

    def to_dict(self) -> dict[str, Any]:
        """``{"iterations": N, "minutes": None}`` or the reverse."""
        return {"iterations": self.iterations, "minutes": self.minutes}

    def label(self) -> str:
        """``100 iterations`` or ``15 min``."""
        if self.iterations is not None:
            return f"{self.iterations} iteration{'s' if self.iterations != 1 else ''}"
        return f"{self.minutes:g} min"


@dataclass(frozen=True)
class RunPlan:
    """One run of a comparison.

    Attributes:
        group: What the comparison varies: the instruction or the variant.
        seed: Torch and env seed.
        instruction: ``cosine`` or ``optimized``.
        variant: ``ctbc``, ``no-ff``, ``no-trigger`` or ``none``.
    """

    group: str
    seed: int
    instruction: str
    variant: str

    @property
    def name(self) -> str:
        """Run directory name, ``<group>-s<seed>``."""
        return f"{self.group}-s{self.seed}"


@dataclass(frozen=True)
class CompareSettings:
    """Everything a comparison holds equal across its runs.

    Attributes:
        spec: The robot.
        seeds: Training seeds (one run per group and seed).
        budget: Training budget of every run.
        envs: Parallel training simulations per run.
        heights: Evaluated step heights [m].
        eval_envs: Simulations per height in the protocol.
        eval_seed: Seed of the evaluation (the same for every run).
        design_step_height: Step height the instructions are planned for [m].
        k_ff_schedule: k_ff schedule (``linear``: the paper's annealing).
        anneal_iterations: N_ann of the annealing [iterations].
        terrain_weights: Training terrain mix (stairs, slope, discrete, flat).
        progress: Progress bars while training (stderr).
        init_from: A run directory every new run starts from (its weights at iteration 0, as
            ``ctbc train --init-from``), e.g. a flat-ground stage; None: from scratch.
        rewards: Every run's reward weights and parameters; ``None``:
            ``RewardConfig.for_robot(spec)``.
        reward_overrides: The ``--reward FIELD=VALUE`` items ``rewards`` was made with, as the
            report records them.
        env_overrides: ``FIELD=VALUE`` items of every run's ``EnvConfig`` (``--env``).
    """

    spec: RobotSpec
    seeds: tuple[int, ...]
    budget: Budget
    envs: int = 512
    heights: tuple[float, ...] = PAPER_HEIGHTS
    eval_envs: int = 100
    eval_seed: int = 0
    design_step_height: float = 0.15
    k_ff_schedule: str = "linear"
    anneal_iterations: int = 2000
    terrain_weights: tuple[float, float, float, float] = (0.6, 0.15, 0.15, 0.1)
    progress: bool = False
    init_from: str | None = None
    rewards: RewardConfig | None = None
    reward_overrides: tuple[str, ...] = ()
    env_overrides: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.seeds:
            raise InvalidValueError("--seeds", self.seeds, "one seed or more")
        if len(set(self.seeds)) != len(self.seeds):
            raise InvalidValueError("--seeds", self.seeds, "distinct seeds")
        if self.envs < 1:
            raise InvalidValueError("--envs", self.envs, "an integer >= 1")
        if self.eval_envs < 1:
            raise InvalidValueError("--eval-envs", self.eval_envs, "an integer >= 1")
        check_heights("--heights", self.heights)

    def protocol(self) -> Protocol:
        """The paper protocol with ``eval_envs`` simulations per height."""
        return dataclasses.replace(Protocol(), envs=self.eval_envs)


def plans_for(kind: str, seeds: Sequence[int], instruction: str = "optimized") -> list[RunPlan]:
    """The runs of a comparison, grouped by instruction or variant, seeds innermost.

    Args:
        kind: ``instructions`` (cosine, optimized; variant ctbc) or ``ablations`` (the four
            variants with ``instruction``).
        seeds: Training seeds.
        instruction: The ablations' instruction.

    Raises:
        InvalidValueError: An unknown kind or instruction.
    """
    if instruction not in INSTRUCTION_METHODS:
        raise InvalidValueError("--instruction", instruction, " or ".join(INSTRUCTION_METHODS))
    if kind == "instructions":
        return [RunPlan(m, s, m, "ctbc") for m in INSTRUCTION_METHODS for s in seeds]
    if kind == "ablations":
        return [RunPlan(v, s, instruction, v) for v in VARIANTS for s in seeds]
    raise InvalidValueError("kind", kind, " or ".join(KINDS))


def output_paths(out_dir: Path, kind: str) -> dict[str, Path]:
    """``{"json", "md", "png"}`` outputs of a comparison."""
    return {ext: Path(out_dir) / f"compare_{kind}.{ext}" for ext in ("json", "md", "png")}


# --- training orchestration -------------------------------------------------------------------


def new_run_configs(plan: RunPlan, settings: CompareSettings) -> tuple[Any, Any]:
    """The env and train configs of a new run (as ``ctbc train`` builds them)."""
    from learning.env_config import EnvConfig, override_env_config
    from learning.terrain_batch import TerrainConfig
    from learning.train import TrainConfig

    train_config = TrainConfig(
        variant=plan.variant,
        seed=plan.seed,
        k_ff_schedule=settings.k_ff_schedule,
        anneal_iterations=settings.anneal_iterations,
    )
    env_config = EnvConfig(
        num_envs=settings.envs,
        seed=plan.seed,
        terrain=TerrainConfig(weights=settings.terrain_weights),
        rewards=(
            RewardConfig.for_robot(settings.spec) if settings.rewards is None else settings.rewards
        ),
    )
    return override_env_config(env_config, settings.env_overrides), train_config


def _instructions(
    method: str, settings: CompareSettings, env_config: Any, cache: dict[str, Any]
) -> dict[str, Instruction]:
    """Both legs' instructions of ``method`` (built once per comparison)."""
    if method not in cache:
        from learning.env import make_env

        one = dataclasses.replace(env_config, num_envs=1)  # instructions need no batch
        env = make_env(settings.spec, one, method, design_step_height=settings.design_step_height)
        cache[method] = env.instructions
    return dict(cache[method])


def _differing(saved: dict[str, Any], wanted: dict[str, Any]) -> tuple[dict, dict]:
    """The top-level entries of ``wanted`` that ``saved`` differs in: (saved's, wanted's)."""
    keys = [k for k in wanted if saved.get(k) != wanted[k]]
    return {k: saved.get(k) for k in keys}, {k: wanted[k] for k in keys}


def _check_run_matches(run_dir: Path, plan: RunPlan, settings: CompareSettings) -> None:
    """Refuse an existing run directory made with other settings than this comparison's."""
    saved = load_run_folder(run_dir)
    record, left, saved_spec = saved.record, saved.instructions["L"], saved.spec
    checks: list[tuple[str, Any, Any]] = [
        ("--robot/--set", saved_spec.name, settings.spec.name),
        ("variant", record["train"]["variant"], plan.variant),
        ("seed", record["train"]["seed"], plan.seed),
        ("--envs", record["env"]["num_envs"], settings.envs),
        ("instruction", left.method, plan.instruction),
        ("--design-step", left.step.height, settings.design_step_height),
        ("--k-ff", record["train"]["k_ff_schedule"], settings.k_ff_schedule),
        ("--anneal-iterations", record["train"]["anneal_iterations"], settings.anneal_iterations),
        ("--terrain", tuple(record["env"]["terrain"]["weights"]), settings.terrain_weights),
        ("--init-from", record.get("init_from"), settings.init_from),
    ]
    saved_env = saved.env_config
    wanted_env = new_run_configs(plan, settings)[0]
    if saved_env != wanted_env:
        env_diff = _differing(dataclasses.asdict(saved_env), dataclasses.asdict(wanted_env))
        checks.append(("--env/--reward", *env_diff))
    if saved_spec != settings.spec and saved_spec.name == settings.spec.name:
        checks[0] = ("--set", *_differing(saved_spec.to_dict(), settings.spec.to_dict()))
    for name, saved, wanted in checks:
        if saved != wanted:
            raise InvalidValueError(
                "--out",
                str(run_dir),
                f"a run made with {name} {wanted} (it has {saved})",
                "use another --out, or the settings that run was made with",
            )


def _progress_done(run_dir: Path, budget: Budget) -> tuple[int, float]:
    """Iterations in the checkpoint and the TensorBoard training time [min] of a run."""
    iterations = int(load_checkpoint(run_dir / CHECKPOINT)["iter"]) + 1
    minutes = train_time_s(run_dir / "tb") / 60 if budget.minutes is not None else 0.0
    return iterations, minutes


def _remaining(run_dir: Path, budget: Budget) -> tuple[int | None, float | None]:
    """``(iterations, minutes)`` still to train (both ``None``: the budget is spent)."""
    iterations, minutes = _progress_done(run_dir, budget)
    if budget.iterations is not None:
        left = budget.iterations - iterations
        return (left, None) if left > 0 else (None, None)
    assert budget.minutes is not None
    left_min = budget.minutes - minutes
    return (None, left_min) if left_min > 0 else (None, None)


def check_existing_run(run_dir: Path, plan: RunPlan, settings: CompareSettings) -> None:
    """Refuse a run directory with a checkpoint that this comparison cannot use.

    Raises:
        InvalidValueError: It was made with other settings, or it finished another budget and
            already holds all of this one or more (training it on would break the equal
            budget; a larger iteration budget resumes it instead).
    """
    _check_run_matches(run_dir, plan, settings)
    marker = read_json_object(run_dir / MARKER)
    if marker is None or marker.get("budget") == settings.budget.to_dict():
        return
    if _remaining(run_dir, settings.budget) == (None, None):
        budget = settings.budget
        flag = "--iterations" if budget.iterations is not None else "--minutes"
        value = budget.iterations if budget.iterations is not None else budget.minutes
        raise InvalidValueError(
            flag,
            value,
            f"the budget {run_dir} finished ({Budget(**marker['budget']).label()}) or more",
            "use another --out for a smaller budget",
        )


def ensure_trained(
    plan: RunPlan,
    settings: CompareSettings,
    runs_dir: Path,
    cache: dict[str, Any] | None = None,
    log: Log = log_to_stderr,
) -> dict[str, Any]:
    """Train, resume or reuse one run until it has finished the budget; return its marker.

    * marker with this budget: reused as it is;
    * checkpoint, no marker (interrupted) or a marker of a smaller iteration budget: resumed
      (``resume=True``) for the rest of the budget;
    * nothing, or only the files of a start that never reached a checkpoint: trained anew.

    Returns:
        The marker: ``budget``, ``iterations``, ``samples``, ``wall_clock_s`` (sum of the
        training calls that completed), ``sessions`` (their ``train`` summaries), ``status``
        of this call (``trained``, ``resumed``, ``reused``).

    Raises:
        InvalidValueError: The run directory was made with other settings, or it holds more
            training than the budget (an equal budget could not be kept).
    """
    from learning.train import train

    cache = {} if cache is None else cache
    run_dir = Path(runs_dir) / plan.name
    marker_path = run_dir / MARKER
    marker = read_json_object(marker_path)
    has_checkpoint = (run_dir / CHECKPOINT).is_file()
    if marker is not None and has_checkpoint and marker.get("budget") == settings.budget.to_dict():
        check_existing_run(run_dir, plan, settings)
        log(f"compare: {plan.name}: reusing the finished run ({settings.budget.label()})")
        return {**marker, "status": "reused"}
    sessions: list[dict[str, Any]] = list(marker.get("sessions", [])) if marker else []
    if has_checkpoint:
        check_existing_run(run_dir, plan, settings)
        iterations, minutes = _remaining(run_dir, settings.budget)
        status = "resumed"
        saved = load_run_folder(run_dir)
        env_config, train_config = saved.env_config, saved.train_config
        instructions = dict(saved.instructions)
    else:
        if run_dir.exists() and any(run_dir.iterdir()):
            entries = {p.name for p in run_dir.iterdir()}
            if not entries <= _START_FILES:
                raise InvalidValueError(
                    "--out",
                    str(run_dir),
                    "a run directory of ctbc compare (or none)",
                    "move it away or use another --out",
                )
            log(f"compare: {plan.name}: no checkpoint yet, starting it again")
            shutil.rmtree(run_dir)
        status = "trained"
        iterations, minutes = settings.budget.iterations, settings.budget.minutes
        env_config, train_config = new_run_configs(plan, settings)
        instructions = _instructions(plan.instruction, settings, env_config, cache)
    if iterations is not None or minutes is not None:
        left = Budget(iterations, None if iterations is not None else minutes).label()
        verb = {"trained": "training", "resumed": "resuming"}[status]
        log(f"compare: {plan.name}: {verb} for {left}")
        summary = train(
            settings.spec,
            env_config,
            train_config,
            instructions,
            run_dir,
            iterations=iterations,
            minutes=minutes,
            resume=status == "resumed",
            init_from=(
                Path(settings.init_from)
                if status == "trained" and settings.init_from is not None
                else None
            ),
            progress=settings.progress,
        )
        sessions.append(summary)
    else:  # interrupted after its last checkpoint: nothing left to train
        log(f"compare: {plan.name}: the checkpoint has the whole budget, marking it finished")
        status = "reused"
    done = int(_progress_done(run_dir, settings.budget)[0])
    marker = {
        "run": plan.name,
        "group": plan.group,
        "instruction": plan.instruction,
        "variant": plan.variant,
        "seed": plan.seed,
        "budget": settings.budget.to_dict(),
        "finished": True,
        "iterations": done,
        "samples": done * train_config.num_steps_per_env * env_config.num_envs,
        "wall_clock_s": round(sum(float(s["wall_clock_s"]) for s in sessions), 1),
        "sessions": sessions,
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    write_json_atomic(marker_path, marker)
    return {**marker, "status": status}


def evaluate_run(
    run_dir: Path, settings: CompareSettings, log: Log = log_to_stderr
) -> dict[str, Any]:
    """The paper protocol on a run's checkpoint, cached in ``run_dir/compare_eval.json``.

    The cache is used when its checkpoint iteration, heights, protocol and seed are this call's.
    """
    from learning.evaluation import evaluate, load_policy

    policy = load_policy(run_dir)
    protocol = settings.protocol()
    key = {
        "iteration": policy.iteration,
        "heights_m": list(settings.heights),
        "protocol": dataclasses.asdict(protocol),
        # The DR it resolves to: a library default that changes (a restitution gate) re-evaluates.
        "randomization": dataclasses.asdict(protocol.randomization_config()),
        "seed": settings.eval_seed,
    }
    key = json.loads(json.dumps(key))  # as the cache file holds it (tuples become lists)
    cache_path = Path(run_dir) / EVAL_CACHE
    cached = read_json_object(cache_path)
    if cached is not None and cached.get("key") == key:
        return dict(cached["result"])
    log(f"compare: {Path(run_dir).name}: evaluating ({protocol.envs} envs per height)")
    # As the cache returns it, so a first evaluation and a cached one are equal.
    result = evaluate(policy, settings.heights, protocol, settings.eval_seed)
    result = json.loads(json.dumps(result))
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


# --- the comparison ---------------------------------------------------------------------------


def _run_entry(
    plan: RunPlan, settings: CompareSettings, runs_dir: Path, cache: dict[str, Any], log: Log
) -> dict[str, Any]:
    """Train (or reuse) one run and evaluate it: its entry in the report's ``runs``."""
    marker = ensure_trained(plan, settings, runs_dir, cache, log)
    run_dir = runs_dir / plan.name
    result = evaluate_run(run_dir, settings, log)
    scalars = _scalars(run_dir / "tb")
    steps, levels = _curve(scalars)
    return {
        "name": plan.name,
        "group": plan.group,
        "instruction": plan.instruction,
        "variant": plan.variant,
        "seed": plan.seed,
        "run_dir": str(run_dir),
        "status": marker["status"],
        "iterations": marker["iterations"],
        "samples": marker["samples"],
        "wall_clock_s": marker["wall_clock_s"],
        "train_time_s": round(_time_s(scalars), 1),
        "final_level": levels[-1] if levels else None,
        "curve": {"iteration": steps, "level": levels},
        "eval_iteration": result["iteration"],
        "k_ff": result["k_ff"],
        "success": result["rows"],
    }


def _group_summary(runs: list[dict[str, Any]], heights: Sequence[float]) -> dict[str, Any]:
    """One group's runs (its seeds) summed up: mean success per height, final levels."""
    rates = np.array([[row["rate"] for row in r["success"]] for r in runs])
    finals = [r["final_level"] for r in runs if r["final_level"] is not None]
    return {
        "heights_m": list(heights),
        "mean_success_rate": [round(float(v), 4) for v in rates.mean(axis=0)],
        "per_seed_success_rate": {str(r["seed"]): [x["rate"] for x in r["success"]] for r in runs},
        "successes": int(sum(x["successes"] for r in runs for x in r["success"])),
        "final_level_mean": float(np.mean(finals)) if finals else None,
        "final_level_std": float(np.std(finals)) if finals else None,
    }


def run_comparison(
    kind: str,
    settings: CompareSettings,
    out_dir: Path,
    instruction: str = "optimized",
    command: str = "",
    log: Log = log_to_stderr,
) -> dict[str, Any]:
    """Train (or reuse) every run, evaluate them, read their curves; return the report.

    Args:
        kind: ``instructions`` or ``ablations``.
        settings: What every run shares.
        out_dir: The comparison folder (runs go to ``out_dir/runs``).
        instruction: The ablations' instruction.
        command: The command line, recorded in the report.
        log: Progress messages (stderr by default).

    Returns:
        JSON-ready report: settings, ``runs`` (one entry per run: training figures, the terrain
        curve, the protocol rows), ``groups`` (per group: mean success per height, per-seed
        rates, final levels), ``paper`` (ablations) or ``jig`` (instructions).
    """
    plans = plans_for(kind, settings.seeds, instruction)
    runs_dir = Path(out_dir) / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    cache: dict[str, Any] = {}
    for plan in plans:  # refuse unusable runs before training any
        if (runs_dir / plan.name / CHECKPOINT).is_file():
            check_existing_run(runs_dir / plan.name, plan, settings)
    runs = [_run_entry(plan, settings, runs_dir, cache, log) for plan in plans]
    groups = {
        group: _group_summary([r for r in runs if r["group"] == group], settings.heights)
        for group in dict.fromkeys(p.group for p in plans)
    }
    protocol = settings.protocol()
    report: dict[str, Any] = {
        "kind": kind,
        "robot": settings.spec.name,
        "spec": settings.spec.to_dict(),
        "seeds": list(settings.seeds),
        "budget": settings.budget.to_dict(),
        "envs": settings.envs,
        "heights_m": list(settings.heights),
        "protocol": dataclasses.asdict(protocol),
        "eval_seed": settings.eval_seed,
        "design_step_height_m": settings.design_step_height,
        "k_ff_schedule": settings.k_ff_schedule,
        "anneal_iterations": settings.anneal_iterations,
        "terrain_weights": list(settings.terrain_weights),
        "init_from": settings.init_from,
        "reward_overrides": list(settings.reward_overrides),
        "env_overrides": list(settings.env_overrides),
        "instruction": instruction if kind == "ablations" else None,
        "runs": runs,
        "groups": groups,
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": platform.machine(),
        "command": command,
    }
    if kind == "ablations":
        report["paper"] = {
            "source": PAPER_TABLE_SOURCE,
            "heights_m": list(PAPER_HEIGHTS),
            "success_percent": {k: list(v) for k, v in PAPER_ABLATION_ROWS.items()},
        }
    else:
        log("compare: jig check of optimized vs cosine")
        from ctbc_hybrid.jig_compare import compare_methods

        report["jig"] = compare_methods(
            settings.spec,
            settings.heights,
            methods=("optimized", "cosine"),
            tread=protocol.tread,
            speed=protocol.speed,
        )
    return report


# --- tables and figure ------------------------------------------------------------------------


def _cm(height: float) -> str:
    return f"{100 * height:g} cm"


def _paper_value(variant: str, height: float) -> str:
    for h, value in zip(PAPER_HEIGHTS, PAPER_ABLATION_ROWS[variant], strict=True):
        if abs(h - height) < 1e-6:
            return str(value)
    return "-"


def _group_label(report: dict[str, Any], group: str) -> str:
    return VARIANT_LABELS.get(group, group) if report["kind"] == "ablations" else group


def success_table(report: dict[str, Any]) -> str:
    """Success rate per group and height: mean over seeds, per-seed counts in brackets.

    Ablations get the paper's row of each variant under ours.
    """
    heights = report["heights_m"]
    lines = [
        "| | " + " | ".join(_cm(h) for h in heights) + " |",
        "|---" * (len(heights) + 1) + "|",
    ]
    for group, summary in report["groups"].items():
        mine = [r for r in report["runs"] if r["group"] == group]
        cells = []
        for i, mean in enumerate(summary["mean_success_rate"]):
            seeds = ", ".join(
                f"s{r['seed']} {r['success'][i]['successes']}/{r['success'][i]['envs']}"
                for r in mine
            )
            cells.append(f"{100 * mean:.0f} ({seeds})")
        ours = " (ours)" if report["kind"] == "ablations" else ""
        lines.append(f"| {_group_label(report, group)}{ours} | " + " | ".join(cells) + " |")
        if report["kind"] == "ablations":
            paper = [_paper_value(group, h) for h in heights]
            lines.append(f"| {_group_label(report, group)} (paper) | " + " | ".join(paper) + " |")
    return "\n".join(lines) + "\n"


def runs_table(report: dict[str, Any]) -> str:
    """Training figures per run."""
    lines = [
        "| run | status | iterations | samples | wall-clock [s] | train time (TB) [s] "
        "| final terrain level | k_ff at eval |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in report["runs"]:
        level = "-" if r["final_level"] is None else f"{r['final_level']:.3f}"
        lines.append(
            f"| {r['name']} | {r['status']} | {r['iterations']} | {r['samples']} | "
            f"{r['wall_clock_s']} | {r['train_time_s']} | {level} | {r['k_ff']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def _jig_cell(entry: dict[str, Any]) -> str:
    if "error" in entry:
        return "infeasible" if "feasible" in entry["error"] else "error"
    result = entry["result"]
    if result["cleared"]:
        return "yes"
    if not result["triggered"]:
        return "no (no trigger)"
    if result["max_riser_force"] > 20.0:
        return f"no (riser {result['max_riser_force']:.0f} N)"
    return "no (off tread)"


def jig_table(jig: dict[str, Any], heights: Sequence[float]) -> str:
    """Jig result per method and height (``yes``: the wheel lands on the tread cleanly)."""
    lines = [
        "| method | " + " | ".join(_cm(h) for h in heights) + " | highest cleared |",
        "|---" * (len(heights) + 2) + "|",
    ]
    for method, report in jig["methods"].items():
        cells = [_jig_cell(entry) for entry in report["results"]]
        top = report["highest_cleared"]
        lines.append(
            f"| {method} | " + " | ".join(cells) + f" | {'-' if top is None else _cm(top)} |"
        )
    return "\n".join(lines) + "\n"


def markdown(report: dict[str, Any]) -> str:
    """The comparison's Markdown: success table, training table, and paper rows or the jig."""
    protocol = report["protocol"]
    budget = Budget(**report["budget"]).label()
    seeds = ",".join(str(s) for s in report["seeds"])
    if report["kind"] == "instructions":
        title = "Instructions: cosine vs optimized (variant ctbc)"
    else:
        title = f"Ablations (instruction: {report['instruction']})"
    lines = [
        f"## {title}",
        "",
        f"Robot `{report['robot']}`, seeds {seeds}, {budget} per run, {report['envs']} envs, "
        f"terrain weights {report['terrain_weights']}, k_ff {report['k_ff_schedule']} "
        f"(N_ann {report['anneal_iterations']}); {report['date']}.",
        "",
        f"Success rate (%), protocol `{protocol['name']}`: {protocol['envs']} envs per height, "
        f"DR {'on' if protocol['randomization'] else 'off'}, {protocol['step_count']} steps, "
        f"tread {protocol['tread']:g} m, {protocol['speed']:g} m/s, {protocol['time_limit']:g} s; "
        "mean over seeds, per seed successes/envs in brackets.",
        "",
        success_table(report),
    ]
    if report["kind"] == "ablations":
        lines += [
            f"Paper rows: {report['paper']['source']}; 100 envs, 3 seeds, 80 000 iterations "
            "('-': height not in the paper).",
            "",
        ]
    lines += ["Training per run.", "", runs_table(report)]
    if "jig" in report:
        jig = report["jig"]
        lines += [
            f"Jig (instruction alone, planned per height; leg {jig['leg']}, "
            f"{jig['speed_m_s']:g} m/s, tread {jig['tread_m']:g} m, margin {jig['margin_m']:g} m, "
            f"trigger {jig['trigger_threshold_n']:g} N; as `ctbc jig compare`).",
            "",
            jig_table(jig, report["heights_m"]),
        ]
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


def plot(report: dict[str, Any], path: Path) -> None:
    """Terrain level vs iteration (mean and ±std over seeds per group) beside success vs height.

    Written through a temporary file and a rename.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax_success) = plt.subplots(1, 2, figsize=(11, 4.2))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    heights = 100 * np.array(report["heights_m"])
    width = 0.8 * float(np.min(np.diff(heights))) if len(heights) > 1 else 1.0
    groups = list(report["groups"])
    for k, group in enumerate(groups):
        color = colors[k % len(colors)]
        label = _group_label(report, group)
        curves = [
            dict(zip(r["curve"]["iteration"], r["curve"]["level"], strict=True))
            for r in report["runs"]
            if r["group"] == group
        ]
        steps, mean, std = seed_band(curves)
        if steps:
            ax.plot(steps, mean, color=color, label=f"{label} (n={len(curves)})")
            if len(curves) > 1:
                ax.fill_between(steps, mean - std, mean + std, color=color, alpha=0.25, lw=0)
            if len(steps) == 1:
                ax.plot(steps, mean, "o", color=color)
        for c in curves:  # a seed's iterations beyond the band (a wall-clock budget's spread)
            tail = sorted(s for s in c if not steps or s >= steps[-1])
            if len(tail) > 1:
                ax.plot(tail, [c[s] for s in tail], color=color, lw=0.8, ls="--", alpha=0.8)
        offset = (k - (len(groups) - 1) / 2) * width / max(len(groups), 1)
        mean_rate = 100 * np.array(report["groups"][group]["mean_success_rate"])
        ax_success.bar(heights + offset, mean_rate, width / max(len(groups), 1), color=color)
        for rates in report["groups"][group]["per_seed_success_rate"].values():
            ax_success.plot(heights + offset, 100 * np.array(rates), ".", color="k", ms=4)
    ax.set_xlabel("iteration")
    ax.set_ylabel("terrain level (mean over envs)")
    ax.set_title("terrain level vs iteration (mean ± std over seeds; dashed: one seed)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax_success.set_xlabel("step height [cm]")
    ax_success.set_ylabel("success rate [%]")
    ax_success.set_ylim(0, 105)
    ax_success.set_xticks(heights)
    ax_success.set_title(f"success ({report['protocol']['envs']} envs; dots: seeds)")
    ax_success.grid(alpha=0.3, axis="y")
    fig.suptitle(
        f"{report['robot']}: compare {report['kind']}, {Budget(**report['budget']).label()} per run"
    )
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=120)
    plt.close(fig)


def write_outputs(report: dict[str, Any], out_dir: Path) -> dict[str, Path]:
    """Write ``compare_<kind>.{json,md,png}`` (each through a rename); return the paths."""
    paths = output_paths(out_dir, report["kind"])
    write_json_atomic(paths["json"], report)
    write_text_atomic(paths["md"], markdown(report))
    plot(report, paths["png"])
    return paths
