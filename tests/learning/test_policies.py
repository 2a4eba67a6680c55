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


def test_ship_script_keeps_the_old_commands_stages_and_evaluations(tmp_path) -> None:
    import importlib.util

    script = Path(__file__).resolve().parents[2] / "docs" / "ship" / "ship_tron1.py"
    spec_ = importlib.util.spec_from_file_location("ship_tron1", script)
    assert spec_ is not None and spec_.loader is not None
    module = importlib.util.module_from_spec(spec_)
    spec_.loader.exec_module(module)
    for name in ("paper", "hole"):
        (tmp_path / f"{name}.json").write_text(json.dumps({"name": name}))
    old = {
        "what_it_is": "old",
        "commands": ["a"],
        "stages": [{"wall_clock_s": 10.0, "samples": 5}],
        "machine": "m",
        "date": "d0",
        "evaluations": {"paper": 1},
        "previous": {"what_it_is": "older"},
    }
    spec = {
        "what_it_is": "new",
        "commands": ["b"],
        "stages": [{"wall_clock_s": 2.5, "samples": 3}],
        "date": "d1",
        "evaluations_note": "n",
    }
    new = module.provenance(old, spec, tmp_path)
    assert new["commands"] == ["a", "b"] and new["stages"] == [*old["stages"], *spec["stages"]]
    assert new["wall_clock_s"] == 12.5 and new["env_steps"] == 8
    assert new["evaluations"]["hole"] == {"name": "hole"}
    assert new["previous"]["evaluations"] == {"paper": 1}
    assert new["previous"]["previous"] == {"what_it_is": "older"}
