"""CasADi leg kinematics cross-checked against Pinocchio and finite differences."""

from __future__ import annotations

import sys
from pathlib import Path

import casadi
import numpy as np
import pinocchio
import pytest

from controllers.leg_kinematics import LegKinematics, casadi_frame_placement, leg_kinematics
from models.errors import InvalidValueError, UnknownNameError

NUM_CONFIGURATIONS = 100
TOLERANCE = 1e-9
FD_STEP = 1e-6
FD_TOLERANCE = 1e-7

CENTAURO_URDF = Path(
    "cmeel.prefix/share/example-robot-data/robots/centauro_description/urdf/centauro.urdf"
)

# A leg exercising every 1-DoF joint kind the URDF parser makes: unaligned revolute (hip), a
# negative coordinate axis (knee, also unaligned in Pinocchio), prismatic along z (slide), an
# unaligned prismatic (ankle_slide), an unaligned continuous wheel (cos/sin coordinates) and a
# fixed joint with a rotation (marker).
TOY_LEG_URDF = """
<robot name="toy_leg">
  <link name="base"/><link name="thigh"/><link name="shank"/><link name="slider"/>
  <link name="ankle"/><link name="wheel"/><link name="tyre_marker"/>
  <joint name="hip" type="revolute">
    <parent link="base"/><child link="thigh"/>
    <origin xyz="0.1 -0.05 0.2" rpy="0.3 -0.2 0.1"/>
    <axis xyz="0 0.6 0.8"/><limit lower="-2" upper="2" effort="10" velocity="10"/>
  </joint>
  <joint name="knee" type="revolute">
    <parent link="thigh"/><child link="shank"/>
    <origin xyz="0.02 0.01 -0.3" rpy="0 0.4 0"/>
    <axis xyz="0 -1 0"/><limit lower="-2" upper="2" effort="10" velocity="10"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="shank"/><child link="slider"/>
    <origin xyz="0 0 -0.25" rpy="0.2 0 -0.1"/>
    <axis xyz="0 0 1"/><limit lower="-0.1" upper="0.1" effort="10" velocity="1"/>
  </joint>
  <joint name="ankle_slide" type="prismatic">
    <parent link="slider"/><child link="ankle"/>
    <origin xyz="0.01 0 -0.05"/>
    <axis xyz="0.6 0.8 0"/><limit lower="-0.1" upper="0.1" effort="10" velocity="1"/>
  </joint>
  <joint name="wheel_joint" type="continuous">
    <parent link="ankle"/><child link="wheel"/>
    <origin xyz="0 0.03 -0.02" rpy="0 0 0.5"/>
    <axis xyz="0 0.8 -0.6"/>
  </joint>
  <joint name="marker" type="fixed">
    <parent link="wheel"/><child link="tyre_marker"/>
    <origin xyz="0 0 -0.1" rpy="0.1 0.2 0.3"/>
  </joint>
</robot>
"""


def _centauro_path() -> Path:
    for entry in sys.path:
        candidate = Path(entry) / CENTAURO_URDF
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(
        f"{CENTAURO_URDF} not found on sys.path; pip install example-robot-data"
    )


@pytest.fixture(scope="module")
def centauro() -> pinocchio.Model:
    return pinocchio.buildModelFromUrdf(str(_centauro_path()))


@pytest.fixture(scope="module")
def centauro_free_flyer() -> pinocchio.Model:
    return pinocchio.buildModelFromUrdf(str(_centauro_path()), pinocchio.JointModelFreeFlyer())


@pytest.fixture(scope="module")
def toy_leg() -> pinocchio.Model:
    return pinocchio.buildModelFromXML(TOY_LEG_URDF)


def _multi_dof_model() -> pinocchio.Model:
    """Free flyer -> spherical -> translation -> planar -> unbounded RZ -> RX, with a tool frame."""
    model = pinocchio.Model()
    rng = np.random.default_rng(3)
    joints = [
        pinocchio.JointModelFreeFlyer(),
        pinocchio.JointModelSpherical(),
        pinocchio.JointModelTranslation(),
        pinocchio.JointModelPlanar(),
        pinocchio.JointModelRUBZ(),
        pinocchio.JointModelRX(),
    ]
    parent = 0
    for index, joint in enumerate(joints):
        placement = pinocchio.SE3.Random() if index else pinocchio.SE3.Identity()
        parent = model.addJoint(parent, joint, placement, f"joint_{index}")
    placement = pinocchio.SE3(pinocchio.rpy.rpyToMatrix(*rng.normal(size=3)), rng.normal(size=3))
    model.addFrame(pinocchio.Frame("tool", parent, placement, pinocchio.FrameType.OP_FRAME))
    return model


def _random_configurations(model: pinocchio.Model, count: int, seed: int) -> np.ndarray:
    """(count, nq) configurations within [-pi, pi] per coordinate (unit quaternions, cos/sin)."""
    pinocchio.seed(seed)
    bound = np.full(model.nq, np.pi)
    return np.array([pinocchio.randomConfiguration(model, -bound, bound) for _ in range(count)])


def _assert_placements_match(model: pinocchio.Model, frame_ids: list[int], seed: int) -> None:
    data = model.createData()
    configurations = _random_configurations(model, NUM_CONFIGURATIONS, seed)
    batch = configurations.T  # (nq, N): casadi maps a function over columns
    for frame_id in frame_ids:
        positions, rotations = casadi_frame_placement(model, frame_id)(batch)
        positions = np.array(positions)  # (3, N)
        rotations = np.array(rotations).reshape(3, NUM_CONFIGURATIONS, 3)  # [R_0 | R_1 | ...]
        for k, q in enumerate(configurations):
            pinocchio.framesForwardKinematics(model, data, q)
            expected = data.oMf[frame_id]
            name = model.frames[frame_id].name
            np.testing.assert_allclose(
                positions[:, k], expected.translation, atol=TOLERANCE, rtol=0, err_msg=name
            )
            np.testing.assert_allclose(
                rotations[:, k, :], expected.rotation, atol=TOLERANCE, rtol=0, err_msg=name
            )


@pytest.mark.parametrize("model_name", ["centauro", "centauro_free_flyer", "toy_leg"])
def test_every_frame_placement_matches_pinocchio(
    model_name: str, request: pytest.FixtureRequest
) -> None:
    model = request.getfixturevalue(model_name)
    _assert_placements_match(model, list(range(len(model.frames))), seed=1)


def test_multi_dof_joints_match_pinocchio() -> None:
    model = _multi_dof_model()
    _assert_placements_match(model, [model.getFrameId("tool")], seed=2)


def test_toy_leg_has_the_joint_kinds_it_claims(toy_leg: pinocchio.Model) -> None:
    kinds = {str(joint.shortname()) for joint in toy_leg.joints[1:]}
    assert {
        "JointModelRevoluteUnaligned",
        "JointModelPZ",
        "JointModelPrismaticUnaligned",
        "JointModelRevoluteUnboundedUnaligned",
    } <= kinds


def test_unsupported_joint_type_names_joint_and_type() -> None:
    model = pinocchio.Model()
    joint_id = model.addJoint(
        0, pinocchio.JointModelSphericalZYX(), pinocchio.SE3.Identity(), "gimbal"
    )
    model.addFrame(
        pinocchio.Frame("tip", joint_id, pinocchio.SE3.Identity(), pinocchio.FrameType.OP_FRAME)
    )
    with pytest.raises(InvalidValueError, match="gimbal") as error:
        casadi_frame_placement(model, "tip")
    assert error.value.value == "JointModelSphericalZYX"


def test_unknown_frame_lists_valid_frames(toy_leg: pinocchio.Model) -> None:
    with pytest.raises(UnknownNameError) as error:
        casadi_frame_placement(toy_leg, "wheeel")
    assert "wheel" in error.value.valid_names
    assert "did you mean" in str(error.value)
    with pytest.raises(InvalidValueError):
        casadi_frame_placement(toy_leg, len(toy_leg.frames))


def _position_jacobian(model: pinocchio.Model, frame: str) -> casadi.Function:
    """q (nq,) -> d(position in world)/dq, shape (3, nq)."""
    q = casadi.SX.sym("q", model.nq)
    position, _ = casadi_frame_placement(model, frame)(q)
    return casadi.Function("jacobian", [q], [casadi.jacobian(position, q)])


@pytest.mark.parametrize("model_name", ["centauro", "toy_leg"])
def test_frame_jacobian_matches_pinocchio_and_finite_differences(
    model_name: str, request: pytest.FixtureRequest
) -> None:
    model = request.getfixturevalue(model_name)
    data = model.createData()
    frame = "wheel_1" if model_name == "centauro" else "tyre_marker"
    frame_id = model.getFrameId(frame)
    jacobian = _position_jacobian(model, frame)
    position = casadi_frame_placement(model, frame)
    # One-coordinate joints only, except the toy wheel (cos, sin): compare its neighbours' columns.
    columns_q = [j.idx_q for j in model.joints[1:] if j.nq == 1]
    columns_v = [j.idx_v for j in model.joints[1:] if j.nq == 1]
    for k, q in enumerate(_random_configurations(model, NUM_CONFIGURATIONS, seed=4)):
        expected = pinocchio.computeFrameJacobian(
            model, data, q, frame_id, pinocchio.LOCAL_WORLD_ALIGNED
        )[:3]
        actual = np.array(jacobian(q))
        np.testing.assert_allclose(
            actual[:, columns_q], expected[:, columns_v], atol=TOLERANCE, rtol=0
        )
        if k < 10:
            for column in columns_q:
                step = np.zeros(model.nq)
                step[column] = FD_STEP
                difference = np.array(position(q + step)[0]) - np.array(position(q - step)[0])
                np.testing.assert_allclose(
                    actual[:, column], difference.ravel() / (2 * FD_STEP), atol=FD_TOLERANCE
                )


def _check_leg_against_pinocchio(model: pinocchio.Model, leg: LegKinematics, seed: int) -> None:
    """Leg view (other joints held) vs full-model FK and Jacobians, plus finite differences."""
    data = model.createData()
    hip_id = model.getJointId(leg.hip_joint)
    wheel_id = model.getJointId(leg.wheel_joint)
    root_id = model.getJointId(leg.root_joint)
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-np.pi, np.pi, size=(NUM_CONFIGURATIONS, 2))
    centres_in_hip = leg.wheel_centre_in_hip(angles[:, 0], angles[:, 1])  # (N, 3)
    jacobians_in_world = leg.wheel_centre_jacobian_in_world(angles[:, 0], angles[:, 1])  # (N, 3, 2)
    for k, (q_hip, q_knee) in enumerate(angles):
        q = leg.configuration(q_hip, q_knee)
        pinocchio.forwardKinematics(model, data, q)
        pinocchio.computeJointJacobians(model, data, q)
        centre = data.oMi[wheel_id] * leg.wheel_offset
        hip_zero = data.oMi[model.parents[hip_id]] * model.jointPlacements[hip_id]
        root = data.oMi[root_id]
        expected = {
            "world": centre.translation,
            "root": root.actInv(centre).translation,
            "hip": hip_zero.actInv(centre).translation,
        }
        jacobian = pinocchio.getFrameJacobian(
            model, data, wheel_id, leg.wheel_offset, pinocchio.LOCAL_WORLD_ALIGNED
        )[:3, [leg.hip_index_v, leg.knee_index_v]]
        expected_jacobian = {
            "world": jacobian,
            "root": root.rotation.T @ jacobian,
            "hip": hip_zero.rotation.T @ jacobian,
        }
        np.testing.assert_allclose(centres_in_hip[k], expected["hip"], atol=TOLERANCE, rtol=0)
        np.testing.assert_allclose(jacobians_in_world[k], jacobian, atol=TOLERANCE, rtol=0)
        for frame in ("hip", "root", "world"):
            point = getattr(leg, f"wheel_centre_in_{frame}")
            leg_jacobian = getattr(leg, f"wheel_centre_jacobian_in_{frame}")
            np.testing.assert_allclose(
                point(q_hip, q_knee), expected[frame], atol=TOLERANCE, rtol=0
            )
            np.testing.assert_allclose(
                leg_jacobian(q_hip, q_knee), expected_jacobian[frame], atol=TOLERANCE, rtol=0
            )
            if k < 10:
                difference = np.column_stack(
                    [
                        point(q_hip + FD_STEP, q_knee) - point(q_hip - FD_STEP, q_knee),
                        point(q_hip, q_knee + FD_STEP) - point(q_hip, q_knee - FD_STEP),
                    ]
                ) / (2 * FD_STEP)
                np.testing.assert_allclose(
                    leg_jacobian(q_hip, q_knee), difference, atol=FD_TOLERANCE
                )


@pytest.mark.parametrize("model_name", ["centauro", "centauro_free_flyer"])
@pytest.mark.parametrize("leg_index", [1, 2])
def test_centauro_leg_view_matches_full_model(
    model_name: str, leg_index: int, request: pytest.FixtureRequest
) -> None:
    model = request.getfixturevalue(model_name)
    q_reference = _random_configurations(model, 1, seed=leg_index)[0]
    leg = leg_kinematics(
        model,
        f"hip_pitch_{leg_index}",
        f"knee_pitch_{leg_index}",
        f"wheel_{leg_index}",
        q_reference,
    )
    assert leg.wheel_joint == f"j_wheel_{leg_index}"
    assert leg.root_joint == ("root_joint" if model_name == "centauro_free_flyer" else "universe")
    _check_leg_against_pinocchio(model, leg, seed=leg_index)


def test_toy_leg_view_matches_full_model(toy_leg: pinocchio.Model) -> None:
    q_reference = _random_configurations(toy_leg, 1, seed=5)[0]
    revolute_knee = leg_kinematics(toy_leg, "hip", "knee", "wheel_joint", q_reference)
    _check_leg_against_pinocchio(toy_leg, revolute_knee, seed=6)
    prismatic_knee = leg_kinematics(toy_leg, "knee", "ankle_slide", "wheel", q_reference)
    _check_leg_against_pinocchio(toy_leg, prismatic_knee, seed=7)


def test_welded_wheel_frame_uses_its_own_placement(toy_leg: pinocchio.Model) -> None:
    model = pinocchio.Model(toy_leg)
    knee_id = model.getJointId("knee")
    offset = pinocchio.SE3(np.eye(3), np.array([0.01, -0.02, -0.28]))
    model.addFrame(pinocchio.Frame("welded_wheel", knee_id, offset, pinocchio.FrameType.OP_FRAME))
    leg = leg_kinematics(model, "hip", "knee", "welded_wheel", pinocchio.neutral(model))
    assert leg.wheel_joint == "knee"
    _check_leg_against_pinocchio(model, leg, seed=8)
    data = model.createData()
    q = leg.configuration(0.3, -0.4)
    pinocchio.forwardKinematics(model, data, q)
    expected = (data.oMi[knee_id] * offset).translation
    np.testing.assert_allclose(leg.wheel_centre_in_world(0.3, -0.4), expected, atol=TOLERANCE)


def test_wheel_names_all_give_the_wheel_joint_origin(toy_leg: pinocchio.Model) -> None:
    q_reference = _random_configurations(toy_leg, 1, seed=9)[0]
    centres = [
        leg_kinematics(toy_leg, "hip", "knee", name, q_reference).wheel_centre_in_hip(0.4, -0.7)
        for name in ("wheel_joint", "wheel", "tyre_marker")
    ]
    np.testing.assert_allclose(centres[1], centres[0], atol=1e-15)
    np.testing.assert_allclose(centres[2], centres[0], atol=1e-15)


def test_leg_functions_are_compact_and_symbolic_in_two_angles(centauro: pinocchio.Model) -> None:
    leg = leg_kinematics(
        centauro, "hip_pitch_1", "knee_pitch_1", "j_wheel_1", pinocchio.neutral(centauro)
    )
    q_hip, q_knee = casadi.SX.sym("q_hip"), casadi.SX.sym("q_knee")
    centre = leg.wheel_centre_in_hip_function(q_hip, q_knee)
    assert centre.shape == (3, 1)
    assert casadi.depends_on(centre, casadi.vertcat(q_hip, q_knee))
    # Held joints and placements are folded into constants: a planar two-link chain is ~20 nodes.
    assert leg.wheel_centre_in_hip_function.n_nodes() < 60
    assert leg.wheel_centre_jacobian_in_hip(0.1, 0.2).shape == (3, 2)
    assert leg.wheel_centre_in_world([0.1, 0.2, 0.3], 0.0).shape == (3, 3)


def test_bad_joint_name_lists_valid_joints(centauro: pinocchio.Model) -> None:
    q = pinocchio.neutral(centauro)
    with pytest.raises(UnknownNameError) as error:
        leg_kinematics(centauro, "hip_pich_1", "knee_pitch_1", "j_wheel_1", q)
    assert error.value.name == "hip_pich_1"
    assert "hip_pitch_1" in error.value.valid_names
    assert "universe" not in error.value.valid_names
    assert "hip_pitch_1" in str(error.value)
    with pytest.raises(UnknownNameError, match="knee"):
        leg_kinematics(centauro, "hip_pitch_1", "knee_1", "j_wheel_1", q)
    with pytest.raises(UnknownNameError, match="wheel"):
        leg_kinematics(centauro, "hip_pitch_1", "knee_pitch_1", "wheel_9", q)


def test_bad_leg_structure_and_reference_raise(centauro: pinocchio.Model) -> None:
    q = pinocchio.neutral(centauro)
    with pytest.raises(InvalidValueError, match="below"):
        leg_kinematics(centauro, "knee_pitch_1", "hip_pitch_1", "j_wheel_1", q)
    with pytest.raises(InvalidValueError, match="below"):
        leg_kinematics(centauro, "hip_pitch_1", "knee_pitch_1", "j_wheel_2", q)
    with pytest.raises(InvalidValueError, match="q_reference"):
        leg_kinematics(centauro, "hip_pitch_1", "knee_pitch_1", "j_wheel_1", q[:-1])
    with pytest.raises(InvalidValueError, match="q_reference"):
        leg_kinematics(centauro, "hip_pitch_1", "knee_pitch_1", "j_wheel_1", q * np.nan)


def test_multi_dof_joint_cannot_be_a_hip() -> None:
    model = _multi_dof_model()
    with pytest.raises(InvalidValueError, match="1-DoF"):
        leg_kinematics(model, "joint_3", "joint_5", "tool", pinocchio.neutral(model))
