"""Shipping a run into the package and finding it by name."""

from __future__ import annotations

import json

import pytest

from learning.evaluation import resolve_policy
from learning.policies import FILES, policy_dir, ship, shipped_policies
from models.errors import InvalidValueError


def test_ship_copies_the_policy_files_with_provenance_and_never_overwrites(
    tmp_path, mini_policy
) -> None:
    target = ship(mini_policy, "demo", {"command": "ctbc train ..."}, root=tmp_path)
    assert shipped_policies(tmp_path) == ["demo"] and policy_dir("demo", tmp_path) == target
    for rel in FILES:
        assert (target / rel).read_bytes() == (mini_policy / rel).read_bytes()
    assert json.loads((target / "provenance.json").read_text())["command"] == "ctbc train ..."
    with pytest.raises(InvalidValueError, match="not shipped yet"):
        ship(mini_policy, "demo", {}, root=tmp_path)
    ship(mini_policy, "demo", {"v": 2}, root=tmp_path, force=True)
    assert json.loads((target / "provenance.json").read_text()) == {"v": 2}
    assert not list(tmp_path.glob(".*"))  # no staging folder left behind
    assert policy_dir("../demo", tmp_path) is None


def test_resolve_policy_names_the_field_and_the_shipped_names(tmp_path, mini_policy) -> None:
    assert resolve_policy(mini_policy) == mini_policy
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


def test_the_shipped_tron1_provenance_adds_up_and_matches_its_checkpoint() -> None:
    import torch

    from learning.policies import POLICY_ROOT

    folder = POLICY_ROOT / "tron1"
    provenance = json.loads((folder / "provenance.json").read_text())
    stages = provenance["stages"]
    assert provenance["wall_clock_s"] == pytest.approx(
        sum(s["wall_clock_s"] for s in stages), abs=0.1
    )
    assert provenance["env_steps"] == sum(s["samples"] for s in stages)
    checkpoint = torch.load(folder / "checkpoint.pt", map_location="cpu", weights_only=True)
    assert stages[-1]["last_iteration"] == checkpoint["iter"]
    assert stages[-1]["wall_clock_s"] == pytest.approx(checkpoint["train_seconds"], abs=0.1)
    for name, evaluation in provenance["evaluations"].items():
        assert evaluation["iteration"] == checkpoint["iter"], name
    assert provenance["previous"]["evaluations"]["paper"]["iteration"] != checkpoint["iter"]
