"""A trained policy's climb, watched: offscreen MP4 rendering and the live MuJoCo viewer.

:func:`climb_env` builds a one-simulation :class:`learning.env.ClimbEnv` on the evaluation
protocol's staircase (paper protocol: 5 steps, tread 0.30 m, first riser 1.5 m ahead, command
0.5 m/s) with domain randomisation off; :func:`climb_steps` drives it with the policy, one policy
step at a time. :func:`render_climb` renders every policy step (50 fps at the 50 Hz policy rate)
from a camera that follows the base from the side into an MP4 (imageio with imageio-ffmpeg's
bundled ffmpeg, H.264); :func:`view_climb` shows the same loop in ``mujoco.viewer``.

The picture is simulation 0 of the batch: :meth:`mujoco.batch.Batch.get_model` gives the model
with that simulation's per-simulation fields (the staircase's ``geom_pos``/``geom_size``/
``geom_quat``), and before each frame its ``qpos`` is copied into a plain ``MjData`` and
``mj_forward`` recomputes the poses.

OpenGL: mujoco picks its context class from ``MUJOCO_GL`` once, when ``import mujoco`` runs (in
``mujoco.rendering.classic.gl_context``), so setting the variable later has no effect in this
process. :func:`find_gl_backend` therefore makes the context itself: with ``MUJOCO_GL`` set it
uses the class mujoco chose from it; otherwise it tries EGL, then OSMesa, by importing
``mujoco.egl`` / ``mujoco.osmesa`` directly and rendering one test frame. Each of those fixes
PyOpenGL's platform (``PYOPENGL_PLATFORM``) for the whole process on import, so after EGL loaded
PyOpenGL, OSMesa can only be reached in a new process with ``MUJOCO_GL=osmesa``. Shadows and
reflections are off by default: with software OpenGL they cost 3-4x per frame (640x480: 33 ms
without, 135 ms with both, on the 2-core reference machine).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from learning.env import ClimbEnv
from learning.evaluation import LoadedPolicy, Protocol, protocol_env_config
from models import names
from models.errors import InvalidValueError

#: The default protocol of a watched climb: the paper's, one env, domain randomisation off.
WATCH_PROTOCOL = Protocol(name="watch", envs=1, randomization=False)
#: Seconds shown after the climb succeeded or failed.
TAIL_S = 1.0
#: Camera: distance [m], azimuth and elevation [deg] (azimuth 90: from the side, +x to the right).
CAMERA = (2.8, 90.0, -20.0)


@dataclass(frozen=True)
class ClimbVideo:
    """What :func:`render_climb` did.

    Attributes:
        path: The MP4 written, or None when no OpenGL backend works (see ``reason``).
        reason: Why nothing was written ("" when ``path`` is set).
        frames: Frames written (the initial state and one per policy step).
        fps: Frames per second (the policy rate).
        backend: The OpenGL backend that rendered (``"egl"``, ``"osmesa"``, ...).
        outcome: ``"success"``, ``"failed"``, ``"time out"`` or ``"running"`` (the video's time
            ran out first).
        sim_seconds: Simulated seconds shown.
        wall_seconds: Wall-clock of the whole rendering.
        size: (width, height) [px].
        step_height: Riser height of the staircase [m].
    """

    path: Path | None
    reason: str = ""
    frames: int = 0
    fps: float = 0.0
    backend: str | None = None
    outcome: str = ""
    sim_seconds: float = 0.0
    wall_seconds: float = 0.0
    size: tuple[int, int] = (0, 0)
    step_height: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (``path`` as a string)."""
        data = dataclasses.asdict(self)
        data["path"] = None if self.path is None else str(self.path)
        return data


# --- the climb ---------------------------------------------------------------------------------
def climb_env(
    policy: LoadedPolicy,
    step_height: float = 0.12,
    protocol: Protocol = WATCH_PROTOCOL,
    seed: int = 0,
) -> ClimbEnv:
    """A reset env (``protocol.envs`` simulations) on the protocol's staircase of ``step_height``.

    The same configuration as :func:`learning.evaluation.evaluate` builds, so a watched climb is
    one of the evaluated ones (with ``protocol.randomization`` as given).

    Raises:
        InvalidValueError: A step height the terrain cannot hold.
    """
    config = dataclasses.replace(protocol_env_config(policy, protocol, seed), nthread=1)
    env = ClimbEnv(policy.spec, config, policy.instructions)
    env.set_k_ff(policy.k_ff)
    restart(env, step_height, protocol)
    return env


def restart(env: ClimbEnv, step_height: float, protocol: Protocol = WATCH_PROTOCOL) -> None:
    """Reset every simulation of ``env`` onto the protocol's staircase of ``step_height``."""
    n = env.num_envs
    env.reset()
    env.set_stairs(
        np.arange(n),
        np.full(n, float(step_height)),
        np.full(n, protocol.tread),
        np.full(n, protocol.start_x),
    )


def climb_steps(
    policy: LoadedPolicy,
    env: ClimbEnv,
    protocol: Protocol = WATCH_PROTOCOL,
    max_steps: int | None = None,
    tail_steps: int = 0,
) -> Iterator[str]:
    """Drive ``env`` (fresh from :func:`climb_env`) with the policy; watch simulation 0.

    Yields simulation 0's outcome so far once for the initial state and once after every policy
    step: ``"running"``, then ``"success"`` (base ``pass_margin`` past the top edge),
    ``"failed"`` (a termination) or ``"time out"``. After an outcome it goes on for
    ``tail_steps`` more steps; it stops after ``max_steps`` steps (default: the protocol's time
    limit) or when the state is no longer finite.
    """
    history = policy.new_history(env.num_envs)
    groups = history.start(env.observations(), env.state.base_lin_vel)
    goal = float(env.terrain.top_edge[0]) + protocol.pass_margin
    limit = env.config.max_episode_steps if max_steps is None else max_steps
    outcome, since = "running", 0
    yield outcome
    for _ in range(limit):
        obs, _, done, info = env.step(policy.act(groups))
        groups = history.step(obs, env.state.base_lin_vel)
        if not np.all(np.isfinite(env.qpos[0])):
            return
        if outcome == "running":
            if env.state.base_pos[0, 0] > goal:
                outcome = "success"
            elif done[0]:
                outcome = "time out" if info["time_outs"][0] else "failed"
        else:
            since += 1
        yield outcome
        if outcome != "running" and since >= tail_steps:
            return


def sim_copy(env: ClimbEnv, sim: int = 0) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A plain model with simulation ``sim``'s per-simulation fields, and data for it."""
    model = env.batch.get_model(sim)
    data = mujoco.MjData(model)
    sync_data(env, model, data, sim)
    return model, data


def sync_data(env: ClimbEnv, model: mujoco.MjModel, data: mujoco.MjData, sim: int = 0) -> None:
    """Copy simulation ``sim``'s state into ``data`` and recompute the poses."""
    data.qpos[:] = env.qpos[sim]
    data.qvel[:] = env.qvel[sim]
    data.time = float(env.episode_step[sim]) * env.config.dt
    mujoco.mj_forward(model, data)


# --- OpenGL ------------------------------------------------------------------------------------
def _candidates() -> list[tuple[str, Callable[[], Any]]]:
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if chosen:

        def mujocos_choice() -> Any:
            from mujoco.rendering.classic import gl_context

            cls = getattr(gl_context, "GLContext", None)
            if cls is None:
                raise RuntimeError("rendering is disabled")
            return cls

        return [(chosen, mujocos_choice)]
    return [(name, functools.partial(_backend_class, name)) for name in ("egl", "osmesa")]


def _backend_class(name: str) -> Any:
    """``mujoco.<name>.GLContext``; importing it fixes PyOpenGL's platform for the process."""
    return importlib.import_module(f"mujoco.{name}").GLContext


class OffscreenRenderer:
    """An OpenGL context, a scene and a side camera that follows the base; RGB frames."""

    def __init__(
        self,
        model: mujoco.MjModel,
        size: tuple[int, int],
        context_class: Any,
        shadows: bool = False,
        reflections: bool = False,
    ) -> None:
        """Make the context current and upload the model (its offscreen buffer grows to fit)."""
        width, height = size
        self.size = size
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self._gl = context_class(width, height)
        self._mjr: mujoco.MjrContext | None = None
        try:
            self._gl.make_current()
            self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr)
        except Exception:
            self.close()
            raise
        self.scene = mujoco.MjvScene(model, maxgeom=2000)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(shadows)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(reflections)
        self.option = mujoco.MjvOption()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance, self.camera.azimuth, self.camera.elevation = CAMERA
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.zeros((height, width, 3), dtype=np.uint8)

    def follow(self, base: np.ndarray) -> None:
        """Point the camera at the base position ``base`` (3,) (a little ahead, at the legs)."""
        self.camera.lookat[:] = (base[0] + 0.3, 0.0, max(base[2] - 0.15, 0.2))

    def render(self, model: mujoco.MjModel, data: mujoco.MjData, text: str = "") -> np.ndarray:
        """One RGB frame (height, width, 3) uint8; ``text`` at the top left."""
        assert self._mjr is not None
        self._gl.make_current()
        every = mujoco.mjtCatBit.mjCAT_ALL.value
        mujoco.mjv_updateScene(model, data, self.option, None, self.camera, every, self.scene)
        mujoco.mjr_render(self._rect, self.scene, self._mjr)
        if text:
            mujoco.mjr_overlay(
                mujoco.mjtFont.mjFONT_NORMAL.value,
                mujoco.mjtGridPos.mjGRID_TOPLEFT.value,
                self._rect,
                text,
                "",
                self._mjr,
            )
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._mjr)
        return np.flipud(self._rgb).copy()

    def close(self) -> None:
        """Free the GL resources (safe to call twice)."""
        if self._gl is None:
            return
        try:
            if self._mjr is not None:
                self._gl.make_current()
                self._mjr.free()
        finally:
            self._mjr = None
            self._gl.free()
            self._gl = None

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@functools.cache
def find_gl_backend() -> tuple[str | None, Any, str]:
    """The first OpenGL backend that renders a test frame, tried once per process.

    Returns:
        ``(name, context class, "")``, or ``(None, None, reason)`` when none works (see the
        module docstring for the order).
    """
    reasons = []
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><geom type="sphere" size="0.1"/></worldbody></mujoco>'
    )
    for name, load in _candidates():
        try:
            cls = load()
            with OffscreenRenderer(model, (32, 32), cls) as probe:
                probe.render(model, mujoco.MjData(model))
        except Exception as exc:  # any failure means: this backend does not work here
            reasons.append(f"{name}: {type(exc).__name__}: {str(exc).strip() or 'failed'}")
            continue
        return name, cls, ""
    hint = "" if os.environ.get("MUJOCO_GL") else " (set MUJOCO_GL to choose one)"
    return None, None, "no OpenGL backend works here" + hint + "; " + "; ".join(reasons)


# --- outputs -----------------------------------------------------------------------------------
def check_video_path(path: Path, field: str = "--video") -> None:
    """Refuse a video file name ffmpeg cannot infer the container from.

    Raises:
        InvalidValueError: ``path`` does not end in ``.mp4``.
    """
    if Path(path).suffix.lower() != ".mp4":
        raise InvalidValueError(field, str(path), "a file name ending in .mp4")


def render_climb(
    policy: LoadedPolicy,
    path: str | Path,
    step_height: float = 0.12,
    *,
    protocol: Protocol = WATCH_PROTOCOL,
    seconds: float | None = None,
    size: tuple[int, int] = (640, 480),
    seed: int = 0,
    shadows: bool = False,
) -> ClimbVideo:
    """Render simulation 0's climb of a ``step_height`` staircase into an MP4 at ``path``.

    One frame for the initial state and one per policy step (``fps`` = the policy rate), until
    :data:`TAIL_S` after the outcome, ``seconds`` of simulation (default: the protocol's time
    limit) or a non-finite state. The file is written under a temporary name and renamed.

    Returns:
        What was written; ``path`` None and ``reason`` set when no OpenGL backend works.

    Raises:
        InvalidValueError: Odd or tiny ``size``, a path not ending in ``.mp4``, a bad height.
    """
    import imageio.v2 as imageio

    path = Path(path)
    check_video_path(path, "path")
    width, height = size
    if width < 16 or height < 16 or width % 2 or height % 2:
        raise InvalidValueError("size", size, "even width and height >= 16 px (H.264, yuv420p)")
    backend, context_class, reason = find_gl_backend()
    if backend is None:
        return ClimbVideo(None, reason, size=size, step_height=step_height)
    start = time.perf_counter()
    env = climb_env(policy, step_height, protocol, seed)
    dt = env.config.dt
    fps = 1.0 / dt
    max_steps = env.config.max_episode_steps if seconds is None else round(seconds / dt)
    model, data = sim_copy(env)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    frames, outcome = 0, "running"
    label = f"{policy.spec.name}, {policy.train_config.variant}: {100 * step_height:g} cm steps"
    try:
        with (
            OffscreenRenderer(model, size, context_class, shadows=shadows) as renderer,
            imageio.get_writer(
                tmp,
                format="FFMPEG",
                mode="I",
                fps=fps,
                codec="libx264",
                pixelformat="yuv420p",
                macro_block_size=2,
                ffmpeg_log_level="error",
            ) as writer,
        ):
            for outcome in climb_steps(policy, env, protocol, max_steps, round(TAIL_S / dt)):
                sync_data(env, model, data)
                renderer.follow(data.qpos[:3])
                text = f"{label}\nt = {data.time:.2f} s  {outcome}"
                writer.append_data(renderer.render(model, data, text))  # type: ignore[attr-defined]
                frames += 1
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(path)
    return ClimbVideo(
        path,
        frames=frames,
        fps=fps,
        backend=backend,
        outcome=outcome,
        sim_seconds=round((frames - 1) * dt, 3),
        wall_seconds=round(time.perf_counter() - start, 2),
        size=size,
        step_height=step_height,
    )


def has_display() -> bool:
    """A window can be opened: ``DISPLAY`` or ``WAYLAND_DISPLAY`` is set."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view_climb(
    policy: LoadedPolicy,
    step_height: float = 0.12,
    *,
    protocol: Protocol = WATCH_PROTOCOL,
    seed: int = 0,
) -> int:
    """Show climbs in ``mujoco.viewer`` until its window closes; returns the attempts shown.

    Real time, the camera tracking the base, a new attempt :data:`TAIL_S` after each outcome.
    """
    import mujoco.viewer

    env = climb_env(policy, step_height, protocol, seed)
    model, data = sim_copy(env)
    dt = env.config.dt
    attempts = 0
    with mujoco.viewer.launch_passive(model, data) as viewer:
        viewer.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        viewer.cam.trackbodyid = model.body(names.BASE_LINK).id
        viewer.cam.distance, viewer.cam.azimuth, viewer.cam.elevation = CAMERA
        while viewer.is_running():
            if attempts:
                restart(env, step_height, protocol)
            attempts += 1
            tick = time.perf_counter()
            for _ in climb_steps(policy, env, protocol, tail_steps=round(TAIL_S / dt)):
                if not viewer.is_running():
                    break
                with viewer.lock():
                    sync_data(env, model, data)
                viewer.sync()
                tick += dt
                time.sleep(max(0.0, tick - time.perf_counter()))
    return attempts
