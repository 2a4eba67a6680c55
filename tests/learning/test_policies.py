"""Shipping a run into the package and finding it by name."""

from __future__ import annotations

import itertools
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
    # A recipe run's provenance (ctbc ship): stages, budgets, the kept snapshot, evaluations.
    import hashlib

    import torch

    from learning.policies import POLICY_ROOT

    folder = POLICY_ROOT / "tron1"
    provenance = json.loads((folder / "provenance.json").read_text())
    stages = provenance["stages"]
    assert provenance["complete"] and provenance["recipe"]["recipe"]
    assert provenance["wall_clock_s"] == pytest.approx(
        sum(s["wall_clock_s"] for s in stages), abs=0.1
    )
    for stage in stages:
        assert stage["env_steps"] == stage["iterations"] * stage["samples_per_iteration"]
    assert provenance["env_steps"] == sum(s["env_steps"] for s in stages)
    for parent, child in itertools.pairwise(stages):  # each stage from the one before
        assert child["parent_checkpoint_sha256"] == parent["kept_sha256"]
    last = stages[-1]
    assert (
        hashlib.sha256((folder / "checkpoint.pt").read_bytes()).hexdigest() == last["kept_sha256"]
    )
    checkpoint = torch.load(folder / "checkpoint.pt", map_location="cpu", weights_only=True)
    assert checkpoint["iter"] == last["kept_iteration"]
    assert last["selection"]["chosen_iteration"] == last["kept_iteration"]
    evaluations = provenance["evaluations"]
    pooled = evaluations["paper_pooled"]
    for k, row in enumerate(pooled["rows"]):  # the pooled counts are the seeds' sums
        assert row["successes"] == sum(
            evaluations[f"paper_seed{seed}"]["rows"][k]["successes"] for seed in pooled["seeds"]
        )
    assert pooled["successes"] == sum(r["successes"] for r in pooled["rows"])
    for seed in pooled["seeds"]:
        assert evaluations[f"paper_seed{seed}"]["iteration"] == checkpoint["iter"]
