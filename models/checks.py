"""Cross-checks of a Pinocchio model against a MuJoCo model of the same robot.

Used by ``ctbc model check`` and ``ctbc demo`` to report, for a generated or exported robot, the
largest forward-kinematics difference of every joint anchor and wheel centre, total masses and
the largest centre-of-mass difference over random configurations; and by ``ctbc model import``
(:func:`compare_with_urdf`) to check an imported spec against the URDF it came from.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import pinocchio as pin

from models import names
from models.loaders import pinocchio_configuration

if TYPE_CHECKING:
    from models.urdf_import import UrdfImport


def random_qpos(m: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
    """A random MuJoCo configuration: base in a 2 m cube, any orientation, joints in limits."""
    qpos = np.zeros(m.nq)
    for j in range(m.njnt):
        adr = m.jnt_qposadr[j]
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            qpos[adr : adr + 3] = rng.uniform(-1.0, 1.0, 3)
            quat = rng.normal(size=4)
            qpos[adr + 3 : adr + 7] = quat / np.linalg.norm(quat)
        elif m.jnt_limited[j]:
            qpos[adr] = rng.uniform(*m.jnt_range[j])
        else:
            qpos[adr] = rng.uniform(-np.pi, np.pi)
    return qpos


def compare_models(
    pin_model: pin.Model, mj_model: mujoco.MjModel, samples: int = 100, seed: int = 0
) -> dict[str, Any]:
    """Compare FK, masses and CoM at ``samples`` random configurations.

    Returns:
        ``max_fk_error_m`` (every joint anchor and wheel centre, world frame),
        ``max_com_error_m``, ``total_mass_pinocchio_kg``, ``total_mass_mujoco_kg``,
        ``joint_limits_equal``, ``samples``.
    """
    d, pd = mujoco.MjData(mj_model), pin_model.createData()
    rng = np.random.default_rng(seed)
    fk_error = com_error = 0.0
    base = mj_model.body(names.BASE_LINK).id
    hinges = [
        mj_model.joint(j).name
        for j in range(mj_model.njnt)
        if mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
    ]
    for _ in range(samples):
        qpos = random_qpos(mj_model, rng)
        d.qpos[:] = qpos
        mujoco.mj_kinematics(mj_model, d)
        mujoco.mj_comPos(mj_model, d)
        q = pinocchio_configuration(pin_model, mj_model, qpos)
        pin.forwardKinematics(pin_model, pd, q)
        for name in hinges:
            anchor = d.xanchor[mj_model.joint(name).id]
            fk_error = max(
                fk_error,
                float(np.abs(anchor - pd.oMi[pin_model.getJointId(name)].translation).max()),
            )
        for side in names.SIDES:
            centre = d.xpos[mj_model.body(names.link_name("wheel", side)).id]
            jid = pin_model.getJointId(names.joint_name("wheel", side))
            fk_error = max(fk_error, float(np.abs(centre - pd.oMi[jid].translation).max()))
        com = pin.centerOfMass(pin_model, pd, q)
        com_error = max(com_error, float(np.abs(d.subtree_com[base] - com).max()))
    limits_equal = True
    for name in (h for h in hinges if mj_model.jnt_limited[mj_model.joint(h).id]):
        jid = pin_model.getJointId(name)
        iq = pin_model.joints[jid].idx_q
        pin_range = (pin_model.lowerPositionLimit[iq], pin_model.upperPositionLimit[iq])
        limits_equal &= bool(np.allclose(mj_model.jnt_range[mj_model.joint(name).id], pin_range))
    return {
        "samples": samples,
        "max_fk_error_m": fk_error,
        "max_com_error_m": com_error,
        "total_mass_pinocchio_kg": float(pin.computeTotalMass(pin_model)),
        "total_mass_mujoco_kg": float(mj_model.body_mass.sum()),
        "joint_limits_equal": limits_equal,
    }


def _set_angle(model: pin.Model, q: np.ndarray, jid: int, angle: float) -> None:
    joint = model.joints[jid]
    if joint.nq == 2:
        q[joint.idx_q : joint.idx_q + 2] = [np.cos(angle), np.sin(angle)]
    else:
        q[joint.idx_q] = angle


def _random_angle(model: pin.Model, jid: int, rng: np.random.Generator) -> float:
    joint = model.joints[jid]
    if joint.nq == 2:
        return float(rng.uniform(-np.pi, np.pi))
    lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
    if not (np.isfinite(lo) and np.isfinite(hi)):
        lo, hi = -np.pi, np.pi
    return float(rng.uniform(lo, hi))


#: A joint of the spec and its URDF joint: (spec joint id, URDF joint id, sign, the wheel
#: centre in the URDF joint's frame for a wheel, else None).
_Pair = tuple[int, int, float, np.ndarray | None]


def _joint_pairs(imported: UrdfImport, spec_model: pin.Model, urdf_model: pin.Model) -> list[_Pair]:
    """Each spec joint with the URDF joint it was imported from."""
    pairs = []
    for side, leg in imported.joints.items():
        for kind, urdf_name in leg.by_kind().items():
            offset = imported.wheel_offsets.get(urdf_name) if kind == "wheel" else None
            point = None if offset is None else np.asarray(offset)
            pairs.append(
                (
                    spec_model.getJointId(names.joint_name(kind, side)),
                    urdf_model.getJointId(urdf_name),
                    imported.signs[urdf_name],
                    point,
                )
            )
    return pairs


def _sampled_errors(
    spec_model: pin.Model,
    urdf_model: pin.Model,
    pairs: list[_Pair],
    samples: int,
    rng: np.random.Generator,
) -> tuple[float, float]:
    """The largest wheel-centre and joint-anchor differences over random configurations [m].

    Base anywhere in a 2 m cube, any orientation; the spec's joints uniform in its limits, the
    URDF's the same angles times their signs, every other URDF joint uniform in its own limits.
    """
    sd, ud = spec_model.createData(), urdf_model.createData()
    mapped = {p[1] for p in pairs}
    others = [j for j in range(2, urdf_model.njoints) if j not in mapped]
    wheel_error = anchor_error = 0.0
    for _ in range(samples):
        qs, qu = pin.neutral(spec_model), pin.neutral(urdf_model)
        quat = rng.normal(size=4)
        base = np.concatenate([rng.uniform(-1.0, 1.0, 3), quat / np.linalg.norm(quat)])
        qs[:7] = qu[:7] = base
        for sj, uj, sign, _ in pairs:
            angle = _random_angle(spec_model, sj, rng)
            _set_angle(spec_model, qs, sj, angle)
            _set_angle(urdf_model, qu, uj, sign * angle)
        for uj in others:
            if urdf_model.joints[uj].nq in (1, 2):
                _set_angle(urdf_model, qu, uj, _random_angle(urdf_model, uj, rng))
        pin.forwardKinematics(spec_model, sd, qs)
        pin.forwardKinematics(urdf_model, ud, qu)
        for sj, uj, _, wheel_point in pairs:
            spec_point = sd.oMi[sj].translation
            if wheel_point is None:
                gap = float(np.abs(spec_point - ud.oMi[uj].translation).max())
                anchor_error = max(anchor_error, gap)
            else:
                gap = float(np.abs(spec_point - ud.oMi[uj].act(wheel_point)).max())
                wheel_error = max(wheel_error, gap)
    return wheel_error, anchor_error


def compare_with_urdf(
    imported: UrdfImport, urdf_model: pin.Model, samples: int = 100, seed: int = 0
) -> dict[str, Any]:
    """How far an imported spec's models are from the URDF it was imported from.

    ``urdf_model`` is Pinocchio's model of the original URDF with a free-flyer root (every
    joint, the locked ones included). At ``samples`` random configurations (base anywhere in a
    2 m cube, any orientation; the spec's joints uniform in its limits, the URDF's the same
    angles times :attr:`~models.urdf_import.UrdfImport.signs`, every other URDF joint uniform in
    its own limits), the largest world-frame difference of the wheel centres and of the joint
    anchors; the total masses; the centre of mass at the spec's default pose (the other joints
    at 0); and :func:`compare_models` of the spec's own Pinocchio and MuJoCo models.

    Returns:
        ``samples``, ``max_wheel_centre_error_m``, ``max_joint_anchor_error_m``,
        ``total_mass_urdf_kg``, ``total_mass_spec_kg``, ``total_mass_relative_error``,
        ``default_pose_com_error_m``, and ``spec_pinocchio_mujoco_fk_error_m``,
        ``spec_pinocchio_mujoco_com_error_m``, ``spec_joint_limits_equal``.
    """
    from models.kinematic_tree import default_joint_angles
    from models.loaders import load_mujoco, load_pinocchio

    spec = imported.spec
    spec_model = load_pinocchio(spec)
    pairs = _joint_pairs(imported, spec_model, urdf_model)
    rng = np.random.default_rng(seed)
    wheel_error, anchor_error = _sampled_errors(spec_model, urdf_model, pairs, samples, rng)
    sd, ud = spec_model.createData(), urdf_model.createData()
    qs, qu = pin.neutral(spec_model), pin.neutral(urdf_model)
    defaults = default_joint_angles(spec)
    for sj, uj, sign, _ in pairs:
        angle = defaults[spec_model.names[sj]]
        _set_angle(spec_model, qs, sj, angle)
        _set_angle(urdf_model, qu, uj, sign * angle)
    com_error = float(
        np.abs(pin.centerOfMass(spec_model, sd, qs) - pin.centerOfMass(urdf_model, ud, qu)).max()
    )
    mass_urdf = float(pin.computeTotalMass(urdf_model))
    mass_spec = float(pin.computeTotalMass(spec_model))
    own = compare_models(spec_model, load_mujoco(spec), samples, seed)
    return {
        "samples": samples,
        "max_wheel_centre_error_m": wheel_error,
        "max_joint_anchor_error_m": anchor_error,
        "total_mass_urdf_kg": mass_urdf,
        "total_mass_spec_kg": mass_spec,
        "total_mass_relative_error": abs(mass_spec - mass_urdf) / mass_urdf,
        "default_pose_com_error_m": com_error,
        "spec_pinocchio_mujoco_fk_error_m": own["max_fk_error_m"],
        "spec_pinocchio_mujoco_com_error_m": own["max_com_error_m"],
        "spec_joint_limits_equal": own["joint_limits_equal"],
    }
