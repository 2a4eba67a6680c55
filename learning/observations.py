"""Observation layouts (paper, Table I) and their whole-batch assembly from an ``EnvState``.

A layout is a list of named terms, each with a size, a scale and a noise level; slices are
derived, never typed by hand. Noise follows the table's "Noise (%)" column as multiplicative
uniform noise, ``x (1 + u)``, ``u ~ U(-p, p)``, applied to the actor's observations only.

Actor (and critic) terms, in order: angular velocity (3, x1.0, +-20 %), projected gravity
(3, x1.0, +-5 %), leg joint positions relative to the default pose (6, x1.0, +-1 %), joint
velocities (8, x0.05, +-50 %), last (fused) actions (8, x1.0, 0 %), and the velocity commands
(3; Table I does not list them but a velocity-tracking policy needs them; scales (2, 2, 0.25)
as LimX's config, FACTS.md). Critic-only: base linear velocity (3, x2.0), average wheel contact
forces over the policy step (6, x1.0 per the table; we divide forces by 100 N first so the
values are O(1), i.e. the scale is 0.01 per newton), and a 77-point height scan (x5.0) of
``clip(base_z - 0.5 - terrain_z, -1, 1)`` on an 11 x 7 grid around the base.

The joint terms' sizes are the robot's (:func:`actor_layout`, :func:`critic_layout` of its
``spec.layout``): the counts above are LimX's 8 joints (:data:`ACTOR_LAYOUT`, 31 inputs); a
hip-knee-wheel robot's 6 joints give 4 leg positions, 6 velocities and 6 actions (25 inputs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from learning.env_state import EnvState
from models.names import LIMX_LAYOUT, JointLayout


@dataclass(frozen=True)
class ObsTerm:
    """One observation term: ``name``, ``size``, ``scale`` (multiplied in), relative ``noise``."""

    name: str
    size: int
    scale: float | tuple[float, ...] = 1.0
    noise: float = 0.0


@dataclass(frozen=True)
class ObsLayout:
    """An ordered set of terms; ``slices[name]`` locates each term in the vector."""

    terms: tuple[ObsTerm, ...]

    @property
    def size(self) -> int:
        """Length of the observation vector."""
        return sum(t.size for t in self.terms)

    @property
    def slices(self) -> dict[str, slice]:
        """Term name -> slice of the vector."""
        out, start = {}, 0
        for term in self.terms:
            out[term.name] = slice(start, start + term.size)
            start += term.size
        return out

    def names(self) -> list[str]:
        """Term names in order."""
        return [t.name for t in self.terms]


def actor_terms(layout: JointLayout = LIMX_LAYOUT) -> tuple[ObsTerm, ...]:
    """The actor's terms (Table I) for a robot's joints: sizes from ``layout``."""
    legs, joints = len(layout.leg_index), layout.num_joints
    return (
        ObsTerm("base_ang_vel", 3, 1.0, 0.20),
        ObsTerm("projected_gravity", 3, 1.0, 0.05),
        ObsTerm("leg_joint_pos", legs, 1.0, 0.01),
        ObsTerm("joint_vel", joints, 0.05, 0.50),
        ObsTerm("last_actions", joints, 1.0, 0.0),
        ObsTerm("commands", 3, (2.0, 2.0, 0.25), 0.0),
    )


#: LimX's actor terms (the presets').
ACTOR_TERMS = actor_terms(LIMX_LAYOUT)
CONTACT_FORCE_SCALE = 0.01
"""Per newton: the table's x1.0 applied to forces in units of 100 N."""
SCAN_X = np.linspace(-0.5, 1.0, 11)
"""Height-scan x offsets in the base's heading frame [m] (11 points, 0.15 m apart)."""
SCAN_Y = np.linspace(-0.3, 0.3, 7)
"""Height-scan y offsets [m] (7 points, 0.1 m apart): 11 x 7 = 77 points (paper: 77)."""
PRIVILEGED_TERMS = (
    ObsTerm("base_lin_vel", 3, 2.0),
    ObsTerm("avg_contact_forces", 6, CONTACT_FORCE_SCALE),
    ObsTerm("height_scan", SCAN_X.size * SCAN_Y.size, 5.0),
)


def actor_layout(layout: JointLayout = LIMX_LAYOUT) -> ObsLayout:
    """The actor's observation layout for a robot's joints (``spec.layout``)."""
    return ObsLayout(actor_terms(layout))


def critic_layout(layout: JointLayout = LIMX_LAYOUT) -> ObsLayout:
    """The critic's: the actor's terms, then the privileged ones."""
    return ObsLayout(actor_terms(layout) + PRIVILEGED_TERMS)


#: LimX's layouts (31 actor inputs, 117 critic inputs): the presets' and the shipped policies'.
ACTOR_LAYOUT = actor_layout(LIMX_LAYOUT)
CRITIC_LAYOUT = critic_layout(LIMX_LAYOUT)


_GRID_X, _GRID_Y = (g.ravel()[None, :] for g in np.meshgrid(SCAN_X, SCAN_Y, indexing="ij"))


#: The scan grid in the yaw frame, (77,) each [m] (x major, as ``height_scan`` is laid out).
GRID_X, GRID_Y = _GRID_X[0].copy(), _GRID_Y[0].copy()


def scan_yaw(base_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cosine and sine (k,) of the base yaw; ``base_quat`` (k, 4) (w, x, y, z)."""
    w, x, y, z = base_quat.T
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.cos(yaw), np.sin(yaw)


def scan_points(base_pos: np.ndarray, base_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World x, y of the 77 height-scan points per env, each (k, 77), turned with base yaw.

    Args:
        base_pos: (k, 3) base positions [m].
        base_quat: (k, 4) base orientations (w, x, y, z).
    """
    c, s = (v[:, None] for v in scan_yaw(base_quat))
    px = base_pos[:, 0:1] + c * _GRID_X - s * _GRID_Y
    py = base_pos[:, 1:2] + s * _GRID_X + c * _GRID_Y
    return px, py


def raw_terms(
    state: EnvState, avg_contact_force: np.ndarray, scan_heights: np.ndarray
) -> dict[str, np.ndarray]:
    """Unscaled values of every term, each (N, size).

    Args:
        state: The batch state.
        avg_contact_force: Wheel contact forces averaged over the policy step (N, 2, 3) [N].
        scan_heights: Terrain height at :func:`scan_points` (N, 77) [m].
    """
    n = state.num_envs
    scan = np.clip(state.base_pos[:, 2:3] - 0.5 - scan_heights, -1.0, 1.0)
    return {
        "base_ang_vel": state.base_ang_vel,
        "projected_gravity": state.projected_gravity,
        "leg_joint_pos": state.q[:, state.leg_index] - state.default_q[:, state.leg_index],
        "joint_vel": state.qd,
        "last_actions": state.actions,
        "commands": state.commands,
        "base_lin_vel": state.base_lin_vel,
        "avg_contact_forces": avg_contact_force.reshape(n, 6),
        "height_scan": scan,
    }


def assemble(
    layout: ObsLayout,
    terms: dict[str, np.ndarray],
    rng: np.random.Generator | None = None,
    noise_scale: float = 1.0,
) -> np.ndarray:
    """Concatenate scaled terms into ``(N, layout.size)`` float32, with noise if ``rng``."""
    n = next(iter(terms.values())).shape[0]
    out = np.empty((n, layout.size), dtype=np.float32)
    for term, sl in zip(layout.terms, layout.slices.values(), strict=True):
        value = terms[term.name] * np.asarray(term.scale)
        if rng is not None and term.noise > 0 and noise_scale > 0:
            value = value * (1.0 + rng.uniform(-1, 1, value.shape) * term.noise * noise_scale)
        out[:, sl] = value
    return out
