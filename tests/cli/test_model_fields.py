"""``ctbc model fields``: every field, its value to 6 significant digits, its unit."""

import json

import numpy as np

from ctbc_hybrid.cli import main
from models.presets import get_robot


def test_model_fields_prints_every_value_short_and_equal_to_6_digits(capsys) -> None:
    assert main(["model", "fields", "--robot", "tron1"]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()}
    values = get_robot("tron1").to_dict()
    assert set(lines) == set(values)
    for name, value in values.items():
        shown = lines[name][len(name) :].strip()
        assert "00000" not in shown and "99999" not in shown  # no float noise
        if isinstance(value, float | list | tuple) and not isinstance(value, str):
            text = shown[: shown.index("]") + 1] if shown.startswith("[") else shown.split()[0]
            parsed = json.loads(text)
            np.testing.assert_allclose(parsed, value, rtol=1e-5, atol=1e-9)
