"""Trials of a comparison: a failing trial is reported by name and the others still run."""

from __future__ import annotations

import pytest

from ctbc_hybrid.trials import Trial, choose_backend, run_trials
from models.errors import InvalidValueError


def test_a_failing_trial_does_not_stop_the_others(tmp_path) -> None:
    ran = []

    def runner(trial: Trial) -> dict:
        ran.append(trial.name)
        if trial.name == "bad":
            raise ValueError("this trial breaks")
        return {"env_steps": 1}

    trials = [Trial(n, "tron1", str(tmp_path / n), 0) for n in ("bad", "good")]
    results = run_trials(trials, backend="local", runner=runner)
    assert ran == ["bad", "good"]
    assert results["good"] == {"ok": True, "provenance": {"env_steps": 1}}
    assert not results["bad"]["ok"] and "ValueError: this trial breaks" in results["bad"]["error"]


def test_trials_are_checked_before_any_starts(tmp_path) -> None:
    def runner(trial: Trial) -> dict:
        raise AssertionError("no trial may start")

    same = [
        Trial("a", "tron1", str(tmp_path / "x"), 0),
        Trial("b", "tron1", str(tmp_path / "x"), 1),
    ]
    with pytest.raises(InvalidValueError, match="trial out"):
        run_trials(same, backend="local", runner=runner)
    with pytest.raises(InvalidValueError, match="--cpus-per-trial"):
        run_trials(same[:1], backend="local", cpus_per_trial=0, runner=runner)
    with pytest.raises(InvalidValueError, match="--backend"):
        choose_backend("slurm", None)
    with pytest.raises(InvalidValueError, match="--address"):
        choose_backend("local", "10.0.0.1:6379")
