"""``ctbc eval --terrain`` and ``--dr``: the protocol on other terrains and other randomisation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ctbc_hybrid.cli import main


@pytest.fixture(scope="module")
def tiny_run(mini_policy) -> Path:
    """The session's miniature recipe policy (no training of this module's own)."""
    return mini_policy


def test_eval_in_the_hole_through_the_cli(tiny_run, tmp_path, capsys, success_rows) -> None:
    capsys.readouterr()
    out = tmp_path / "hole.json"
    argv = ["eval", "--policy", str(tiny_run), "--terrain", "hole", "--envs", "2"]
    assert main([*argv, "--heights", "0.1", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert "| hole depth | 10 cm |" in table and "paper, CTBC" not in table
    result = json.loads(out.read_text())
    assert result["protocol"]["name"] == "paper" and result["protocol"]["terrain"] == "hole"
    [row] = result["rows"]
    assert row["height_m"] == 0.1
    success_rows(result["rows"], 2)
    # Without --heights the hole is 10 cm deep: the same seeded episodes, the same count.
    assert main([*argv, "--json", str(out)]) == 0
    assert json.loads(out.read_text())["rows"] == [row]


def test_eval_on_open_stairs_through_the_cli(tiny_run, tmp_path, capsys) -> None:
    out = tmp_path / "open.json"
    argv = ["eval", "--policy", str(tiny_run), "--terrain", "open-stairs", "--envs", "2"]
    assert main([*argv, "--heights", "0.08", "--json", str(out)]) == 0
    assert "| open-stairs | 8 cm |" in capsys.readouterr().out
    result = json.loads(out.read_text())
    assert result["protocol"]["terrain"] == "open-stairs" and result["rows"][0]["envs"] == 2


def test_cli_terrains_are_the_protocols() -> None:
    from ctbc_hybrid.commands.evaluate import TERRAINS
    from learning.evaluation import TERRAINS as PROTOCOL_TERRAINS
    from learning.evaluation import Protocol

    assert TERRAINS == PROTOCOL_TERRAINS and Protocol().terrain == "stairs"


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--terrain", "lava"], "invalid choice: 'lava'"),
        (["--terrain", "hole", "--protocol", "tracking"], "--terrain='hole'"),
        (["--terrain", "hole", "--heights", "0.5"], "depth=0.5"),
        (["--dr", "frict=1"], "--dr=['frict=1']"),
        (["--dr", "friction_range=2,1"], "friction_range"),
        (["--dr", "off", "--dr", "push=false"], "'off' alone"),
        (["--protocol", "tracking", "--dr", "off"], "no --dr with --protocol tracking"),
        (["--dr-rows", "--dr", "off"], "no --dr off with --dr-rows"),
        (["--dr-rows", "--snapshots"], "--dr-rows"),
        (["--k-ff", "-1"], "--k-ff=-1.0"),
    ],
)
def test_bad_terrain_is_one_line_and_exit_2(
    tiny_run, tmp_path, extra, needle, one_line_exit_2
) -> None:
    one_line_exit_2(["eval", "--policy", str(tiny_run), *extra], needle, tmp_path)


def test_dr_changes_reach_the_env_and_the_record(tiny_run, tmp_path, capsys) -> None:
    from learning.evaluation import Protocol, load_policy, protocol_env_config

    out = tmp_path / "dr.json"
    argv = ["eval", "--policy", str(tiny_run), "--envs", "2", "--heights", "0.08"]
    changes = ["--dr", "friction_range=0.6,1.3", "--dr", "restitution=false"]
    assert main([*argv, *changes, "--json", str(out)]) == 0
    assert "Table III with friction_range=0.6,1.3, restitution=false." in capsys.readouterr().out
    record = json.loads(out.read_text())
    protocol = record["protocol"]
    assert protocol["randomization_overrides"] == ["friction_range=0.6,1.3", "restitution=false"]
    # The record also holds the DR it resolved to: the ranges in force, the restitution gate.
    assert record["randomization"]["friction"] == [0.6, 1.3]
    assert record["randomization"]["restitution"] is None
    argv_gate = [*argv, "--dr", "airborne_gate=speed", "--json", str(out)]
    assert main(argv_gate) == 0
    assert json.loads(out.read_text())["randomization"]["airborne_gate"] == "speed"
    rows = Protocol(
        **{**protocol, "randomization_overrides": tuple(protocol["randomization_overrides"])}
    )
    config = protocol_env_config(load_policy(str(tiny_run)), rows).randomization
    assert config.friction_range == (0.6, 1.3) and not config.restitution and config.push
    assert main([*argv, "--dr", "off", "--json", str(out)]) == 0
    assert "Domain randomisation off." in capsys.readouterr().out
    assert json.loads(out.read_text())["protocol"]["randomization"] is False


def test_dr_rows_sweeps_each_row_alone_and_without(
    tiny_run, tmp_path, capsys, success_rows
) -> None:
    from learning.randomization import ROWS

    out = tmp_path / "rows.json"
    argv = ["eval", "--policy", str(tiny_run), "--envs", "1", "--heights", "0.08", "--dr-rows"]
    assert main([*argv, "--dr", "push_velocity=0.5", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert "| Table III row | alone 8 cm | without 8 cm |" in table
    sweep = json.loads(out.read_text())
    assert [r["row"] for r in sweep["rows"]] == [*ROWS, "push"]
    assert sweep["protocol"]["randomization_overrides"] == ["push_velocity=0.5"]
    for case in [
        sweep["all"],
        sweep["none"],
        *(r[k] for r in sweep["rows"] for k in ("alone", "without")),
    ]:
        success_rows(case, 1)
        assert len(case) == 1
    assert len(table.strip().splitlines()) == 2 + 2 + len(ROWS) + 1


def test_k_ff_is_the_one_evaluated_and_recorded(tiny_run, tmp_path, capsys) -> None:
    out = tmp_path / "kff.json"
    argv = ["eval", "--policy", str(tiny_run), "--envs", "2", "--heights", "0.08"]
    assert main([*argv, "--k-ff", "0", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["k_ff"] == 0.0
