"""Configuration of the batched climbing env: frozen dataclasses, one per concern, units stated.

Defaults follow the paper and LimX's config where they give numbers (cited per field); the
rest are stated choices.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from controllers.contact_trigger import PeriodicConfig, TriggerConfig
from models.errors import InvalidValueError

#: Paper, Sec. III-A "Terrains" / Fig. 6: stairs from 8 cm high, 50 cm wide to 20 cm, 28 cm.
STAIRS_EASIEST = (0.08, 0.50)
STAIRS_HARDEST = (0.20, 0.28)


@dataclass(frozen=True)
class TerrainConfig:
    """Per-env staircases on a curriculum of difficulty levels.

    Attributes:
        num_levels: Difficulty rows (paper: 10); level l has d = l / (num_levels - 1).
        step_count: Risers per staircase.
        start_x: Range of the first riser's distance ahead of the spawn point [m].
        platform_length: Top platform length [m].
        width: Staircase width [m].
        flat_fraction: Share of envs on flat ground (no staircase) [-].
        max_init_level: Highest level an env starts at [-].
        promote_margin: Passing the top edge by this much promotes the env [m] (the paper
            protocol's success criterion, 0.3 m).
        easiest: (step height, tread) at d = 0 [m].
        hardest: (step height, tread) at d = 1 [m].
    """

    num_levels: int = 10
    step_count: int = 5
    start_x: tuple[float, float] = (1.0, 2.0)
    platform_length: float = 3.0
    width: float = 3.0
    flat_fraction: float = 0.1
    max_init_level: int = 0
    promote_margin: float = 0.3
    easiest: tuple[float, float] = STAIRS_EASIEST
    hardest: tuple[float, float] = STAIRS_HARDEST

    def __post_init__(self) -> None:
        if self.num_levels < 1:
            raise InvalidValueError("num_levels", self.num_levels, ">= 1")
        if not 0 <= self.flat_fraction <= 1:
            raise InvalidValueError("flat_fraction", self.flat_fraction, "0..1")
        if self.step_count < 1:
            raise InvalidValueError("step_count", self.step_count, ">= 1")

    def stairs_at(self, level: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(step height, tread) [m] of levels (array or scalar), linear easiest -> hardest."""
        level = np.asarray(level, dtype=float)
        d = np.zeros_like(level) if self.num_levels == 1 else level / (self.num_levels - 1)
        h = self.easiest[0] + d * (self.hardest[0] - self.easiest[0])
        w = self.easiest[1] + d * (self.hardest[1] - self.easiest[1])
        return h, w


@dataclass(frozen=True)
class CommandConfig:
    """Velocity commands, resampled at reset.

    Attributes:
        vx: Forward speed range [m/s].
        vy: Lateral speed range [m/s].
        yaw_rate: Yaw-rate range [rad/s].
    """

    vx: tuple[float, float] = (0.3, 1.0)
    vy: tuple[float, float] = (0.0, 0.0)
    yaw_rate: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class EnvConfig:
    """The batched env.

    Attributes:
        num_envs: Simulations in the batch.
        sim_dt: Physics step [s] (LimX: 0.005, FACTS.md).
        decimation: Physics steps per policy step (LimX: 4, i.e. 50 Hz).
        episode_length_s: Time-out [s] (LimX: 20 s).
        action_clip: Policy actions are clipped to +-this [action units].
        k_fb: Policy gain in a = k_fb a_pi + k_ff a_ff (paper: constant).
        use_instruction: Add the instruction (False: the paper's "w/o feedforward").
        use_trigger: Lift on contact (False: periodic lifting, the "w/o contact-trigger").
        trigger: Contact-trigger settings (paper: 30 N, 3 frames).
        periodic: Schedule used when ``use_trigger`` is False.
        terrain: Staircases and curriculum.
        commands: Velocity commands.
        observation_noise: Scale of the Table I noise (0 disables) [-].
        tilt_termination: Terminate when projected gravity z exceeds this for
            ``tilt_time`` (LimX: -0.1 for 0.5 s).
        tilt_time: [s].
        contact_termination: Terminate on base or abad contact above this [N] (LimX: 10 N).
        min_base_height: Terminate when the base is lower above the terrain [m].
        nthread: Physics threads (0: one per core).
        seed: Random seed of resets, commands and noise.
        auto_reset: Reset finished envs inside ``step`` (False: the caller resets them, as a
            Gymnasium env does).
        stage2: The paper's Stage II: adds the "same foot x position" reward (-2.0).
    """

    num_envs: int = 256
    sim_dt: float = 0.005
    decimation: int = 4
    episode_length_s: float = 20.0
    action_clip: float = 10.0
    k_fb: float = 1.0
    use_instruction: bool = True
    use_trigger: bool = True
    trigger: TriggerConfig = field(default_factory=TriggerConfig)
    periodic: PeriodicConfig = field(default_factory=PeriodicConfig)
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    commands: CommandConfig = field(default_factory=CommandConfig)
    observation_noise: float = 1.0
    tilt_termination: float = -0.1
    tilt_time: float = 0.5
    contact_termination: float = 10.0
    min_base_height: float = 0.25
    nthread: int = 0
    seed: int = 0
    auto_reset: bool = True
    stage2: bool = False

    def __post_init__(self) -> None:
        if self.num_envs < 1:
            raise InvalidValueError("num_envs", self.num_envs, ">= 1")
        if self.decimation < 1:
            raise InvalidValueError("decimation", self.decimation, ">= 1")
        if not self.sim_dt > 0:
            raise InvalidValueError("sim_dt", self.sim_dt, "> 0 s")

    @property
    def dt(self) -> float:
        """Policy step [s]."""
        return self.sim_dt * self.decimation

    @property
    def max_episode_steps(self) -> int:
        """Policy steps until the time-out."""
        return round(self.episode_length_s / self.dt)
