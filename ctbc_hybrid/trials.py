"""Trials of a study: ordinary resumable recipe runs, placed by Ray or run one after another.

A :class:`Trial` is one ``ctbc train --recipe`` run in its own folder (a recipe, a seed, an arm,
how far, what it may take over from another run). :func:`run_trials` runs a list of them and
returns, per trial, its provenance or its error: one trial that fails does not stop the others.

Backends:

- ``local``: in this process, one after another (no extra dependency).
- ``ray`` (``pip install -e ".[sweep]"``): each trial a Ray task declaring ``cpus_per_trial``
  CPUs, on this machine (``ray.init()``: as many at once as its CPUs allow) or on an existing
  cluster (``address``). Ray only places trials and gathers results: a trial writes its run
  folder where its ``out`` says (on a cluster, a path every node shares), and a trial whose
  worker died is run again by Ray, and resumes from its last checkpoint, as a rerun of the
  whole command does.
- ``auto``: ``ray`` when a cluster address is given or Ray is installed, else ``local``.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from models.errors import InvalidValueError

BACKENDS = ("auto", "local", "ray")
#: Times Ray runs a trial again after its worker process died.
RAY_RETRIES = 3

Log = Callable[[str], None]


@dataclass(frozen=True)
class Trial:
    """One recipe run of a study.

    Attributes:
        name: The trial's name (its folder's), e.g. ``no-ff-s1``.
        recipe: The recipe file's path.
        out: The run folder; resumed when it holds a run already.
        seed: Training seed.
        arm: The recipe's arm (``[compare]``), None for the recipe itself.
        until: Last stage to train (None: all).
        budget_scale: The recipe's budget scale.
        reuse: A run whose finished stages this one takes over while they match.
        extra: ``--cfg`` assignments for every stage (recorded by the run).
    """

    name: str
    recipe: str
    out: str
    seed: int
    arm: str | None = None
    until: str | None = None
    budget_scale: float = 1.0
    reuse: str | None = None
    extra: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return dataclasses.asdict(self)


def run_trial(trial: Trial) -> dict[str, Any]:
    """Run (or resume) one trial here; returns the run's provenance.

    Its messages go to ``<out>.log`` beside the run folder (appended), so a trial's story
    survives whichever worker ran it.
    """
    from learning.recipe import load_recipe
    from learning.recipe_run import RECORD, run_recipe

    out = Path(trial.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    log_path = out.parent / f"{out.name}.log"

    def log(message: str) -> None:
        with log_path.open("a") as f:
            f.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S')} {message}\n")

    resume = (out / RECORD).is_file()
    log(f"trial {trial.name}: {'resuming' if resume else 'starting'} {trial.to_dict()}")
    provenance = run_recipe(
        load_recipe(trial.recipe),
        out,
        seed=None if resume else trial.seed,
        resume=resume,
        until=trial.until,
        budget_scale=None if resume else trial.budget_scale,
        extra=trial.extra,
        progress=False,
        reuse=None if trial.reuse is None else Path(trial.reuse),
        arm=trial.arm,
        log=log,
    )
    log(f"trial {trial.name}: done, {provenance['env_steps']} env steps")
    return provenance


def ray_available() -> bool:
    """Whether Ray is installed."""
    return importlib.util.find_spec("ray") is not None


def choose_backend(backend: str, address: str | None) -> str:
    """``local`` or ``ray`` for ``backend`` (see the module docstring).

    Raises:
        InvalidValueError: An unknown backend, or ``ray`` (or an address) without Ray installed.
    """
    if backend not in BACKENDS:
        raise InvalidValueError("--backend", backend, f"one of {', '.join(BACKENDS)}")
    if backend == "local" and address is not None:
        raise InvalidValueError("--address", address, "only with Ray", "drop --backend local")
    wants_ray = backend == "ray" or address is not None
    if wants_ray and not ray_available():
        raise InvalidValueError(
            "--backend" if backend == "ray" else "--address",
            backend if backend == "ray" else address,
            "Ray installed",
            'pip install -e ".[sweep]"',
        )
    if backend == "auto":
        return "ray" if ray_available() else "local"
    return backend


def run_trials(
    trials: Sequence[Trial],
    *,
    backend: str = "auto",
    cpus_per_trial: float = 2.0,
    address: str | None = None,
    log: Log | None = None,
    runner: Callable[[Trial], dict[str, Any]] = run_trial,
) -> dict[str, dict[str, Any]]:
    """Run every trial; per trial name ``{"ok": True, "provenance": ...}`` or its error.

    Raises:
        InvalidValueError: A bad backend, ``cpus_per_trial`` <= 0, repeated trial names or
            folders, or a Ray cluster that cannot be reached (before any trial starts).
    """
    say = log or (lambda message: None)
    if not cpus_per_trial > 0:
        raise InvalidValueError("--cpus-per-trial", cpus_per_trial, "> 0", "e.g. 2")
    for what, values in (("name", [t.name for t in trials]), ("out", [t.out for t in trials])):
        if len(set(values)) != len(values):
            raise InvalidValueError(f"trial {what}", values, "distinct trials")
    chosen = choose_backend(backend, address)
    if not trials:
        return {}
    if chosen == "local":
        results = {}
        for trial in trials:
            say(f"trial {trial.name}: running here")
            results[trial.name] = _guarded(runner, trial)
            say(f"trial {trial.name}: {'done' if results[trial.name]['ok'] else 'failed'}")
        return results
    return _run_on_ray(trials, cpus_per_trial, address, say, runner)


def _guarded(runner: Callable[[Trial], dict[str, Any]], trial: Trial) -> dict[str, Any]:
    """``runner(trial)`` as a result: its provenance, or its error by name."""
    try:
        return {"ok": True, "provenance": runner(trial)}
    except Exception as exc:  # a trial's failure is its result, the others go on
        return {
            "ok": False,
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(limit=8),
        }


def _run_on_ray(
    trials: Sequence[Trial],
    cpus_per_trial: float,
    address: str | None,
    say: Log,
    runner: Callable[[Trial], dict[str, Any]],
) -> dict[str, dict[str, Any]]:
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        except Exception as exc:  # ConnectionError, RuntimeError, ValueError by Ray version
            raise InvalidValueError(
                "--address", address, "a reachable Ray cluster (ray start --head)", str(exc)
            ) from None
    try:
        task = ray.remote(num_cpus=cpus_per_trial, max_retries=RAY_RETRIES)(_guarded)
        pending = {task.remote(runner, trial): trial for trial in trials}
        say(
            f"ray: {len(trials)} trials, {cpus_per_trial:g} CPUs each, "
            f"{ray.cluster_resources().get('CPU', 0):g} CPUs in the cluster"
        )
        results: dict[str, dict[str, Any]] = {}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            trial = pending.pop(done[0])
            try:
                results[trial.name] = ray.get(done[0])
            except Exception as exc:  # the worker died more often than RAY_RETRIES
                results[trial.name] = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
            say(f"trial {trial.name}: {'done' if results[trial.name]['ok'] else 'failed'}")
        return {t.name: results[t.name] for t in trials}
    finally:
        if started_here:
            ray.shutdown()
