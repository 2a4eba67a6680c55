"""Arguments and helpers shared by several sub-commands."""

from __future__ import annotations

import argparse
from pathlib import Path

from models.errors import InvalidValueError
from models.presets import PRESETS, robot_from_cli
from models.robot_spec import RobotSpec


class DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` with each default shown, except where there is none (None, False, [])."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default in (None, False, []) or action.default is argparse.SUPPRESS:
            return action.help
        return super()._get_help_string(action)


def add_robot_arguments(
    parser: argparse.ArgumentParser, default: str | None = "tron1", what: str = "robot preset"
) -> None:
    """``--robot NAME|FILE.json`` and repeatable ``--set FIELD=VALUE``."""
    parser.add_argument(
        "--robot",
        default=default,
        metavar="NAME|FILE.json",
        help=f"{what}: one of {', '.join(PRESETS)}, or a spec file written by "
        "`ctbc model export` or `ctbc model import`",
    )
    add_set_argument(
        parser,
        "override a RobotSpec field, e.g. --set wheel_radius=0.10 "
        "(vectors as x,y,z; list fields with `ctbc model fields`)",
    )


def add_set_argument(parser: argparse.ArgumentParser, help: str) -> None:
    """Repeatable ``--set FIELD=VALUE`` RobotSpec overrides (``args.overrides``)."""
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE", help=help
    )


def robot_from_args(args: argparse.Namespace) -> RobotSpec:
    """The spec named by ``--robot`` (a preset or a spec file) with ``--set`` overrides applied."""
    return robot_from_cli(args.robot, args.overrides)


def add_override_arguments(parser: argparse.ArgumentParser, scope: str = "") -> None:
    """``--reward FIELD=VALUE`` and ``--env FIELD=VALUE`` (``args.reward``, ``args.env_overrides``).

    ``scope`` ends each help text, e.g. ``" of every run"``.
    """
    parser.add_argument(
        "--reward",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a RewardConfig weight or parameter (default: the paper's Table II), "
        f"e.g. --reward yaw_tracking_sharpness=4{scope}",
    )
    parser.add_argument(
        "--env",
        dest="env_overrides",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override any EnvConfig field by its dotted path, e.g. --env commands.vx=0.3,0.6 "
        f"--env terrain.easiest=0.05,0.5{scope}",
    )


def add_force_argument(parser: argparse.ArgumentParser) -> None:
    """``--force``: allow overwriting existing output files."""
    parser.add_argument(
        "--force", action="store_true", help="overwrite output files that already exist"
    )


def check_writable(paths: list[Path], force: bool) -> None:
    """Refuse to overwrite existing files unless ``force``; create parent folders.

    Raises:
        InvalidValueError: A file exists and ``force`` is false.
    """
    existing = [p for p in paths if p.exists()]
    if existing and not force:
        raise InvalidValueError(
            "--out", str(existing[0]), "a path that does not exist yet", "pass --force to overwrite"
        )
    for p in paths:
        p.parent.mkdir(parents=True, exist_ok=True)
