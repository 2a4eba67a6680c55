"""Terrain descriptions and their analytic height query: the registry of terrain kinds.

Every terrain is a frozen dataclass in its own frame: the robot drives along +x, the ground is
z = 0 unless stated, and ``height(x, y)`` returns the top surface seen from above (the higher side
on a vertical edge), vectorised with numpy broadcasting. The shapes live in
:mod:`models.terrain_shapes` and :mod:`models.terrain_random`; their MuJoCo geoms, built from the
same numbers, in :mod:`models.terrain_mjcf`; tests check the two against ``mujoco.mj_ray``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from models.errors import UnknownNameError
from models.terrain_random import DiscreteObstacles, RoughSlope
from models.terrain_shapes import Flat, FloatArray, Hole, OpenStairs, Slope, Stairs

__all__ = [
    "TERRAIN_KINDS",
    "DiscreteObstacles",
    "Flat",
    "FloatArray",
    "Hole",
    "OpenStairs",
    "RoughSlope",
    "Slope",
    "Stairs",
    "Terrain",
    "terrain_from_name",
]

Terrain = Flat | Slope | RoughSlope | Stairs | OpenStairs | DiscreteObstacles | Hole
"""Any terrain description."""

TERRAIN_KINDS: dict[str, type[Terrain]] = {
    cls.kind: cls for cls in (Flat, Slope, RoughSlope, Stairs, OpenStairs, DiscreteObstacles, Hole)
}
"""Terrain classes by name (``"flat"``, ``"slope"``, ``"rough-slope"``, ...)."""


def terrain_from_name(kind: str, **params: Any) -> Terrain:
    """Build a terrain from its name and keyword parameters.

    Args:
        kind: One of ``TERRAIN_KINDS`` (``"flat"``, ``"slope"``, ``"rough-slope"``, ``"stairs"``,
            ``"open-stairs"``, ``"discrete"``, ``"hole"``).
        **params: Fields of that terrain class (units as in its field docstrings); missing ones
            take their defaults.

    Returns:
        The terrain description.

    Raises:
        UnknownNameError: ``kind`` or a parameter name is not valid.
        InvalidValueError: A parameter is out of range.
    """
    if kind not in TERRAIN_KINDS:
        raise UnknownNameError("terrain", kind, TERRAIN_KINDS)
    cls = TERRAIN_KINDS[kind]
    fields = {f.name for f in dataclasses.fields(cls)}
    for name in params:
        if name not in fields:
            raise UnknownNameError(f"{kind} terrain parameter", name, fields)
    return cls(**params)
