"""Paths of the URDFs shipped by the ``example-robot-data`` PyPI package (no download).

The package installs its files under the cmeel prefix,
``<site-packages>/cmeel.prefix/share/example-robot-data/robots/`` (FACTS.md).
"""

from __future__ import annotations

import sysconfig
from pathlib import Path

from models.errors import InvalidValueError


def example_robot_data_dir() -> Path:
    """The ``robots/`` folder of the installed example-robot-data package."""
    for key in ("purelib", "platlib"):
        candidate = (
            Path(sysconfig.get_paths()[key]) / "cmeel.prefix/share/example-robot-data/robots"
        )
        if candidate.is_dir():
            return candidate
    raise InvalidValueError(
        "example-robot-data",
        "not installed",
        "the example-robot-data package",
        "pip install example-robot-data",
    )


def example_robot_urdf(relative: str) -> Path:
    """Path of one URDF, e.g. ``example_robot_urdf("centauro_description/urdf/centauro.urdf")``."""
    path = example_robot_data_dir() / relative
    if not path.is_file():
        raise InvalidValueError("urdf", relative, f"a file under {example_robot_data_dir()}")
    return path
