"""``ctbc model import``: a URDF becomes a spec that agrees with it; ``--robot FILE.json``."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from ctbc_hybrid.cli import main
from models.checks import compare_with_urdf
from models.errors import InvalidValueError
from models.loaders import load_mujoco
from models.presets import get_robot, r0, robot_from_cli, tron1
from models.robot_spec import RobotSpec
from models.urdf import build_urdf
from models.urdf_import import ASSUMED_FIELDS, FK_TOLERANCE, UrdfImport, import_urdf

FIXTURE = Path(__file__).parents[1] / "fixtures" / "hobby_biped.urdf"
SAMPLES = 20


@pytest.fixture(scope="module")
def hobby() -> UrdfImport:
    return import_urdf(FIXTURE, "hobby", samples=SAMPLES)


def _same(a: object, b: object) -> bool:
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-10, abs_tol=1e-12)
    return a == b


@pytest.mark.parametrize("preset", [tron1, r0], ids=["tron1", "r0"])
def test_a_presets_generated_urdf_imports_as_the_same_spec(preset) -> None:
    spec = preset()
    result = import_urdf(build_urdf(spec), spec.name, tyre=spec.tyre, samples=SAMPLES)
    carried = [f.name for f in dataclasses.fields(RobotSpec) if f.name not in ASSUMED_FIELDS]
    differ = [n for n in carried if not _same(getattr(result.spec, n), getattr(spec, n))]
    assert differ == []
    # With the fields no URDF carries taken from the preset, it is the preset.
    again = result.spec.replace(**{n: getattr(spec, n) for n in ASSUMED_FIELDS})
    assert all(_same(getattr(again, n), getattr(spec, n)) for n in spec.to_dict())
    assert set(result.signs.values()) == {1.0}
    assert result.report["dropped"]["locked_joints"] == []


def test_the_hobby_urdf_agrees_with_its_imported_spec(hobby: UrdfImport) -> None:
    a = hobby.report["agreement"]
    assert a["max_wheel_centre_error_m"] <= FK_TOLERANCE
    assert a["max_joint_anchor_error_m"] <= FK_TOLERANCE
    assert a["total_mass_relative_error"] <= 1e-12
    assert a["default_pose_com_error_m"] <= 1e-9
    assert a["spec_pinocchio_mujoco_fk_error_m"] <= 1e-9
    assert a["spec_joint_limits_equal"]
    spec = hobby.spec
    # The base-frame design values in the fixture's header comment.
    assert _same(spec.base_to_abad, (0.0, 0.06, -0.03))
    assert _same(spec.abad_to_hip, (0.0, 0.025, -0.02))
    assert _same(spec.hip_to_knee, (-0.03, 0.0, -0.10))
    assert _same(spec.knee_to_wheel, (0.03, 0.02, -0.10))  # tyre 8 mm outboard of the joint
    assert _same(spec.hip_com, (-0.015, 0.0, -0.05))
    assert _same((spec.hip_range, spec.knee_range), ((-1.2, 0.6), (-0.3, 2.2)))
    assert (spec.wheel_radius, spec.wheel_width, spec.hip_torque_limit) == (0.03, 0.016, 2.5)
    assert math.isclose(spec.total_mass, 2.83)  # the IMU and the locked head are in the base
    assert hobby.signs == {
        "left_hip_roll": 1.0,
        "left_hip_pitch": -1.0,
        "left_knee": 1.0,
        "left_wheel": -1.0,
        "right_hip_roll": -1.0,
        "right_hip_pitch": 1.0,
        "right_knee": -1.0,
        "right_wheel": 1.0,
    }
    dropped = hobby.report["dropped"]
    assert dropped["locked_joints"] == ["head_pan"]
    assert len(dropped["meshes"]) == 3 and len(dropped["transmissions"]) == 2


def test_one_configuration_by_hand_puts_the_wheels_where_the_urdf_does(
    hobby, wheels_where_the_urdf_puts_them
) -> None:
    """Independent of compare_with_urdf: the signs and tyre offset, applied here."""
    angles = {"abad": 0.2, "hip": -0.7, "knee": 1.1, "wheel": 0.5}
    # The right leg's spec angles mirror the left's, so the URDF's are the mirrored ones too.
    centres = wheels_where_the_urdf_puts_them(hobby, FIXTURE, angles)
    # The legs are bent: the wheel centre moved from its zero-pose place.
    assert abs(centres["R"][2] + 0.25) > 0.02


def test_the_check_catches_a_spec_one_millimetre_off(hobby) -> None:
    model = pin.buildModelFromUrdf(str(FIXTURE), pin.JointModelFreeFlyer())
    x, y, z = hobby.spec.knee_to_wheel
    off = dataclasses.replace(hobby, spec=hobby.spec.replace(knee_to_wheel=(x + 0.001, y, z)))
    assert compare_with_urdf(off, model, samples=5)["max_wheel_centre_error_m"] > 5e-4


def test_the_hobby_robot_simulates_without_blowing_up(hobby) -> None:
    """2 s of MuJoCo at the env's 5 ms step with the PD servos holding the default pose."""
    m = load_mujoco(hobby.spec, floor=True, actuators="pd")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    for i in range(m.nu):
        joint = m.actuator_trnid[i, 0]
        d.ctrl[i] = d.qpos[m.jnt_qposadr[joint]] if m.jnt_limited[joint] else 0.0
    assert m.opt.timestep == 0.005
    for _ in range(400):
        mujoco.mj_step(m, d)
    assert np.isfinite(d.qpos).all()
    assert np.abs(d.qvel).max() < 5.0  # come to rest (it tips over: nothing balances it)
    assert d.qpos[2] > 0.0  # above the floor


def test_robot_file_works_wherever_a_preset_name_does(hobby, tmp_path) -> None:
    from learning.recipe import resolve_settings
    from learning.rewards import RewardConfig

    path = tmp_path / "hobby.json"
    path.write_text(json.dumps(hobby.spec.to_dict()))
    assert get_robot(str(path)) == hobby.spec
    assert robot_from_cli(str(path), ["wheel_radius=0.032"]).wheel_radius == 0.032
    setup = resolve_settings(str(path), ("robot.leg_kp=3.0",))
    assert setup.spec == hobby.spec.replace(leg_kp=3.0)
    rewards = RewardConfig.for_robot(hobby.spec)
    assert setup.env.rewards == rewards
    assert rewards.base_height_target < 0.5 * RewardConfig().base_height_target
    with pytest.raises(InvalidValueError, match="spec file"):
        get_robot(str(tmp_path / "missing.json"))
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(InvalidValueError, match="JSON"):
        get_robot(str(tmp_path / "bad.json"))


def test_import_writes_the_spec_file_model_export_writes(tmp_path, capsys) -> None:
    out = tmp_path / "robots"
    argv = ["model", "import", "--urdf", str(FIXTURE), "--name", "hobby", "--out", str(out)]
    assert main([*argv, "--samples", "5"]) == 0
    printed = capsys.readouterr().out
    assert (
        "hip_L_Joint = -left_hip_pitch" in printed and "abad_R_Joint = -right_hip_roll" in printed
    )
    assert "locked joints ['head_pan']" in printed and "0.008 m along the axis" in printed
    assert "thigh.stl" in printed and "check vs URDF" in printed
    assert (
        main(["model", "export", "--robot", str(out / "hobby.json"), "--out", str(tmp_path)]) == 0
    )
    exported = json.loads((tmp_path / "hobby.json").read_text())
    assert exported == json.loads((out / "hobby.json").read_text())
    assert main([*argv, "--samples", "5"]) == 2  # exists: --force
    assert "--force" in capsys.readouterr().err


def _edit(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


def _broken(kind: str) -> str:
    text = FIXTURE.read_text()
    if kind == "no wheel":
        for side in ("left", "right"):
            text = _edit(
                text,
                f'<joint name="{side}_wheel" type="continuous">',
                f'<joint name="{side}_axle" type="fixed">',
            )
        return text
    if kind == "wheel not continuous":
        return _edit(
            text,
            '<joint name="left_wheel" type="continuous">',
            '<joint name="left_wheel" type="revolute">',
        )
    if kind == "branch":
        return _edit(
            text,
            "</robot>",
            '<link name="probe"/><joint name="left_probe" type="revolute">'
            '<parent link="left_thigh"/><child link="probe"/>'
            '<limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>',
        )
    if kind == "no abad":
        return _edit(
            text,
            '<joint name="left_hip_roll" type="revolute">',
            '<joint name="left_hip_roll" type="fixed">',
        )
    if kind == "zero mass":
        start = text.index('<link name="left_thigh">')
        return text[:start] + _edit(text[start:], '<mass value="0.18"/>', '<mass value="0"/>')
    if kind == "bad inertia":
        start = text.index('<link name="right_shin">')
        return text[:start] + re.sub(r'ixx="[^"]+"', 'ixx="-1e-3"', text[start:], count=1)
    if kind == "asymmetric":
        return _edit(
            text,
            '<origin xyz="0.03 0 -0.1" rpy="3.14159265358979 0.4',
            '<origin xyz="0.031 0 -0.1" rpy="3.14159265358979 0.4',
        )
    if kind == "mesh wheel":
        for side in ("left", "right"):
            start = text.index(f'<link name="{side}_wheel">')
            stop = text.index("</link>", start)
            wheel = re.sub(r"<cylinder [^>]*>", '<mesh filename="tyre.stl"/>', text[start:stop])
            text = text[:start] + wheel + text[stop:]
        return text
    return text


def test_joints_named_explicitly_and_a_wheel_radius_stated_import_the_same(hobby) -> None:
    named = import_urdf(
        FIXTURE,
        "hobby",
        joints={
            "abad": ("right_hip_roll", "left_hip_roll"),
            "knee": ("left_knee", "right_knee"),
            "wheel": ("right_wheel", "left_wheel"),
        },
        wheel_radius=0.0305,
        samples=2,
    )
    assert named.spec == hobby.spec.replace(
        wheel_radius=0.0305,
        **{k: getattr(named.spec, k) for k in ("wheel_kd", "wheel_action_scale")},
    )
    assert named.joints == hobby.joints


def test_a_wheel_with_only_a_mesh_needs_its_radius_stated(tmp_path) -> None:
    with pytest.raises(InvalidValueError, match="no collision cylinder"):
        import_urdf(_broken("mesh wheel"), "x", samples=2)
    stated = import_urdf(_broken("mesh wheel"), "x", wheel_radius=0.03, samples=2)
    # Its width is the uniform disc's of the wheel's moments (the fixture's 0.016 m disc).
    assert math.isclose(stated.spec.wheel_width, 0.016, rel_tol=1e-9)
    assert stated.report["agreement"]["max_wheel_centre_error_m"] <= FK_TOLERANCE


@pytest.mark.parametrize(
    ("kind", "extra", "needle"),
    [
        ("no wheel", [], "wheel joint"),
        (
            "wheel not continuous",
            [],
            "joint left_wheel type='revolute' is invalid: expected continuous",
        ),
        (
            "branch",
            [],
            "joint left_probe='revolute' is invalid: expected no movable joint branching",
        ),
        ("no abad", [], "abduction"),
        ("unknown joint", ["--hip", "left_hip,right_hip"], "unknown hip joint 'left_hip'"),
        ("zero mass", [], "link left_thigh mass=0.0 is invalid: expected > 0 kg"),
        ("bad inertia", [], "link right_shin inertia"),
        ("radius", ["--wheel-radius", "0.035"], "collision cylinder of left_wheel"),
        ("asymmetric", [], "joint right_knee origin"),
        ("preset name", ["--name", "tron1"], "a preset's name"),
    ],
)
def test_bad_urdfs_exit_2_with_one_line_and_write_nothing(
    tmp_path, capsys, kind, extra, needle
) -> None:
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(_broken(kind))
    out = tmp_path / "out"
    argv = ["model", "import", "--urdf", str(urdf), "--out", str(out), "--name", "x", *extra]
    assert main([*argv, "--samples", "2"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], captured.err
    assert not out.exists()


def test_a_urdf_whose_base_frame_faces_y_imports_with_base_rpy(hobby) -> None:
    """The fixture below a root link in which it is turned by +90 degrees about z."""
    text = _edit(
        FIXTURE.read_text(),
        '<robot name="hobby_biped">',
        '<robot name="hobby_biped"><link name="y_forward"/><joint name="turn" type="fixed">'
        '<origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/><parent link="y_forward"/>'
        '<child link="base_link"/></joint>',
    )
    with pytest.raises(InvalidValueError, match="one wheel at \\+y and one at -y"):
        import_urdf(text, "hobby", samples=2)
    turned = import_urdf(text, "hobby", samples=SAMPLES, base_rpy=(0.0, 0.0, -math.pi / 2))
    assert all(_same(getattr(turned.spec, n), getattr(hobby.spec, n)) for n in hobby.spec.to_dict())
    assert turned.report["agreement"]["max_wheel_centre_error_m"] <= FK_TOLERANCE


def test_legs_a_millimetre_from_mirror_images_import_averaged_within_a_stated_tolerance() -> None:
    from models.urdf_import import fk_bound

    text = _broken("asymmetric")  # the right knee 1 mm off the left's mirror image
    result = import_urdf(text, "hobby", samples=SAMPLES, mirror_tolerance=0.002)
    gap = result.report["mirror_gap_m"]
    assert math.isclose(gap, 0.001, rel_tol=1e-6)
    error = result.report["agreement"]["max_wheel_centre_error_m"]
    assert 1e-5 < error <= fk_bound(gap)
    # The mean of both legs: the thigh is 0.5 mm longer in x than the left one's.
    assert math.isclose(result.spec.hip_to_knee[0], -0.0305, abs_tol=1e-9)


def test_the_spec_keeps_the_urdfs_joint_names_and_signs(hobby) -> None:
    from models.robot_spec import robot_joint_names

    own = robot_joint_names(hobby.spec)
    assert {k: (m["urdf"], m["sign"]) for k, m in hobby.report["joint_map"].items()} == own
    assert own["hip_L_Joint"] == ("left_hip_pitch", -1.0)
    assert RobotSpec.from_dict(hobby.spec.to_dict()) == hobby.spec
    # A preset names its joints as the spec does: no map, and its spec file is as before.
    assert "joint_map" not in tron1().to_dict() and tron1().joint_map == ""
    assert robot_joint_names(tron1())["knee_R_Joint"] == ("knee_R_Joint", 1.0)
    for bad in ("hip_L_Joint=-a", hobby.spec.joint_map.replace("right_knee", "left_knee")):
        with pytest.raises(InvalidValueError, match="joint_map"):
            hobby.spec.replace(joint_map=bad)
