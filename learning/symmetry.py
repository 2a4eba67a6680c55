"""Left-right mirror symmetry of observations and actions, for rsl-rl-lib's ``Symmetry``.

A wheeled biped is its own mirror image in the sagittal (x-z) plane: the mirror of a state,
with the legs swapped, is as reachable as the state, and the mirror of a good action in it is
as good. rsl-rl-lib's ``Symmetry`` extension (Mittal et al., ICRA 2024) uses that to double
each PPO minibatch with mirrored samples (``augment``) or to penalise a policy that disagrees
with its own mirror (``mirror-loss``). The paper's conclusions (ctbc.tex, Sec. V) report "a
persistent kinematic bias" in which leg leads and leave symmetry-breaking rewards to future
work; a mirrored batch is the usual way to make a policy treat both legs alike.

The mirror of a vector is a permutation with signs, ``x'[..., i] = sign[i] * x[..., index[i]]``,
derived from the observation layout's term names and the robot's joint names, never typed by
hand:

- polar vectors (velocities, gravity, forces): y flips;
- axial vectors (angular velocity): x and z flip;
- joints: the left and right joint of a kind swap, times ``models.names.MIRROR_SIGN`` (with
  LimX's mirrored pitch axes, hip and knee angles flip sign, abduction and wheels keep it);
- commands (vx, vy, yaw rate): vy and the yaw rate flip;
- the height scan: its y offsets reverse (the grid is symmetric about the base's x axis).

:func:`augment` is the ``data_augmentation_func`` rsl-rl calls; it reads the layouts and joints
from the env it is given.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from models import names
from models.errors import InvalidValueError

if TYPE_CHECKING:  # torch and tensordict only where rsl-rl calls in
    import torch
    from tensordict import TensorDict

    from learning.observations import ObsLayout

#: ``TrainConfig.symmetry`` values: no mirror, mirrored samples appended to every minibatch
#: (rsl-rl's data augmentation), or the mirror loss on the policy's means.
MODES = ("off", "augment", "mirror-loss")

_POLAR = (1.0, -1.0, 1.0)
_AXIAL = (-1.0, 1.0, -1.0)
_JOINT = re.compile(r"^(?P<kind>[a-z]+)_(?P<side>[LR])_Joint$")


@dataclass(frozen=True)
class MirrorMap:
    """``mirror(x)[..., i] = sign[i] * x[..., index[i]]``; applying it twice is the identity."""

    index: np.ndarray
    sign: np.ndarray

    def __post_init__(self) -> None:
        twice = self.index[self.index]
        if not (np.array_equal(twice, np.arange(self.index.size))
                and np.all(self.sign * self.sign[self.index] == 1.0)):  # fmt: skip
            raise ValueError("a mirror map must be its own inverse")

    @property
    def size(self) -> int:
        """Length of the vectors it mirrors."""
        return int(self.index.size)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The mirror of ``x`` (..., size)."""
        return x[..., self.index] * self.sign

    @staticmethod
    def concat(parts: Sequence[MirrorMap]) -> MirrorMap:
        """The map of the concatenated vectors (each part mirrored within itself)."""
        index, sign, start = [], [], 0
        for part in parts:
            index.append(part.index + start)
            sign.append(part.sign)
            start += part.size
        return MirrorMap(np.concatenate(index), np.concatenate(sign))


def _fixed(signs: Sequence[float]) -> MirrorMap:
    return MirrorMap(np.arange(len(signs)), np.asarray(signs, dtype=float))


def joint_mirror(joint_names: Sequence[str]) -> MirrorMap:
    """Swap each left joint with the right one of its kind, with ``names.MIRROR_SIGN``.

    Raises:
        InvalidValueError: A joint name that is not LimX's ``{kind}_{side}_Joint``, or a joint
            without its other side.
    """
    joint_names = list(joint_names)
    index, sign = [], []
    for name in joint_names:
        match = _JOINT.match(name)
        if match is None or match["kind"] not in names.MIRROR_SIGN:
            raise InvalidValueError(
                "joint", name, "a {kind}_{L|R}_Joint name of models.names", "name it as LimX"
            )
        other = "R" if match["side"] == "L" else "L"
        partner = names.joint_name(match["kind"], other)  # type: ignore[arg-type]
        if partner not in joint_names:
            raise InvalidValueError("joint", name, f"a joint with its mirror {partner}")
        index.append(joint_names.index(partner))
        sign.append(names.MIRROR_SIGN[match["kind"]])
    return MirrorMap(np.asarray(index), np.asarray(sign, dtype=float))


def _scan_mirror(nx: int, ny: int) -> MirrorMap:
    """The (nx, ny) x-major height scan with its y offsets reversed."""
    grid = np.arange(nx * ny).reshape(nx, ny)
    return MirrorMap(grid[:, ::-1].ravel(), np.ones(nx * ny))


def term_mirror(term: str, size: int, joint_names: Sequence[str]) -> MirrorMap:
    """The mirror of one observation term.

    Raises:
        InvalidValueError: A term this module does not know (a new term needs its rule here).
    """
    from learning.observations import SCAN_X, SCAN_Y

    leg = [j for j in joint_names if not j.startswith("wheel")]
    rules = {
        "base_ang_vel": lambda: _fixed(_AXIAL),
        "projected_gravity": lambda: _fixed(_POLAR),
        "base_lin_vel": lambda: _fixed(_POLAR),
        "commands": lambda: _fixed((1.0, -1.0, -1.0)),
        "leg_joint_pos": lambda: joint_mirror(leg),
        "joint_vel": lambda: joint_mirror(joint_names),
        "last_actions": lambda: joint_mirror(joint_names),
        # (L, R) x (fx, fy, fz): the wheels swap and fy flips.
        "avg_contact_forces": lambda: MirrorMap(
            np.array([3, 4, 5, 0, 1, 2]), np.array(_POLAR + _POLAR)
        ),
        "height_scan": lambda: _scan_mirror(SCAN_X.size, SCAN_Y.size),
    }
    if term not in rules:
        raise InvalidValueError("observation term", term, f"one of {', '.join(rules)}")
    mirror = rules[term]()
    if mirror.size != size:
        raise InvalidValueError(f"observation term {term}", size, f"{mirror.size} values")
    return mirror


def layout_mirror(layout: ObsLayout, joint_names: Sequence[str]) -> MirrorMap:
    """The mirror of a whole observation vector of ``layout``."""
    return MirrorMap.concat([term_mirror(t.name, t.size, joint_names) for t in layout.terms])


def group_mirrors(
    actor: ObsLayout, critic: ObsLayout, joint_names: Sequence[str], history_length: int
) -> dict[str, MirrorMap]:
    """The mirror of every observation group rsl-rl stores, by group name.

    ``policy`` and ``critic`` by their layouts; the estimator's ``history`` (``history_length``
    actor frames, oldest first), its target ``velocity`` and the stored ``estimate`` (base
    linear velocities) when ``history_length`` > 0.
    """
    from learning.estimator import ESTIMATE_KEY, HISTORY_GROUP, VELOCITY_GROUP

    policy = layout_mirror(actor, joint_names)
    out = {"policy": policy, "critic": layout_mirror(critic, joint_names)}
    if history_length:
        out[HISTORY_GROUP] = MirrorMap.concat([policy] * history_length)
        out[VELOCITY_GROUP] = out[ESTIMATE_KEY] = _fixed(_POLAR)
    return out


def env_mirrors(env: Any) -> tuple[dict[str, MirrorMap], MirrorMap]:
    """The observation groups' and the actions' mirrors of an :class:`RslVecEnv` (cached)."""
    cached = getattr(env, "_mirrors", None)
    if cached is None:
        climb = env.env
        joints = climb.spec.layout.joint_names  # the robot's own joints (6 or 8)
        groups = group_mirrors(climb.actor_layout, climb.critic_layout, joints, env.history.length)
        cached = (groups, joint_mirror(joints))
        env._mirrors = cached
    return cached


def augment(
    env: Any,
    obs: TensorDict | None = None,
    actions: torch.Tensor | None = None,
) -> tuple[TensorDict | None, torch.Tensor | None]:
    """rsl-rl's ``data_augmentation_func``: the batch followed by its mirror.

    Returns ``obs`` and ``actions`` with twice their rows, the originals first (``None`` stays
    ``None``). Every group of ``obs`` is mirrored by :func:`env_mirrors`'s map of its name.

    Raises:
        KeyError: A group without a mirror.
    """
    import torch

    groups, action_map = env_mirrors(env)

    def doubled(x: torch.Tensor, mirror: MirrorMap) -> torch.Tensor:
        index = torch.as_tensor(mirror.index, device=x.device)
        sign = torch.as_tensor(mirror.sign, dtype=x.dtype, device=x.device)
        return torch.cat([x, x[..., index] * sign], dim=0)

    out_obs = None
    if obs is not None:
        out_obs = obs.__class__(
            {str(key): doubled(obs[key], groups[str(key)]) for key in obs.keys()},
            batch_size=[2 * obs.batch_size[0]],
            device=obs.device,
        )
    out_actions = None if actions is None else doubled(actions, action_map)
    return out_obs, out_actions


def symmetry_cfg(mode: str, mirror_loss_coef: float) -> dict[str, Any] | None:
    """rsl-rl's ``algorithm.symmetry_cfg`` for ``TrainConfig.symmetry`` (None: off).

    Raises:
        InvalidValueError: An unknown mode.
    """
    if mode not in MODES:
        raise InvalidValueError("train.symmetry", mode, f"one of {', '.join(MODES)}")
    if mode == "off":
        return None
    return {
        "data_augmentation_func": "learning.symmetry:augment",
        "use_data_augmentation": mode == "augment",
        "use_mirror_loss": mode == "mirror-loss",
        "mirror_loss_coeff": mirror_loss_coef if mode == "mirror-loss" else 0.0,
    }
