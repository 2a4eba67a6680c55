"""``ctbc play``: watch a trained policy climb a staircase (MuJoCo viewer, or an MP4 headless)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ctbc_hybrid.commands.common import add_force_argument
from models.errors import InvalidValueError


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``play``."""
    parser = commands.add_parser(
        "play",
        help="watch a policy climb: the MuJoCo viewer on a display, or --video FILE.mp4",
        description=(
            "One climb of the evaluation staircase (paper protocol: 5 steps, tread 0.30 m, "
            "first riser 1.5 m ahead, 0.5 m/s), domain randomisation off. With --video the "
            "climb is rendered offscreen (OpenGL through EGL or OSMesa; MUJOCO_GL picks one) "
            "into an MP4, one frame per policy step; without it the MuJoCo viewer opens (needs "
            "a display) and replays a new attempt after each outcome until it is closed."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--policy", default="tron1", help="run directory (ctbc train) or shipped name"
    )
    parser.add_argument("--height", type=float, default=0.12, help="step height [m]")
    parser.add_argument("--video", type=Path, help="write an MP4 here instead of opening a window")
    parser.add_argument(
        "--seconds", type=float, help="longest video [s] (default: the protocol's 20 s)"
    )
    parser.add_argument("--width", type=int, default=640, help="video width [px]")
    parser.add_argument("--video-height", type=int, default=480, help="video height [px]")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episode's randomisation")
    add_force_argument(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Render the MP4 (prints a JSON summary) or open the viewer."""
    from ctbc_hybrid.video import has_display

    if args.video is None and not has_display():
        raise InvalidValueError(
            "DISPLAY",
            "",
            "a display for the MuJoCo viewer (DISPLAY or WAYLAND_DISPLAY set)",
            "pass --video FILE.mp4 to render the climb offscreen instead",
        )
    if args.video is not None:
        from ctbc_hybrid.video import check_video_path

        check_video_path(args.video)
        if args.video.exists() and not args.force:
            raise InvalidValueError(
                "--video", str(args.video), "a file that does not exist yet", "pass --force"
            )
    if args.seconds is not None and not args.seconds > 0:
        raise InvalidValueError("--seconds", args.seconds, "> 0 s")
    from learning.evaluation import load_policy

    policy = load_policy(args.policy)  # validates --policy before the height is placed
    from ctbc_hybrid.video import render_climb, view_climb

    if args.video is None:
        attempts = view_climb(policy, args.height, seed=args.seed)
        print(f"viewer closed after {attempts} attempt(s)")
        return 0
    video = render_climb(
        policy,
        args.video,
        args.height,
        seconds=args.seconds,
        size=(args.width, args.video_height),
        seed=args.seed,
    )
    if video.path is None:
        raise InvalidValueError(
            "--video", str(args.video), "an OpenGL backend for offscreen rendering", video.reason
        )
    print(json.dumps(video.to_dict(), indent=1))
    return 0
