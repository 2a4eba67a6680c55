"""A hip-knee-wheel robot's networks started from Tron1's (``learning.layout_transfer``).

The shipped ``tron1-flat`` policy cut to Tron1 without abduction joints: on observations whose
shared joints are the source's and whose dropped (abad) inputs sit at the source's running mean,
the cut actor's actions are the source's hip, knee and wheel actions, its estimate the source's,
and the cut critic's value the source's.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from rsl_rl.utils import resolve_class
from tensordict import TensorDict

from learning.estimator import HISTORY_GROUP
from learning.evaluation import load_policy, template_observations
from learning.layout_transfer import action_rows, observation_columns, transfer_checkpoint
from learning.observations import actor_layout, critic_layout
from learning.policies import policy_dir
from learning.run_folder import CHECKPOINT, load_checkpoint
from models.errors import InvalidValueError
from models.names import LIMX_LAYOUT, joint_layout

HKW = joint_layout("hip-knee-wheel")
N = 5


@pytest.fixture(scope="module")
def networks() -> dict[str, object]:
    source = load_policy("tron1-flat")
    state = load_checkpoint(policy_dir("tron1-flat") / CHECKPOINT)
    cut = transfer_checkpoint(state, LIMX_LAYOUT, HKW)
    cfg = source.train_config.rsl_rl()
    built = {}
    for group, outputs in (("actor", HKW.num_joints), ("critic", 1)):
        cls, kwargs = resolve_class(cfg[group])
        obs = template_observations(source.train_config, layout=HKW)
        model = cls(obs, cfg["obs_groups"], group, outputs, **kwargs)
        model.load_state_dict(cut[f"{group}_state_dict"], strict=True)
        built[group] = model.eval()
    src_cls, src_kwargs = resolve_class(cfg["critic"])
    src_critic = src_cls(
        template_observations(source.train_config), cfg["obs_groups"], "critic", 1, **src_kwargs
    )
    src_critic.load_state_dict(state["critic_state_dict"], strict=True)
    return {"source": source, "cut": cut, "src_critic": src_critic.eval(), **built}


def test_columns_follow_the_joint_names() -> None:
    cols = observation_columns(actor_layout(), actor_layout(HKW), LIMX_LAYOUT, HKW)
    # Source (LimX) columns: IMU 0-5, leg positions 6-11 (abad, hip, knee of L then R),
    # velocities 12-19 and actions 20-27 (abad, hip, knee, wheel of L then R), commands 28-30.
    assert cols.tolist() == [
        *range(6),
        7, 8, 10, 11,
        13, 14, 15, 17, 18, 19,
        21, 22, 23, 25, 26, 27,
        28, 29, 30,
    ]  # fmt: skip
    assert action_rows(LIMX_LAYOUT, HKW).tolist() == [1, 2, 3, 5, 6, 7]
    critic = observation_columns(critic_layout(), critic_layout(HKW), LIMX_LAYOUT, HKW)
    assert critic[:25].tolist() == cols.tolist() and critic[25:].tolist() == list(range(31, 117))
    with pytest.raises(InvalidValueError, match="abad_L_Joint"):
        action_rows(HKW, LIMX_LAYOUT)  # a 6-joint run cannot start an 8-joint robot


def _embedded(target: torch.Tensor, columns: np.ndarray, mean: torch.Tensor) -> torch.Tensor:
    """A source observation: the target's values at their columns, the source mean elsewhere."""
    source = mean.expand(target.shape[0], -1).clone()
    source[:, columns] = target
    return source


def test_the_cut_networks_reproduce_the_source_on_the_shared_joints(networks) -> None:
    source, cut_actor = networks["source"], networks["actor"]
    rng = torch.Generator().manual_seed(0)
    cols = observation_columns(actor_layout(), actor_layout(HKW), LIMX_LAYOUT, HKW)
    src_actor = source.actor
    mean = src_actor.obs_normalizer._mean
    est_mean = src_actor.estimator.normalizer._mean
    frames = source.history_length
    obs = torch.randn(N, 25, generator=rng)
    history = torch.randn(N, frames, 25, generator=rng)
    src_history = torch.stack(
        [_embedded(history[:, f], cols, est_mean) for f in range(frames)], dim=1
    )
    target_groups = TensorDict(
        {"policy": obs, HISTORY_GROUP: history.reshape(N, -1)}, batch_size=[N]
    )
    source_groups = TensorDict(
        {"policy": _embedded(obs, cols, mean), HISTORY_GROUP: src_history.reshape(N, -1)},
        batch_size=[N],
    )
    with torch.inference_mode():
        got = cut_actor(target_groups)
        want = src_actor(source_groups)[:, action_rows(LIMX_LAYOUT, HKW)]
    assert got.shape == (N, 6)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)
    # The critic likewise.
    critic_cols = observation_columns(critic_layout(), critic_layout(HKW), LIMX_LAYOUT, HKW)
    src_critic = networks["src_critic"]
    critic_obs = torch.randn(N, critic_layout(HKW).size, generator=rng)
    embedded = _embedded(critic_obs, critic_cols, src_critic.obs_normalizer._mean)
    with torch.inference_mode():
        value = networks["critic"](TensorDict({"critic": critic_obs}, batch_size=[N]))
        src_value = src_critic(TensorDict({"critic": embedded}, batch_size=[N]))
    torch.testing.assert_close(value, src_value, rtol=1e-5, atol=1e-5)
    assert not any("optimizer" in k for k in networks["cut"])


def test_a_hip_knee_wheel_run_starts_from_tron1_flat(hkw_run) -> None:
    """tests/learning/conftest.py's run, trained from tron1-flat, is a hip-knee-wheel policy."""
    assert load_policy(hkw_run).spec.layout == HKW
