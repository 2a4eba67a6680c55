"""``ctbc model``: export a robot's URDF, MJCF and spec; import a URDF; list the spec's fields."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from ctbc_hybrid.commands.common import (
    add_force_argument,
    add_robot_arguments,
    add_set_argument,
    check_writable,
    robot_from_args,
)
from ctbc_hybrid.files import write_text_atomic
from models.errors import InvalidValueError
from models.kinematic_tree import standing_height
from models.mjcf import build_mjcf
from models.presets import PRESETS
from models.robot_spec import field_docs, parse_overrides
from models.urdf import build_urdf


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``model export``, ``model check``, ``model import`` and ``model fields``."""
    parser = commands.add_parser("model", help="robot models: export URDF/MJCF/JSON, list fields")
    sub = parser.add_subparsers(dest="model_command", metavar="SUBCOMMAND")
    sub.required = True
    export = sub.add_parser(
        "export",
        help="write DIR/NAME.urdf, DIR/NAME.xml (MJCF with a floor) and DIR/NAME.json",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_robot_arguments(export)
    export.add_argument("--out", type=Path, required=True, help="output folder")
    export.add_argument(
        "--stairs",
        default=None,
        metavar="HEIGHT[,TREAD]",
        help="also write DIR/NAME-stairs.xml: the robot on the evaluation staircase (5 steps of "
        "HEIGHT m, TREAD m deep, default 0.30) with the env's PD servos and spawn pose and the "
        "trial's rules, the scene ctbc deploy run takes",
    )
    add_force_argument(export)
    export.set_defaults(handler=run_export)
    check = sub.add_parser(
        "check",
        help="load the robot in Pinocchio and MuJoCo and print how far they disagree (JSON)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_robot_arguments(check)
    check.add_argument(
        "--from",
        dest="from_dir",
        type=Path,
        default=None,
        help="check the files exported to this folder (NAME.urdf, NAME.xml) instead of "
        "generating them",
    )
    check.add_argument("--samples", type=int, default=100, help="random configurations")
    check.set_defaults(handler=run_check)
    _register_import(sub)
    fields = sub.add_parser("fields", help="list RobotSpec fields with units and values")
    add_robot_arguments(fields)
    fields.set_defaults(handler=run_fields)


def run_export(args: argparse.Namespace) -> int:
    """Write the three files and print their paths and key figures as JSON."""
    spec = robot_from_args(args)
    out: Path = args.out
    paths = {ext: out / f"{spec.name}.{ext}" for ext in ("urdf", "xml", "json")}
    scene = None
    if args.stairs is not None:
        from learning.deploy_scene import stairs_scene

        try:
            values = [float(v) for v in args.stairs.split(",")]
        except ValueError:
            values = []
        if len(values) not in (1, 2):
            raise InvalidValueError("--stairs", args.stairs, "HEIGHT or HEIGHT,TREAD [m]")
        scene = stairs_scene(spec, values[0], values[1] if len(values) == 2 else None)
        paths["scene"] = out / f"{spec.name}-stairs.xml"
    check_writable(list(paths.values()), args.force)
    if scene is not None:
        write_text_atomic(paths["scene"], scene)
    write_text_atomic(paths["urdf"], build_urdf(spec))
    write_text_atomic(paths["xml"], build_mjcf(spec, floor=True))
    write_text_atomic(paths["json"], json.dumps(spec.to_dict(), indent=2) + "\n")
    summary = {
        "robot": spec.name,
        "total_mass_kg": round(spec.total_mass, 6),
        "wheel_radius_m": spec.wheel_radius,
        "standing_height_m": round(standing_height(spec), 6),
        "files": {k: str(v) for k, v in paths.items()},
    }
    print(json.dumps(summary, indent=2))
    return 0


def run_check(args: argparse.Namespace) -> int:
    """Print :func:`models.checks.compare_models` for the robot as JSON."""
    import mujoco
    import pinocchio as pin

    from models.checks import compare_models
    from models.loaders import load_mujoco, load_pinocchio

    spec = robot_from_args(args)
    if args.from_dir is None:
        pin_model, mj_model = load_pinocchio(spec), load_mujoco(spec)
        source = "generated"
    else:
        urdf, xml = (args.from_dir / f"{spec.name}.{ext}" for ext in ("urdf", "xml"))
        for path in (urdf, xml):
            if not path.is_file():
                raise InvalidValueError(
                    "--from", str(path), "an exported file", "run ctbc model export"
                )
        pin_model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
        mj_model = mujoco.MjModel.from_xml_path(str(xml))
        source = str(args.from_dir)
    if args.samples < 1:
        raise InvalidValueError("--samples", args.samples, ">= 1")
    report = {
        "robot": spec.name,
        "source": source,
        **compare_models(pin_model, mj_model, args.samples),
    }
    print(json.dumps(report, indent=2))
    return 0


def run_fields(args: argparse.Namespace) -> int:
    """Print every field with its value and documented unit."""
    spec = robot_from_args(args)
    docs = field_docs()
    values = spec.to_dict()
    width = max(len(n) for n in values)
    for name, value in values.items():
        print(f"{name:<{width}}  {_short(value):<28}  {docs.get(name, '')}")
    return 0


def _short(value: object) -> str:
    """A field's value as JSON with floats to 6 significant digits (0.1178955, not ...0003)."""
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_short(v) for v in value) + "]"
    return json.dumps(value)


def _import_description() -> str:
    """``ctbc model import --help``'s description, with the import's bounds."""
    from models import urdf_import_limits as ui

    return (
        "Read link offsets, masses, centres of mass, inertias, joint limits, the "
        "wheel radius and collision shapes from a URDF (Pinocchio for the kinematics and "
        "inertias), map them onto RobotSpec, print what was approximated or dropped, check the "
        "spec against the URDF (wheel centres to "
        f"{ui.FK_TOLERANCE:g} m over random configurations, total mass, centre of mass at the "
        "default pose, and the spec's Pinocchio vs MuJoCo models) and write DIR/NAME.json. "
        "Refused (exit 2, nothing written): no wheel joint, a wheel joint that is not "
        "continuous, a leg that is not an abad-hip-knee-wheel or hip-knee-wheel serial chain from "
        "the base (a hip-knee-wheel robot's spec has its 6 joints only), named "
        "joints that do not exist, a link with non-positive mass or inertia, a wheel radius "
        f"more than {ui.WHEEL_RADIUS_TOLERANCE:g} m from the collision cylinder's, an "
        f"inertia error beyond {ui.MAX_INERTIA_ERROR:g}, a collision volume change beyond "
        f"{ui.MAX_VOLUME_CHANGE:.0%}, legs that are not mirror images. Use the spec with "
        "--robot DIR/NAME.json."
    )


def _register_import(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "import",
        help="import a wheeled biped's URDF as a spec file DIR/NAME.json (the format of "
        "model export), checked against the URDF",
        description=_import_description(),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--urdf", type=Path, required=True, help="the robot's URDF file")
    parser.add_argument("--name", required=True, help="robot name (file name and model name)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    _add_import_geometry_arguments(parser)
    add_set_argument(
        parser,
        "set a RobotSpec field last, e.g. the ones no URDF carries: --set leg_kp=6 "
        "--set default_knee=0.3",
    )
    parser.add_argument(
        "--samples", type=int, default=100, help="random configurations of the URDF check"
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the report here")
    add_force_argument(parser)
    parser.set_defaults(handler=run_import)


def _add_import_geometry_arguments(parser: argparse.ArgumentParser) -> None:
    """The joints, radii, tyre, mirror tolerance and base orientation of ``model import``."""
    from models import urdf_import_limits as ui

    for kind in ("abad", "hip", "knee", "wheel"):
        parser.add_argument(
            f"--{kind}",
            default=None,
            metavar="LEFT,RIGHT",
            help=f"the two {kind} joint names (default: found from the wheels, by name: "
            f"{', '.join(ui.NAME_PATTERNS['wheel'])}, or the only two continuous joints, and "
            "their chains to the base)"
            if kind == "wheel"
            else f"the two {kind} joint names (default: found on the wheels' chains"
            + ("; legs of 3 movable joints have none: hip-knee-wheel)" if kind == "abad" else ")"),
        )
    parser.add_argument(
        "--wheel-radius",
        type=float,
        default=None,
        help="wheel radius [m] (default: the wheel link's collision cylinder; stated and "
        "found must agree)",
    )
    parser.add_argument(
        "--leg-link-radius",
        type=float,
        default=None,
        help="capsule radius of the leg links [m] (default: the length-weighted mean radius of "
        "their collision primitives)",
    )
    parser.add_argument(
        "--tyre", choices=("solid", "pneumatic"), default="solid", help="tyre contact model"
    )
    parser.add_argument(
        "--mirror-tolerance",
        type=float,
        default=ui.MIRROR_TOLERANCE,
        metavar="M",
        help="how far [m] the right leg's joint origins may be from the mirror image of the "
        "left's (CAD exports often differ by millimetres); the spec takes the mean of both legs "
        "and the URDF check's bound grows by 4 x the gap",
    )
    parser.add_argument(
        "--base-rpy",
        default=None,
        metavar="R,P,Y",
        help="orientation [rad] of the URDF's root link frame in the spec's base frame (x "
        "forward, y left, z up), for a URDF with another convention: e.g. 0,0,-1.5707963 for "
        "one whose forward is +y and left -x (default: the URDF's root link frame is REP 103's)",
    )


def _joint_pairs(args: argparse.Namespace) -> dict[str, tuple[str, str]]:
    pairs: dict[str, tuple[str, str]] = {}
    for kind in ("abad", "hip", "knee", "wheel"):
        value = getattr(args, kind)
        if value is None:
            continue
        parts = [p.strip() for p in value.split(",")]
        if len(parts) != 2 or not all(parts):
            raise InvalidValueError(f"--{kind}", value, "LEFT,RIGHT: two joint names")
        pairs[kind] = (parts[0], parts[1])
    return pairs


def _base_rpy(text: str | None) -> tuple[float, float, float] | None:
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InvalidValueError("--base-rpy", text, "R,P,Y: three angles [rad]", "e.g. 0,0,1.5708")
    return values


def _import_lines(report: dict) -> list[str]:
    """The import report, as the lines ``ctbc model import`` prints."""
    lines = [f"imported {report['source']} as {report['robot']}"]
    if report["base_rpy"] is not None:
        lines.append(
            f"  base frame: the URDF's root link turned by rpy {report['base_rpy']} (x forward)"
        )
    lines += _joint_lines(report)
    lines += _inertial_lines(report)
    lines += _collision_lines(report["collision"])
    for key, value in report["approximated"].items():
        lines.append(f"  {key}: {value:.3g}")
    assumed = ", ".join(
        f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in report["assumed"].items()
    )
    lines.append(f"  assumed (no URDF carries them; --set to change): {assumed}")
    dropped = report["dropped"]
    lines.append(
        f"  dropped: {len(dropped['meshes'])} mesh(es), locked joints "
        f"{dropped['locked_joints'] or 'none'}, transmissions {dropped['transmissions'] or 'none'}"
        f", {dropped['gazebo_tags']} gazebo tag(s)"
    )
    for mesh in dropped["meshes"]:
        lines.append(f"    {mesh}")
    return lines + _check_lines(report)


def _joint_lines(report: dict) -> list[str]:
    """The joint map, the wheel centres moved along their axes and the import's notes."""
    count = len(report["joint_map"])
    has_abad = "abad" in report["joints"]["L"]
    legs = "abad-hip-knee-wheel" if has_abad else "hip-knee-wheel, no abduction joint"
    lines = [
        f"  {count} joints, legs {legs} (the spec's and the deploy contract's names = sign x "
        "the URDF's):"
    ]
    for side in ("L", "R"):
        listed = ", ".join(
            f"{spec_name} = {'+' if m['sign'] > 0 else '-'}{m['urdf']}"
            for spec_name, m in report["joint_map"].items()
            if f"_{side}_" in spec_name
        )
        lines.append(f"    {listed}")
    for wheel, offset in report["wheel_centre_offset_m"].items():
        if offset > 0:
            lines.append(
                f"  wheel centre of {wheel}: the tyre cylinder's, {offset:.4g} m along the axis "
                "from the joint origin"
            )
    for note in report["notes"]:
        lines.append(f"  note: {note}")
    return lines


def _inertial_lines(report: dict) -> list[str]:
    """Masses, inertia errors, left/right asymmetries and narrowed limits."""
    mass = report["total_mass_kg"]
    lines = [f"  total mass: URDF {mass['urdf']:.6g} kg, spec {mass['spec']:.6g} kg"]
    errors = ", ".join(f"{k} {v:.3g}" for k, v in report["inertia_error"].items())
    lines.append(
        "  inertia error per body, named by its joint (||I - diag||_2 / largest moment, base "
        f"axes; exact about the joint axis): {errors}"
    )
    asym = ", ".join(f"{k} {v:.3g}" for k, v in report["mass_asymmetry"].items())
    lines.append(f"  left/right mass asymmetry (averaged): {asym}")
    if report["mirror_gap_m"] > 0:
        lines.append(
            f"  left/right joint origins differ from mirror images by up to "
            f"{report['mirror_gap_m']:.3g} m (averaged)"
        )
    for item in report["limits_narrowed"]:
        lines.append(f"  limits narrowed to both legs' common range: {item}")
    return lines


def _collision_lines(col: dict) -> list[str]:
    """The base box, the leg and wheel radii and each collision group's volume change."""
    lines = [f"  base box: {col['base']}"]
    lines.append(
        f"  leg link radius {col['leg_link_radius_m']['used']:.6g} m "
        f"(fitted {col['leg_link_radius_m']['fitted']}), wheel radius "
        f"{col['wheel_radius_m']['used']:.6g} m (cylinder {col['wheel_radius_m']['cylinder']}, "
        f"stated {col['wheel_radius_m']['stated']})"
    )
    for group, v in col["volumes"].items():
        if math.isfinite(v["urdf_m3"]):
            urdf = (
                f"URDF {v['urdf_m3']:.4g} m^3 -> spec {v['spec_m3']:.4g} m^3 ({v['change']:+.1%})"
            )
        else:
            urdf = f"URDF meshes only (not measured) -> spec {v['spec_m3']:.4g} m^3"
        lines.append(f"  collision volume {group}: {urdf}")
    return lines


def _check_lines(report: dict) -> list[str]:
    """The agreement with the URDF and of the spec's Pinocchio and MuJoCo models."""
    a = report["agreement"]
    return [
        f"  check vs URDF ({a['samples']} random configurations, bound "
        f"{report['bounds']['fk_m']:.3g} m): wheel centres "
        f"{a['max_wheel_centre_error_m']:.2e} m, joint anchors "
        f"{a['max_joint_anchor_error_m']:.2e} m, "
        f"total mass {a['total_mass_relative_error']:.2e} (relative), CoM at the default pose "
        f"{a['default_pose_com_error_m']:.2e} m",
        f"  check spec Pinocchio vs MuJoCo: FK {a['spec_pinocchio_mujoco_fk_error_m']:.2e} m, CoM "
        f"{a['spec_pinocchio_mujoco_com_error_m']:.2e} m, joint limits equal "
        f"{a['spec_joint_limits_equal']}",
    ]


def run_import(args: argparse.Namespace) -> int:
    """Import the URDF, print the report, write DIR/NAME.json (and ``--json``)."""
    from models.urdf_import import import_urdf

    if args.samples < 1:
        raise InvalidValueError("--samples", args.samples, ">= 1")
    if args.name in PRESETS:
        raise InvalidValueError(
            "--name",
            args.name,
            f"a name other than a preset's name ({', '.join(PRESETS)})",
            "code that goes by the robot's name (a profile's default height range, the "
            "reports' preset rows) would take the import for the preset",
        )
    overrides = parse_overrides(args.overrides)
    result = import_urdf(
        args.urdf,
        args.name,
        joints=_joint_pairs(args),  # type: ignore[arg-type]
        wheel_radius=args.wheel_radius,
        leg_link_radius=args.leg_link_radius,
        tyre=args.tyre,
        overrides=overrides,
        samples=args.samples,
        base_rpy=_base_rpy(args.base_rpy),
        mirror_tolerance=args.mirror_tolerance,
    )
    spec = result.spec
    path = args.out / f"{spec.name}.json"
    paths = [path] + ([args.json] if args.json else [])
    check_writable(paths, args.force)
    write_text_atomic(path, json.dumps(spec.to_dict(), indent=2) + "\n")
    if args.json:
        write_text_atomic(args.json, json.dumps(result.report, indent=2) + "\n")
    for line in _import_lines(result.report):
        print(line)
    print(f"wrote {path} (use it with --robot {path})")
    return 0
