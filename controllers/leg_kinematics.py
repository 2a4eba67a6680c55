r"""Forward kinematics of a Pinocchio model as CasADi expressions, and a planar leg view.

PyPI ``pin`` has no ``pinocchio.casadi`` module (FACTS.md), so the symbolic kinematics are rebuilt
here from the numeric model: joint placements ``model.jointPlacements``, joint types and axes, and
frame placements ``model.frames[i].placement``. Fixed URDF joints are already folded into those
placements by Pinocchio's parser.

Math (product of exponentials along the kinematic chain). Write a rigid transform as
:math:`X = (R, p) \in SE(3)`, composed by :math:`(R_1, p_1)(R_2, p_2) = (R_1 R_2, R_1 p_2 + p_1)`.
For joint :math:`i` with parent :math:`\lambda(i)`, constant placement :math:`X_{\lambda(i), i}^0`
(``model.jointPlacements[i]``) and joint motion :math:`X_{J_i}(q_i)`,

.. math::

    {}^0X_i(q) = {}^0X_{\lambda(i)}(q) \; X_{\lambda(i), i}^0 \; X_{J_i}(q_i),
    \qquad {}^0X_0 = (I, 0),

and a frame :math:`f` attached to joint :math:`j` with placement :math:`{}^jX_f`
(``model.frames[f].placement``) sits at :math:`{}^0X_f(q) = {}^0X_j(q)\, {}^jX_f`. The joint
motions, with :math:`[a]_\times` the skew matrix of a unit axis :math:`a`:

- revolute about :math:`a` (``RX``/``RY``/``RZ``, ``RevoluteUnaligned``):
  :math:`X_J = (\exp(q [a]_\times), 0)` with Rodrigues' formula
  :math:`\exp(q [a]_\times) = \cos q\, I + \sin q\, [a]_\times + (1 - \cos q)\, a a^\top`;
- unbounded revolute (``RUBX``/``RUBY``/``RUBZ``, ``RevoluteUnboundedUnaligned``), whose
  configuration is :math:`(\cos q, \sin q)`: the same rotation built from those two numbers;
- prismatic along :math:`a` (``PX``/``PY``/``PZ``, ``PrismaticUnaligned``): :math:`X_J = (I, q a)`;
- free flyer, :math:`q = (x, y, z, q_x, q_y, q_z, q_w)`: :math:`X_J = (R(\mathbf{q}), (x, y, z))`
  with :math:`R(\mathbf{q})` the rotation of the unit quaternion (Pinocchio's [x, y, z, w] order);
- spherical, :math:`q = (q_x, q_y, q_z, q_w)`: :math:`X_J = (R(\mathbf{q}), 0)`;
- translation, :math:`q = (x, y, z)`: :math:`X_J = (I, (x, y, z))`;
- planar, :math:`q = (x, y, \cos\theta, \sin\theta)`: :math:`X_J = (R_z(\theta), (x, y, 0))`.

Other joint types (helical, universal, spherical ZYX, mimic, composite, ellipsoid) raise
:class:`~models.errors.InvalidValueError` naming the joint and its type.

Leg view. For a hip joint :math:`h`, a knee joint :math:`k` below it and the wheel joint :math:`w`
below the knee, with every other coordinate held at a reference configuration
:math:`\bar q`, the wheel centre (the origin of the wheel joint, whatever frame names it) is

.. math::

    p^{hip}(q_h, q_k) = \mathrm{trans}\Big( X_{J_h}(q_h) \prod_{i \in \text{path}(h \to w)}
    X_{\lambda(i), i}^0 \, X_{J_i}(q_i) \Big),

expressed in the *hip frame*: the hip joint's frame at :math:`q_h = 0`, i.e. the frame
:math:`{}^0X_{\lambda(h)} X_{\lambda(h), h}^0` fixed on the hip's parent body with its origin on
the hip axis. The same point is also given in the world frame and in the root frame (the free-flyer
body when the chain starts with a free flyer, else the world), together with its Jacobian
:math:`\partial p / \partial (q_h, q_k)` of shape (3, 2). Constant factors (placements and held
joints) are multiplied numerically before they meet a symbol, so the ``SX`` graph holds only the
two symbolic joint motions and a few constant matrix products; constants within 1e-12 of 0 or
+-1 (URDF round-off) are snapped when they meet a symbol, which keeps the graph small and moves
results by well under 1e-11 m (about 4e-13 m on centauro).

Every position is in metres; angles in radians (prismatic coordinates in metres).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi
import numpy as np
import numpy.typing as npt
import pinocchio

from models.errors import InvalidValueError, UnknownNameError

__all__ = [
    "LegKinematics",
    "casadi_frame_placement",
    "leg_kinematics",
]

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_REVOLUTE_UNBOUNDED = {
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
_MULTI_DOF = {
    "JointModelFreeFlyer",
    "JointModelSpherical",
    "JointModelTranslation",
    "JointModelPlanar",
}
_SUPPORTED = _REVOLUTE | _REVOLUTE_UNBOUNDED | _PRISMATIC | _MULTI_DOF

_SNAP_TOLERANCE = 1e-12
"""Constants closer than this to 0 or +-1 are snapped when they enter a symbolic expression."""


@dataclass
class _Transform:
    """A rigid transform (R, p): R (3, 3), p (3,), numeric (numpy) or symbolic (SX)."""

    rotation: np.ndarray | casadi.SX
    translation: np.ndarray | casadi.SX

    @staticmethod
    def identity() -> _Transform:
        return _Transform(np.eye(3), np.zeros(3))

    @staticmethod
    def from_se3(placement: pinocchio.SE3) -> _Transform:
        return _Transform(np.array(placement.rotation), np.array(placement.translation))

    def is_numeric(self) -> bool:
        return isinstance(self.rotation, np.ndarray) and isinstance(self.translation, np.ndarray)

    def __matmul__(self, other: _Transform) -> _Transform:
        if self.is_numeric() and other.is_numeric():
            return _Transform(
                self.rotation @ other.rotation, self.rotation @ other.translation + self.translation
            )
        rotation = casadi.mtimes(_sx(self.rotation), _sx(other.rotation))
        translation = casadi.mtimes(_sx(self.rotation), _sx(other.translation)) + _sx(
            self.translation
        )
        return _Transform(rotation, translation)


def _sx(value: np.ndarray | casadi.SX) -> casadi.SX:
    """Return ``value`` as an SX matrix; numeric arrays become constant SX, snapped.

    Entries within ``_SNAP_TOLERANCE`` of 0 or +-1 (URDF round-off such as 1e-14 m or
    cos(pi / 2)) are snapped to that value, so that SX's simplification of ``0 * x`` and ``1 * x``
    keeps the graph small; the result moves by at most about 1e-12 m.
    """
    if isinstance(value, casadi.SX):
        return value
    snapped = np.array(value, dtype=float)
    for target in (0.0, 1.0, -1.0):
        snapped[np.abs(snapped - target) < _SNAP_TOLERANCE] = target
    return casadi.SX(casadi.DM(snapped))


def _numeric_if_constant(transform: _Transform) -> _Transform:
    """Turn a symbolic transform whose entries are all constants into a numpy one."""
    if transform.is_numeric():
        return transform
    rotation, translation = _sx(transform.rotation), _sx(transform.translation)
    if rotation.is_constant() and translation.is_constant():
        return _Transform(
            np.array(casadi.DM(rotation)), np.array(casadi.DM(translation)).reshape(3)
        )
    return transform


def _skew(axis: np.ndarray) -> np.ndarray:
    """Skew matrix [a]x of a 3-vector, shape (3, 3)."""
    x, y, z = axis
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _axis_rotation(axis: np.ndarray, cos: casadi.SX, sin: casadi.SX) -> casadi.SX:
    """Rotation cos I + sin [a]x + (1 - cos) a a^T about a unit axis, shape (3, 3).

    A coordinate axis gets the explicit matrix (no ``c + (1 - c)`` terms in the graph).
    """
    for k in range(3):
        if abs(abs(axis[k]) - 1.0) < 1e-15 and np.count_nonzero(axis) == 1:
            s = sin if axis[k] > 0 else -sin
            i, j = (k + 1) % 3, (k + 2) % 3
            rotation = casadi.SX.eye(3)
            rotation[i, i] = cos
            rotation[j, j] = cos
            rotation[i, j] = -s
            rotation[j, i] = s
            return rotation
    outer = np.outer(axis, axis)
    return (
        cos * casadi.SX(casadi.DM(np.eye(3) - outer))
        + sin * casadi.SX(casadi.DM(_skew(axis)))
        + casadi.SX(casadi.DM(outer))
    )


def _quaternion_rotation(x: casadi.SX, y: casadi.SX, z: casadi.SX, w: casadi.SX) -> casadi.SX:
    """Rotation matrix (3, 3) of a unit quaternion given as (x, y, z, w), as Eigen builds it."""
    return casadi.vertcat(
        casadi.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        casadi.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        casadi.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def _joint_type(model: pinocchio.Model, joint_id: int) -> str:
    """Pinocchio's short type name of a joint (``"JointModelRX"``), checked to be supported."""
    type_name = str(model.joints[joint_id].shortname())
    if type_name not in _SUPPORTED:
        raise InvalidValueError(
            f"joint {model.names[joint_id]!r} type",
            type_name,
            "one of " + ", ".join(sorted(_SUPPORTED)),
            "replace the joint in the description or extend controllers/leg_kinematics.py",
        )
    return type_name


def _joint_axis(model: pinocchio.Model, joint_id: int) -> np.ndarray:
    """Unit axis (3,) of a 1-DoF revolute or prismatic joint, read from its motion subspace.

    The motion subspace S (6,) is (linear, angular); revolute joints use its angular part,
    prismatic ones its linear part. Reading S covers aligned and unaligned joints alike, including
    ``RevoluteUnboundedUnaligned`` whose Python binding does not expose ``axis``.
    """
    joint = model.joints[joint_id]
    data = joint.createData()
    joint.calc(data, pinocchio.neutral(model))
    subspace = np.array(data.S).reshape(6)
    axis = subspace[:3] if str(joint.shortname()) in _PRISMATIC else subspace[3:]
    return axis / np.linalg.norm(axis)


def _joint_motion(
    model: pinocchio.Model, joint_id: int, q: casadi.SX, axes: dict[int, np.ndarray]
) -> _Transform:
    """Joint motion X_J(q_i) of one joint; ``q`` is the full configuration (nq,) as SX."""
    type_name = _joint_type(model, joint_id)
    start = model.joints[joint_id].idx_q
    if type_name in _REVOLUTE or type_name in _REVOLUTE_UNBOUNDED or type_name in _PRISMATIC:
        if joint_id not in axes:
            axes[joint_id] = _joint_axis(model, joint_id)
        axis = axes[joint_id]
        if type_name in _PRISMATIC:
            return _Transform(casadi.SX.eye(3), q[start] * casadi.SX(casadi.DM(axis)))
        if type_name in _REVOLUTE:
            cos, sin = casadi.cos(q[start]), casadi.sin(q[start])
        else:
            cos, sin = q[start], q[start + 1]
        return _Transform(_axis_rotation(axis, cos, sin), casadi.SX.zeros(3))
    if type_name == "JointModelFreeFlyer":
        return _Transform(
            _quaternion_rotation(*(q[start + k] for k in range(3, 7))), q[start : start + 3]
        )
    if type_name == "JointModelSpherical":
        return _Transform(
            _quaternion_rotation(*(q[start + k] for k in range(4))), casadi.SX.zeros(3)
        )
    if type_name == "JointModelTranslation":
        return _Transform(casadi.SX.eye(3), q[start : start + 3])
    # Planar: (x, y, cos, sin).
    rotation = _axis_rotation(np.array([0.0, 0.0, 1.0]), q[start + 2], q[start + 3])
    return _Transform(rotation, casadi.vertcat(q[start], q[start + 1], 0))


def _joint_path(model: pinocchio.Model, joint_id: int, ancestor_id: int) -> list[int]:
    """Joints from just below ``ancestor_id`` down to ``joint_id`` (root first).

    Raises:
        InvalidValueError: ``ancestor_id`` is not an ancestor of ``joint_id`` (nor equal to it).
    """
    path: list[int] = []
    current = joint_id
    while current != ancestor_id:
        if current == 0:
            raise InvalidValueError(
                "joint",
                model.names[joint_id],
                f"a joint below {model.names[ancestor_id]!r} in the kinematic tree",
                "name joints of one leg, from the hip down to the wheel",
            )
        path.append(current)
        current = model.parents[current]
    return path[::-1]


def _chain(
    model: pinocchio.Model,
    q: casadi.SX,
    path: Sequence[int],
    axes: dict[int, np.ndarray],
    start: _Transform | None = None,
) -> _Transform:
    """Compose start * prod_i (placement_i * X_J_i(q)) along ``path`` (see module docstring).

    Runs of constant factors are multiplied numerically first, so that only genuinely symbolic
    joint motions enter the SX graph.
    """
    symbolic: _Transform | None = None
    pending = _Transform.identity() if start is None else _numeric_if_constant(start)
    if not pending.is_numeric():
        symbolic, pending = pending, _Transform.identity()
    for joint_id in path:
        pending = pending @ _Transform.from_se3(model.jointPlacements[joint_id])
        motion = _numeric_if_constant(_joint_motion(model, joint_id, q, axes))
        if motion.is_numeric():
            pending = pending @ motion
        else:
            symbolic = pending @ motion if symbolic is None else symbolic @ pending @ motion
            pending = _Transform.identity()
    return pending if symbolic is None else symbolic @ pending


def _frame_id(model: pinocchio.Model, frame: str | int) -> int:
    """Index of a frame given by name or index."""
    if isinstance(frame, str):
        if not model.existFrame(frame):
            raise UnknownNameError("frame", frame, [f.name for f in model.frames])
        return int(model.getFrameId(frame))
    if not 0 <= frame < len(model.frames):
        raise InvalidValueError("frame", frame, f"a frame index in [0, {len(model.frames) - 1}]")
    return int(frame)


def casadi_frame_placement(model: pinocchio.Model, frame: str | int) -> casadi.Function:
    """Symbolic world placement of one frame of a numeric Pinocchio model.

    Args:
        model: Pinocchio model (fixed base or with a free-flyer root).
        frame: Frame name or index in ``model.frames``.

    Returns:
        A CasADi ``SX`` function ``q (nq,) -> (position_in_world (3,) [m],
        rotation_in_world (3, 3))``, equal to ``pinocchio.framesForwardKinematics`` followed by
        ``data.oMf[frame]``. Quaternion coordinates are used as given (Pinocchio assumes them unit).

    Raises:
        UnknownNameError: ``frame`` is not a frame name (lists the valid names).
        InvalidValueError: a frame index out of range, or a joint on the frame's chain whose type
            is not supported (names the joint and the type).
    """
    frame_id = _frame_id(model, frame)
    frame_data = model.frames[frame_id]
    q = casadi.SX.sym("q", model.nq)
    parent = int(frame_data.parentJoint)
    placement = _chain(model, q, _joint_path(model, parent, 0), {})
    placement = placement @ _Transform.from_se3(frame_data.placement)
    name = str(frame_data.name)
    return casadi.Function(
        f"placement_{name}",
        [q],
        [_sx(placement.translation), _sx(placement.rotation)],
        ["q"],
        ["position_in_world", "rotation_in_world"],
    )


def _joint_id(model: pinocchio.Model, name: str, role: str) -> int:
    """Index of a joint by name; unknown names list the model's joint names."""
    if not model.existJointName(name):
        raise UnknownNameError(f"{role} joint", name, list(model.names)[1:])
    return int(model.getJointId(name))


def _wheel_target(
    model: pinocchio.Model, wheel_frame_or_joint: str, knee_id: int
) -> tuple[int, pinocchio.SE3]:
    """The wheel centre as (joint index, offset in that joint's frame).

    The wheel centre is the origin of the wheel joint, whatever the frame is named: a joint name
    gives that joint's origin; a frame name gives the origin of the joint that carries the frame
    (``parentJoint``), so ``wheel``, ``j_wheel`` or a contact frame on the wheel all give the same
    point. A frame carried by the knee joint itself is a welded wheel: its own placement (the
    fixed joint's origin) is the centre.
    """
    if model.existJointName(wheel_frame_or_joint):
        return int(model.getJointId(wheel_frame_or_joint)), pinocchio.SE3.Identity()
    if model.existFrame(wheel_frame_or_joint):
        frame = model.frames[model.getFrameId(wheel_frame_or_joint)]
        joint_id = int(frame.parentJoint)
        if joint_id == knee_id:
            return joint_id, pinocchio.SE3(frame.placement)
        return joint_id, pinocchio.SE3.Identity()
    raise UnknownNameError(
        "wheel joint or frame",
        wheel_frame_or_joint,
        sorted(set(list(model.names)[1:]) | {f.name for f in model.frames}),
    )


def _as_pair(q_hip: npt.ArrayLike, q_knee: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, bool]:
    """Broadcast two joint inputs to row vectors (1, N); the flag says whether they were scalar."""
    hip, knee = np.broadcast_arrays(np.asarray(q_hip, dtype=float), np.asarray(q_knee, dtype=float))
    if hip.ndim > 1:
        raise InvalidValueError("q_hip/q_knee shape", hip.shape, "a scalar or shape (N,)")
    return hip.reshape(1, -1), knee.reshape(1, -1), hip.ndim == 0


@dataclass(frozen=True, eq=False)
class LegKinematics:
    """Planar view of one leg: the wheel centre as a function of (q_hip, q_knee).

    Built by :func:`leg_kinematics`. Every other coordinate is held at ``q_reference``. The
    ``*_function`` attributes are CasADi ``SX`` functions with two scalar inputs ``q_hip`` [rad]
    and ``q_knee`` [rad] (metres for a prismatic joint), ready for an NLP; the methods of the same
    names without the suffix evaluate them on numpy inputs.

    Attributes:
        hip_joint: Hip joint name.
        knee_joint: Knee joint name.
        wheel_joint: Name of the joint whose origin (plus ``wheel_offset``) is the wheel centre.
        wheel_offset: Placement of the wheel centre in the wheel joint's frame (identity unless a
            frame carried by the knee names a welded wheel; then ``wheel_joint`` is the knee).
        q_reference: Configuration (nq,) holding every joint but hip and knee.
        hip_index_q: Index of the hip coordinate in q.
        knee_index_q: Index of the knee coordinate in q.
        hip_index_v: Index of the hip velocity in v (a Pinocchio Jacobian column).
        knee_index_v: Index of the knee velocity in v.
        root_joint: Name of the root joint whose frame is the "root" frame, or ``"universe"``
            (the world) for a fixed-base chain.
        wheel_centre_in_hip_function: (q_hip, q_knee) -> wheel centre (3,) [m] in the hip frame
            (the hip joint's frame at q_hip = 0, fixed on the hip's parent body).
        wheel_centre_in_root_function: (q_hip, q_knee) -> wheel centre (3,) [m] in the root frame.
        wheel_centre_in_world_function: (q_hip, q_knee) -> wheel centre (3,) [m] in the world.
        wheel_centre_jacobian_in_hip_function: (q_hip, q_knee) -> d(centre in hip)/d(q_hip,
            q_knee), shape (3, 2) [m/rad].
        wheel_centre_jacobian_in_root_function: The same for the root frame, (3, 2).
        wheel_centre_jacobian_in_world_function: The same for the world frame, (3, 2).
    """

    hip_joint: str
    knee_joint: str
    wheel_joint: str
    wheel_offset: pinocchio.SE3 = field(repr=False)
    q_reference: np.ndarray = field(repr=False)
    hip_index_q: int
    knee_index_q: int
    hip_index_v: int
    knee_index_v: int
    root_joint: str
    wheel_centre_in_hip_function: casadi.Function = field(repr=False)
    wheel_centre_in_root_function: casadi.Function = field(repr=False)
    wheel_centre_in_world_function: casadi.Function = field(repr=False)
    wheel_centre_jacobian_in_hip_function: casadi.Function = field(repr=False)
    wheel_centre_jacobian_in_root_function: casadi.Function = field(repr=False)
    wheel_centre_jacobian_in_world_function: casadi.Function = field(repr=False)

    @staticmethod
    def _points(
        function: casadi.Function, q_hip: npt.ArrayLike, q_knee: npt.ArrayLike
    ) -> np.ndarray:
        hip, knee, scalar = _as_pair(q_hip, q_knee)
        out = np.array(function(hip, knee))  # (3, N)
        return out[:, 0] if scalar else out.T

    @staticmethod
    def _jacobians(
        function: casadi.Function, q_hip: npt.ArrayLike, q_knee: npt.ArrayLike
    ) -> np.ndarray:
        hip, knee, scalar = _as_pair(q_hip, q_knee)
        out = np.array(function(hip, knee))  # (3, 2 N): [J_0 | J_1 | ...]
        jacobians = out.reshape(3, hip.shape[1], 2).transpose(1, 0, 2)
        return jacobians[0] if scalar else jacobians

    def wheel_centre_in_hip(self, q_hip: npt.ArrayLike, q_knee: npt.ArrayLike) -> np.ndarray:
        """Wheel centre [m] in the hip frame: shape (3,) for scalars, (N, 3) for (N,) inputs."""
        return self._points(self.wheel_centre_in_hip_function, q_hip, q_knee)

    def wheel_centre_in_root(self, q_hip: npt.ArrayLike, q_knee: npt.ArrayLike) -> np.ndarray:
        """Wheel centre [m] in the root frame: shape (3,) or (N, 3)."""
        return self._points(self.wheel_centre_in_root_function, q_hip, q_knee)

    def wheel_centre_in_world(self, q_hip: npt.ArrayLike, q_knee: npt.ArrayLike) -> np.ndarray:
        """Wheel centre [m] in the world frame (root pose from ``q_reference``): (3,) or (N, 3)."""
        return self._points(self.wheel_centre_in_world_function, q_hip, q_knee)

    def wheel_centre_jacobian_in_hip(
        self, q_hip: npt.ArrayLike, q_knee: npt.ArrayLike
    ) -> np.ndarray:
        """d(wheel centre in hip)/d(q_hip, q_knee) [m/rad]: shape (3, 2) or (N, 3, 2)."""
        return self._jacobians(self.wheel_centre_jacobian_in_hip_function, q_hip, q_knee)

    def wheel_centre_jacobian_in_root(
        self, q_hip: npt.ArrayLike, q_knee: npt.ArrayLike
    ) -> np.ndarray:
        """d(wheel centre in root)/d(q_hip, q_knee) [m/rad]: shape (3, 2) or (N, 3, 2)."""
        return self._jacobians(self.wheel_centre_jacobian_in_root_function, q_hip, q_knee)

    def wheel_centre_jacobian_in_world(
        self, q_hip: npt.ArrayLike, q_knee: npt.ArrayLike
    ) -> np.ndarray:
        """d(wheel centre in world)/d(q_hip, q_knee) [m/rad]: shape (3, 2) or (N, 3, 2)."""
        return self._jacobians(self.wheel_centre_jacobian_in_world_function, q_hip, q_knee)

    def configuration(self, q_hip: float, q_knee: float) -> np.ndarray:
        """Full configuration (nq,): ``q_reference`` with the hip and knee coordinates replaced."""
        q = self.q_reference.copy()
        q[self.hip_index_q] = q_hip
        q[self.knee_index_q] = q_knee
        return q


def _check_leg_joint(model: pinocchio.Model, joint_id: int, role: str) -> None:
    """A hip or knee must be a 1-DoF revolute or prismatic joint (one coordinate, one velocity)."""
    type_name = _joint_type(model, joint_id)
    if type_name not in _REVOLUTE | _PRISMATIC:
        raise InvalidValueError(
            f"{role} joint {model.names[joint_id]!r} type",
            type_name,
            "a 1-DoF revolute or prismatic joint (nq = nv = 1)",
            "pick the leg's pitch joints",
        )


def _reference(model: pinocchio.Model, q_reference: npt.ArrayLike) -> np.ndarray:
    reference = np.array(q_reference, dtype=float)
    if reference.shape != (model.nq,) or not np.all(np.isfinite(reference)):
        raise InvalidValueError(
            "q_reference",
            f"array of shape {reference.shape}",
            f"a finite array of shape ({model.nq},) (model.nq)",
            "start from pinocchio.neutral(model)",
        )
    return reference


def _centre_functions(
    q_hip: casadi.SX, q_knee: casadi.SX, transforms: dict[str, _Transform]
) -> dict[str, casadi.Function]:
    """The wheel centre and its Jacobian in each frame, as CasADi functions of (hip, knee)."""
    inputs = [q_hip, q_knee]
    names_in = ["q_hip", "q_knee"]
    leg_q = casadi.vertcat(q_hip, q_knee)
    functions: dict[str, casadi.Function] = {}
    for frame_name, transform in transforms.items():
        centre = _sx(transform.translation)
        name = f"wheel_centre_in_{frame_name}"
        functions[name] = casadi.Function(name, inputs, [centre], names_in, [name])
        jac_name = f"wheel_centre_jacobian_in_{frame_name}"
        jacobian = casadi.jacobian(centre, leg_q)
        functions[jac_name] = casadi.Function(jac_name, inputs, [jacobian], names_in, [jac_name])
    return functions


def leg_kinematics(
    model: pinocchio.Model,
    hip_joint: str,
    knee_joint: str,
    wheel_frame_or_joint: str,
    q_reference: npt.ArrayLike,
) -> LegKinematics:
    """Build the planar leg view of the wheel centre (see the module docstring for the math).

    Args:
        model: Pinocchio model (fixed base or with a free-flyer root).
        hip_joint: Name of the hip (pitch) joint, 1-DoF revolute or prismatic.
        knee_joint: Name of the knee joint, below the hip, 1-DoF revolute or prismatic.
        wheel_frame_or_joint: Name of the wheel joint or of a frame carried by it; the wheel
            centre is the origin of that joint. A frame carried by the knee joint (a welded
            wheel) gives its own placement.
        q_reference: Configuration (nq,) at which every other joint is held (free-flyer pose
            included; its quaternion should be unit, as Pinocchio assumes).

    Returns:
        The :class:`LegKinematics` view.

    Raises:
        UnknownNameError: An unknown joint (or wheel frame) name; lists the valid names.
        InvalidValueError: ``q_reference`` of the wrong shape or not finite, a hip or knee that is
            not a 1-DoF joint, joints not in hip -> knee -> wheel order, or an unsupported joint
            type on the chain.
    """
    hip_id = _joint_id(model, hip_joint, "hip")
    knee_id = _joint_id(model, knee_joint, "knee")
    wheel_id, wheel_offset = _wheel_target(model, wheel_frame_or_joint, knee_id)
    _check_leg_joint(model, hip_id, "hip")
    _check_leg_joint(model, knee_id, "knee")
    reference = _reference(model, q_reference)
    if knee_id == hip_id:
        raise InvalidValueError("knee_joint", knee_joint, "a joint other than the hip")
    knee_path = _joint_path(model, knee_id, hip_id)
    wheel_path = _joint_path(model, wheel_id, knee_id) if wheel_id != knee_id else []

    q_hip, q_knee = casadi.SX.sym("q_hip"), casadi.SX.sym("q_knee")
    hip_q, knee_q = model.joints[hip_id].idx_q, model.joints[knee_id].idx_q
    q = casadi.SX(casadi.DM(reference))
    q[hip_q] = q_hip
    q[knee_q] = q_knee
    axes: dict[int, np.ndarray] = {}

    hip_motion = _joint_motion(model, hip_id, q, axes)
    offset = _Transform.from_se3(wheel_offset)
    centre_in_hip = _chain(model, q, [*knee_path, *wheel_path], axes, start=hip_motion) @ offset
    hip_path = _joint_path(model, hip_id, 0)
    top_id = hip_path[0]
    root_id = top_id if str(model.joints[top_id].shortname()) == "JointModelFreeFlyer" else 0
    root_to_hip_parent = _chain(model, q, _joint_path(model, model.parents[hip_id], root_id), axes)
    hip_zero = root_to_hip_parent @ _Transform.from_se3(model.jointPlacements[hip_id])
    centre_in_root = hip_zero @ centre_in_hip
    world_to_root = _chain(model, q, _joint_path(model, root_id, 0), axes)
    centre_in_world = world_to_root @ centre_in_root

    functions = _centre_functions(
        q_hip, q_knee, {"hip": centre_in_hip, "root": centre_in_root, "world": centre_in_world}
    )
    return LegKinematics(
        hip_joint=hip_joint,
        knee_joint=knee_joint,
        wheel_joint=str(model.names[wheel_id]),
        wheel_offset=pinocchio.SE3(wheel_offset),
        q_reference=reference,
        hip_index_q=int(hip_q),
        knee_index_q=int(knee_q),
        hip_index_v=int(model.joints[hip_id].idx_v),
        knee_index_v=int(model.joints[knee_id].idx_v),
        root_joint=str(model.names[root_id]),
        wheel_centre_in_hip_function=functions["wheel_centre_in_hip"],
        wheel_centre_in_root_function=functions["wheel_centre_in_root"],
        wheel_centre_in_world_function=functions["wheel_centre_in_world"],
        wheel_centre_jacobian_in_hip_function=functions["wheel_centre_jacobian_in_hip"],
        wheel_centre_jacobian_in_root_function=functions["wheel_centre_jacobian_in_root"],
        wheel_centre_jacobian_in_world_function=functions["wheel_centre_jacobian_in_world"],
    )
