"""The cosine instruction's lift (``instruction.cosine_lift``): the paper's 10 cm unless stated.

The paper sized its cosine for "about 10 cm" on the Tron1 (Sec. III-D); on the 3 cm-wheel
hobby biped that is 3.3 wheel radii and a third of its standing height (its curriculum stalled
at level 3.5-3.7 of 20, docs/EXPERIMENTS.md run 32), so the generic recipe states it as the
Tron1's share of the wheel. Nothing stated, every robot keeps the 10 cm it trained with.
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


def test_unless_stated_the_cosine_lifts_every_robot_10_cm() -> None:
    for name, robot in (("tron1", None), ("r0", None), ("generic", str(HOBBY))):
        recipe = load_recipe(name, robot=robot)
        setup = recipe.resolve(recipe.stages[0])  # nothing states it before the stairs
        both = setup.instructions() if setup.instruction.source == "cosine" else None
        assert setup.instruction.cosine_lift == 0.10, name
        if both is not None:
            for side in ("L", "R"):
                assert _peak_rise(both[side]) == pytest.approx(0.10, abs=1e-9), (name, side)
    tron1 = load_recipe("tron1")
    for stage in tron1.stages:
        assert tron1.resolve(stage).instruction.cosine_lift == 0.10, stage.name


def test_the_generic_recipe_lifts_the_tron1s_share_of_the_wheel() -> None:
    hobby = load_recipe("generic", robot=str(HOBBY))
    both = hobby.resolve(hobby.stage("stairs-curriculum")).instructions()
    for side in ("L", "R"):
        assert _peak_rise(both[side]) == pytest.approx(0.7874 * 0.03, abs=1e-9)
    tron1 = load_recipe("generic", robot="tron1")
    stated = tron1.resolve(tron1.stage("stairs-refine")).instruction.cosine_lift
    assert stated == pytest.approx(0.10, abs=1e-5)  # the tron1 recipe's 10 cm
    too_high = hobby.resolve(hobby.stage("stairs-curriculum"), 0, ("instruction.cosine_lift=0.5",))
    with pytest.raises(InvalidValueError, match=r"instruction\.cosine_lift"):
        too_high.instructions()
