"""Pinocchio (URDF) and MuJoCo (MJCF) models generated from one RobotSpec agree."""

from __future__ import annotations

import dataclasses
import json

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from models import names
from models.errors import InvalidValueError, LegCannotReachGroundError, UnknownNameError
from models.kinematic_tree import standing_height
from models.loaders import load_mujoco, load_pinocchio, pinocchio_configuration
from models.presets import PRESETS, get_robot, robot_from_cli
from models.robot_spec import RobotSpec, field_docs, field_names

SPECS = {
    "tron1": get_robot("tron1"),
    "r0": get_robot("r0"),
    "tron1_r10_heavy": get_robot("tron1", wheel_radius=0.10, base_mass=12.0),
}


def _random_qpos(m: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
    qpos = np.zeros(m.nq)
    qpos[:3] = rng.uniform(-1.0, 1.0, 3)
    quat = rng.normal(size=4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    for j in range(1, m.njnt):
        adr = m.jnt_qposadr[j]
        if m.jnt_limited[j]:
            lo, hi = m.jnt_range[j]
            qpos[adr] = rng.uniform(lo, hi)
        else:
            qpos[adr] = rng.uniform(-np.pi, np.pi)
    return qpos


@pytest.fixture(params=sorted(SPECS), scope="module")
def models(request: pytest.FixtureRequest) -> tuple[RobotSpec, mujoco.MjModel, pin.Model]:
    spec = SPECS[request.param]
    return spec, load_mujoco(spec), load_pinocchio(spec)


def test_joint_anchors_and_wheel_centres_agree(models) -> None:
    _, m, pm = models
    d, pd = mujoco.MjData(m), pm.createData()
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(100):
        qpos = _random_qpos(m, rng)
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        pin.forwardKinematics(pm, pd, pinocchio_configuration(pm, m, qpos))
        for name in names.JOINT_NAMES:
            anchor_mj = d.xanchor[m.joint(name).id]
            anchor_pin = pd.oMi[pm.getJointId(name)].translation
            worst = max(worst, float(np.abs(anchor_mj - anchor_pin).max()))
        for side in names.SIDES:
            centre_mj = d.xpos[m.body(names.link_name("wheel", side)).id]
            centre_pin = pd.oMi[pm.getJointId(names.joint_name("wheel", side))].translation
            worst = max(worst, float(np.abs(centre_mj - centre_pin).max()))
            rot_mj = d.xmat[m.body(names.link_name("wheel", side)).id].reshape(3, 3)
            rot_pin = pd.oMi[pm.getJointId(names.joint_name("wheel", side))].rotation
            np.testing.assert_allclose(rot_mj, rot_pin, atol=1e-9)
    assert worst <= 1e-6, worst


def test_mass_com_and_inertia_agree(models) -> None:
    spec, m, pm = models
    d, pd = mujoco.MjData(m), pm.createData()
    assert m.body_mass.sum() == pytest.approx(spec.total_mass, abs=1e-9)
    assert pin.computeTotalMass(pm) == pytest.approx(spec.total_mass, abs=1e-9)
    rng = np.random.default_rng(1)
    armature = m.dof_armature[6:]
    for _ in range(20):
        qpos = _random_qpos(m, rng)
        d.qpos[:] = qpos
        mujoco.mj_forward(m, d)
        q = pinocchio_configuration(pm, m, qpos)
        com_pin = pin.centerOfMass(pm, pd, q)
        np.testing.assert_allclose(d.subtree_com[m.body(names.BASE_LINK).id], com_pin, atol=1e-9)
        # The joint-joint block of the mass matrix is independent of how each simulator
        # parametrises the base velocity, so it must agree (MuJoCo adds armature).
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        mass_pin = pin.crba(pm, pd, q)
        mass_pin = np.triu(mass_pin) + np.triu(mass_pin, 1).T
        order = [pm.joints[pm.getJointId(m.joint(j).name)].idx_v for j in range(1, m.njnt)]
        np.testing.assert_allclose(
            full[6:, 6:] - np.diag(armature), mass_pin[np.ix_(order, order)], atol=1e-9
        )


def test_joint_limits_agree(models) -> None:
    spec, m, pm = models
    for name in names.JOINT_NAMES:
        jid_mj, jid_pin = m.joint(name).id, pm.getJointId(name)
        idx_q, idx_v = pm.joints[jid_pin].idx_q, pm.joints[jid_pin].idx_v
        kind = name.split("_")[0]
        torque = getattr(spec, f"{kind}_torque_limit")
        velocity = getattr(spec, f"{kind}_velocity_limit")
        assert pm.effortLimit[idx_v] == pytest.approx(torque)
        assert pm.velocityLimit[idx_v] == pytest.approx(velocity)
        np.testing.assert_allclose(m.actuator(name).ctrlrange, [-torque, torque])
        if kind == "wheel":
            assert not m.jnt_limited[jid_mj]
            continue
        lo_pin, hi_pin = pm.lowerPositionLimit[idx_q], pm.upperPositionLimit[idx_q]
        np.testing.assert_allclose(m.jnt_range[jid_mj], [lo_pin, hi_pin], atol=1e-12)
        left = getattr(spec, f"{kind}_range")
        side = name.split("_")[1]
        expected = names.side_range(kind, side, left)  # type: ignore[arg-type]
        np.testing.assert_allclose([lo_pin, hi_pin], expected, atol=1e-12)


def test_mirror_symmetry_of_the_default_pose() -> None:
    spec = SPECS["tron1"].replace(default_hip=0.3, default_knee=0.5, default_abad=0.1)
    m = load_mujoco(spec)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_kinematics(m, d)
    for kind in names.JOINT_KINDS:
        left = d.xpos[m.body(names.link_name(kind, "L")).id]
        right = d.xpos[m.body(names.link_name(kind, "R")).id]
        np.testing.assert_allclose(right, left * [1, -1, 1], atol=1e-12)


def test_home_keyframe_stands_on_the_floor(models) -> None:
    spec, m, _ = models
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    for side in names.SIDES:
        centre = d.xpos[m.body(names.link_name("wheel", side)).id]
        assert centre[2] == pytest.approx(spec.wheel_radius, abs=1e-9)
    assert d.qpos[2] == pytest.approx(standing_height(spec))


def test_sensors_are_present_and_wheel_force_is_the_world_on_the_wheel() -> None:
    spec = SPECS["tron1"]
    m = load_mujoco(spec)
    expected = [
        names.GYRO_SENSOR,
        names.ORIENTATION_SENSOR,
        names.ACCELEROMETER_SENSOR,
        names.BASE_LINVEL_SENSOR,
        *(names.sensor_name("jointpos", j) for j in names.JOINT_NAMES),
        *(names.sensor_name("jointvel", j) for j in names.JOINT_NAMES),
        *(names.body_contact_sensor(b) for b in names.PENALISED_BODIES),
        *(names.wheel_contact_sensor(s) for s in names.SIDES),
        *(names.wheel_normal_sensor(s) for s in names.SIDES),
    ]
    assert [m.sensor(i).name for i in range(m.nsensor)] == expected
    assert [m.actuator(i).name for i in range(m.nu)] == list(names.JOINT_NAMES)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    home = d.qpos.copy()
    qadr = [m.jnt_qposadr[m.joint(j).id] for j in names.JOINT_NAMES]
    vadr = [m.jnt_dofadr[m.joint(j).id] for j in names.JOINT_NAMES]
    legs = np.array(["wheel" not in j for j in names.JOINT_NAMES])
    for _ in range(40):  # hold the default pose with the spec's PD law for 0.2 s
        torque = spec.leg_kp * (home[qadr] - d.qpos[qadr]) - spec.leg_kd * d.qvel[vadr]
        d.ctrl[:] = np.where(legs, torque, -spec.wheel_kd * d.qvel[vadr])
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    total_z = 0.0
    for side in names.SIDES:
        wheel = m.body(names.link_name("wheel", side)).id
        by_hand = np.zeros(3)
        for i in range(d.ncon):
            con = d.contact[i]
            bodies = (m.geom_bodyid[con.geom1], m.geom_bodyid[con.geom2])
            if wheel not in bodies:
                continue
            f6 = np.zeros(6)
            mujoco.mj_contactForce(m, d, i, f6)
            world = con.frame.reshape(3, 3).T @ f6[:3]  # force on geom2 from geom1
            by_hand += world if bodies[1] == wheel else -world
        sensed = d.sensor(names.wheel_contact_sensor(side)).data
        np.testing.assert_allclose(sensed, by_hand, atol=1e-9)
        total_z += sensed[2]
    weight = spec.total_mass * 9.81
    assert 0.5 * weight < total_z < 1.5 * weight


def test_spec_json_round_trip_and_field_docs() -> None:
    spec = SPECS["tron1_r10_heavy"]
    assert RobotSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    docs = field_docs()
    assert set(docs) == set(field_names())
    # Every field states a unit (or says it has none).
    for name, doc in docs.items():
        assert "[" in doc or name in {"name", "tyre"}, name


def test_overrides_from_cli_strings() -> None:
    spec = robot_from_cli("tron1", ["wheel_radius=0.10", "base_com=0.05,0,-0.16"])
    assert spec.wheel_radius == 0.10
    assert spec.base_com == (0.05, 0.0, -0.16)
    assert set(PRESETS) == {"tron1", "r0"}


@pytest.mark.parametrize(
    ("changes", "error", "field"),
    [
        ({"wheel_radius": -0.1}, InvalidValueError, "wheel_radius"),
        ({"wheel_radius": 0.0}, InvalidValueError, "wheel_radius"),
        ({"knee_range": (1.0, -1.0)}, InvalidValueError, "knee_range"),
        ({"base_mass": float("nan")}, InvalidValueError, "base_mass"),
        ({"hip_inertia": (0.01, 0.01, 0.5)}, InvalidValueError, "hip_inertia"),
        ({"knee_to_wheel": (0.15, 0.04, 0.10)}, LegCannotReachGroundError, "knee_to_wheel"),
        ({"base_size": (0.3, 0.3, 2.5)}, LegCannotReachGroundError, "knee_to_wheel"),
        ({"default_knee": 2.0}, InvalidValueError, "default_knee"),
    ],
)
def test_bad_specs_raise_typed_errors(changes, error, field) -> None:
    with pytest.raises(error) as info:
        SPECS["tron1"].replace(**changes)
    assert info.value.field == field
    assert field in str(info.value)


def test_unknown_names_list_valid_ones() -> None:
    with pytest.raises(UnknownNameError, match="tron1"):
        get_robot("tron2")
    with pytest.raises(UnknownNameError, match="wheel_radius"):
        robot_from_cli("tron1", ["wheel_radus=0.1"])
    with pytest.raises(InvalidValueError, match="base_com"):
        robot_from_cli("tron1", ["base_com=0.1,0.2"])


def test_the_tree_builder_reads_the_fields_without_the_spec_checks() -> None:
    # models.robot_spec checks a spec with the tree; the tree reads only the fields
    # (models.robot_fields), so the two modules do not import each other.
    import subprocess
    import sys

    code = "import sys, models.kinematic_tree; print('models.robot_spec' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    # One declaration of the fields: RobotSpec adds none, and every one has its unit's docstring.
    from models.robot_fields import RobotFields

    assert field_names() == tuple(f.name for f in dataclasses.fields(RobotFields))
    assert set(field_docs()) == set(field_names())
