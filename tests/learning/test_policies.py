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


def test_the_shipped_flat_policy_is_found_by_name_and_acts(capsys) -> None:
    from ctbc_hybrid.cli import main
    from learning.policies import POLICY_ROOT

    assert "tron1-flat" in shipped_policies()
    assert resolve_policy("tron1-flat") == POLICY_ROOT / "tron1-flat"
    provenance = json.loads((POLICY_ROOT / "tron1-flat" / "provenance.json").read_text())
    assert provenance["commands"] and provenance["env_steps"] > 0
    argv = ["eval", "--policy", "tron1-flat", "--protocol", "tracking", "--speeds", "0.5"]
    assert main([*argv, "--envs", "2"]) == 0
    assert "| 0.5 |" in capsys.readouterr().out
