"""The robot-dependent settings of training and evaluation, derived from the robot's size.

The env's defaults (:class:`learning.env_config.EnvConfig`), the instruction's design step and the
evaluation protocol's staircase and speed are numbers tuned for the LimX Tron1: a 0.127 m wheel,
a base 0.907 m above the ground, 22.3 kg. For another robot they are scaled by the ratio of its
size to its **anchor's**: the preset of the robot's name for ``tron1`` and ``r0`` (so a preset
keeps every number it was tuned and trained with: its ratios are exactly 1 and its configs are
returned unchanged), Tron1 for any other robot (a spec file, ``--robot FILE.json``). A preset
with fields changed (``--set``) is scaled from its own unchanged preset.

What scales with what (:class:`SizeRatios`):

- heights of obstacles a wheel meets (the curriculum's risers, the instruction's design step):
  with the wheel radius, the paper's measure of a climb ("a universal framework for various wheel
  sizes", paper, Sec. I);
- lengths of the body (the base-height termination, the base CoM shift of the domain
  randomisation, the staircase treads): with the standing height (base above flat ground at the
  default pose, :func:`models.kinematic_tree.standing_height`); a tread never below the terrain's
  :data:`learning.terrain_batch.MIN_TREAD`;
- speeds (the commanded forward speeds, the pushes, the protocol's speed): with the robot's
  protocol speed :meth:`RobotSize.speed`, Tron1's 0.5 m/s (paper protocol) scaled by the square
  root of the standing height (equal Froude numbers, as for pendulums of another length) and no
  more than :data:`TOP_SPEED_SHARE` of the wheels' top rim speed (velocity limit x radius);
- forces and masses (the contact trigger's threshold, the base-contact termination, the payload
  range): with the total mass.

Recipes may state values in these quantities (:func:`robot_quantities`, ``"1.5*wheel_radius"``;
:func:`learning.recipe.bind_relative_values`), so one recipe trains any robot.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Any

from controllers.defaults import JIG_TRIGGER_THRESHOLD as JIG_TRIGGER_THRESHOLD
from controllers.defaults import LIFT_MARGIN as LIFT_MARGIN
from controllers.defaults import PROTOCOL_SPEED as PROTOCOL_SPEED
from controllers.defaults import PROTOCOL_TREAD as PROTOCOL_TREAD
from learning.env_config import EnvConfig
from learning.randomization import RandomizationConfig
from learning.terrain_batch import MIN_TREAD
from models.errors import InvalidValueError
from models.robot_spec import RobotSpec

#: The robot whose numbers the defaults are (the anchor of every robot that is not a preset).
REFERENCE_ROBOT = "tron1"
# The anchors scaled here (Tron1's protocol speed and tread, the optimized lift's corner margin,
# the jig's trigger threshold) are declared once, in controllers.defaults, which
# learning.evaluation.Protocol, controllers.lift_optimizer.LiftProblem and learning.jig read too.
#: A robot's protocol speed is at most this share of its wheels' top rim speed [-]: the largest
#: commands (twice the protocol speed in the recipes) then leave half the wheel speed for
#: balancing. Tron1's 0.5 m/s is 0.10 of its 5.08 m/s, r0's 0.5 m/s 0.23 of its 2.2 m/s.
TOP_SPEED_SHARE = 0.25


@dataclass(frozen=True)
class RobotSize:
    """The measures of a robot the settings scale with.

    Attributes:
        wheel_radius: [m].
        standing_height: Base origin above flat ground at the default pose [m].
        total_mass: [kg].
        top_speed: The wheels' top rim speed, ``wheel_velocity_limit x wheel_radius`` [m/s].
    """

    wheel_radius: float
    standing_height: float
    total_mass: float
    top_speed: float

    @classmethod
    def of(cls, spec: RobotSpec) -> RobotSize:
        """The measures of ``spec``."""
        from models.kinematic_tree import standing_height

        return cls(
            spec.wheel_radius,
            standing_height(spec),
            spec.total_mass,
            spec.wheel_velocity_limit * spec.wheel_radius,
        )

    def speed(self, reference: RobotSize) -> float:
        """The protocol speed of this robot [m/s] (see the module docstring)."""
        froude = PROTOCOL_SPEED * math.sqrt(self.standing_height / reference.standing_height)
        return min(froude, TOP_SPEED_SHARE * self.top_speed)

    def tread(self, reference: RobotSize) -> float:
        """The protocol tread of this robot [m]: Tron1's 0.30 m x the standing-height ratio."""
        return max(MIN_TREAD, PROTOCOL_TREAD * self.standing_height / reference.standing_height)


def reference_size() -> RobotSize:
    """The measures of :data:`REFERENCE_ROBOT`."""
    from models.presets import get_robot

    return RobotSize.of(get_robot(REFERENCE_ROBOT))


def robot_quantities(spec: RobotSpec) -> dict[str, float]:
    """The quantities a recipe may state values in, for ``spec``.

    ``wheel_radius`` and ``standing_height`` [m], ``speed`` (the protocol speed [m/s]) and
    ``tread`` (the protocol tread [m]); for Tron1 0.127, 0.907, 0.5 and 0.30.
    """
    size, reference = RobotSize.of(spec), reference_size()
    return {
        "wheel_radius": size.wheel_radius,
        "standing_height": size.standing_height,
        "speed": size.speed(reference),
        "tread": size.tread(reference),
    }


#: ``NUMBER*QUANTITY``, a value in one of :func:`robot_quantities` (``"1.5*wheel_radius"``).
_RELATIVE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*\*\s*([a-z_]+)\s*$")


def is_relative(value: Any) -> bool:
    """Whether ``value`` is a text ``NUMBER*QUANTITY``."""
    return isinstance(value, str) and _RELATIVE.match(value) is not None


def relative_value(text: str, quantities: dict[str, float], where: str) -> float:
    """The number ``NUMBER*QUANTITY`` stands for (``"1.5*wheel_radius"`` -> 0.1905 for Tron1).

    Raises:
        InvalidValueError: Not of that form, or an unknown quantity.
    """
    match = _RELATIVE.match(text)
    if match is None or match.group(2) not in quantities:
        raise InvalidValueError(
            where,
            text,
            f"a number, or NUMBER*QUANTITY with QUANTITY one of {', '.join(quantities)}",
            "e.g. 1.5*wheel_radius",
        )
    return float(match.group(1)) * quantities[match.group(2)]


def anchor(spec: RobotSpec) -> RobotSpec:
    """The robot whose tuned numbers ``spec`` scales from: its preset, or Tron1."""
    from models.presets import PRESETS, get_robot

    return get_robot(spec.name if spec.name in PRESETS else REFERENCE_ROBOT)


@dataclass(frozen=True)
class SizeRatios:
    """A robot's measures over its anchor's (:func:`anchor`); all 1 for a preset itself.

    Attributes:
        radius: Wheel radius ratio.
        height: Standing height ratio.
        mass: Total mass ratio.
        speed: Protocol speed ratio (:meth:`RobotSize.speed`).
    """

    radius: float
    height: float
    mass: float
    speed: float

    @property
    def identity(self) -> bool:
        """The robot is its anchor's size: every setting stays as tuned."""
        return self.radius == self.height == self.mass == self.speed == 1.0

    def tread(self, tread: float) -> float:
        """A tread of the anchor's scaled to this robot, no shorter than the terrain allows [m]."""
        return tread if self.identity else max(MIN_TREAD, tread * self.height)


def size_ratios(spec: RobotSpec) -> SizeRatios:
    """``spec``'s measures over its anchor's."""
    base = anchor(spec)
    if base == spec:
        return SizeRatios(1.0, 1.0, 1.0, 1.0)
    size, ref, reference = RobotSize.of(spec), RobotSize.of(base), reference_size()
    return SizeRatios(
        size.wheel_radius / ref.wheel_radius,
        size.standing_height / ref.standing_height,
        size.total_mass / ref.total_mass,
        size.speed(reference) / ref.speed(reference),
    )


def env_config_for_robot(spec: RobotSpec, config: EnvConfig | None = None) -> EnvConfig:
    """``config`` (default: ``EnvConfig()``) with its robot-dependent values scaled to ``spec``.

    Unchanged for a preset itself. Otherwise (module docstring): the base-height termination
    and the base CoM shift x the height ratio; the commanded forward speeds and the push
    velocity x the speed ratio; the curriculum's risers x the wheel-radius ratio and its treads
    x the height ratio (at least ``MIN_TREAD``), its run-up to the first riser, promotion margin
    and top platform x the height ratio; the trigger threshold, the base-contact
    termination and the payload range x the mass ratio. The rewards are
    ``RewardConfig.for_robot``'s (``config.rewards``, left as given).
    """
    config = config or EnvConfig()
    k = size_ratios(spec)
    if k.identity:
        return config
    terrain = config.terrain
    terrain = dataclasses.replace(
        terrain,
        easiest=(terrain.easiest[0] * k.radius, k.tread(terrain.easiest[1])),
        hardest=(terrain.hardest[0] * k.radius, k.tread(terrain.hardest[1])),
        # Lengths of the course, as the protocol's (Protocol.for_robot): with Tron1's 1-2 m
        # run-up, 0.3 m margin and 3 m platform, the hobby biped (0.28 m tall, commands of
        # 0.14-0.32 m/s) needed 3-15 s to reach its first riser of a 20 s episode and its
        # curriculum stalled at level 0.2 of 20 (docs/EXPERIMENTS.md run 32).
        start_x=(terrain.start_x[0] * k.height, terrain.start_x[1] * k.height),
        promote_margin=terrain.promote_margin * k.height,
        platform_length=terrain.platform_length * k.height,
    )
    vx = config.commands.vx
    return dataclasses.replace(
        config,
        min_base_height=config.min_base_height * k.height,
        contact_termination=config.contact_termination * k.mass,
        commands=dataclasses.replace(config.commands, vx=(vx[0] * k.speed, vx[1] * k.speed)),
        trigger=dataclasses.replace(config.trigger, threshold=config.trigger.threshold * k.mass),
        terrain=terrain,
        randomization=randomization_for_robot(spec, config.randomization),
    )


def randomization_for_robot(spec: RobotSpec, config: RandomizationConfig) -> RandomizationConfig:
    """Table III's dimensioned rows scaled to ``spec`` (unchanged for a preset itself).

    The payload range x the mass ratio, the base CoM shift x the height ratio, the push
    velocity x the speed ratio; the factors, friction, restitution, angles and delays are
    dimensionless or robot-independent and stay.
    """
    k = size_ratios(spec)
    if k.identity:
        return config
    (x0, x1), (y0, y1), (z0, z1) = config.com_shift_range
    h = k.height
    return dataclasses.replace(
        config,
        payload_mass_range=(config.payload_mass_range[0] * k.mass,
                            config.payload_mass_range[1] * k.mass),
        com_shift_range=((x0 * h, x1 * h), (y0 * h, y1 * h), (z0 * h, z1 * h)),
        push_velocity=config.push_velocity * k.speed,
    )  # fmt: skip


def design_step_for_robot(spec: RobotSpec, design_step: float) -> float:
    """A design step height of the anchor's scaled to ``spec``'s wheel radius [m]."""
    k = size_ratios(spec)
    return design_step if k.identity else design_step * k.radius


def lift_margin_for_robot(spec: RobotSpec, margin: float) -> float:
    """An optimized lift's corner margin of the anchor's scaled to ``spec``'s body [m].

    The margin covers how far a PD-played lift trails its plan (``LiftProblem.margin``, 4 cm
    on Tron1's jig), a length of the leg's motion, so it scales with the standing height as the
    treads do: a 3 cm-wheel hobby robot 0.2 m tall gets 9 mm, and with Tron1's 4 cm its
    optimizer found no lift onto even a 1 cm step (2.5 cm with 1 cm).
    """
    k = size_ratios(spec)
    return margin if k.identity else margin * k.height


@dataclass(frozen=True)
class LiftSettings:
    """The step and approach a lift of a robot is planned and checked for by default.

    What ``ctbc profile`` and ``ctbc jig`` use where ``--tread/--speed/--margin/--threshold``
    are not given; a preset's are Tron1's protocol numbers as they were tuned (0.30 m,
    0.5 m/s, 0.04 m, the jig's 10 N), any other robot's those scaled as the env scales its own
    (:func:`lift_settings`).

    Attributes:
        tread: Tread depth [m] (:meth:`SizeRatios.tread` of the protocol's 0.30 m).
        speed: Forward base speed [m/s] (the protocol's 0.5 m/s x the speed ratio).
        margin: The optimized lift's corner margin [m] (:func:`lift_margin_for_robot`).
        trigger_threshold: The jig's contact-trigger threshold [N] (``learning.jig``'s
            ``JIG_TRIGGER_THRESHOLD`` x the mass ratio, as the env's trigger threshold).
        anchor: The robot the numbers are scaled from (:func:`anchor`).
        ratios: ``spec``'s size over the anchor's.
    """

    tread: float
    speed: float
    margin: float
    trigger_threshold: float
    anchor: str
    ratios: SizeRatios

    def describe(self) -> str:
        """One line: the values and where they come from."""
        values = (
            f"tread {self.tread:.4g} m, speed {self.speed:.4g} m/s, margin {self.margin:.4g} m, "
            f"jig trigger {self.trigger_threshold:.4g} N"
        )
        k = self.ratios
        if k.identity:
            return f"{values} ({self.anchor}'s own)"
        return (
            f"{values} ({self.anchor}'s {PROTOCOL_TREAD:g} m, {PROTOCOL_SPEED:g} m/s, "
            f"{LIFT_MARGIN:g} m, {JIG_TRIGGER_THRESHOLD:g} N scaled to this robot: standing height "
            f"x{k.height:.3g}, speed x{k.speed:.3g}, mass x{k.mass:.3g})"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON form (values and ratios)."""
        return {
            "tread_m": self.tread,
            "speed_m_s": self.speed,
            "margin_m": self.margin,
            "trigger_threshold_n": self.trigger_threshold,
            "scaled_from": self.anchor,
            "ratios": dataclasses.asdict(self.ratios),
        }


def lift_settings(spec: RobotSpec) -> LiftSettings:
    """``spec``'s default tread, speed, corner margin and jig trigger threshold.

    A preset itself gets exactly 0.30 m, 0.5 m/s, 0.04 m and 10 N; another robot (a spec
    file, a preset with ``--set`` changes) those of its anchor scaled as the env and the
    evaluation protocol scale theirs: the tread x the standing-height ratio (at least
    ``MIN_TREAD``), the speed x the speed ratio, the margin x the standing-height ratio, the
    threshold x the mass ratio. The hobby biped (tests/fixtures/hobby_biped.urdf): 0.10 m,
    0.225 m/s, 12 mm, 1.3 N.
    """
    k = size_ratios(spec)
    return LiftSettings(
        tread=k.tread(PROTOCOL_TREAD),
        speed=PROTOCOL_SPEED if k.identity else PROTOCOL_SPEED * k.speed,
        margin=lift_margin_for_robot(spec, LIFT_MARGIN),
        trigger_threshold=(JIG_TRIGGER_THRESHOLD if k.identity else JIG_TRIGGER_THRESHOLD * k.mass),
        anchor=anchor(spec).name,
        ratios=k,
    )
