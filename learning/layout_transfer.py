"""Start a robot's networks from a run of another joint layout (``--init-from``, ``init_from``).

A hip-knee-wheel robot (6 joints, 25 actor inputs) cannot load Tron1's networks (8 joints, 31
inputs) as they are, but it can start from them: every input and output of the target's networks
that names a joint takes the source's weights of the joint of the same name, every other term
(IMU, commands, the critic's privileged terms) the source's as they are, and the source's inputs
and outputs of joints the target does not have (its abad joints) are dropped. The observation
normalisers are cut the same way. Where the target's observation equals the source's on the
shared joints and the dropped joints sit at the source's running mean, the transferred actor's
actions (and estimator's estimate, and critic's value) are exactly the source's on the shared
joints (tests/learning/test_layout_transfer.py).

The optimiser states are not carried (their moments have the source's shapes): the new run
starts Adam afresh at its configured learning rate.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from learning.observations import ObsLayout, actor_layout, critic_layout
from models.errors import InvalidValueError
from models.names import JointLayout

#: Observation terms with one column per joint, and which joints: the leg joints or all.
JOINT_TERMS = {"leg_joint_pos": "legs", "joint_vel": "all", "last_actions": "all"}


def _joints(layout: JointLayout, which: str) -> tuple[str, ...]:
    return layout.leg_joint_names if which == "legs" else layout.joint_names


def _index_of(joint: str, source: tuple[str, ...], what: str) -> int:
    if joint not in source:
        raise InvalidValueError(
            what,
            joint,
            f"a joint the source run's robot has ({', '.join(source)})",
            "start this robot from a run of a robot with at least its joints, or from new networks",
        )
    return source.index(joint)


def observation_columns(
    source: ObsLayout, target: ObsLayout, source_joints: JointLayout, target_joints: JointLayout
) -> np.ndarray:
    """For each column of a ``target`` observation, the ``source`` column it takes (int64).

    Raises:
        InvalidValueError: A target term the source lacks, a term of another size that is not
            per joint, or a target joint the source's robot does not have.
    """
    starts = source.slices
    sizes = {t.name: t.size for t in source.terms}
    columns: list[int] = []
    for term in target.terms:
        if term.name not in starts:
            raise InvalidValueError(
                "observation term", term.name, f"one of the source's {source.names()}"
            )
        start = starts[term.name].start
        if term.name in JOINT_TERMS:
            which = JOINT_TERMS[term.name]
            src = _joints(source_joints, which)
            for joint in _joints(target_joints, which):
                columns.append(start + _index_of(joint, src, f"observation {term.name}"))
        elif term.size == sizes[term.name]:
            columns.extend(range(start, start + term.size))
        else:
            raise InvalidValueError(
                f"observation term {term.name} size", term.size, f"{sizes[term.name]}, the source's"
            )
    return np.asarray(columns, dtype=np.int64)


def action_rows(source_joints: JointLayout, target_joints: JointLayout) -> np.ndarray:
    """For each target action (joint), the source action of the joint of the same name."""
    src = source_joints.joint_names
    return np.asarray(
        [_index_of(j, src, "action joint") for j in target_joints.joint_names], dtype=np.int64
    )


def _normalizer(state: dict[str, torch.Tensor], prefix: str, columns: np.ndarray) -> None:
    for stat in ("_mean", "_var", "_std"):
        key = f"{prefix}.{stat}"
        if key in state:
            state[key] = state[key][:, columns].clone()


def _last_linear(state: dict[str, torch.Tensor], prefix: str) -> int:
    layers = [int(k.split(".")[-2]) for k in state if k.startswith(prefix) and k.endswith("weight")]
    return max(layers)


def _first_layer_columns(weight: torch.Tensor, obs: np.ndarray, source_size: int) -> torch.Tensor:
    """The first layer's weight with the target's input columns.

    The observation's columns mapped, then any extra inputs after it (the actor's velocity
    estimate) as they are.
    """
    extra = np.arange(source_size, weight.shape[1], dtype=np.int64)
    return weight[:, np.concatenate([obs, extra])].clone()


def transfer_checkpoint(
    state: dict[str, Any], source_joints: JointLayout, target_joints: JointLayout
) -> dict[str, Any]:
    """A checkpoint of a robot of ``source_joints``, cut to a robot of ``target_joints``.

    The actor (its observation normaliser, first layer, last layer and action noise; its
    estimator's normaliser and the first layer over the history's frames) and the critic (its
    normaliser and first layer); the optimiser states left out, everything else as it is.

    Raises:
        InvalidValueError: The target has a joint or a term the source has not
            (:func:`observation_columns`).
    """
    actor_src, actor_dst = actor_layout(source_joints), actor_layout(target_joints)
    critic_src, critic_dst = critic_layout(source_joints), critic_layout(target_joints)
    obs = observation_columns(actor_src, actor_dst, source_joints, target_joints)
    critic_obs = observation_columns(critic_src, critic_dst, source_joints, target_joints)
    rows = action_rows(source_joints, target_joints)
    actor = dict(state["actor_state_dict"])
    _normalizer(actor, "obs_normalizer", obs)
    actor["mlp.0.weight"] = _first_layer_columns(actor["mlp.0.weight"], obs, actor_src.size)
    last = _last_linear(actor, "mlp.")
    for key in (f"mlp.{last}.weight", f"mlp.{last}.bias"):
        actor[key] = actor[key][rows].clone()
    for key in [k for k in actor if k.startswith("distribution.")]:
        if actor[key].ndim == 1 and actor[key].shape[0] == source_joints.num_joints:
            actor[key] = actor[key][rows].clone()
    if "estimator.mlp.0.weight" in actor:
        _normalizer(actor, "estimator.normalizer", obs)
        weight = actor["estimator.mlp.0.weight"]
        frames = weight.shape[1] // actor_src.size
        history = np.concatenate([f * actor_src.size + obs for f in range(frames)])
        actor["estimator.mlp.0.weight"] = weight[:, history].clone()
    critic = dict(state["critic_state_dict"])
    _normalizer(critic, "obs_normalizer", critic_obs)
    critic["mlp.0.weight"] = _first_layer_columns(
        critic["mlp.0.weight"], critic_obs, critic_src.size
    )
    out = {k: v for k, v in state.items() if "optimizer" not in k}
    out.update(actor_state_dict=actor, critic_state_dict=critic)
    return out
