"""Shipping a run into the package and finding it by name."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from learning.evaluation import resolve_policy
from learning.policies import FILES, policy_dir, ship, shipped_policies
from models.errors import InvalidValueError

RUN = Path(__file__).resolve().parents[2] / "checkpoints" / "tron1-ctbc-s1-normal"


def test_ship_copies_the_policy_files_with_provenance_and_never_overwrites(tmp_path) -> None:
    target = ship(RUN, "demo", {"command": "ctbc train ..."}, root=tmp_path)
    assert shipped_policies(tmp_path) == ["demo"] and policy_dir("demo", tmp_path) == target
    for rel in FILES:
        assert (target / rel).read_bytes() == (RUN / rel).read_bytes()
    assert json.loads((target / "provenance.json").read_text())["command"] == "ctbc train ..."
    with pytest.raises(InvalidValueError, match="not shipped yet"):
        ship(RUN, "demo", {}, root=tmp_path)
    ship(RUN, "demo", {"v": 2}, root=tmp_path, force=True)
    assert json.loads((target / "provenance.json").read_text()) == {"v": 2}
    assert not list(tmp_path.glob(".*"))  # no staging folder left behind
    assert policy_dir("../demo", tmp_path) is None


def test_resolve_policy_names_the_field_and_the_shipped_names(tmp_path) -> None:
    assert resolve_policy(RUN) == RUN
    with pytest.raises(InvalidValueError, match=r"--policy.*shipped policy name"):
        resolve_policy(tmp_path / "missing")
