"""Cross-checks of a Pinocchio model against a MuJoCo model of the same robot.

Used by ``ctbc model check`` and ``ctbc demo`` to report, for a generated or exported robot, the
largest forward-kinematics difference of every joint anchor and wheel centre, total masses and
the largest centre-of-mass difference over random configurations.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from models import names
from models.loaders import pinocchio_configuration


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
    for _ in range(samples):
        qpos = random_qpos(mj_model, rng)
        d.qpos[:] = qpos
        mujoco.mj_kinematics(mj_model, d)
        mujoco.mj_comPos(mj_model, d)
        q = pinocchio_configuration(pin_model, mj_model, qpos)
        pin.forwardKinematics(pin_model, pd, q)
        for name in names.JOINT_NAMES:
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
    for name in names.LEG_JOINT_NAMES:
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
