"""The deploy runner's scene: an MJCF of the robot on the evaluation staircase, the trial in it.

:func:`stairs_scene` writes what ``ctbc model export --stairs HEIGHT[,TREAD]`` saves and
:mod:`ctbc_hybrid.deploy.runner` runs: the robot as the env builds it (PD servos at the physics
rate, the env's physics step, the spawn pose as the ``home`` keyframe: the standing height plus the
env's spawn drop, default joint angles), the success protocol's staircase as plain boxes
(``step_count`` steps of one height, the first riser ``start_x`` ahead of the spawn, the top one
``platform_length`` deep, ``width`` wide, down to the env's box bottom), and the trial in MJCF
``custom`` fields, so the runner builds no terrain and reads no library code:

- numeric ``ctbc_stairs``: height, tread, start_x, step_count, width, platform_length [m, -];
- numeric ``ctbc_trial``: time limit [s], pass margin past the top edge [m], tilt termination
  (projected gravity z above it) [-] held for the tilt time [s], contact termination [N],
  lowest base height above the terrain [m] (the env's terminations and the protocol's success);
- text ``ctbc_termination_sensors``: the contact sensors (base and abad, or the base alone for
  a robot without abad: ``spec.layout.termination_bodies``) whose net force ends a trial above
  the contact termination, comma-separated.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from learning.env import SPAWN_DROP
from learning.env_config import EnvConfig
from learning.evaluation import Protocol
from learning.terrain_batch import BOX_BOTTOM, TerrainConfig, box_geom
from models import names
from models.errors import InvalidValueError
from models.kinematic_tree import default_joint_angles, robot_tree, standing_height
from models.mjcf import build_mjcf
from models.robot_spec import RobotSpec

#: Format tag of the scene's ``ctbc_scene`` text field.
SCENE_FORMAT = "ctbc-scene/1"
#: LimX's penalised bodies whose contact terminates (the env's: base and both abad links); a
#: robot's own are ``spec.layout.termination_bodies``.
TERMINATION_BODIES = names.LIMX_LAYOUT.termination_bodies


def stairs_scene(
    spec: RobotSpec,
    height: float,
    tread: float | None = None,
    protocol: Protocol | None = None,
    env: EnvConfig | None = None,
) -> str:
    """The scene MJCF (see the module docstring) of ``height`` [m] stairs, ``tread`` deep [m].

    ``tread`` defaults to the protocol's (0.30 m); ``protocol`` and ``env`` give the staircase,
    the success rule, the physics step and the terminations (defaults: the paper protocol and
    :class:`EnvConfig` on the robot's scale, :meth:`Protocol.for_robot` and
    :func:`learning.robot_settings.env_config_for_robot`: a preset's as they are, a smaller
    robot's tread, base-height and contact terminations its own, as ``ctbc eval`` scores it).

    Raises:
        InvalidValueError: A height or tread outside (0, 0.30] m / [0.10, 0.60] m.
    """
    from learning.robot_settings import env_config_for_robot

    protocol = protocol or Protocol().for_robot(spec)
    env = env or env_config_for_robot(spec, EnvConfig(num_envs=1))
    tread = protocol.tread if tread is None else tread
    if not 0 < height <= 0.30:
        raise InvalidValueError("--stairs height", height, "0 < height <= 0.30 m")
    if not 0.10 <= tread <= 0.60:
        raise InvalidValueError("--stairs tread", tread, "0.10 <= tread <= 0.60 m")
    terrain = TerrainConfig()
    width, platform = terrain.width, terrain.platform_length
    geoms = []
    for k in range(protocol.step_count):
        x0 = protocol.start_x + k * tread
        length = tread if k < protocol.step_count - 1 else platform
        top = (k + 1) * height
        box = box_geom(f"stair_{k}", (x0, x0 + length), width / 2, top)
        # The centre as the env places it (BatchTerrain._place_box), to the last bit: box_geom's
        # BOX_BOTTOM + (top - BOX_BOTTOM) / 2 can differ from it by an ulp (1e-17 m), and a wheel
        # on the box (a cylinder-box contact, found by convex collision to 1e-6) answered that with
        # velocities 1e-4 apart after one control step (ctbc_hybrid.deploy.agreement.compare).
        box.set("pos", f"{(x0 + (x0 + length)) / 2} 0 {(top + BOX_BOTTOM) / 2}")
        geoms.append(box)
    xml = build_mjcf(
        spec,
        floor=True,
        timestep=env.sim_dt,
        world_geoms=geoms,
        actuators="pd",
        base_height_offset=SPAWN_DROP,
    )
    root = ET.fromstring(xml)
    # The spawn pose at full precision (the env's reset writes it so, the generic MJCF rounds it).
    key = root.find("keyframe/key")
    assert key is not None
    qpos = [float(v) for v in (key.get("qpos") or "").split()]
    qpos[2] = standing_height(spec) + SPAWN_DROP
    q0 = default_joint_angles(spec)
    joints = [b.joint.name for b in robot_tree(spec) if b.joint is not None]
    qpos[7:] = [q0[name] for name in joints]
    key.set("qpos", " ".join(repr(v) for v in qpos))
    custom = ET.SubElement(root, "custom")
    stairs = (height, tread, protocol.start_x, protocol.step_count, width, platform)
    trial = (
        protocol.time_limit,
        protocol.pass_margin,
        env.tilt_termination,
        env.tilt_time,
        env.contact_termination,
        env.min_base_height,
    )
    ET.SubElement(custom, "text", name="ctbc_scene", data=SCENE_FORMAT)
    ET.SubElement(
        custom, "numeric", name="ctbc_stairs", data=" ".join(repr(float(v)) for v in stairs)
    )
    ET.SubElement(
        custom, "numeric", name="ctbc_trial", data=" ".join(repr(float(v)) for v in trial)
    )
    sensors = ",".join(names.body_contact_sensor(b) for b in spec.layout.termination_bodies)
    ET.SubElement(custom, "text", name="ctbc_termination_sensors", data=sensors)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"
