"""``ctbc demo`` with a policy, the climb video and ``ctbc play``."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from ctbc_hybrid.cli import main
from ctbc_hybrid.commands import demo


@pytest.fixture(scope="module")
def policy(mini_policy):
    from learning.evaluation import load_policy

    return load_policy(mini_policy)


def gl_or_skip() -> None:
    from ctbc_hybrid.video import find_gl_backend

    backend, _, reason = find_gl_backend()
    if backend is None:
        pytest.skip(reason)


def frame_count(path: Path) -> tuple[int, tuple[int, ...]]:
    import imageio.v2 as imageio

    with imageio.get_reader(path, format="FFMPEG") as reader:
        frames = [frame.shape for frame in reader]
    return len(frames), frames[0]


def test_demo_evaluates_the_policy_and_writes_summary_and_video(
    tmp_path, capsys, monkeypatch, mini_policy, success_rows, record_figures
) -> None:
    monkeypatch.setattr(demo, "DEMO_VIDEO_S", 0.1)  # 6 frames: the test checks the plumbing
    argv = ["demo", "--out", str(tmp_path), "--policy", str(mini_policy), "--eval-envs", "2"]
    with record_figures() as figures:
        assert main(argv) == 0
    out = capsys.readouterr().out
    assert "reduced sweep: 2 envs per height" in out and "| paper, CTBC (%) |" in out
    report = json.loads((tmp_path / "demo.json").read_text())
    rows = report["evaluation"]["rows"]
    assert [r["height_m"] for r in rows] == list(demo.DEMO_HEIGHTS)
    success_rows(rows, 2)
    assert report["policy"]["iteration"] > 0
    for stage in ("model", "instruction", "jig", "pictures", "evaluation", "summary_png"):
        assert report["stages_s"][stage] >= 0
    # Each stage printed as it finished, in order, with its time, before the summary table.
    names = list(demo.STAGES)
    lines = out.splitlines()
    assert lines[0].startswith(f"ctbc demo: Tron1 end to end into {tmp_path}/, 8 stages")
    for number, key in enumerate(names, start=1):
        seconds = report["stages_s"][key]
        assert lines[number].startswith(f"[{number}/8] {demo.STAGES[key]} ({seconds:.1f} s): ")
    assert lines.index("| stage | result |") > len(names)
    assert "| 95 % interval (Wilson) |" in out
    # The summary draws the instruction the policy plays, and says which.
    from controllers.instruction import Instruction

    played = Instruction.load(mini_policy / "instructions" / "L.json")
    assert report["policy"]["instruction"] == played.method
    assert f"plays the {played.method} instruction" in lines[5]
    left = figures["demo_summary.png"].axes[0]
    title = "the instruction this policy plays (its instructions/L.json)"
    assert left.get_title().startswith(f"{title}: {played.method}")
    wheel = next(line for line in left.get_lines() if line.get_label().startswith("wheel centre"))
    np.testing.assert_allclose(wheel.get_xdata(), played.wheel_x)
    np.testing.assert_allclose(wheel.get_ydata(), played.wheel_z)
    with Image.open(tmp_path / "demo_summary.png") as image:
        image.verify()
        assert image.format == "PNG" and image.size[0] > image.size[1] > 200
    video = report["video"]
    if "skipped" in video:
        assert not (tmp_path / "demo_climb.mp4").exists()
        pytest.skip(f"video: {video['skipped']}")
    assert video["frames"] == 6 and video["size"] == [640, 480]
    assert frame_count(tmp_path / "demo_climb.mp4") == (6, (480, 640, 3))


def test_demo_prints_a_stage_line_before_its_first_heavy_step(tmp_path, until_heavy) -> None:
    done = until_heavy("demo", "--out", str(tmp_path), "--no-video")
    assert done.returncode == 3, done.stderr
    first, heavy = done.stdout.splitlines()
    stages = "model check, instruction, jig, pictures, policy, evaluation, summary picture"
    assert first.startswith("ctbc demo: Tron1 end to end") and first.endswith(stages)
    assert heavy.startswith("HEAVY ")


def test_demo_refuses_an_existing_folder_before_loading_anything_heavy(
    tmp_path, until_heavy
) -> None:
    (tmp_path / "demo.json").write_text("{}")
    done = until_heavy("demo", "--out", str(tmp_path))
    assert done.returncode == 2 and done.stdout == ""
    (line,) = done.stderr.splitlines()
    assert "demo.json" in line and "pass --force to overwrite" in line


def test_demo_without_a_shipped_policy_says_so_and_skips(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setattr("learning.policies.policy_dir", lambda name, root=None: None)
    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.count("no shipped policy 'tron1'") == 1
    report = json.loads((tmp_path / "demo.json").read_text())
    assert "evaluation" not in report and not (tmp_path / "demo_summary.png").exists()


def test_demo_rejects_a_bad_policy_before_running(tmp_path, capsys) -> None:
    assert main(["demo", "--out", str(tmp_path), "--policy", str(tmp_path / "nope")]) == 2
    assert "--policy" in capsys.readouterr().err
    assert not (tmp_path / "demo.json").exists()


def test_render_climb_writes_one_frame_per_policy_step(tmp_path, policy) -> None:
    from ctbc_hybrid.video import render_climb

    video = render_climb(policy, tmp_path / "climb.mp4", 0.12, seconds=0.3, size=(160, 120))
    if video.path is None:
        pytest.skip(video.reason)
    assert video.fps == 50 and video.frames == 16 and video.outcome == "running"
    assert frame_count(video.path) == (16, (120, 160, 3))
    assert not list(tmp_path.glob(".*"))  # the temporary file was renamed


def test_play_writes_a_video_headless(tmp_path, capsys, mini_policy) -> None:
    gl_or_skip()
    path = tmp_path / "play.mp4"
    argv = ["play", "--policy", str(mini_policy), "--video", str(path), "--seconds", "0.1"]
    assert main([*argv, "--width", "160", "--video-height", "120"]) == 0
    assert json.loads(capsys.readouterr().out)["frames"] == 6
    assert frame_count(path)[0] == 6
    assert main([*argv, "--width", "160", "--video-height", "120"]) == 2  # exists, no --force


def test_play_without_display_or_video_is_one_line_and_exit_2(
    tmp_path, mini_policy, monkeypatch, one_line_exit_2
) -> None:
    for name in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    needle = "(DISPLAY or WAYLAND_DISPLAY set); pass --video"  # names both and the fix
    one_line_exit_2(["play", "--policy", str(mini_policy)], needle, tmp_path)


def test_render_climb_without_gl_returns_the_reason(tmp_path, policy, monkeypatch) -> None:
    import ctbc_hybrid.video as video

    monkeypatch.setattr(video, "find_gl_backend", lambda: (None, None, "no GL in this test"))
    result = video.render_climb(policy, tmp_path / "climb.mp4")
    assert result.path is None and result.reason == "no GL in this test"
    assert not (tmp_path / "climb.mp4").exists()


def test_view_climb_syncs_every_policy_step_and_restarts(policy, monkeypatch) -> None:
    import contextlib

    import mujoco.viewer

    import ctbc_hybrid.video as video

    class FakeViewer:
        def __init__(self) -> None:
            self.cam = mujoco.MjvCamera()
            self.syncs = 0

        def is_running(self) -> bool:
            return self.syncs < 12

        def lock(self):
            return contextlib.nullcontext()

        def sync(self) -> None:
            self.syncs += 1

        def __enter__(self):
            return self

        def __exit__(self, *exc) -> None:
            pass

    fake = FakeViewer()
    monkeypatch.setattr(mujoco.viewer, "launch_passive", lambda model, data: fake)
    monkeypatch.setattr(video, "TAIL_S", 0.0)
    # 0.1 s attempts: the initial frame and 5 steps each, then a restart on the same env.
    short = dataclasses.replace(video.WATCH_PROTOCOL, time_limit=0.1)
    assert video.view_climb(policy, 0.12, protocol=short) == 2 and fake.syncs == 12
    assert fake.cam.type == mujoco.mjtCamera.mjCAMERA_TRACKING
