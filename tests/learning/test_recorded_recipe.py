"""A run's recipe comes from the text it recorded, once its recipe file has changed or gone."""

from __future__ import annotations

import json

import pytest

from learning.recipe import load_recipe
from learning.recipe_run import RECORD, _run_record, recorded_recipe
from models.errors import InvalidValueError


@pytest.mark.parametrize(("name", "robot"), [("tron1", None), ("generic", "r0")])
def test_the_recorded_text_gives_the_recipe_the_run_was_made_by(tmp_path, name, robot) -> None:
    recipe = load_recipe(name, robot=robot)
    record = _run_record(recipe, 1, 1.0, (), None)
    record.update(recipe="gone", recipe_path="/nowhere/gone.toml")  # the file is no more
    (tmp_path / RECORD).write_text(json.dumps(record))
    again = recorded_recipe(tmp_path)
    assert again.sha256 == recipe.sha256 and again.robot == recipe.robot
    assert [s.name for s in again.stages] == [s.name for s in recipe.stages]
    assert again.resolve(again.stages[-1]).env == recipe.resolve(recipe.stages[-1]).env
    with pytest.raises(InvalidValueError, match="RUN"):
        recorded_recipe(tmp_path / "empty")
