"""Training smoke tests through the real CLI: a tiny budget, finite weights, a resumable run."""

from __future__ import annotations

import json

import torch

from ctbc_hybrid.cli import main
from learning.train import CHECKPOINT, load_checkpoint


def test_train_writes_a_resumable_weights_only_checkpoint(tmp_path, capsys) -> None:
    run = tmp_path / "run"
    argv = ["train", "--iterations", "2", "--envs", "16", "--out", str(run), "--no-progress"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    summary = json.loads(out[out.index("{") :])
    assert summary["iterations"] == 2 and summary["samples"] == 2 * 24 * 16
    state = load_checkpoint(run / CHECKPOINT)
    assert state["iter"] == 1
    for name, tensor in state["actor_state_dict"].items():
        assert torch.isfinite(tensor).all(), name
    config = json.loads((run / "config.json").read_text())
    assert config["train"]["variant"] == "ctbc" and config["robot"]["name"] == "tron1"
    assert (run / "instructions" / "L.json").is_file()
    # The same run directory is refused without --resume, and --resume continues it.
    assert main(argv) == 2
    assert main([*argv[:2], "1", *argv[3:], "--resume"]) == 0
    assert load_checkpoint(run / CHECKPOINT)["iter"] == 2
