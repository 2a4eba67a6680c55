"""Hip-knee-wheel legs (no abduction joint): the spec, its models and ``ctbc model import``.

Such a robot has only its real joints everywhere: 6 joints in its layout, URDF, MJCF (actuators
and sensors) and joint map, and no abad field in its spec file.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ctbc_hybrid.cli import main
from models import names
from models.checks import compare_models
from models.errors import InvalidValueError, UnknownNameError
from models.loaders import load_mujoco, load_pinocchio
from models.presets import get_robot, tron1
from models.robot_spec import NO_ABAD_FIELDS, RobotSpec
from models.urdf import build_urdf
from models.urdf_import import ASSUMED_FIELDS, FK_TOLERANCE, UrdfImport, import_urdf

FIXTURE = Path(__file__).parents[1] / "fixtures" / "hobby_biped_hkw.urdf"
SAMPLES = 20
HKW_JOINTS = (
    "hip_L_Joint",
    "knee_L_Joint",
    "wheel_L_Joint",
    "hip_R_Joint",
    "knee_R_Joint",
    "wheel_R_Joint",
)


@pytest.fixture(scope="module")
def hkw() -> UrdfImport:
    return import_urdf(FIXTURE, "hobby_hkw", samples=SAMPLES)


def test_the_layout_of_a_hip_knee_wheel_robot_has_its_six_joints() -> None:
    layout = names.joint_layout("hip-knee-wheel")
    assert layout.joint_names == HKW_JOINTS and layout.num_joints == 6
    assert layout.leg_joint_names == ("hip_L_Joint", "knee_L_Joint", "hip_R_Joint", "knee_R_Joint")
    assert layout.leg_index == (0, 1, 3, 4) and layout.wheel_index == (2, 5)
    assert layout.index("knee", "R") == 4 and not layout.has_abad
    assert layout.penalised_bodies == (
        "base_Link",
        "hip_L_Link",
        "knee_L_Link",
        "hip_R_Link",
        "knee_R_Link",
    )
    assert layout.termination_bodies == ("base_Link",)
    # LimX's layout is the module's constants, unchanged.
    limx = tron1().layout
    assert limx is names.LIMX_LAYOUT and limx.joint_names == names.JOINT_NAMES
    assert limx.leg_index == (0, 1, 2, 4, 5, 6) and limx.wheel_index == (3, 7)
    assert names.TERMINATION_BODIES == ("base_Link", "abad_L_Link", "abad_R_Link")
    with pytest.raises(UnknownNameError, match="leg_topology"):
        names.joint_layout("hip-wheel")


def test_the_hip_knee_wheel_urdf_imports_without_abad_and_agrees_with_the_urdf(hkw) -> None:
    spec = hkw.spec
    assert spec.leg_topology == "hip-knee-wheel" and spec.layout.joint_names == HKW_JOINTS
    a = hkw.report["agreement"]
    # Pinocchio on the original URDF and on the spec's generated one, random configurations.
    assert a["samples"] == SAMPLES and a["max_wheel_centre_error_m"] <= FK_TOLERANCE
    assert a["max_joint_anchor_error_m"] <= FK_TOLERANCE
    assert a["total_mass_relative_error"] <= 1e-12 and a["default_pose_com_error_m"] <= 1e-9
    assert a["spec_pinocchio_mujoco_fk_error_m"] <= 1e-9 and a["spec_joint_limits_equal"]
    # The fixture's header: the hip joint's base-frame origin and the leg below it.
    assert np.allclose(spec.base_to_abad, (0.0, 0.085, -0.05), atol=1e-12)
    assert np.allclose(spec.hip_to_knee, (-0.03, 0.0, -0.10), atol=1e-12)
    assert np.allclose(spec.knee_to_wheel, (0.03, 0.02, -0.10), atol=1e-12)
    assert (spec.hip_range, spec.knee_range) == ((-1.2, 0.6), (-0.3, 2.2))
    assert math.isclose(spec.total_mass, 2.83)  # the brackets are in the base now
    assert math.isclose(spec.base_mass, 1.6 + 0.02 + 0.15 + 2 * 0.12)
    assert hkw.signs == {
        "left_hip_pitch": -1.0,
        "left_knee": 1.0,
        "left_wheel": -1.0,
        "right_hip_pitch": 1.0,
        "right_knee": -1.0,
        "right_wheel": 1.0,
    }
    mapped = spec.joint_map.split(",")
    assert [m.split("=")[0] for m in mapped] == list(HKW_JOINTS)
    assert hkw.report["joints"]["L"] == {
        "hip": "left_hip_pitch",
        "knee": "left_knee",
        "wheel": "left_wheel",
    }


def test_one_configuration_by_hand_puts_the_hkw_wheels_where_the_urdf_does(
    hkw, wheels_where_the_urdf_puts_them
) -> None:
    """Independent of compare_with_urdf: the signs and the tyre offset applied here."""
    centres = wheels_where_the_urdf_puts_them(
        hkw, FIXTURE, {"hip": -0.7, "knee": 1.1, "wheel": 0.5}
    )
    assert abs(centres["R"][2] + 0.25) > 0.02  # the legs are bent


def test_the_spec_file_has_no_abad_field_and_round_trips(hkw, tmp_path) -> None:
    spec = hkw.spec
    data = spec.to_dict()
    assert not set(NO_ABAD_FIELDS) & set(data) and data["leg_topology"] == "hip-knee-wheel"
    assert RobotSpec.from_dict(data) == spec
    path = tmp_path / "hkw.json"
    path.write_text(json.dumps(data))
    assert get_robot(str(path)) == spec
    # LimX's spec files carry no leg_topology and load as before.
    assert "leg_topology" not in tron1().to_dict()
    assert RobotSpec.from_dict(tron1().to_dict()) == tron1()


def test_spec_to_urdf_to_import_round_trips_a_hip_knee_wheel_robot(hkw) -> None:
    spec = hkw.spec
    again = import_urdf(build_urdf(spec), spec.name, tyre=spec.tyre, samples=SAMPLES).spec
    carried = [
        f.name
        for f in dataclasses.fields(RobotSpec)
        if f.name not in ASSUMED_FIELDS and f.name != "joint_map"
    ]
    differ = [n for n in carried if getattr(again, n) != pytest.approx(getattr(spec, n))]
    assert differ == []
    assert again.joint_map == ""  # the generated URDF's joints are the spec's own


def test_the_models_have_six_joints_actuators_and_sensors_and_agree(hkw) -> None:
    spec = hkw.spec
    m = load_mujoco(spec, actuators="pd")
    hinges = [
        m.joint(j).name for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
    ]
    assert sorted(hinges) == sorted(HKW_JOINTS)
    assert [m.actuator(i).name for i in range(m.nu)] == list(HKW_JOINTS)
    # Position servos on the 4 leg joints, velocity servos on the 2 wheels.
    positions = [m.actuator(i).name for i in range(m.nu) if m.actuator_biasprm[i, 1] != 0]
    assert positions == ["hip_L_Joint", "knee_L_Joint", "hip_R_Joint", "knee_R_Joint"]
    sensors = {m.sensor(i).name for i in range(m.nsensor)}
    assert {names.sensor_name("jointpos", j) for j in HKW_JOINTS} <= sensors
    assert names.body_contact_sensor("hip_L_Link") in sensors
    assert not any("abad" in s for s in sensors)
    bodies = {m.body(i).name for i in range(m.nbody)}
    assert not any("abad" in b for b in bodies)
    pin_model = load_pinocchio(spec)
    assert pin_model.njoints == 2 + 6  # universe, free flyer, 6 joints
    check = compare_models(pin_model, m, samples=SAMPLES)
    assert check["max_fk_error_m"] < 1e-9 and check["max_com_error_m"] < 1e-9
    assert check["joint_limits_equal"]
    # The home keyframe stands on the floor: the wheels' lowest point at z = 0.
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_kinematics(m, d)
    wheel = d.xpos[m.body(names.link_name("wheel", "L")).id]
    assert abs(wheel[2] - spec.wheel_radius) < 1e-9


def test_tron1_without_abad_keeps_the_hip_where_the_abad_put_it() -> None:
    spec = tron1()
    hkw = spec.without_abad()
    hip = np.add(spec.base_to_abad, spec.abad_to_hip)
    assert np.allclose(hkw.base_to_abad, hip) and hkw.layout.num_joints == 6
    assert math.isclose(hkw.total_mass, spec.total_mass - 2 * spec.abad_mass)
    assert hkw.without_abad() is hkw
    check = compare_models(load_pinocchio(hkw), load_mujoco(hkw), samples=5)
    assert check["max_fk_error_m"] < 1e-9


@pytest.mark.parametrize(
    ("changes", "field"),
    [({"abad_mass": 1.0}, "abad_mass"), ({"abad_to_hip": (0.0, 0.02, 0.0)}, "abad_to_hip")],
)
def test_abad_values_on_a_leg_without_abad_are_refused(changes, field) -> None:
    with pytest.raises(InvalidValueError, match=f"^{field}=.*leg without an abad joint"):
        tron1().without_abad().replace(**changes)
    with pytest.raises(UnknownNameError, match="leg_topology"):
        tron1().replace(leg_topology="hip-wheel")


def test_model_import_and_check_of_a_hip_knee_wheel_urdf(tmp_path, capsys) -> None:
    out = tmp_path / "robots"
    argv = ["model", "import", "--urdf", str(FIXTURE), "--name", "hkw", "--out", str(out)]
    assert main([*argv, "--samples", "5"]) == 0
    printed = capsys.readouterr().out
    assert "6 joints, legs hip-knee-wheel, no abduction joint" in printed
    assert "hip_L_Joint = -left_hip_pitch" in printed and "abad" not in printed.split("check")[0]
    written = json.loads((out / "hkw.json").read_text())
    assert written["leg_topology"] == "hip-knee-wheel" and "abad_mass" not in written
    assert main(["model", "check", "--robot", str(out / "hkw.json"), "--samples", "5"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["max_fk_error_m"] < 1e-9 and report["joint_limits_equal"]
    # Naming an abad joint the legs do not have is refused.
    assert main([*argv, "--force", "--samples", "2", "--abad", "left_knee,right_knee"]) == 2
