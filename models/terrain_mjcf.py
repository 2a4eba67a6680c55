"""MuJoCo geometry of the terrains in :mod:`models.terrain`.

A terrain becomes a few primitives (boxes, a heightfield, a ground plane), then MJCF elements that
another module inserts into a robot's ``<asset>`` and ``<worldbody>``. All terrain geoms are in geom
group 0 and named ``prefix + part``. Boxes reach down to ``BOX_BOTTOM_Z`` (or below a pit floor),
under the ground plane, so only their tops and risers show.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from models.errors import UnknownNameError
from models.terrain import (
    TERRAIN_KINDS,
    DiscreteObstacles,
    Flat,
    Hole,
    OpenStairs,
    RoughSlope,
    Slope,
    Stairs,
    Terrain,
)

BOX_BOTTOM_Z = -0.1
"""z of the bottom face of terrain boxes [m] (below the ground plane at z = 0)."""
RAMP_HALF_THICKNESS = 0.05
"""Half thickness of the tilted ramp box of a :class:`Slope` [m] (less on a very short platform)."""
HFIELD_BASE = 0.1
"""Depth of a heightfield's solid base below its lowest point [m] (MuJoCo's hfield ``size[3]``)."""
TERRAIN_GROUP = 0
"""Geom group of every terrain geom."""
GROUND_RGBA = "0.55 0.6 0.65 1"
TERRAIN_RGBA = "0.75 0.7 0.6 1"


@dataclass(frozen=True)
class BoxGeom:
    """A box geom."""

    name: str
    """Part name, appended to the prefix."""
    centre: tuple[float, float, float]
    """Centre in the terrain frame [m]."""
    half_size: tuple[float, float, float]
    """Half sizes along the box axes [m]."""
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    """Orientation (w, x, y, z) [-]."""


@dataclass(frozen=True)
class PlaneGeom:
    """An infinite horizontal plane."""

    name: str
    """Part name, appended to the prefix."""
    z: float
    """Height of the plane [m]."""


@dataclass(frozen=True, eq=False)
class HFieldGeom:
    """A heightfield geom with its asset."""

    name: str
    """Part name, appended to the prefix (the asset is named alike)."""
    centre: tuple[float, float, float]
    """Centre of the heightfield's footprint, at its zero elevation, in the terrain frame [m]."""
    size: tuple[float, float, float, float]
    """MuJoCo hfield size: half x, half y, height of elevation 1, base depth [m]."""
    elevation: NDArray[np.float32]
    """Normalised heights in [0, 1], shape ``(nrow, ncol)``, row 0 at the lowest y [-]."""


Primitive = BoxGeom | PlaneGeom | HFieldGeom
"""Any terrain primitive."""


@dataclass(frozen=True)
class TerrainElements:
    """MJCF elements of a terrain, ready to append to ``<asset>`` and ``<worldbody>``."""

    assets: tuple[ET.Element, ...]
    """Asset elements (``<hfield>``); empty for box-only terrains."""
    geoms: tuple[ET.Element, ...]
    """``<geom>`` elements, in geom group 0."""


def _box(
    name: str, x: tuple[float, float], y: tuple[float, float], z: tuple[float, float]
) -> BoxGeom:
    """Axis-aligned box spanning the closed intervals ``x``, ``y``, ``z`` [m]."""
    centre = (0.5 * (x[0] + x[1]), 0.5 * (y[0] + y[1]), 0.5 * (z[0] + z[1]))
    half = (0.5 * (x[1] - x[0]), 0.5 * (y[1] - y[0]), 0.5 * (z[1] - z[0]))
    return BoxGeom(name, centre, half)


def _slope(t: Slope) -> list[Primitive]:
    a = t.angle
    half_z = RAMP_HALF_THICKNESS
    if a > 0.0:
        # The ramp's end face leans forward by 2 half_z sin(a); keep it under the platform.
        half_z = min(half_z, 0.5 * t.platform_length / math.sin(a))
    normal = (-math.sin(a), math.cos(a))
    mid = (t.start_x + 0.5 * t.length, 0.5 * t.top_height)
    ramp = BoxGeom(
        "ramp",
        (mid[0] - half_z * normal[0], 0.0, mid[1] - half_z * normal[1]),
        (0.5 * t.length / math.cos(a), 0.5 * t.width, half_z),
        (math.cos(0.5 * a), 0.0, -math.sin(0.5 * a), 0.0),
    )
    y = (-0.5 * t.width, 0.5 * t.width)
    return [ramp, _box("platform", (t.top_x, t.end_x), y, (BOX_BOTTOM_Z, t.top_height))]


def _rough_slope(t: RoughSlope) -> list[Primitive]:
    half_x = 0.5 * (t.end_x - t.start_x)
    size = (half_x, 0.5 * t.width, t.elevation_scale, HFIELD_BASE)
    return [HFieldGeom("hfield", (t.start_x + half_x, 0.0, 0.0), size, t.elevation)]


def _stairs(t: Stairs) -> list[Primitive]:
    y = (-0.5 * t.width, 0.5 * t.width)
    edges = [*t.riser_x, t.end_x]
    return [
        _box(f"step{k + 1}", (edges[k], edges[k + 1]), y, (BOX_BOTTOM_Z, (k + 1) * t.step_height))
        for k in range(t.count)
    ]


def _open_stairs(t: OpenStairs) -> list[Primitive]:
    y = (-0.5 * t.width, 0.5 * t.width)
    return [
        _box(f"slab{k + 1}", (front, back), y, (top - t.thickness, top))
        for k, (front, back, top) in enumerate(t.slabs)
    ]


def _discrete(t: DiscreteObstacles) -> list[Primitive]:
    return [
        _box(f"box{k}", (cx - hx, cx + hx), (cy - hy, cy + hy), (BOX_BOTTOM_Z, top))
        for k, (cx, cy, hx, hy, top) in enumerate(t.boxes.tolist())
    ]


def _hole(t: Hole) -> list[Primitive]:
    a, big = 0.5 * t.width, 0.5 * t.outer_width
    z = (-t.depth + BOX_BOTTOM_Z, 0.0)
    return [
        _box("rim_south", (-big, big), (-big, -a), z),
        _box("rim_north", (-big, big), (a, big), z),
        _box("rim_west", (-big, -a), (-a, a), z),
        _box("rim_east", (a, big), (-a, a), z),
    ]


def terrain_primitives(terrain: Terrain, include_ground: bool = True) -> tuple[Primitive, ...]:
    """Decompose a terrain into MuJoCo primitives, in the terrain's own frame.

    Args:
        terrain: Any terrain description.
        include_ground: Add the infinite ground plane (z = 0; the pit floor at ``-depth`` for a
            :class:`Hole`). Leave it out when the world already has one.

    Returns:
        Boxes, heightfields and at most one plane; a staircase is ``count`` boxes.
    """
    if isinstance(terrain, Flat):
        parts: list[Primitive] = []
    elif isinstance(terrain, Slope):
        parts = _slope(terrain)
    elif isinstance(terrain, RoughSlope):
        parts = _rough_slope(terrain)
    elif isinstance(terrain, Stairs):
        parts = _stairs(terrain)
    elif isinstance(terrain, OpenStairs):
        parts = _open_stairs(terrain)
    elif isinstance(terrain, DiscreteObstacles):
        parts = _discrete(terrain)
    elif isinstance(terrain, Hole):
        parts = _hole(terrain)
    else:
        raise UnknownNameError("terrain type", type(terrain).__name__, TERRAIN_KINDS)
    if include_ground:
        floor = -terrain.depth if isinstance(terrain, Hole) else 0.0
        parts.insert(0, PlaneGeom("ground", floor))
    return tuple(parts)


def _fmt(values: Sequence[float]) -> str:
    return " ".join(repr(float(v)) for v in values)


def primitive_elements(
    parts: Sequence[Primitive], prefix: str, offset: tuple[float, float] = (0.0, 0.0)
) -> TerrainElements:
    """MJCF elements of primitives, shifted by ``offset``.

    Args:
        parts: Primitives in the terrain frame.
        prefix: Prepended to every geom and asset name.
        offset: World ``(x, y)`` of the terrain frame's origin [m].

    Returns:
        The asset and geom elements.
    """
    assets: list[ET.Element] = []
    geoms: list[ET.Element] = []
    for part in parts:
        attrs = {"name": prefix + part.name, "group": str(TERRAIN_GROUP), "rgba": TERRAIN_RGBA}
        if isinstance(part, PlaneGeom):
            attrs.update(type="plane", size="0 0 0.1", pos=_fmt((0.0, 0.0, part.z)))
            attrs["rgba"] = GROUND_RGBA
        else:
            centre = (part.centre[0] + offset[0], part.centre[1] + offset[1], part.centre[2])
            attrs["pos"] = _fmt(centre)
            if isinstance(part, BoxGeom):
                attrs.update(type="box", size=_fmt(part.half_size), quat=_fmt(part.quat))
            else:
                nrow, ncol = part.elevation.shape
                # MJCF lists elevation rows from the highest y down, like an image.
                data = " ".join(f"{v:.9g}" for v in np.flipud(part.elevation).ravel())
                hfield = {"nrow": str(nrow), "ncol": str(ncol), "size": _fmt(part.size)}
                hfield.update(name=attrs["name"], elevation=data)
                assets.append(ET.Element("hfield", hfield))
                attrs.update(type="hfield", hfield=attrs["name"])
        geoms.append(ET.Element("geom", attrs))
    return TerrainElements(tuple(assets), tuple(geoms))


def terrain_elements(
    terrain: Terrain,
    prefix: str = "terrain_",
    offset: tuple[float, float] = (0.0, 0.0),
    include_ground: bool = True,
) -> TerrainElements:
    """MJCF elements of a terrain, to insert into a robot model.

    Args:
        terrain: Any terrain description.
        prefix: Prepended to every geom and asset name.
        offset: World ``(x, y)`` of the terrain frame's origin [m] (the ground plane stays put).
        include_ground: Add the ground plane (see :func:`terrain_primitives`).

    Returns:
        Assets for ``<asset>`` and geoms for ``<worldbody>``.
    """
    return primitive_elements(terrain_primitives(terrain, include_ground), prefix, offset)


def standalone_mjcf(elements: TerrainElements, model: str = "terrain") -> str:
    """A complete MJCF document holding only the given terrain elements and a light.

    Args:
        elements: Terrain assets and geoms.
        model: Model name.

    Returns:
        The MJCF text.
    """
    root = ET.Element("mujoco", model=model)
    if elements.assets:
        ET.SubElement(root, "asset").extend(elements.assets)
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", name="sun", pos="0 0 10", dir="0 0 -1", directional="true")
    world.extend(elements.geoms)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def terrain_mjcf(terrain: Terrain, prefix: str = "terrain_") -> str:
    """A complete standalone MJCF of one terrain with its ground plane.

    Args:
        terrain: Any terrain description.
        prefix: Prepended to every geom and asset name.

    Returns:
        The MJCF text, loadable with ``mujoco.MjModel.from_xml_string``.
    """
    return standalone_mjcf(terrain_elements(terrain, prefix), f"terrain-{terrain.kind}")
