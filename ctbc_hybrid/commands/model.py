"""``ctbc model``: export a robot's URDF, MJCF and spec; list the spec's fields."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco
import pinocchio as pin

from ctbc_hybrid.commands.common import (
    add_force_argument,
    add_robot_arguments,
    check_writable,
    robot_from_args,
)
from ctbc_hybrid.files import write_text_atomic
from models.checks import compare_models
from models.errors import InvalidValueError
from models.kinematic_tree import standing_height
from models.loaders import load_mujoco, load_pinocchio
from models.mjcf import build_mjcf
from models.robot_spec import field_docs
from models.urdf import build_urdf


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``model export`` and ``model fields``."""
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
        print(f"{name:<{width}}  {json.dumps(value):<28}  {docs.get(name, '')}")
    return 0
