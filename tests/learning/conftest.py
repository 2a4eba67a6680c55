"""Fixtures shared by the learning tests."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def hkw_run(tmp_path_factory) -> Path:
    """A hip-knee-wheel run: Tron1 without abduction joints (``RobotSpec.without_abad``)
    started from the shipped ``tron1-flat`` (``learning.layout_transfer``) and trained for one
    iteration (4 envs x 4 steps, estimator on, a checkpoint saved).

    Made once for test_layout_transfer.py (the run loads as a 6-joint policy) and
    test_hip_knee_wheel_deploy.py (its export, deploy contract and deploy runner); the tests
    only read it.
    """
    import torch

    from learning.env import make_env
    from learning.env_config import EnvConfig
    from learning.policies import policy_dir
    from learning.train import TrainConfig, train
    from models.presets import tron1

    spec = tron1().without_abad()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    run = tmp_path_factory.mktemp("hkw") / "run"
    config = EnvConfig(num_envs=4)
    env = make_env(spec, config, "cosine")
    train_config = TrainConfig(num_steps_per_env=4, save_interval=1)
    try:
        train(
            spec, config, train_config, env.instructions, run, iterations=1, progress=False,
            init_from=policy_dir("tron1-flat"),
        )  # fmt: skip
    finally:
        torch.set_num_threads(threads)
    return run
