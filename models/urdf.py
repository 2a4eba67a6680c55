"""URDF of a ``RobotSpec`` (for Pinocchio), serialised from the kinematic tree.

The tree is :func:`models.kinematic_tree.robot_tree`.

The base is the root link; load it with a free-flyer root joint
(``pinocchio.buildModelFromXML(urdf, pinocchio.JointModelFreeFlyer())``, see
:mod:`models.loaders`). URDF has no capsule, so capsules are written as cylinders covering the same
segment (only MuJoCo collides; Pinocchio uses kinematics and inertias).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from models.kinematic_tree import Geom, robot_tree
from models.robot_spec import RobotSpec


def _fmt(values: tuple[float, ...] | list[float] | np.ndarray) -> str:
    return " ".join(f"{float(v):.12g}" for v in values)


def _rpy_from_z_to(direction: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of a rotation taking +z onto ``direction`` (R = Rz Ry Rx)."""
    d = direction / np.linalg.norm(direction)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, d)
    c = float(z @ d)
    if np.linalg.norm(v) < 1e-12:
        rot = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        rot = np.eye(3) + k + k @ k / (1 + c)
    roll = math.atan2(rot[2, 1], rot[2, 2])
    pitch = -math.asin(max(-1.0, min(1.0, rot[2, 0])))
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    return (roll, pitch, yaw)


def _shape(parent: ET.Element, tag: str, geom: Geom) -> None:
    el = ET.SubElement(parent, tag, name=geom.name)
    geometry: ET.Element
    if geom.kind == "box":
        ET.SubElement(el, "origin", xyz=_fmt(geom.centre), rpy="0 0 0")
        geometry = ET.SubElement(el, "geometry")
        ET.SubElement(geometry, "box", size=_fmt(geom.size))
    elif geom.kind == "cylinder":
        ET.SubElement(el, "origin", xyz=_fmt(geom.centre), rpy=_fmt((math.pi / 2, 0.0, 0.0)))
        geometry = ET.SubElement(el, "geometry")
        ET.SubElement(
            geometry, "cylinder", radius=f"{geom.radius:.12g}", length=f"{geom.length:.12g}"
        )
    else:
        start, end = np.asarray(geom.start), np.asarray(geom.end)
        mid = (start + end) / 2
        length = float(np.linalg.norm(end - start))
        ET.SubElement(el, "origin", xyz=_fmt(mid), rpy=_fmt(_rpy_from_z_to(end - start)))
        geometry = ET.SubElement(el, "geometry")
        ET.SubElement(geometry, "cylinder", radius=f"{geom.radius:.12g}", length=f"{length:.12g}")


def build_urdf(spec: RobotSpec) -> str:
    """The robot's URDF as a string (base link root, no floating joint)."""
    robot = ET.Element("robot", name=spec.name)
    for body in robot_tree(spec):
        link = ET.SubElement(robot, "link", name=body.name)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=_fmt(body.inertial.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=f"{body.inertial.mass:.12g}")
        ixx, iyy, izz = body.inertial.inertia
        ET.SubElement(
            inertial,
            "inertia",
            ixx=f"{ixx:.12g}",
            ixy="0",
            ixz="0",
            iyy=f"{iyy:.12g}",
            iyz="0",
            izz=f"{izz:.12g}",
        )
        for geom in body.geoms:
            _shape(link, "visual", geom)
            _shape(link, "collision", geom)
        if body.parent is None or body.joint is None:
            continue
        jt = body.joint
        joint = ET.SubElement(
            robot, "joint", name=jt.name, type="revolute" if jt.range else "continuous"
        )
        ET.SubElement(joint, "origin", xyz=_fmt(body.pos), rpy="0 0 0")
        ET.SubElement(joint, "parent", link=body.parent)
        ET.SubElement(joint, "child", link=body.name)
        ET.SubElement(joint, "axis", xyz=_fmt(jt.axis))
        limit = {"effort": f"{jt.torque_limit:.12g}", "velocity": f"{jt.velocity_limit:.12g}"}
        if jt.range:
            limit.update(lower=f"{jt.range[0]:.12g}", upper=f"{jt.range[1]:.12g}")
        ET.SubElement(joint, "limit", limit)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
