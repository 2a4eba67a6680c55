"""``ctbc bench train``'s update breakdown and its ``--cfg`` settings (a tiny batch)."""

from __future__ import annotations

from ctbc_hybrid.cli import main


def test_bench_train_splits_the_iteration_into_collection_ppo_and_estimator(
    bench_train_report,
) -> None:
    report = bench_train_report  # tests/cli/conftest.py: BENCH_TRAIN_ARGV, run once
    assert report["num_learning_epochs"] == 1 and report["cfg"] == ["train.num_learning_epochs=1"]
    # The estimator's minibatches are part of the update, the update part of the iteration.
    assert 0 < report["estimator_update_s"] < report["update_s"] < report["iteration_s"]
    share = report["update_s"] / report["iteration_s"]
    assert abs(report["update_share"] - share) < 2e-3


def test_bench_train_refuses_a_setting_it_does_not_take(capsys) -> None:
    argv = ["bench", "train", "--envs", "4", "--iterations", "1", "--repeats", "1"]
    assert main([*argv, "--cfg", "instruction.source=cosine"]) == 2
    err = capsys.readouterr().err
    assert "--cfg" in err and "instruction.source" in err and len(err.strip().splitlines()) == 1
    assert main([*argv, "--cfg", "train.no_such_field=1"]) == 2
    assert "no_such_field" in capsys.readouterr().err
