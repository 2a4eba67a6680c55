"""Robot presets: LimX Tron1 (wheel-foot) and Cowarobot R0, both with LimX's joint names.

``tron1`` numbers are LimX's public wheel-foot Tron1 description (FACTS.md, "LimX Dynamics Tron1",
WF_TRON1A): link offsets, masses, limits, PD gains and action scales. Where LimX publishes no
number (link inertias, collision shapes, armature, tyre softness) the preset states its
approximation in a comment.

``r0`` has no public model: the paper gives 65 kg, solid rubber tyres, "small-diameter (11 cm)"
and a 2 rad/s knee speed limit (paper, Sec. IV, Cowarobot R0). We read 11 cm as the **diameter**
(the R0 section says "small-diameter"), i.e. a 0.055 m wheel radius, which also makes its 7.5 cm
climb "beyond its wheel radius" as the paper claims. Its geometry is a Tron1-like leg scaled to
0.32 m links; every R0 number except those four is an assumption.

Wherever a preset is named (``--robot``), a spec file may be instead: ``--robot FILE.json``
(:func:`get_robot`), as ``ctbc model export`` or ``ctbc model import`` write it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from models.errors import InvalidValueError, UnknownNameError
from models.robot_spec import RobotSpec, parse_overrides


def _box_inertia(mass: float, size: tuple[float, float, float]) -> tuple[float, float, float]:
    """Principal moments of a uniform box [kg m^2]."""
    x, y, z = size
    return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)


def _rod_inertia(mass: float, length: float, radius: float) -> tuple[float, float, float]:
    """A uniform rod along z: (perpendicular, perpendicular, axial) [kg m^2]."""
    perp = mass * (3 * radius * radius + length * length) / 12
    return (perp, perp, mass * radius * radius / 2)


def tron1() -> RobotSpec:
    """LimX Dynamics Tron1, wheel-foot variant (22.3 kg, 0.127 m pneumatic wheels)."""
    base_size = (0.26, 0.30, 0.24)  # approximation of the trunk's envelope
    return RobotSpec(
        name="tron1",
        base_mass=9.585,
        base_com=(0.046, 0.0, -0.164),
        base_inertia=_box_inertia(9.585, base_size),  # LimX gives none: uniform box
        base_size=base_size,
        base_box_centre=(0.03, 0.0, -0.14),
        base_to_abad=(0.0556, 0.105, -0.2602),
        abad_to_hip=(-0.077, 0.0205, 0.0),
        hip_to_knee=(-0.150, -0.0205, -0.2598),
        knee_to_wheel=(0.150, 0.0435, -0.2598),
        leg_link_radius=0.03,
        abad_mass=1.469,
        abad_com=(-0.0385, 0.01, 0.0),
        abad_inertia=(0.0018, 0.0025, 0.0018),
        hip_mass=2.30,
        hip_com=(-0.075, -0.01, -0.13),
        hip_inertia=_rod_inertia(2.30, 0.30, 0.03),
        knee_mass=1.49,
        knee_com=(0.075, 0.02, -0.13),
        knee_inertia=_rod_inertia(1.49, 0.30, 0.025),
        wheel_mass=1.08,
        wheel_inertia_axial=9.74e-3,  # LimX URDF iyy
        wheel_inertia_radial=9.74e-3 / 2 + 1.08 * 0.05**2 / 12,  # thin-disc relation
        wheel_radius=0.127,
        wheel_width=0.05,  # LimX URDF (their MJCF uses 0.01 m)
        tyre="pneumatic",
        tyre_timeconst=0.02,  # soft: about 4 physics steps at 200 Hz
        tyre_dampratio=1.0,
        tyre_friction=1.0,
        abad_range=(-0.384, 1.396),
        hip_range=(-1.012, 1.396),
        knee_range=(-0.873, 1.361),
        abad_velocity_limit=15.0,
        hip_velocity_limit=15.0,
        knee_velocity_limit=15.0,
        wheel_velocity_limit=40.0,
        abad_torque_limit=80.0,
        hip_torque_limit=80.0,
        knee_torque_limit=80.0,
        wheel_torque_limit=40.0,
        leg_armature=0.01,  # assumption: a typical geared actuator's reflected inertia
        wheel_armature=0.005,
        leg_kp=42.0,
        leg_kd=2.5,
        wheel_kd=0.8,
        leg_action_scale=0.25,
        # LimX uses 0.5 rad/s per unit (1.0 in Isaac Lab, 0.8 in deploy code); at r = 0.127 m that
        # is 0.06 m/s per unit, far from the 0.5-1.5 m/s commands. We take 10 rad/s per unit.
        wheel_action_scale=10.0,
        default_abad=0.0,
        default_hip=0.0,
        default_knee=0.0,
    )


def r0() -> RobotSpec:
    """Cowarobot R0 (65 kg, 0.055 m solid tyres, 2 rad/s knee); see the module docstring."""
    base_size = (0.45, 0.40, 0.40)
    return RobotSpec(
        name="r0",
        base_mass=45.0,  # so that the total is the paper's 65 kg (arm included in the base)
        base_com=(0.03, 0.0, -0.10),
        base_inertia=_box_inertia(45.0, base_size),
        base_size=base_size,
        base_box_centre=(0.02, 0.0, -0.12),
        base_to_abad=(0.08, 0.14, -0.30),
        abad_to_hip=(-0.09, 0.03, 0.0),
        hip_to_knee=(-0.16, -0.03, -0.277),
        knee_to_wheel=(0.16, 0.06, -0.277),
        leg_link_radius=0.035,
        abad_mass=2.5,
        abad_com=(-0.045, 0.015, 0.0),
        abad_inertia=(0.004, 0.006, 0.004),
        hip_mass=3.5,
        hip_com=(-0.08, -0.015, -0.14),
        hip_inertia=_rod_inertia(3.5, 0.32, 0.035),
        knee_mass=2.5,
        knee_com=(0.08, 0.03, -0.14),
        knee_inertia=_rod_inertia(2.5, 0.32, 0.03),
        wheel_mass=1.5,
        wheel_inertia_axial=1.5 * 0.055**2 / 2,
        wheel_inertia_radial=1.5 * (3 * 0.055**2 + 0.05**2) / 12,
        wheel_radius=0.055,
        wheel_width=0.05,
        tyre="solid",
        tyre_timeconst=0.01,  # stiff: 2 physics steps at 200 Hz, MuJoCo's stable minimum
        tyre_dampratio=1.0,
        tyre_friction=0.9,
        abad_range=(-0.384, 1.396),
        hip_range=(-1.012, 1.396),
        knee_range=(-0.873, 1.361),
        abad_velocity_limit=6.0,
        hip_velocity_limit=6.0,
        knee_velocity_limit=2.0,  # paper: "maximum knee joint velocity ... within 2 rad/s"
        wheel_velocity_limit=40.0,
        abad_torque_limit=120.0,
        hip_torque_limit=150.0,
        knee_torque_limit=150.0,
        wheel_torque_limit=30.0,
        leg_armature=0.03,
        wheel_armature=0.005,
        leg_kp=150.0,
        leg_kd=6.0,
        wheel_kd=1.5,
        leg_action_scale=0.25,
        wheel_action_scale=20.0,  # 1.1 m/s per unit at r = 0.055 m
        default_abad=0.0,
        default_hip=0.0,
        default_knee=0.0,
    )


PRESETS: dict[str, Callable[[], RobotSpec]] = {"tron1": tron1, "r0": r0}


def is_spec_file(name: str) -> bool:
    """Whether ``--robot`` names a spec file (``*.json``, as ``ctbc model export/import`` write)."""
    return name.endswith(".json")


def robot_from_file(path: str | Path) -> RobotSpec:
    """The spec in a JSON file written by ``ctbc model export`` or ``ctbc model import``.

    Raises:
        InvalidValueError: The file is missing, not JSON, or not a spec (names the field).
        UnknownNameError: The file has a key that is not a ``RobotSpec`` field.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise InvalidValueError(
            "--robot",
            str(path),
            f"a preset ({', '.join(PRESETS)}) or a spec file that exists",
            f"{exc.strerror or exc}; write one with ctbc model export or ctbc model import",
        ) from None
    except ValueError as exc:
        raise InvalidValueError("--robot", str(path), "a JSON spec file", str(exc)) from None
    if not isinstance(data, dict):
        raise InvalidValueError("--robot", str(path), "a JSON object of RobotSpec fields")
    return RobotSpec.from_dict(data)


def get_robot(name: str, **overrides: Any) -> RobotSpec:
    """A preset by name, or a spec file (``*.json``), with any fields overridden, validated.

    Example: ``get_robot("tron1", wheel_radius=0.10, base_mass=11.0)``,
    ``get_robot("robots/hobby.json")``.

    Raises:
        UnknownNameError: ``name`` is not a preset or an override is not a field.
        InvalidValueError: An override is out of range, or the spec file is missing or bad.
    """
    if is_spec_file(name):
        spec = robot_from_file(name)
    elif name not in PRESETS:
        raise UnknownNameError("robot", name, [*PRESETS, "FILE.json"])
    else:
        spec = PRESETS[name]()
    return spec.replace(**overrides) if overrides else spec


def robot_from_cli(name: str, assignments: list[str] | tuple[str, ...] = ()) -> RobotSpec:
    """A preset or spec file with ``FIELD=VALUE`` overrides as on the command line (``--set``)."""
    return get_robot(name, **parse_overrides(assignments))
