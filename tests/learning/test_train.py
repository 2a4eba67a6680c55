"""Training smoke tests through the real CLI: a tiny budget, finite weights, a resumable run."""

from __future__ import annotations

import json

import torch

from ctbc_hybrid.cli import main
from learning.train import CHECKPOINT, load_checkpoint


def test_train_writes_a_resumable_weights_only_checkpoint(tmp_path, capsys) -> None:
    run = tmp_path / "run"
    argv = ["train", "--iterations", "2", "--envs", "16", "--out", str(run), "--no-progress"]
    assert main([*argv, "--ppo", "desired_kl=0.004", "--ppo", "num_mini_batches=2"]) == 0
    out = capsys.readouterr().out
    summary = json.loads(out[out.index("{") :])
    assert summary["iterations"] == 2 and summary["samples"] == 2 * 24 * 16
    state = load_checkpoint(run / CHECKPOINT)
    assert state["iter"] == 1
    for name, tensor in state["actor_state_dict"].items():
        assert torch.isfinite(tensor).all(), name
    config = json.loads((run / "config.json").read_text())
    assert config["train"]["variant"] == "ctbc" and config["robot"]["name"] == "tron1"
    # --ppo settings are the run's (and --resume keeps them).
    assert config["train"]["desired_kl"] == 0.004 and config["train"]["num_mini_batches"] == 2
    assert (run / "instructions" / "L.json").is_file()
    # The same run directory is refused without --resume, and --resume continues it.
    assert main(argv) == 2
    assert main([*argv[:2], "1", *argv[3:], "--resume"]) == 0
    assert load_checkpoint(run / CHECKPOINT)["iter"] == 2


def test_wilson_interval_on_hand_computed_cases() -> None:
    from learning.evaluation import wilson_interval

    # 98/100: p = 0.98, z = 1.96: centre (0.98 + 0.019208) / 1.038416 = 0.962252,
    # half = 1.96 sqrt(0.000196 + 0.00009604) / 1.038416 = 0.032254 -> [0.930, 0.9945].
    lo, hi = wilson_interval(98, 100)
    assert abs(lo - 0.92999) < 1e-4 and abs(hi - 0.99451) < 1e-4
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0


def test_eval_runs_the_paper_protocol_on_a_run(tmp_path, capsys) -> None:
    run = tmp_path / "run"
    assert (
        main(["train", "--iterations", "1", "--envs", "8", "--out", str(run), "--no-progress"]) == 0
    )
    capsys.readouterr()
    out_json = tmp_path / "eval.json"
    argv = [
        "eval",
        "--policy",
        str(run),
        "--heights",
        "0.08,0.10",
        "--envs",
        "4",
        "--json",
        str(out_json),
    ]
    assert main(argv) == 0
    table = capsys.readouterr().out
    assert "8 cm" in table and "10 cm" in table
    result = json.loads(out_json.read_text())
    assert [r["envs"] for r in result["rows"]] == [4, 4]
    assert result["protocol"]["name"] == "paper" and result["protocol"]["tread"] == 0.30
    for row in result["rows"]:
        assert 0 <= row["successes"] <= 4 and row["ci95"][0] <= row["rate"] <= row["ci95"][1]


def test_init_from_starts_a_new_run_from_another_runs_weights(tmp_path, capsys) -> None:
    flat = tmp_path / "flat"
    common = ["--iterations", "1", "--envs", "8", "--no-progress"]
    assert main(["train", "--terrain", "flat", *common, "--out", str(flat)]) == 0
    stairs = tmp_path / "stairs"
    argv = ["train", "--terrain", "stairs", *common, "--out", str(stairs)]
    assert main([*argv, "--init-from", str(flat)]) == 0
    capsys.readouterr()
    source = load_checkpoint(flat / CHECKPOINT)
    state = load_checkpoint(stairs / CHECKPOINT)
    assert state["iter"] == 0  # a new run, counted from 0
    # One PPO update moved the weights away from the source's, but by an update, not a re-init.
    name = next(iter(source["actor_state_dict"]))
    diff = (state["actor_state_dict"][name] - source["actor_state_dict"][name]).abs().max()
    assert 0 < float(diff) < 0.1
    config = json.loads((stairs / "config.json").read_text())
    assert config["init_from"] == str(flat)
    assert config["env"]["terrain"]["weights"] == [1.0, 0.0, 0.0, 0.0]
    # A missing source is refused (exit 2) before anything is written.
    assert main([*argv[:-1], str(tmp_path / "x"), "--init-from", str(tmp_path / "nope")]) == 2


def test_snapshots_are_kept_and_evaluation_loads_one(tmp_path) -> None:
    import pytest

    from learning.env import make_env
    from learning.env_config import EnvConfig
    from learning.evaluation import load_policy
    from learning.terrain_batch import TerrainConfig
    from learning.train import TrainConfig, snapshot_path, train
    from models.errors import InvalidValueError
    from models.presets import get_robot

    spec = get_robot("tron1")
    env_config = EnvConfig(num_envs=8, terrain=TerrainConfig.only("flat"))
    instructions = make_env(spec, env_config, "cosine").instructions
    config = TrainConfig(num_steps_per_env=4, save_interval=1, snapshot_interval=2)
    run = tmp_path / "run"
    train(spec, env_config, config, instructions, run, iterations=5, progress=False)
    kept = sorted(p.name for p in (run / "snapshots").iterdir())
    assert kept == ["model_000002.pt", "model_000004.pt"]
    assert load_checkpoint(snapshot_path(run, 2))["iter"] == 2
    assert load_policy(run, 2).iteration == 2 and load_policy(run).iteration == 4
    with pytest.raises(InvalidValueError, match=r"\[2, 4\]"):
        load_policy(run, 3)
    with pytest.raises(InvalidValueError, match="snapshot_interval"):
        TrainConfig(save_interval=20, snapshot_interval=30)
    # Training wall-clock travels with each checkpoint and grows with the iteration.
    seconds = [load_policy(run, 2).train_seconds, load_policy(run).train_seconds]
    assert seconds[0] is not None and 0 < seconds[0] < seconds[1]
    # ctbc eval --snapshots: one row per kept snapshot and the latest checkpoint.
    out = tmp_path / "snap.json"
    argv = ["eval", "--policy", str(run), "--snapshots", "--heights", "0.08", "--envs", "2"]
    assert main([*argv, "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["snapshots"]
    assert [r["iteration"] for r in rows] == [2, 4]
    assert all(r["rows"][0]["envs"] == 2 and r["train_seconds"] > 0 for r in rows)


def test_the_update_runs_on_its_threads_and_rollouts_go_back_to_one() -> None:
    import pytest

    from learning.train import TrainConfig, _with_threads
    from models.errors import InvalidValueError

    seen: list[int] = []

    def update() -> dict[str, float]:
        seen.append(torch.get_num_threads())
        raise RuntimeError("boom")

    torch.set_num_threads(1)
    with pytest.raises(RuntimeError):
        _with_threads(update, 2)()
    assert seen == [2] and torch.get_num_threads() == 1
    with pytest.raises(InvalidValueError, match="update_threads"):
        TrainConfig(update_threads=0)


def test_terrain_levels_are_checkpointed_resumed_and_carried_by_init_levels(tmp_path, capsys):
    import numpy as np

    common = ["--terrain", "stairs", "--envs", "16", "--no-progress"]
    source = tmp_path / "source"
    spread = ["--env", "terrain.max_init_level=9", "--env", "terrain.num_levels=10"]
    assert main(["train", *common, *spread, "--iterations", "1", "--out", str(source)]) == 0
    levels = load_checkpoint(source / CHECKPOINT)["terrain_level"].numpy()
    assert levels.shape == (16,) and levels.max() > 2  # spread over levels 0-9
    # Resumed, the run goes on from its levels (one episode end moves a level by at most 1).
    assert main(["train", *common, "--iterations", "1", "--out", str(source), "--resume"]) == 0
    resumed = load_checkpoint(source / CHECKPOINT)["terrain_level"].numpy()
    assert np.abs(resumed - levels).max() <= 1
    # A new run with --init-levels starts where the source is, not at level 0.
    carried = tmp_path / "carried"
    argv = ["train", *common, "--env", "terrain.num_levels=10", "--iterations", "1"]
    assert main([*argv, "--init-from", str(source), "--init-levels", "--out", str(carried)]) == 0
    start = load_checkpoint(carried / CHECKPOINT)["terrain_level"].numpy()
    assert np.abs(start - resumed).max() <= 1 and start.mean() > 1.5
    assert json.loads((carried / "config.json").read_text())["init_levels"] is True
    capsys.readouterr()
    # Another number of envs cannot take the source's levels: one line, exit 2, nothing written.
    wrong = ["train", "--terrain", "stairs", "--envs", "8", "--no-progress", "--iterations", "1"]
    other = tmp_path / "other"
    assert main([*wrong, "--init-from", str(source), "--init-levels", "--out", str(other)]) == 2
    err = capsys.readouterr().err
    assert "--init-levels" in err and "16 envs" in err and not other.exists()
    assert main([*wrong, "--init-levels", "--out", str(other)]) == 2
