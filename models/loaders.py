"""Load a ``RobotSpec`` into Pinocchio and MuJoCo, and map configurations between them.

Configuration layouts differ: MuJoCo's free joint is ``[x, y, z, qw, qx, qy, qz]`` and a hinge is
one angle; Pinocchio's free flyer is ``[x, y, z, qx, qy, qz, qw]`` and a continuous (wheel)
joint is ``[cos, sin]``. :func:`pinocchio_configuration` converts by joint name.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from models import names
from models.mjcf import build_mjcf
from models.robot_spec import RobotSpec
from models.urdf import build_urdf


def load_pinocchio(spec: RobotSpec, *, floating_base: bool = True) -> pin.Model:
    """Pinocchio model of the spec's URDF, with a free-flyer root unless ``floating_base=False``."""
    urdf = build_urdf(spec)
    if floating_base:
        return pin.buildModelFromXML(urdf, pin.JointModelFreeFlyer())
    return pin.buildModelFromXML(urdf)


def load_mujoco(spec: RobotSpec, **mjcf_options: Any) -> mujoco.MjModel:
    """Compiled MuJoCo model of the spec's MJCF (options as :func:`models.mjcf.build_mjcf`)."""
    return mujoco.MjModel.from_xml_string(build_mjcf(spec, **mjcf_options))


def pinocchio_configuration(
    pin_model: pin.Model, mj_model: mujoco.MjModel, qpos: np.ndarray
) -> np.ndarray:
    """Pinocchio configuration (``pin_model.nq``,) equal to MuJoCo's ``qpos`` (``mj_model.nq``,)."""
    q = pin.neutral(pin_model)
    for jid in range(1, pin_model.njoints):
        joint = pin_model.joints[jid]
        name = pin_model.names[jid]
        iq = joint.idx_q
        if joint.nq == 7:
            adr = mj_model.jnt_qposadr[mj_model.joint(names.FREE_JOINT).id]
            pos, quat_wxyz = qpos[adr : adr + 3], qpos[adr + 3 : adr + 7]
            q[iq : iq + 3] = pos
            q[iq + 3 : iq + 7] = [*quat_wxyz[1:], quat_wxyz[0]]
            continue
        angle = qpos[mj_model.jnt_qposadr[mj_model.joint(name).id]]
        if joint.nq == 2:
            q[iq : iq + 2] = [np.cos(angle), np.sin(angle)]
        else:
            q[iq] = angle
    return q
