"""Legs from presets and from external URDFs (example-robot-data's centauro)."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from models import names
from models.errors import InvalidValueError, LegCannotReachGroundError, UnknownNameError
from models.leg import leg_from_spec, leg_from_urdf
from models.loaders import load_mujoco
from models.presets import get_robot
from models.robot_data import example_robot_urdf

CENTAURO = example_robot_urdf("centauro_description/urdf/centauro.urdf")
HELD = {"hip_yaw_1": 0.0, "ankle_pitch_1": 0.3, "ankle_yaw_1": 0.0}


def test_centauro_leg_matches_the_full_model() -> None:
    leg = leg_from_urdf(CENTAURO, "hip_pitch_1", "knee_pitch_1", "j_wheel_1", 0.124, HELD)
    assert list(leg.model.names)[1:] == ["hip_pitch_1", "knee_pitch_1", "j_wheel_1"]
    full = pin.buildModelFromUrdf(str(CENTAURO))
    data = full.createData()
    hip, knee = full.getJointId("hip_pitch_1"), full.getJointId("knee_pitch_1")
    assert leg.hip_range == pytest.approx(
        (
            full.lowerPositionLimit[full.joints[hip].idx_q],
            full.upperPositionLimit[full.joints[hip].idx_q],
        )
    )
    assert leg.knee_velocity_limit == pytest.approx(full.velocityLimit[full.joints[knee].idx_v])
    rng = np.random.default_rng(0)
    for _ in range(50):
        q_hip, q_knee = rng.uniform(*leg.hip_range), rng.uniform(*leg.knee_range)
        q = pin.neutral(full)
        for name, value in HELD.items():
            q[full.joints[full.getJointId(name)].idx_q] = value
        q[full.joints[hip].idx_q], q[full.joints[knee].idx_q] = q_hip, q_knee
        pin.forwardKinematics(full, data, q)
        expected = data.oMi[full.getJointId("j_wheel_1")].translation
        np.testing.assert_allclose(leg.wheel_centre_in_root(q_hip, q_knee), expected, atol=1e-12)


@pytest.mark.parametrize("robot", ["tron1", "r0"])
@pytest.mark.parametrize("side", names.SIDES)
def test_preset_leg_matches_mujoco(robot: str, side: names.Side) -> None:
    spec = get_robot(robot)
    leg = leg_from_spec(spec, side)
    m = load_mujoco(spec)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q_hip, q_knee = rng.uniform(*leg.hip_range), rng.uniform(*leg.knee_range)
        d.qpos[:] = 0
        d.qpos[3] = 1.0  # base at the origin, identity orientation
        d.qpos[m.jnt_qposadr[m.joint(leg.hip_joint).id]] = q_hip
        d.qpos[m.jnt_qposadr[m.joint(leg.knee_joint).id]] = q_knee
        mujoco.mj_kinematics(m, d)
        wheel = d.xpos[m.body(names.link_name("wheel", side)).id]
        np.testing.assert_allclose(leg.wheel_centre_in_root(q_hip, q_knee), wheel, atol=1e-9)


def test_paper_lift_signs_raise_the_wheel_straight_up() -> None:
    # hip +a, knee +2a on the left (hip -a, knee -2a on the right) with LimX's axes lift the
    # wheel with no fore-aft shift on Tron1's symmetric zero pose (FACTS.md: 0.207 m at a = 0.5).
    spec = get_robot("tron1")
    for side, sign in (("L", 1.0), ("R", -1.0)):
        leg = leg_from_spec(spec, side)  # type: ignore[arg-type]
        assert leg.lift_signs() == (int(sign), int(sign))
        low = leg.wheel_centre_in_root(0.0, 0.0)
        high = leg.wheel_centre_in_root(sign * 0.5, sign * 1.0)
        assert high[2] - low[2] == pytest.approx(0.207, abs=1e-3)
        assert high[0] == pytest.approx(low[0], abs=1e-9)


def test_bad_external_legs_raise_typed_errors() -> None:
    args = ("hip_pitch_1", "knee_pitch_1", "j_wheel_1")
    with pytest.raises(UnknownNameError, match="knee_pitch_1"):
        leg_from_urdf(CENTAURO, "hip_pitch_1", "knee_pich_1", "j_wheel_1", 0.124)
    with pytest.raises(InvalidValueError, match="wheel_radius"):
        leg_from_urdf(CENTAURO, *args, 0.0)
    with pytest.raises(InvalidValueError, match="below the hip"):
        leg_from_urdf(CENTAURO, "knee_pitch_1", "hip_pitch_1", "j_wheel_1", 0.124)
    with pytest.raises(InvalidValueError, match="parallel"):
        leg_from_urdf(CENTAURO, *args, 0.124, {"ankle_yaw_1": 0.6})
    with pytest.raises(InvalidValueError, match="y axis"):
        leg_from_urdf(CENTAURO, *args, 0.124, {"hip_yaw_1": 0.6})
    with pytest.raises(InvalidValueError, match="urdf"):
        leg_from_urdf("/nonexistent.urdf", *args, 0.124)


LIMIT = '<limit lower="-1" upper="1" effort="10" velocity="5"/>'
UPSIDE_DOWN = f"""<robot name="up">
  <link name="base"/><link name="thigh"/><link name="shank"/><link name="wheel"/>
  <joint name="hip" type="revolute"><parent link="base"/><child link="thigh"/>
    <origin xyz="0 0 0"/><axis xyz="0 1 0"/>{LIMIT}</joint>
  <joint name="knee" type="revolute"><parent link="thigh"/><child link="shank"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>{LIMIT}</joint>
  <joint name="spin" type="continuous"><parent link="shank"/><child link="wheel"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit effort="10" velocity="20"/></joint>
</robot>"""


def test_a_leg_pointing_up_cannot_reach_the_ground(tmp_path) -> None:
    path = tmp_path / "up.urdf"
    path.write_text(UPSIDE_DOWN)
    with pytest.raises(LegCannotReachGroundError, match="below the hip"):
        leg_from_urdf(path, "hip", "knee", "spin", 0.1)
