"""A wheeled leg as the instruction layer sees it: hip pitch, knee pitch and a wheel.

The same :class:`Leg` comes from a preset (:func:`leg_from_spec`) or from any URDF
(:func:`leg_from_urdf`, e.g. one leg of example-robot-data's ``centauro``), so a user's own robot
goes through the same code as the presets. Every other joint of the source model is locked at a
given value (``pinocchio.buildReducedModel``), leaving a fixed-base model with exactly the hip,
knee and wheel joints. The leg must be planar: hip, knee and wheel axes parallel at the reference
pose, and along the root frame's y axis (the lift happens in the x-z plane, x forward).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from models import names
from models.errors import InvalidValueError, LegCannotReachGroundError, UnknownNameError
from models.kinematic_tree import default_joint_angles
from models.loaders import load_pinocchio
from models.names import Side
from models.robot_spec import RobotSpec

#: Largest angle between the hip, knee and wheel axes for a leg to count as planar [rad].
PLANAR_AXIS_TOLERANCE = math.radians(5.0)


@dataclass(frozen=True, eq=False)
class Leg:
    """One wheeled leg: a fixed-base Pinocchio model with joints (hip, knee, wheel) only.

    Attributes:
        model: Reduced Pinocchio model; its root frame is the source model's root (the base).
        hip_joint: Hip-pitch joint name.
        knee_joint: Knee-pitch joint name.
        wheel_joint: Wheel joint name; its origin is the wheel centre.
        wheel_radius: Wheel radius [m].
        q_reference: Reference configuration of the reduced model (default pose) (model.nq,).
        hip_range: Hip position limits (lower, upper) [rad].
        knee_range: Knee position limits [rad].
        hip_velocity_limit: [rad/s].
        knee_velocity_limit: [rad/s].
        hip_torque_limit: [N m].
        knee_torque_limit: [N m].
        source: Where the leg came from (preset name and side, or a URDF path).
    """

    model: pin.Model
    hip_joint: str
    knee_joint: str
    wheel_joint: str
    wheel_radius: float
    q_reference: np.ndarray
    hip_range: tuple[float, float]
    knee_range: tuple[float, float]
    hip_velocity_limit: float
    knee_velocity_limit: float
    hip_torque_limit: float
    knee_torque_limit: float
    source: str
    _data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_data", self.model.createData())

    def joint_id(self, name: str) -> int:
        """Pinocchio joint id of ``name`` in :attr:`model`."""
        return int(self.model.getJointId(name))

    def configuration(self, q_hip: float, q_knee: float) -> np.ndarray:
        """Reduced-model configuration with hip and knee set (absolute angles) [rad]."""
        q = self.q_reference.copy()
        q[self.model.joints[self.joint_id(self.hip_joint)].idx_q] = q_hip
        q[self.model.joints[self.joint_id(self.knee_joint)].idx_q] = q_knee
        return q

    @property
    def q_hip_reference(self) -> float:
        """Hip angle of the reference pose [rad]."""
        return float(self.q_reference[self.model.joints[self.joint_id(self.hip_joint)].idx_q])

    @property
    def q_knee_reference(self) -> float:
        """Knee angle of the reference pose [rad]."""
        return float(self.q_reference[self.model.joints[self.joint_id(self.knee_joint)].idx_q])

    def placements(self, q_hip: float, q_knee: float) -> dict[str, pin.SE3]:
        """World (root-frame) placement of the hip, knee and wheel joints."""
        pin.forwardKinematics(self.model, self._data, self.configuration(q_hip, q_knee))
        return {
            n: pin.SE3(self._data.oMi[self.joint_id(n)])
            for n in (self.hip_joint, self.knee_joint, self.wheel_joint)
        }

    def wheel_centre_in_root(self, q_hip: float, q_knee: float) -> np.ndarray:
        """Wheel centre in the root (base) frame (3,) [m]."""
        return self.placements(q_hip, q_knee)[self.wheel_joint].translation.copy()

    def wheel_centre_in_hip(self, q_hip: float, q_knee: float) -> np.ndarray:
        """Wheel centre in the hip joint's parent frame at the hip origin (3,) [m].

        The frame is the hip joint's frame at zero hip angle, so it does not turn with the hip.
        """
        poses = self.placements(q_hip, q_knee)
        hip_parent = self._data.oMi[int(self.model.parents[self.joint_id(self.hip_joint)])]
        hip_origin = hip_parent * self.model.jointPlacements[self.joint_id(self.hip_joint)]
        return np.asarray(hip_origin.actInv(poses[self.wheel_joint].translation))

    def lift_signs(self, probe: float = 0.1) -> tuple[int, int]:
        """Signs (hip, knee) of the paper's 1:2 hip:knee motion that lift the wheel.

        Found on the model, not assumed from axis conventions: of the four sign pairs, the one
        whose ``(hip, knee) = (s_h probe, 2 s_k probe)`` [rad] raises the wheel centre most per
        unit of fore-aft shift. For Tron1's left leg this is (+1, +1), for its right (-1, -1).
        """
        base = self.wheel_centre_in_root(self.q_hip_reference, self.q_knee_reference)
        best: tuple[float, tuple[int, int]] | None = None
        for sh in (1, -1):
            for sk in (1, -1):
                moved = self.wheel_centre_in_root(
                    self.q_hip_reference + sh * probe, self.q_knee_reference + 2 * sk * probe
                )
                score = float(moved[2] - base[2] - abs(moved[0] - base[0]))
                if best is None or score > best[0]:
                    best = (score, (sh, sk))
        assert best is not None
        return best[1]

    def pitch_axis_in_root(self) -> np.ndarray:
        """Unit hip axis in the root frame at the reference pose (3,)."""
        return _axis_in_world(
            self.model, self._data, self.q_reference, self.joint_id(self.hip_joint)
        )


def _axis_in_world(model: pin.Model, data: pin.Data, q: np.ndarray, jid: int) -> np.ndarray:
    """Unit rotation axis of 1-DoF joint ``jid`` in the world frame (3,)."""
    pin.forwardKinematics(model, data, q)
    pin.computeJointJacobians(model, data, q)
    jac = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.WORLD)
    axis = jac[3:, model.joints[jid].idx_v]
    return np.asarray(axis / np.linalg.norm(axis))


def _is_ancestor(model: pin.Model, ancestor: int, jid: int) -> bool:
    while jid > 0:
        jid = int(model.parents[jid])
        if jid == ancestor:
            return True
    return False


def _limits(model: pin.Model, jid: int) -> tuple[tuple[float, float], float, float]:
    iq, iv = model.joints[jid].idx_q, model.joints[jid].idx_v
    rng = (float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq]))
    return rng, float(model.velocityLimit[iv]), float(model.effortLimit[iv])


def _chain_ids(
    model: pin.Model, hip_joint: str, knee_joint: str, wheel_joint: str
) -> dict[str, int]:
    """The leg's joint ids; a 1-DoF hip and knee, the knee below the hip, the wheel below it."""
    ids = {n: int(model.getJointId(n)) for n in (hip_joint, knee_joint, wheel_joint)}
    for role, name in (("hip", hip_joint), ("knee", knee_joint)):
        if model.joints[ids[name]].nq != 1 or model.joints[ids[name]].nv != 1:
            raise InvalidValueError(
                role,
                name,
                "a 1-DoF revolute joint",
                f"{name} is {model.joints[ids[name]].shortname()}",
            )
    if not _is_ancestor(model, ids[hip_joint], ids[knee_joint]):
        raise InvalidValueError("knee", knee_joint, f"a joint below the hip {hip_joint!r}")
    if not _is_ancestor(model, ids[knee_joint], ids[wheel_joint]):
        raise InvalidValueError("wheel", wheel_joint, f"a joint below the knee {knee_joint!r}")
    return ids


def _check_planar(
    reduced: pin.Model, q_ref: np.ndarray, hip_joint: str, others: tuple[str, str]
) -> None:
    """The knee and wheel axes parallel to the hip's, and the hip's along the root's y (pitch)."""
    data = reduced.createData()
    axes = {
        n: _axis_in_world(reduced, data, q_ref, int(reduced.getJointId(n)))
        for n in (hip_joint, *others)
    }
    for name in others:
        cos = abs(float(axes[hip_joint] @ axes[name]))
        if cos < math.cos(PLANAR_AXIS_TOLERANCE):
            raise InvalidValueError(
                f"{name} axis",
                np.round(axes[name], 3).tolist(),
                f"parallel to the hip axis {np.round(axes[hip_joint], 3).tolist()} within "
                f"{math.degrees(PLANAR_AXIS_TOLERANCE):.0f} deg (a planar leg)",
                "hold the other joints at values that make the leg planar",
            )
    if abs(float(axes[hip_joint][1])) < math.cos(PLANAR_AXIS_TOLERANCE):
        raise InvalidValueError(
            f"{hip_joint} axis",
            np.round(axes[hip_joint], 3).tolist(),
            "along the root frame's y axis (pitch; x is the driving direction)",
            "hold yaw/roll joints at values that align the leg with the x-z plane",
        )


def leg_from_model(
    model: pin.Model,
    hip_joint: str,
    knee_joint: str,
    wheel_joint: str,
    wheel_radius: float,
    held: Mapping[str, float] | None = None,
    *,
    source: str = "model",
) -> Leg:
    """A :class:`Leg` from a Pinocchio model, other joints locked at ``held`` (default 0).

    Args:
        model: Any fixed-base Pinocchio model containing the leg.
        hip_joint: Hip-pitch joint name.
        knee_joint: Knee-pitch joint name (a descendant of the hip).
        wheel_joint: Wheel joint name (a descendant of the knee); its origin is the wheel centre.
        wheel_radius: Wheel radius [m].
        held: Joint name -> value [rad or m] for joints to lock; also gives the hip and knee
            reference angles if they are listed. Unlisted joints lock at their neutral value.
        source: Description stored on the leg.

    Raises:
        UnknownNameError: A joint name that is not in the model.
        InvalidValueError: Bad radius, a joint that is not 1-DoF, a broken chain, a non-planar leg.
        LegCannotReachGroundError: The wheel bottom is not below the hip and knee.
    """
    if not (math.isfinite(wheel_radius) and wheel_radius > 0):
        raise InvalidValueError("wheel_radius", wheel_radius, "> 0 m", "pass the tyre's radius")
    held = dict(held or {})
    valid = [str(n) for n in list(model.names)[1:]]
    for name in (hip_joint, knee_joint, wheel_joint, *held):
        if name not in valid:
            raise UnknownNameError("joint", name, valid)
    ids = _chain_ids(model, hip_joint, knee_joint, wheel_joint)

    q_full = pin.neutral(model)
    for name, value in held.items():
        joint = model.joints[int(model.getJointId(name))]
        if joint.nq != 1:
            raise InvalidValueError(f"held[{name}]", value, "only 1-DoF joints can be held")
        q_full[joint.idx_q] = value
    keep = set(ids.values())
    lock = [j for j in range(1, model.njoints) if j not in keep]
    reduced = pin.buildReducedModel(model, lock, q_full) if lock else model.copy()
    q_ref = pin.neutral(reduced)
    for name in (hip_joint, knee_joint):
        joint_r = reduced.joints[int(reduced.getJointId(name))]
        q_ref[joint_r.idx_q] = q_full[model.joints[ids[name]].idx_q]
    _check_planar(reduced, q_ref, hip_joint, (knee_joint, wheel_joint))
    hip_rng, hip_vel, hip_tau = _limits(reduced, int(reduced.getJointId(hip_joint)))
    knee_rng, knee_vel, knee_tau = _limits(reduced, int(reduced.getJointId(knee_joint)))
    leg = Leg(
        reduced,
        hip_joint,
        knee_joint,
        wheel_joint,
        float(wheel_radius),
        q_ref,
        hip_rng,
        knee_rng,
        hip_vel,
        knee_vel,
        hip_tau,
        knee_tau,
        source,
    )
    _check_reaches_ground(leg)
    return leg


def _check_reaches_ground(leg: Leg) -> None:
    poses = leg.placements(leg.q_hip_reference, leg.q_knee_reference)
    bottom = poses[leg.wheel_joint].translation[2] - leg.wheel_radius
    for name in (leg.hip_joint, leg.knee_joint):
        z = poses[name].translation[2]
        if bottom >= z:
            raise LegCannotReachGroundError(
                "wheel_radius",
                leg.wheel_radius,
                f"a wheel whose bottom (z = {bottom:.3f} m) is below the {name} joint "
                f"(z = {z:.3f} m) at the reference pose",
                "check the joint names and the held joint values",
            )


def leg_from_urdf(
    path: str | Path,
    hip_joint: str,
    knee_joint: str,
    wheel_joint: str,
    wheel_radius: float,
    held: Mapping[str, float] | None = None,
) -> Leg:
    """A :class:`Leg` from any URDF file (kinematics only, meshes are not loaded).

    Raises:
        InvalidValueError: The file does not exist or does not parse as URDF.
        (and everything :func:`leg_from_model` raises)
    """
    path = Path(path)
    if not path.is_file():
        raise InvalidValueError("urdf", str(path), "an existing URDF file")
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (ValueError, RuntimeError) as exc:
        raise InvalidValueError("urdf", str(path), "a URDF Pinocchio can parse", str(exc)) from None
    return leg_from_model(
        model, hip_joint, knee_joint, wheel_joint, wheel_radius, held, source=str(path)
    )


def leg_from_spec(spec: RobotSpec, side: Side = "L") -> Leg:
    """The leg ``side`` of a preset or overridden spec, at its default pose."""
    model = load_pinocchio(spec, floating_base=False)
    held = default_joint_angles(spec)
    leg = leg_from_model(
        model,
        names.joint_name("hip", side),
        names.joint_name("knee", side),
        names.joint_name("wheel", side),
        spec.wheel_radius,
        held={k: v for k, v in held.items() if "wheel" not in k},
        source=f"{spec.name}:{side}",
    )
    return leg
