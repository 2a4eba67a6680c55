"""``ctbc profile`` and ``ctbc jig`` take a robot's tread, speed, margin and trigger threshold
from its size (``learning.robot_settings.lift_settings``), not Tron1's, unless given.

A preset keeps the numbers it had (0.30 m, 0.5 m/s, 0.04 m, 10 N); the hobby biped
(tests/fixtures/hobby_biped.urdf, a spec file robot) gets them scaled from Tron1's.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from controllers.instruction import Instruction
from ctbc_hybrid.cli import main
from learning.robot_settings import lift_settings
from models.presets import get_robot
from models.urdf_import import import_urdf

FIXTURE = Path(__file__).parents[1] / "fixtures" / "hobby_biped.urdf"


@pytest.fixture(scope="module")
def hobby_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The hobby biped imported, as a spec file (``ctbc model import`` writes the same)."""
    path = tmp_path_factory.mktemp("robots") / "hobby.json"
    path.write_text(json.dumps(import_urdf(FIXTURE, "hobby", samples=5).spec.to_dict()))
    return path


@pytest.fixture(scope="module")
def hobby_profile(hobby_file: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """``ctbc profile --robot hobby.json --step-height 0.015``, the defaults: file, output."""
    out = tmp_path_factory.mktemp("lift") / "lift.json"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["profile", "--robot", str(hobby_file), "--step-height", "0.015", "--out",
                     str(out)])  # fmt: skip
    assert code == 0
    return out, printed.getvalue()


@pytest.fixture(scope="module")
def hobby_lift(hobby_profile: tuple[Path, str]) -> Path:
    """The optimized lift ``ctbc profile`` planned for the hobby robot by default."""
    return hobby_profile[0]


def _printed_json(text: str) -> dict:
    return json.loads(text[text.index("{") : text.rindex("}") + 1])


def test_a_file_robots_profile_is_planned_on_its_own_tread_speed_and_margin(
    hobby_file: Path, hobby_profile: tuple[Path, str]
) -> None:
    own = lift_settings(get_robot(str(hobby_file)))
    assert own.tread < 0.30 and own.speed < 0.5 and own.margin < 0.04
    lift = Instruction.load(hobby_profile[0])
    used = (lift.step.tread, lift.speed, lift.params["margin"])
    assert used == (own.tread, own.speed, own.margin)
    printed = _printed_json(hobby_profile[1])["settings"]
    assert (printed["tread_m"], printed["speed_m_s"], printed["margin_m"]) == (
        own.tread, own.speed, own.margin
    )  # fmt: skip
    assert printed["given"] == [] and "scaled" in printed["defaults"]


def test_given_values_win_and_a_preset_keeps_its_numbers(
    hobby_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "lift.json"
    given = ["--tread", "0.2", "--speed", "0.1", "--margin", "0.01"]
    argv = ["profile", "--method", "cosine", "--step-height", "0.015", "--out", str(out)]
    assert main([*argv, "--robot", str(hobby_file), *given]) == 0
    lift = Instruction.load(out)
    assert (lift.step.tread, lift.speed) == (0.2, 0.1)
    printed = _printed_json(capsys.readouterr().out)["settings"]
    assert printed["given"] == ["--tread", "--speed", "--margin"] and printed["margin_m"] == 0.01
    for preset in ("tron1", "r0"):
        assert main([*argv, "--robot", preset, "--force"]) == 0
        lift = Instruction.load(out)
        assert (lift.step.tread, lift.speed) == (0.30, 0.5)
        printed = _printed_json(capsys.readouterr().out)["settings"]
        assert (printed["tread_m"], printed["speed_m_s"], printed["margin_m"]) == (0.30, 0.5, 0.04)
    # A preset with a field changed is scaled from its own preset.
    assert main([*argv, "--robot", "tron1", "--set", "wheel_radius=0.10", "--force"]) == 0
    scaled = lift_settings(get_robot("tron1", wheel_radius=0.10))
    assert Instruction.load(out).speed == scaled.speed != 0.5


def test_the_jig_triggers_on_a_file_robots_own_threshold(
    hobby_file: Path, hobby_lift: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Tron1's 10 N is more than the hobby wheel ever pushes on the riser (9.9 N): with it the
    trigger never fires and the lift never plays; scaled by its mass (1.3 N) it clears."""
    own = lift_settings(get_robot(str(hobby_file))).trigger_threshold
    argv = ["jig", "--robot", str(hobby_file), "--instruction", str(hobby_lift)]
    assert main(argv) == 0
    result = _printed_json(capsys.readouterr().out)
    assert result["trigger_threshold_n"] == own < 2.0
    assert result["triggered"] and result["cleared"]
    assert result["max_force_before_trigger"] < 10.0
    assert main([*argv, "--threshold", "10"]) == 0
    assert not _printed_json(capsys.readouterr().out)["triggered"]


def test_a_blind_profiles_speeds_tread_and_margin_are_the_robots(hobby_file: Path) -> None:
    from controllers.blind_lift import DEFAULT_SPEED_RANGE, robot_settings
    from ctbc_hybrid.cli import build_parser
    from ctbc_hybrid.commands.profile import settings_from_args
    from learning.robot_settings import size_ratios

    def settings(*argv: str) -> dict:
        base = ["profile", "--method", "blind", "--out", "x.json"]
        return settings_from_args(build_parser().parse_args([*base, *argv]))

    for preset in ("tron1", "r0"):  # as before: the protocol's band, 0.30 m, its corner margin
        used = settings("--robot", preset)
        assert used["speed_range_m_s"] == ",".join(f"{v:g}" for v in DEFAULT_SPEED_RANGE)
        assert (used["tread_m"], used["margin_m"]) == (0.30, robot_settings(preset)["margin"])
    spec = get_robot(str(hobby_file))
    k = size_ratios(spec)
    used = settings("--robot", str(hobby_file))
    low, high = (float(v) for v in used["speed_range_m_s"].split(","))
    assert (low, high) == pytest.approx((0.45 * k.speed, 0.55 * k.speed))
    assert used["tread_m"] == lift_settings(spec).tread
    assert used["margin_m"] == pytest.approx(robot_settings("hobby")["margin"] * k.height)
    given = settings("--robot", str(hobby_file), "--speed-range", "0.2,0.25", "--margin", "0.01")
    assert (given["speed_range_m_s"], given["margin_m"]) == ("0.2,0.25", 0.01)
    assert given["given"] == ["--margin", "--speed-range"]


def test_each_default_is_read_from_its_one_declaration(capsys: pytest.CaptureFixture[str]) -> None:
    """Tron1's protocol tread and speed, the optimized lift's corner margin and the jig's trigger
    threshold are declared once (controllers.defaults): every dataclass and function default,
    robot_settings' anchors and the --help texts that print them agree with it, and with the
    numbers the presets were tuned with."""
    import inspect

    from controllers import defaults
    from controllers.blind_lift import BlindLiftProblem
    from controllers.instruction_builders import cosine_instruction, projected_cosine_instruction
    from controllers.lift_optimizer import LiftProblem
    from ctbc_hybrid import results
    from ctbc_hybrid.jig_compare import compare_methods
    from learning import robot_settings
    from learning.evaluation import Protocol
    from learning.free_jig import FreeJigConfig
    from learning.jig import run_jig

    def default(function: object, name: str) -> object:
        return inspect.signature(function).parameters[name].default  # type: ignore[arg-type]

    treads = {
        "Protocol": Protocol.tread,
        "LiftProblem": LiftProblem.tread,
        "BlindLiftProblem": BlindLiftProblem.tread,
        "FreeJigConfig": FreeJigConfig.tread,
        "compare_methods": default(compare_methods, "tread"),
        "cosine_instruction": default(cosine_instruction, "tread"),
        "projected_cosine_instruction": default(projected_cosine_instruction, "tread"),
        "results.JIG_TREAD": results.JIG_TREAD,
        "robot_settings": robot_settings.PROTOCOL_TREAD,
    }
    speeds = {
        "Protocol": Protocol.speed,
        "LiftProblem": LiftProblem.speed,
        "FreeJigConfig": FreeJigConfig.speed,
        "compare_methods": default(compare_methods, "speed"),
        "cosine_instruction": default(cosine_instruction, "speed"),
        "projected_cosine_instruction": default(projected_cosine_instruction, "speed"),
        "results.JIG_SPEED": results.JIG_SPEED,
        "robot_settings": robot_settings.PROTOCOL_SPEED,
        "DEFAULT_SPEED_RANGE centre": sum(defaults.DEFAULT_SPEED_RANGE) / 2,
    }
    margins = {
        "LiftProblem": LiftProblem.margin,
        "compare_methods": default(compare_methods, "margin"),
        "results.JIG_MARGIN": results.JIG_MARGIN,
        "robot_settings": robot_settings.LIFT_MARGIN,
    }
    thresholds = {
        "run_jig": default(run_jig, "trigger_threshold"),
        "compare_methods": default(compare_methods, "threshold"),
        "robot_settings": robot_settings.JIG_TRIGGER_THRESHOLD,
    }
    for declared, tuned, found in (
        (defaults.PROTOCOL_TREAD, 0.30, treads),
        (defaults.PROTOCOL_SPEED, 0.5, speeds),
        (defaults.LIFT_MARGIN, 0.04, margins),
        (defaults.JIG_TRIGGER_THRESHOLD, 10.0, thresholds),
    ):
        assert declared == tuned  # what tron1 and r0 were tuned and trained with
        assert {k: v for k, v in found.items() if v != declared} == {}
    helps = {}
    for command in ("profile", "jig"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        helps[command] = " ".join(capsys.readouterr().out.split())
    for command, text in helps.items():
        assert f"(default: {defaults.PROTOCOL_TREAD:.2f} for a preset" in text, command
        assert f"(default: {defaults.PROTOCOL_SPEED:g} for a preset" in text, command
        assert f"(default: {defaults.LIFT_MARGIN:g} for a preset" in text, command
    assert f"(default: {defaults.JIG_TRIGGER_THRESHOLD:g} for a preset" in helps["jig"]
    assert f"the protocol's {defaults.PROTOCOL_SPEED:g} m/s" in helps["profile"]
