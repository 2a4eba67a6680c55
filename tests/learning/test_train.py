"""Training through the real CLI: the budget, checkpoints, snapshots, TensorBoard and a resume.

One small run (16 envs, 5 iterations, then resumed for 3) is shared by the module; the tests read
what it wrote and what it recorded while it ran.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from ctbc_hybrid.cli import main
from learning import train as train_module
from learning.env import ClimbEnv
from learning.run_folder import (
    CHECKPOINT,
    kept_snapshots,
    load_checkpoint,
    load_run_folder,
    snapshot_path,
)
from learning.train import TrainConfig, TrainingRunner, _with_threads
from models.errors import InvalidValueError

ENVS, STEPS = 16, 24
FIRST, MORE = 5, 3
#: Settings of the shared run: stairs with levels spread over 0-9, a short estimator history,
#: PPO settings through --ppo, a checkpoint every 2 iterations and a snapshot every 4.
SETTINGS = [
    "--terrain", "stairs", "--envs", str(ENVS), "--instruction", "cosine", "--no-progress",
    "--env", "terrain.num_levels=10", "--cfg", "train.history_length=4",
]  # fmt: skip
NEW_RUN = [
    "--env", "terrain.max_init_level=9", "--ppo", "desired_kl=0.004", "--ppo",
    "num_mini_batches=2", "--cfg", "train.save_interval=2", "--cfg", "train.snapshot_interval=4",
]  # fmt: skip


@dataclass
class Trained:
    """The shared run and what happened while it trained.

    Attributes:
        run: The run directory.
        summaries: ``ctbc train``'s printed summary of the first call and of the resume.
        writes: ``(file name, iteration)`` of every checkpoint and snapshot write, in order.
        envs_built: ClimbEnvs built by each call.
        restored: ``(levels given, env levels after)`` of each terrain-level restore.
        first_checkpoint: The checkpoint's bytes when the first call ended.
    """

    run: Path
    summaries: list[dict[str, Any]]
    writes: list[tuple[str, int]]
    envs_built: list[int]
    restored: list[tuple[np.ndarray, np.ndarray]]
    first_checkpoint: bytes


def _cli(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    return code, out.getvalue()


def _summary(stdout: str) -> dict[str, Any]:
    return dict(json.loads(stdout[stdout.index("{") :]))


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Trained:
    record = Trained(tmp_path_factory.mktemp("train") / "run", [], [], [], [], b"")
    save, build, restore = (
        train_module._write_atomically,
        ClimbEnv.__init__,
        train_module.restore_levels,
    )

    def counted_save(state: dict[str, Any], path: Path) -> None:
        record.writes.append((path.name, int(state["iter"])))
        save(state, path)

    def counted_build(self: ClimbEnv, *args: Any, **kwargs: Any) -> None:
        record.envs_built[-1] += 1
        build(self, *args, **kwargs)

    def recorded_restore(env: ClimbEnv, levels: np.ndarray) -> None:
        restore(env, levels)
        record.restored.append((np.array(levels), env.level.copy()))

    base = ["train", *SETTINGS, "--out", str(record.run)]
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(train_module, "_write_atomically", counted_save)
        patch.setattr(ClimbEnv, "__init__", counted_build)
        patch.setattr(train_module, "restore_levels", recorded_restore)
        for argv in ([*base, *NEW_RUN, "--iterations", str(FIRST)],
                     [*base, "--iterations", str(MORE), "--resume"]):  # fmt: skip
            record.envs_built.append(0)
            code, stdout = _cli(argv)
            assert code == 0
            record.summaries.append(_summary(stdout))
            if not record.first_checkpoint:
                record.first_checkpoint = (record.run / CHECKPOINT).read_bytes()
    return record


def test_the_budget_in_iterations_is_met_exactly_and_a_resume_numbers_on(trained) -> None:
    first, resumed = trained.summaries
    assert (first["iterations"], first["last_iteration"]) == (FIRST, FIRST - 1)
    assert (resumed["iterations"], resumed["last_iteration"]) == (MORE, FIRST + MORE - 1)
    assert first["samples"] == FIRST * STEPS * ENVS and resumed["samples"] == MORE * STEPS * ENVS
    assert load_checkpoint(trained.run / CHECKPOINT)["iter"] == FIRST + MORE - 1
    # rsl-rl's report of every iteration, each once: 0-4 of 5, then 5-7 of 8.
    console = (trained.run / "console.log").read_text()
    seen = [(int(a), int(b)) for a, b in re.findall(r"Learning iteration (\d+)/(\d+)", console)]
    total = FIRST + MORE
    assert seen == [(i, FIRST) for i in range(FIRST)] + [(i, total) for i in range(FIRST, total)]
    # ctbc train builds one env per call (the instructions need none).
    assert trained.envs_built == [1, 1]
    config = json.loads((trained.run / "config.json").read_text())
    assert config["train"]["desired_kl"] == 0.004 and config["train"]["num_mini_batches"] == 2
    assert config["train"]["variant"] == "ctbc" and config["robot"]["name"] == "tron1"


def test_checkpoints_are_written_once_per_interval_and_snapshots_at_theirs(trained) -> None:
    # Iterations 0-4: rsl-rl saves at 0, 2, 4 and after the last (4: not written again);
    # the resume (5-7) at 6 and after the last, 7. The snapshot at 4 is that checkpoint's state.
    assert trained.writes == [
        (CHECKPOINT, 0), (CHECKPOINT, 2), (CHECKPOINT, 4), ("model_000004.pt", 4),
        (CHECKPOINT, 6), (CHECKPOINT, 7),
    ]  # fmt: skip
    assert kept_snapshots(trained.run) == [4]
    with io.BytesIO(trained.first_checkpoint) as f:
        first = torch.load(f, weights_only=True)
    _assert_identical(load_checkpoint(snapshot_path(trained.run, 4)), first, "snapshot")
    assert not list(trained.run.glob("**/.*.tmp"))


def test_tensorboard_has_one_event_file_per_call_numbered_across_the_resume(trained) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    assert len(list((trained.run / "tb").glob("events.out.tfevents.*"))) == 2
    events = EventAccumulator(str(trained.run / "tb"), size_guidance={"scalars": 0})
    events.Reload()
    tags = events.Tags()["scalars"]
    every_iteration = [
        "Loss/surrogate", "Loss/value", "Loss/estimator", "Loss/learning_rate",
        "Policy/mean_std", "Perf/total_fps", "/terrain/level", "/curriculum/k_ff",
    ]  # fmt: skip
    for tag in every_iteration:
        assert tag in tags
        assert [e.step for e in events.Scalars(tag)] == list(range(FIRST + MORE)), tag
    assert any(tag.startswith("/reward/") for tag in tags)
    losses = [e.value for e in events.Scalars("Loss/estimator")]
    assert all(math.isfinite(v) and v >= 0 for v in losses)


def test_a_checkpoint_round_trips_bit_exactly_through_a_new_runner(trained, tmp_path) -> None:
    state = load_checkpoint(trained.run / CHECKPOINT)  # weights only, no code unpickled
    assert {"iter", "train_seconds", "terrain_level", "estimator_optimizer_state_dict"} <= set(
        state
    )
    folder = load_run_folder(trained.run)
    env = ClimbEnv(folder.spec, folder.env_config, folder.instructions)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = TrainingRunner(env, folder.train_config, tmp_path, start_iteration=8)
    runner.alg.load(state, None, strict=True)
    again = runner.alg.save()
    assert set(again) == set(state) - {"iter", "train_seconds", "terrain_level"}
    for key, value in again.items():
        _assert_identical(value, state[key], key)


def _assert_identical(a: Any, b: Any, where: str) -> None:
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b), where
    elif isinstance(a, dict):
        assert set(a) == set(b), where
        for key in a:
            _assert_identical(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_identical(x, y, f"{where}[{i}]")
    else:
        assert a == b, where


def test_terrain_levels_are_checkpointed_and_a_resume_starts_from_them(trained) -> None:
    # The first call's checkpoint, as the resume read it.
    with io.BytesIO(trained.first_checkpoint) as f:
        saved = torch.load(f, weights_only=True)["terrain_level"].numpy()
    assert saved.shape == (ENVS,) and saved.max() > 2  # spread over levels 0-9
    # The only restore is the resume's, from exactly those levels.
    [(given, after)] = trained.restored
    np.testing.assert_array_equal(given, saved)
    np.testing.assert_array_equal(after, saved)


def test_the_estimator_trains_in_every_iteration_and_on_after_the_resume(trained) -> None:
    from learning.estimator import EstimatorActor
    from learning.evaluation import load_policy

    console = (trained.run / "console.log").read_text().splitlines()
    losses = [float(line.split(":")[1]) for line in console if "Mean estimator loss" in line]
    assert len(losses) == FIRST + MORE and all(math.isfinite(v) and v >= 0 for v in losses)
    with io.BytesIO(trained.first_checkpoint) as f:
        before = torch.load(f, weights_only=True)["actor_state_dict"]["estimator.mlp.0.weight"]
    after = load_checkpoint(trained.run / CHECKPOINT)["actor_state_dict"]["estimator.mlp.0.weight"]
    assert not torch.equal(before, after)
    policy = load_policy(trained.run)
    assert isinstance(policy.actor, EstimatorActor) and policy.history_length == 4
    assert policy.iteration == FIRST + MORE - 1
    groups = policy.new_history(3).start(
        {"policy": np.zeros((3, 31), dtype=np.float32)}, np.zeros((3, 3))
    )
    assert groups["history"].shape == (3, 4 * 31)
    actions = policy.act(groups)
    assert actions.shape == (3, 8) and np.isfinite(actions).all()


def test_an_existing_run_is_refused_without_resume_and_a_resume_needs_a_run(
    trained, tmp_path, capsys
) -> None:
    before = (trained.run / CHECKPOINT).read_bytes()
    argv = ["train", *SETTINGS, "--iterations", "1"]
    assert main([*argv, "--out", str(trained.run)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main([*argv, "--out", str(tmp_path / "none"), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "config.json" in err[0]
    assert (trained.run / CHECKPOINT).read_bytes() == before


def test_init_from_starts_a_new_run_from_another_runs_weights_and_levels(
    trained, tmp_path, capsys
) -> None:
    source_bytes = (trained.run / CHECKPOINT).read_bytes()
    source = load_checkpoint(trained.run / CHECKPOINT)
    carried = tmp_path / "carried"
    argv = ["train", *SETTINGS, "--iterations", "1", "--init-from", str(trained.run)]
    restored: list[np.ndarray] = []
    restore = train_module.restore_levels
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(
            train_module,
            "restore_levels",
            lambda env, levels: (restored.append(np.array(levels)), restore(env, levels)),
        )
        code, _ = _cli([*argv, "--init-levels", "--out", str(carried)])
    assert code == 0
    state = load_checkpoint(carried / CHECKPOINT)
    assert state["iter"] == 0  # a new run, counted from 0
    # One PPO update moved the weights away from the source's, but by an update, not a re-init.
    name = next(iter(source["actor_state_dict"]))
    diff = (state["actor_state_dict"][name] - source["actor_state_dict"][name]).abs().max()
    assert 0 < float(diff) < 0.1
    # Its envs started at the source's levels, exactly.
    assert len(restored) == 1
    np.testing.assert_array_equal(restored[0], source["terrain_level"].numpy())
    config = json.loads((carried / "config.json").read_text())
    assert config["init_from"] == str(trained.run) and config["init_levels"] is True
    assert (trained.run / CHECKPOINT).read_bytes() == source_bytes  # the source is untouched
    # Another number of envs cannot take the source's levels; a missing source; --init-levels
    # alone: one line, exit 2, nothing written.
    capsys.readouterr()
    other = tmp_path / "other"
    eight = [a if a != str(ENVS) else "8" for a in argv]
    for bad, needle in (
        ([*eight, "--init-levels"], f"{ENVS} envs"),
        ([*argv[:-1], str(tmp_path / "nope")], "checkpoint"),
        ([*argv[:-2], "--init-levels"], "--init-levels"),
    ):
        assert main([*bad, "--out", str(other)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], err
        assert not other.exists()


def test_eval_runs_the_paper_protocol_on_the_run_and_on_each_snapshot(
    trained, tmp_path, capsys
) -> None:
    from learning.evaluation import load_policy, wilson_interval

    plain, snaps = tmp_path / "eval.json", tmp_path / "snap.json"
    argv = ["eval", "--policy", str(trained.run), "--heights", "0.08,0.10", "--envs", "2"]
    assert main([*argv, "--json", str(plain)]) == 0
    table = capsys.readouterr().out
    assert "8 cm" in table and "10 cm" in table
    result = json.loads(plain.read_text())
    assert result["protocol"]["name"] == "paper" and result["protocol"]["tread"] == 0.30
    for row in result["rows"]:
        assert row["envs"] == 2 and row["rate"] == row["successes"] / 2
        interval = wilson_interval(row["successes"], 2)
        assert row["ci95"] == pytest.approx(list(interval), abs=5e-4)  # rounded to 3 places
    # ctbc eval --snapshots: one row per kept snapshot and the latest checkpoint; the latest's
    # rows are the plain evaluation's (same seed), and training wall-clock grows.
    assert main([*argv, "--snapshots", "--json", str(snaps)]) == 0
    rows = json.loads(snaps.read_text())["snapshots"]
    assert [r["iteration"] for r in rows] == [4, FIRST + MORE - 1]
    assert rows[-1]["rows"] == result["rows"]
    assert 0 < rows[0]["train_seconds"] < rows[1]["train_seconds"]
    assert load_policy(trained.run, 4).iteration == 4
    with pytest.raises(InvalidValueError, match=r"\[4\]"):
        load_policy(trained.run, 3)


def test_a_wall_clock_limit_ends_the_call_after_the_iteration_that_used_it(tmp_path) -> None:
    from learning.env import build_instructions
    from learning.env_config import EnvConfig
    from learning.terrain_batch import TerrainConfig
    from learning.train import train
    from models.presets import get_robot

    spec = get_robot("tron1")
    env_config = EnvConfig(num_envs=4, terrain=TerrainConfig.only("flat"))
    config = TrainConfig(num_steps_per_env=4, save_interval=10, estimator=False)
    instructions = build_instructions(spec, env_config, "cosine")
    run = tmp_path / "run"
    summary = train(spec, env_config, config, instructions, run, minutes=1e-4, progress=False)
    # 6 ms: the first iteration takes longer, so it is the only one, and it is checkpointed.
    assert summary["iterations"] == 1 and load_checkpoint(run / CHECKPOINT)["iter"] == 0
    assert "Learning iteration 0/1" in (run / "console.log").read_text()
    with pytest.raises(InvalidValueError, match="iterations"):
        train(spec, env_config, config, instructions, tmp_path / "b", iterations=0)
    with pytest.raises(InvalidValueError, match="exactly one"):
        train(spec, env_config, config, instructions, tmp_path / "c", iterations=1, minutes=1.0)
    for endless in (float("inf"), float("nan")):  # a direct caller too, not only the CLI
        with pytest.raises(InvalidValueError, match="finite"):
            train(spec, env_config, config, instructions, tmp_path / "d", minutes=endless)
    assert not (tmp_path / "b").exists() and not (tmp_path / "c").exists()


def test_the_update_runs_on_its_threads_and_rollouts_go_back_to_one() -> None:
    seen: list[int] = []

    def update() -> dict[str, float]:
        seen.append(torch.get_num_threads())
        raise RuntimeError("boom")

    torch.set_num_threads(1)
    seconds: list[float] = []
    with pytest.raises(RuntimeError):
        _with_threads(update, 2, seconds)()
    # A failed update is timed too: the wall-clock list stays one entry per call.
    assert seen == [2] and torch.get_num_threads() == 1 and len(seconds) == 1 and seconds[0] >= 0
    with pytest.raises(InvalidValueError, match="update_threads"):
        TrainConfig(update_threads=0)
    with pytest.raises(InvalidValueError, match="snapshot_interval"):
        TrainConfig(save_interval=20, snapshot_interval=30)


def test_a_run_records_the_rewards_its_env_plays_not_none(tmp_path) -> None:
    """EnvConfig.rewards None means the robot's: config.json holds those, for R0 its own."""
    from learning.env_config import EnvConfig, env_config_from_dict
    from learning.rewards import RewardConfig
    from learning.run_folder import write_run_folder
    from learning.train import train
    from models.presets import get_robot

    class Written(Exception):
        pass

    def write_then_stop(run_dir: Path, *args: Any) -> None:
        write_run_folder(run_dir, *args)
        raise Written  # the record is all this test needs: no env, no training

    spec = get_robot("r0")
    with pytest.MonkeyPatch.context() as patch, pytest.raises(Written):
        patch.setattr(train_module, "write_run_folder", write_then_stop)
        train(spec, EnvConfig(num_envs=2), TrainConfig(), {}, tmp_path / "run", iterations=1)
    recorded = json.loads((tmp_path / "run" / "config.json").read_text())["env"]
    assert recorded["rewards"] is not None
    rewards = env_config_from_dict(recorded).rewards
    assert rewards == RewardConfig.for_robot(spec) != RewardConfig.for_robot(get_robot("tron1"))


def test_a_minutes_budget_shows_its_total_and_time_left(capsys) -> None:
    from types import SimpleNamespace

    from learning.train import _progress_bar

    env = SimpleNamespace(level=np.zeros(2), k_ff=1.0)
    with _progress_bar(True, None, "ctbc", env, minutes=0.5) as advance:  # type: ignore[arg-type]
        assert advance is not None
        advance(0)
        advance(1)
    err = capsys.readouterr().err
    # 30 s of budget, counted in seconds, with the iterations done beside it.
    assert "/30 [" in err and "it=2" in err
    with _progress_bar(True, 5, "ctbc", env) as advance:  # type: ignore[arg-type]
        assert advance is not None
        advance(0)
    assert "1/5 [" in capsys.readouterr().err
