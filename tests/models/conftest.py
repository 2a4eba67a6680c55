"""Helpers shared by the model tests."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from models import names
from models.loaders import load_pinocchio
from models.urdf_import import UrdfImport

#: Largest distance between the URDF's and the spec's wheel centre in one configuration [m].
WHEEL_CENTRE_TOL = 1e-9


def _set_angle(model: pin.Model, q: np.ndarray, joint: str, angle: float) -> None:
    """``angle`` [rad] into ``q`` at ``joint`` (a continuous joint holds cos and sin)."""
    j = model.joints[model.getJointId(joint)]
    if j.nq == 2:
        q[j.idx_q : j.idx_q + 2] = (math.cos(angle), math.sin(angle))
    else:
        q[j.idx_q] = angle


def assert_wheels_where_the_urdf_puts_them(
    imported: UrdfImport, urdf: Path, left_angles: dict[str, float]
) -> dict[str, np.ndarray]:
    """One configuration by hand, independent of ``compare_with_urdf``: signs and tyre offsets.

    Every leg joint of the imported spec at ``left_angles[kind]`` [rad] on the left leg and its
    mirror image on the right (:func:`models.names.side_value`), the URDF's joint at that angle
    times its sign (``imported.signs``); Pinocchio's forward kinematics of both. Asserts each
    wheel centre of the URDF (its wheel joint's frame moved by ``imported.wheel_offsets``) is
    within :data:`WHEEL_CENTRE_TOL` of the spec's wheel joint, and returns the spec's wheel
    centres by side [m].
    """
    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    spec_model = load_pinocchio(imported.spec)
    q, qs = pin.neutral(model), pin.neutral(spec_model)
    for side, leg in imported.joints.items():
        for kind, urdf_name in leg.by_kind().items():
            angle = names.side_value(kind, side, left_angles[kind])
            _set_angle(model, q, urdf_name, imported.signs[urdf_name] * angle)
            _set_angle(spec_model, qs, names.joint_name(kind, side), angle)
    data, sdata = model.createData(), spec_model.createData()
    pin.forwardKinematics(model, data, q)
    pin.forwardKinematics(spec_model, sdata, qs)
    centres = {}
    for side, leg in imported.joints.items():
        urdf_centre = data.oMi[model.getJointId(leg.wheel)].act(
            np.asarray(imported.wheel_offsets[leg.wheel])
        )
        wheel = spec_model.getJointId(names.joint_name("wheel", side))
        centres[side] = np.array(sdata.oMi[wheel].translation)
        assert np.abs(urdf_centre - centres[side]).max() < WHEEL_CENTRE_TOL, side
    return centres


@pytest.fixture(scope="session")
def wheels_where_the_urdf_puts_them() -> Callable[..., dict[str, np.ndarray]]:
    """:func:`assert_wheels_where_the_urdf_puts_them`, for tests (conftest is not importable)."""
    return assert_wheels_where_the_urdf_puts_them
