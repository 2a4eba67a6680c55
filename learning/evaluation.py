"""The success-rate protocol ("paper", ARCHITECTURE.md) for a trained policy.

Protocol ``paper``: 100 envs with domain randomisation on, a straight staircase of 5 steps of one
height (8, 10, 12, 15, 18, 20, 22 cm), tread 0.30 m, command vx = 0.5 m/s; an env succeeds when
its base passes the top edge by 0.3 m within 20 s without a termination (fall, base/abad
contact, too low, non-finite). Results give the count, the rate and a 95 % Wilson interval. The
controller is the one the run trained: its trigger and instruction settings and the k_ff its
schedule had reached at the evaluated checkpoint (0 for a fully annealed policy); a policy with a
velocity estimator reads the same observation history as in training
(:class:`learning.estimator.ObservationHistory`).

``Protocol.terrain`` picks what each height is evaluated on (``TERRAINS``): ``stairs`` (the
above), ``open-stairs`` (the paper's open-gap stairs: the same steps, treads and start as slabs
``open_thickness`` thick (4 cm) with ``open_gap`` open gaps (5 cm),
:meth:`learning.terrain_batch.BatchTerrain.set_open_stairs`) or ``hole`` (the paper's 10 cm hole
escape: every env spawns in a square pit ``hole_width`` wide (1 m), the heights are its depths
(default ``HOLE_DEPTHS``), and an env succeeds when its base passes the pit's far edge by
``pass_margin`` within the pit's width, :meth:`learning.terrain_batch.BatchTerrain.set_hole`).

Every length and height of the protocol is Tron1's; :meth:`Protocol.for_robot` scales them to
another robot (a spec file) and :func:`robot_heights` gives its heights (pit depths on the hole),
so a 3 cm-wheel hobby robot is scored on its own stairs, slabs and pit, not Tron1's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from rsl_rl.models import MLPModel
from rsl_rl.utils import resolve_class
from tensordict import TensorDict

from controllers.defaults import PROTOCOL_SPEED, PROTOCOL_TREAD
from controllers.instruction import Instruction
from learning.env import ClimbEnv
from learning.env_config import CommandConfig, EnvConfig, override_env_config
from learning.estimator import ObservationHistory
from learning.observations import actor_layout, critic_layout
from learning.randomization import RandomizationConfig
from learning.robot_settings import randomization_for_robot
from learning.run_folder import (
    CHECKPOINT,
    CONFIG,
    kept_snapshots,
    load_checkpoint,
    load_run_folder,
    snapshot_path,
)
from learning.terrain_batch import (
    HOLE_DEPTH,
    HOLE_OUTER_WIDTH,
    HOLE_WIDTH,
    MAX_STEP_HEIGHT,
    OPEN_GAP,
    OPEN_THICKNESS,
    TerrainConfig,
)
from learning.train import TrainConfig, variant_env_config
from models.errors import InvalidValueError, UnknownNameError
from models.names import LIMX_LAYOUT, JointLayout
from models.robot_spec import RobotSpec

#: Step heights of the paper's success table [m] (paper, Table IV).
PAPER_HEIGHTS = (0.08, 0.10, 0.12, 0.15, 0.18, 0.20, 0.22)
#: The paper's CTBC success rates at those heights [%] (paper, Table IV).
PAPER_CTBC_ROW = (100, 100, 100, 98, 96, 86, 70)
#: Terrains of the success protocol (``Protocol.terrain``).
TERRAINS = ("stairs", "open-stairs", "hole")
#: Pit depths of the hole protocol by default [m] (paper: a 10 cm hole; ``Hole.depth``).
HOLE_DEPTHS = (HOLE_DEPTH,)


@dataclass(frozen=True)
class Protocol:
    """A fixed evaluation protocol.

    Attributes:
        name: Protocol name recorded in results.
        envs: Simulations per height.
        step_count: Steps of the staircase.
        tread: Tread depth [m] (open stairs: slab front to slab front).
        speed: Commanded forward speed [m/s].
        start_x: First riser distance ahead of the spawn [m].
        pass_margin: Distance past the top edge (hole: the pit's far edge) that counts as
            success [m].
        time_limit: Seconds per attempt [s].
        randomization: Domain randomisation on.
        randomization_overrides: ``FIELD=VALUE`` changes to Table III's rows
            (:class:`learning.randomization.RandomizationConfig` fields, e.g.
            ``friction_range=0.6,1.3`` or ``restitution=false``); empty: the paper's table.
        terrain: What each height is evaluated on, one of ``TERRAINS`` (``"hole"``: the
            heights are pit depths; ``step_count``, ``tread`` and ``start_x`` do not apply).
        open_thickness: Open stairs: slab thickness [m] (the paper's 4 cm,
            ``OpenStairs.thickness``); no thicker than the lowest evaluated riser
            (:meth:`for_heights`).
        open_gap: Open stairs: open gap from a slab's back to the next slab's front [m] (5 cm:
            0.25 m slabs at the 0.30 m tread), less than ``tread``.
        hole_width: Hole: side of the square pit [m] (the paper's 1 m, ``Hole.width``).
    """

    name: str = "paper"
    envs: int = 100
    step_count: int = 5
    tread: float = PROTOCOL_TREAD
    speed: float = PROTOCOL_SPEED
    start_x: float = 1.5
    pass_margin: float = 0.3
    time_limit: float = 20.0
    randomization: bool = True
    randomization_overrides: tuple[str, ...] = ()
    terrain: str = "stairs"
    open_thickness: float = OPEN_THICKNESS
    open_gap: float = OPEN_GAP
    hole_width: float = HOLE_WIDTH

    def __post_init__(self) -> None:
        if self.terrain not in TERRAINS:
            raise UnknownNameError("protocol terrain", self.terrain, TERRAINS)
        checks = (
            ("open_thickness", self.open_thickness, 0 < self.open_thickness <= MAX_STEP_HEIGHT,
             f"0 < thickness <= {MAX_STEP_HEIGHT} m", "Protocol().for_robot(spec) gives a "
             "robot's own (Tron1's 4 cm x its wheel-radius ratio)"),
            ("open_gap", self.open_gap, 0 <= self.open_gap < self.tread,
             f"0 <= gap < tread ({self.tread:g} m)", "the slabs are tread - gap deep"),
            ("hole_width", self.hole_width, 0 < self.hole_width < HOLE_OUTER_WIDTH,
             f"0 < width < {HOLE_OUTER_WIDTH:g} m", "the ground around the pit is "
             f"{HOLE_OUTER_WIDTH:g} m square"),
        )  # fmt: skip
        for name, value, ok, valid, fix in checks:
            if not ok:  # NaN fails too
                raise InvalidValueError(f"protocol {name}", value, valid, fix)
        self.randomization_config()  # a bad override fails here, naming itself

    def for_robot(self, spec: RobotSpec) -> Protocol:
        """This protocol on ``spec``'s scale: its lengths and speed scaled as the training's.

        Unchanged for a preset itself (:func:`learning.robot_settings.size_ratios`); for
        another robot the lengths of the body and terrain x its standing-height ratio (the
        tread, at least the terrain's ``MIN_TREAD``; the first riser's distance ``start_x``;
        the ``pass_margin`` past the top edge; the open stairs' ``open_gap``; the pit's
        ``hole_width``), the open stairs' slab thickness ``open_thickness`` x its wheel-radius
        ratio, and the speed x its speed ratio, so a protocol of Tron1's numbers becomes the
        robot's: the hobby biped (3 cm wheels, 0.28 m tall) starts 0.46 m before its first
        riser, passes 0.09 m past the top, climbs 9.4 mm slabs with 15 mm gaps and escapes a
        0.31 m pit; Tron1 (12.7 cm, 0.907 m) 1.5 m, 0.3 m, 4 cm, 5 cm and 1 m.

        The slab thickness goes with the wheel, not the body: with the riser open, the slab's
        front face is the obstacle the wheel meets (the part of a riser that is there), a
        height like the risers, which the protocol scores in wheel radii
        (:func:`robot_heights`). Tron1's 4 cm is 0.31 of its wheel radius and half its lowest
        riser (8 cm); the hobby's 9.4 mm keeps the 0.31 and is under its lowest riser (0.5
        wheel radii, 15 mm), where Tron1's 4 cm was refused (a slab is at most its rise).
        :meth:`for_heights` bounds it by the lowest riser evaluated. The domain randomisation
        is scaled where the env is built (:func:`protocol_env_config`).
        """
        from learning.robot_settings import size_ratios

        k = size_ratios(spec)
        if k.identity:
            return self
        return dataclasses.replace(
            self,
            tread=k.tread(self.tread),
            speed=self.speed * k.speed,
            start_x=self.start_x * k.height,
            pass_margin=self.pass_margin * k.height,
            open_thickness=self.open_thickness * k.radius,
            open_gap=self.open_gap * k.height,
            hole_width=self.hole_width * k.height,
        )

    def for_heights(self, heights: tuple[float, ...] | list[float]) -> Protocol:
        """This protocol with its open-stairs slabs no thicker than the lowest of ``heights``.

        A slab is at most its rise (its bottom would reach below the slab before it;
        :meth:`learning.terrain_batch.BatchTerrain.set_open_stairs` refuses it), so on open
        stairs ``open_thickness`` becomes ``min(open_thickness, min(heights))``: one thickness
        for every height of a table, the protocol's own wherever it fits (Tron1's 4 cm at the
        paper's 8-22 cm stays). ``self`` where nothing changes (another terrain, no height
        below the thickness).
        """
        if self.terrain != "open-stairs" or not heights or min(heights) >= self.open_thickness:
            return self
        return dataclasses.replace(self, open_thickness=float(min(heights)))

    def randomization_config(self) -> RandomizationConfig:
        """Table III with ``randomization_overrides`` applied, or every row off.

        Raises:
            InvalidValueError: An override that names no field or does not parse (``--dr``).
        """
        if not self.randomization:
            return RandomizationConfig.off()
        assignments = [f"randomization.{item}" for item in self.randomization_overrides]
        try:
            config = override_env_config(EnvConfig(), assignments)
        except InvalidValueError as exc:
            raise InvalidValueError(
                "--dr",
                list(self.randomization_overrides),
                "FIELD=VALUE of RandomizationConfig, e.g. friction_range=0.6,1.3",
                str(exc),
            ) from None
        return config.randomization


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial rate."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def pooled_rows(
    heights: tuple[float, ...] | list[float], per_seed: list[list[int]], envs: int
) -> list[dict[str, Any]]:
    """Rows as :func:`evaluate` gives them, of successes pooled over seeds.

    ``per_seed`` holds one list of successes per height for each seed, each of ``envs`` envs.
    """
    n = envs * len(per_seed)
    rows = []
    for i, height in enumerate(heights):
        k = sum(seed[i] for seed in per_seed)
        lo, hi = wilson_interval(k, n)
        rows.append(
            {"height_m": height, "successes": k, "envs": n, "rate": k / n,
             "ci95": [round(lo, 3), round(hi, 3)]}
        )  # fmt: skip
    return rows


@dataclass
class LoadedPolicy:
    """A trained run, ready to act: spec, configs, instructions, actor, k_ff in force.

    Attributes:
        spec: The robot.
        env_config: The env settings the run trained with that matter to acting (one env).
        train_config: The run's training configuration.
        instructions: ``{"L": ..., "R": ...}`` lift instructions of the run.
        actor: The actor (an ``EstimatorActor`` when ``train_config.estimator``), in eval mode.
        iteration: Iteration of the loaded checkpoint.
        k_ff: Feedforward gain the schedule had reached at ``iteration``.
        run_dir: The run directory.
        record: The run's ``config.json`` (robot, env and train records as saved).
        train_seconds: Training wall-clock when the checkpoint was written [s] (None for
            checkpoints saved before it was recorded).
    """

    spec: RobotSpec
    env_config: EnvConfig
    train_config: TrainConfig
    instructions: dict[str, Instruction]
    actor: MLPModel
    iteration: int
    k_ff: float
    run_dir: Path | None = None
    record: dict[str, Any] = field(default_factory=dict)
    train_seconds: float | None = None

    @property
    def history_length(self) -> int:
        """Frames of observation history the actor reads (0 without estimator)."""
        return self.train_config.actor_history_length

    def new_history(self, num_envs: int) -> ObservationHistory:
        """An observation window for ``num_envs`` envs, as the actor's training built it."""
        size = actor_layout(self.spec.layout).size
        return ObservationHistory(num_envs, self.history_length, size)

    def act(self, groups: dict[str, np.ndarray]) -> np.ndarray:
        """Deterministic actions (N, J) for observation groups (from :meth:`new_history`)."""
        n = next(iter(groups.values())).shape[0]
        obs = TensorDict({k: torch.from_numpy(v) for k, v in groups.items()}, batch_size=[n])
        with torch.inference_mode():
            return self.actor(obs).numpy()


def resolve_policy(name_or_dir: str | Path) -> Path:
    """The run directory a ``--policy`` value names (run, recipe run or shipped name).

    A recipe run (``ctbc train --recipe``) names its last finished stage's kept snapshot.

    Raises:
        InvalidValueError: Not a run directory with a config and a checkpoint.
    """
    from learning.policies import policy_dir, shipped_policies
    from learning.recipe_run import final_policy, is_recipe_run

    path = Path(name_or_dir)
    if (path / CONFIG).is_file() and (path / CHECKPOINT).is_file():
        return path
    if is_recipe_run(path):
        final = final_policy(path)
        if final is None:
            raise InvalidValueError(
                "--policy",
                str(path),
                "a recipe run with a finished stage",
                "wait for its first stage, or name a stage's run: RUN/stages/NAME/run",
            )
        return final
    shipped = policy_dir(str(name_or_dir))
    if shipped is not None:
        return shipped
    names = ", ".join(shipped_policies()) or "none"
    raise InvalidValueError(
        "--policy",
        str(name_or_dir),
        f"a run directory made by ctbc train ({CONFIG} and {CHECKPOINT}) or a shipped "
        f"policy name ({names})",
    )


def template_observations(
    train_config: TrainConfig, num_envs: int = 1, layout: JointLayout = LIMX_LAYOUT
) -> TensorDict:
    """Zero observation groups with the shapes the run's models were built from.

    ``layout``: the run's robot's joints (``spec.layout``; LimX's by default).
    """
    actor_size = actor_layout(layout).size
    zeros = {
        "policy": np.zeros((num_envs, actor_size), dtype=np.float32),
        "critic": np.zeros((num_envs, critic_layout(layout).size), dtype=np.float32),
    }
    history = ObservationHistory(num_envs, train_config.actor_history_length, actor_size)
    groups = history.start(zeros, np.zeros((num_envs, 3)))
    return TensorDict({k: torch.from_numpy(v) for k, v in groups.items()}, batch_size=[num_envs])


def load_policy(run_dir: str | Path, iteration: int | None = None) -> LoadedPolicy:
    """Load a run directory's exact configuration and its latest checkpoint (weights only).

    ``iteration`` picks a kept snapshot (``RUN_DIR/snapshots``) instead of the latest.

    Raises:
        InvalidValueError: Not a run directory, or no snapshot of ``iteration``.
    """
    run_dir = resolve_policy(run_dir)
    checkpoint = run_dir / CHECKPOINT
    if iteration is not None:
        checkpoint = snapshot_path(run_dir, iteration)
        if not checkpoint.is_file():
            kept = kept_snapshots(run_dir)
            raise InvalidValueError(
                "--iteration", iteration, f"a kept snapshot of {run_dir}: {kept or 'none kept'}"
            )
    folder = load_run_folder(run_dir)
    train_config = folder.train_config
    state = load_checkpoint(checkpoint)
    cfg = train_config.rsl_rl()
    actor_class, actor_cfg = resolve_class(cfg["actor"])
    layout = folder.spec.layout
    actor = actor_class(
        template_observations(train_config, layout=layout),
        cfg["obs_groups"],
        "actor",
        layout.num_joints,
        **actor_cfg,
    )
    actor.load_state_dict(state["actor_state_dict"])
    actor.eval()
    iteration = int(state["iter"])
    seconds = state.get("train_seconds")
    return LoadedPolicy(
        folder.spec,
        # The run's own env (rate, action clip, trigger, noise, ...), one env.
        dataclasses.replace(folder.env_config, num_envs=1),
        train_config,
        folder.instructions,
        actor,
        iteration,
        float(train_config.k_ff()(iteration)),
        run_dir,
        folder.record,
        None if seconds is None else float(seconds),
    )


#: A robot's protocol heights in wheel radii where it is not a preset (issue 26: 0.5, 1.0 and
#: 1.5 x the wheel radius).
PROTOCOL_RADII = (0.5, 1.0, 1.5)


def robot_heights(spec: RobotSpec, terrain: str = "stairs") -> tuple[float, ...]:
    """The step heights the protocol scores ``spec`` at by default on ``terrain`` [m].

    Stairs and open stairs: ``PAPER_HEIGHTS`` for a preset as it is (r0's too, as before), else
    ``PROTOCOL_RADII`` x its wheel radius. The hole (``terrain="hole"``, the heights are pit
    depths): ``HOLE_DEPTHS`` for a preset, else those x the wheel-radius ratio (a pit's wall is
    a height the wheel climbs; the hobby biped's 10 cm becomes 2.4 cm, 0.79 wheel radii as
    Tron1's).

    Raises:
        UnknownNameError: ``terrain`` not one of ``TERRAINS``.
    """
    from learning.robot_settings import size_ratios

    if terrain not in TERRAINS:
        raise UnknownNameError("protocol terrain", terrain, TERRAINS)
    k = size_ratios(spec)
    if terrain == "hole":
        return HOLE_DEPTHS if k.identity else tuple(d * k.radius for d in HOLE_DEPTHS)
    if k.identity:
        return PAPER_HEIGHTS
    return tuple(k * spec.wheel_radius for k in PROTOCOL_RADII)


def protocol_env_config(policy: LoadedPolicy, protocol: Protocol, seed: int = 0) -> EnvConfig:
    """The run's own env set up for ``protocol``: its staircase, speed, time limit and DR.

    The DR's dimensioned rows are scaled to the run's robot (``randomization_for_robot``:
    unchanged for a preset); the protocol's tread and speed are as given (``Protocol.for_robot``
    scales them).
    """
    return variant_env_config(
        dataclasses.replace(
            policy.env_config,
            num_envs=protocol.envs,
            auto_reset=False,
            seed=seed,
            episode_length_s=protocol.time_limit,
            practice_lift_rate=0.0,
            terrain=TerrainConfig.only("stairs", step_count=protocol.step_count),
            commands=CommandConfig(vx=(protocol.speed, protocol.speed)),
            randomization=randomization_for_robot(policy.spec, protocol.randomization_config()),
        ),
        policy.train_config.variant,
    )


def place_terrain(env: ClimbEnv, protocol: Protocol, height: float) -> None:
    """Put every env of ``env`` on the protocol's terrain at ``height`` (hole: depth) [m]."""
    n = env.num_envs
    ids = np.arange(n)
    if protocol.terrain == "hole":
        env.terrain.set_hole(ids, np.full(n, height), protocol.hole_width)
    elif protocol.terrain == "open-stairs":
        env.terrain.set_open_stairs(
            ids,
            np.full(n, height),
            np.full(n, protocol.tread),
            np.full(n, protocol.start_x),
            gap=protocol.open_gap,
            thickness=protocol.open_thickness,
        )
    else:
        env.set_stairs(
            ids, np.full(n, height), np.full(n, protocol.tread), np.full(n, protocol.start_x)
        )


def evaluate(
    policy: LoadedPolicy,
    heights: tuple[float, ...] | None = None,
    protocol: Protocol | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """Run the protocol at every height; returns rows of successes, envs, rate and ci95.

    ``heights`` [m] default to ``PAPER_HEIGHTS`` (``HOLE_DEPTHS`` on the hole, where they are
    pit depths; rows keep the key ``height_m``), for a robot that is not a preset to
    :func:`robot_heights`; ``protocol`` to ``Protocol().for_robot(policy.spec)``. Open stairs'
    slabs are no thicker than the lowest height (:meth:`Protocol.for_heights`). The result's
    ``protocol`` records every protocol field as evaluated, its name, terrain and slab
    thickness included, and ``randomization`` the DR it resolved to (ranges in force, the
    restitution gate).
    """
    protocol = protocol or Protocol().for_robot(policy.spec)
    if heights is None:
        heights = robot_heights(policy.spec, protocol.terrain)
    protocol = protocol.for_heights(heights)
    torch.set_num_threads(1)
    config = protocol_env_config(policy, protocol, seed)
    env = ClimbEnv(policy.spec, config, policy.instructions)
    env.set_k_ff(policy.k_ff)
    history = policy.new_history(protocol.envs)
    rows = []
    n = protocol.envs
    ids = np.arange(n)
    for height in heights:
        env.reset()
        place_terrain(env, protocol, height)
        groups = history.start(env.observations(), env.state.base_lin_vel)
        success = np.zeros(n, dtype=bool)
        failed = np.zeros(n, dtype=bool)
        for _ in range(config.max_episode_steps):
            obs, _, done, info = env.step(policy.act(groups))
            # No auto-reset here: a finished env is only scored, never restarted.
            groups = history.step(obs, env.state.base_lin_vel)
            active = ~(success | failed)
            pos = env.state.base_pos
            success |= active & env.terrain.passed(ids, pos[:, 0], pos[:, 1], protocol.pass_margin)
            failed |= active & done & ~info["time_outs"] & ~success
            if not np.any(~(success | failed)):
                break
        k = int(success.sum())
        lo, hi = wilson_interval(k, n)
        rows.append(
            {
                "height_m": height,
                "successes": k,
                "envs": n,
                "rate": k / n,
                "ci95": [round(lo, 3), round(hi, 3)],
            }
        )
    return {
        "protocol": dataclasses.asdict(protocol),
        "randomization": env.randomizer.to_dict(),
        "robot": policy.spec.name,
        "trained_on": policy.record.get("robot", {}).get("name", policy.spec.name),
        "iteration": policy.iteration,
        "k_ff": policy.k_ff,
        "variant": policy.train_config.variant,
        "rows": rows,
    }


TRACKING_SPEEDS = (0.3, 0.5, 0.8, 1.0)


def evaluate_tracking(
    policy: LoadedPolicy,
    speeds: tuple[float, ...] = TRACKING_SPEEDS,
    envs: int = 100,
    seconds: float = 8.0,
    settle: float = 2.0,
    randomization: bool = True,
    seed: int = 0,
) -> dict[str, Any]:
    """Velocity tracking on flat ground: per commanded forward speed, the base speed it holds.

    Every env gets the same command from rest; after ``settle`` seconds the base velocity (base
    frame) is averaged per env until ``seconds``. Rows: ``mean_vx`` (over envs that did not
    fall), ``vx_std_over_envs``, ``mean_abs_error`` (|cmd - vx| per step), ``mean_abs_yaw_rate``,
    ``falls`` (terminations that were not time-outs), ``lift_starts_per_env_s`` (false lifts:
    there is no obstacle).
    """
    torch.set_num_threads(1)
    from learning.randomization import RandomizationConfig

    rows = []
    for speed in speeds:
        config = variant_env_config(
            dataclasses.replace(
                policy.env_config,
                num_envs=envs,
                auto_reset=False,
                seed=seed,
                episode_length_s=seconds + 1.0,
                practice_lift_rate=0.0,
                terrain=TerrainConfig.only("flat"),
                commands=CommandConfig(vx=(speed, speed)),
                randomization=randomization_for_robot(policy.spec, RandomizationConfig())
                if randomization
                else RandomizationConfig.off(),
            ),
            policy.train_config.variant,
        )
        env = ClimbEnv(policy.spec, config, policy.instructions)
        env.set_k_ff(policy.k_ff)
        history = policy.new_history(envs)
        env.reset()
        groups = history.start(env.observations(), env.state.base_lin_vel)
        fell = np.zeros(envs, dtype=bool)
        vx, yaw, lifts = [], [], 0
        for step in range(round(seconds / config.dt)):
            obs, _, done, info = env.step(policy.act(groups))
            groups = history.step(obs, env.state.base_lin_vel)
            fell |= done & ~info["time_outs"]
            lifts += int(env.trigger.started.sum())
            if step * config.dt >= settle:
                vx.append(env.state.base_lin_vel[:, 0].copy())
                yaw.append(env.state.base_ang_vel[:, 2].copy())
        v, w = np.array(vx)[:, ~fell], np.array(yaw)[:, ~fell]
        rows.append(
            {
                "command_mps": speed,
                "mean_vx": round(float(v.mean()), 4) if v.size else None,
                "vx_std_over_envs": round(float(v.mean(0).std()), 4) if v.size else None,
                "mean_abs_error": round(float(np.abs(speed - v).mean()), 4) if v.size else None,
                "mean_abs_yaw_rate": round(float(np.abs(w).mean()), 4) if w.size else None,
                "falls": int(fell.sum()),
                "envs": envs,
                "lift_starts_per_env_s": round(lifts / (envs * seconds), 4),
            }
        )
    return {
        "protocol": "tracking",
        "iteration": policy.iteration,
        "k_ff": policy.k_ff,
        "variant": policy.train_config.variant,
        "randomization": randomization,
        "rows": rows,
    }


def tracking_table(result: dict[str, Any]) -> str:
    """Markdown table of :func:`evaluate_tracking`."""
    lines = [
        "| command [m/s] | mean vx [m/s] | spread over envs | mean abs error | abs yaw rate "
        "[rad/s] | falls | lifts per env-s |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['command_mps']:g} | {r['mean_vx']} | {r['vx_std_over_envs']} | "
            f"{r['mean_abs_error']} | {r['mean_abs_yaw_rate']} | {r['falls']}/{r['envs']} | "
            f"{r['lift_starts_per_env_s']} |"
        )
    return "\n".join(lines) + "\n"


def randomization_sensitivity(
    policy: LoadedPolicy,
    heights: tuple[float, ...],
    protocol: Protocol | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """Success with each row of Table III alone and with all rows but it, beside all and none.

    ``protocol``'s own ``randomization_overrides`` stay under every case (the sweep then
    switches rows on and off on top of them). Returns ``{"protocol", "all", "none", "rows":
    [{"row", "alone", "without"}]}``, each case an :func:`evaluate` row list.
    """
    from learning.randomization import ROWS

    protocol = protocol or Protocol()
    names = (*ROWS, "push")

    def case(switches: list[str]) -> list[dict[str, Any]]:
        changed = dataclasses.replace(
            protocol,
            randomization=True,
            randomization_overrides=(*protocol.randomization_overrides, *switches),
        )
        return evaluate(policy, heights, changed, seed)["rows"]

    rows = [
        {
            "row": name,
            "alone": case([f"{other}=false" for other in names if other != name]),
            "without": case([f"{name}=false"]),
        }
        for name in names
    ]
    return {
        "protocol": dataclasses.asdict(protocol),
        "iteration": policy.iteration,
        "all": case([]),
        "none": case([f"{name}=false" for name in names]),
        "rows": rows,
    }


def sensitivity_table(result: dict[str, Any]) -> str:
    """Markdown: successes by row alone and all-but-the-row, per height."""
    heights = [r["height_m"] for r in result["all"]]
    head = " | ".join(f"alone {100 * h:g} cm | without {100 * h:g} cm" for h in heights)
    lines = [f"| Table III row | {head} |", "|---" * (2 * len(heights) + 1) + "|"]

    def cells(alone: list[dict[str, Any]] | None, without: list[dict[str, Any]] | None) -> str:
        out = []
        for k in range(len(heights)):
            for rows in (alone, without):
                out.append("-" if rows is None else f"{rows[k]['successes']}/{rows[k]['envs']}")
        return " | ".join(out)

    lines.append(f"| every row (Table III) | {cells(None, result['all'])} |")
    lines.append(f"| no row | {cells(result['none'], None)} |")
    for row in result["rows"]:
        lines.append(f"| {row['row']} | {cells(row['alone'], row['without'])} |")
    return "\n".join(lines) + "\n"


def markdown_table(result: dict[str, Any], paper_row: tuple[int, ...] | None = None) -> str:
    """Success table by height, with the paper's CTBC row beside it when given."""
    heights = [r["height_m"] for r in result["rows"]]
    protocol = result.get("protocol")
    terrain = protocol.get("terrain", "stairs") if isinstance(protocol, dict) else "stairs"
    corner = {"stairs": " |", "hole": " hole depth |"}.get(terrain, f" {terrain} |")
    head = f"|{corner} " + " | ".join(f"{100 * h:g} cm" for h in heights) + " |"
    lines = [head, "|---" * (len(heights) + 1) + "|"]
    ours = [f"{r['successes']}/{r['envs']} ({100 * r['rate']:.0f} %)" for r in result["rows"]]
    on = ""
    if result.get("robot") and result.get("robot") != result.get("trained_on"):
        on = f", {result['trained_on']} policy on {result['robot']}"
    lines.append(
        f"| this policy ({result['variant']}, it {result['iteration']}{on}) | "
        + " | ".join(ours)
        + " |"
    )
    if paper_row is not None:
        lines.append("| paper, CTBC (%) | " + " | ".join(str(v) for v in paper_row) + " |")
    table = "\n".join(lines) + "\n"
    if isinstance(protocol, dict) and not protocol.get("randomization", True):
        table += "\nDomain randomisation off.\n"
    elif isinstance(protocol, dict) and protocol.get("randomization_overrides"):
        changes = ", ".join(protocol["randomization_overrides"])
        table += f"\nDomain randomisation: Table III with {changes}.\n"
    return table
