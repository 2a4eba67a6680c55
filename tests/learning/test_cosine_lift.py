"""The cosine instruction's lift (``instruction.cosine_lift``): the paper's 10 cm unless stated.

The paper sized its cosine for "about 10 cm" on the Tron1 (Sec. III-D); on the 3 cm-wheel
hobby biped that is 3.3 wheel radii and a third of its standing height, so a recipe may state
it in the robot's quantities. Nothing stated, every robot keeps the 10 cm it trained with.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from learning.recipe import load_recipe
from models.errors import InvalidValueError

HOBBY = Path(__file__).parents[2] / "docs" / "robots" / "hobby_hkw.json"


def _peak_rise(instruction) -> float:
    z = np.asarray(instruction.wheel_z)
    return float(z.max() - z[0])


def test_the_default_cosine_lifts_every_robot_10_cm() -> None:
    for robot in ("tron1", str(HOBBY)):
        recipe = load_recipe("generic", robot=robot)
        both = recipe.resolve(recipe.stage("stairs-curriculum")).instructions()
        for side in ("L", "R"):
            assert _peak_rise(both[side]) == pytest.approx(0.10, abs=1e-9), (robot, side)


def test_a_recipe_states_the_lift_in_the_robots_wheel_radii() -> None:
    recipe = load_recipe("generic", robot=str(HOBBY))
    stage = recipe.stage("stairs-curriculum")
    setup = recipe.resolve(stage, 0, ("instruction.cosine_lift=0.79*wheel_radius",))
    assert setup.instruction.cosine_lift == pytest.approx(0.79 * 0.03)
    both = setup.instructions()
    assert _peak_rise(both["L"]) == pytest.approx(0.79 * 0.03, abs=1e-9)
    assert _peak_rise(both["R"]) == pytest.approx(0.79 * 0.03, abs=1e-9)
    too_high = recipe.resolve(stage, 0, ("instruction.cosine_lift=0.5",))
    with pytest.raises(InvalidValueError, match=r"instruction\.cosine_lift"):
        too_high.instructions()
