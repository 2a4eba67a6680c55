"""Robot-dependent settings from the robot's size (``learning.robot_settings``), the generic recipe.

A preset keeps every number it was tuned with; a robot of a spec file gets Tron1's scaled to its
wheel, standing height, speed and mass; a recipe states values in those quantities
(``"1.5*wheel_radius"``), so ``generic.toml`` trains any robot. The robot the project did not
make is the hand-written hobby biped (tests/fixtures/hobby_biped.urdf, 0.03 m wheels, 2.8 kg).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from controllers.lift_optimizer import LiftProblem
from learning.env import ClimbEnv, make_env
from learning.env_config import EnvConfig
from learning.evaluation import PAPER_HEIGHTS, Protocol, robot_heights
from learning.jig import JIG_TRIGGER_THRESHOLD
from learning.randomization import RandomizationConfig
from learning.recipe import InstructionConfig, load_recipe, resolve_settings
from learning.rewards import RewardConfig
from learning.robot_settings import (
    design_step_for_robot,
    env_config_for_robot,
    lift_margin_for_robot,
    lift_settings,
    randomization_for_robot,
    robot_quantities,
    size_ratios,
)
from learning.terrain_batch import MIN_TREAD, TerrainConfig
from models import names
from models.errors import InvalidValueError
from models.kinematic_tree import standing_height
from models.presets import PRESETS, get_robot
from models.urdf_import import import_urdf

FIXTURE = Path(__file__).parents[1] / "fixtures" / "hobby_biped.urdf"


@pytest.fixture(scope="module")
def hobby_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The hobby biped imported, as a spec file (``ctbc model import`` writes the same)."""
    spec = import_urdf(FIXTURE, "hobby", samples=5).spec
    path = tmp_path_factory.mktemp("robots") / "hobby.json"
    path.write_text(json.dumps(spec.to_dict()))
    return path


@pytest.mark.parametrize("name", list(PRESETS))
def test_a_preset_keeps_every_setting_it_was_tuned_with(name: str) -> None:
    spec = get_robot(name)
    assert size_ratios(spec).identity
    config, randomization = EnvConfig(), RandomizationConfig()
    assert env_config_for_robot(spec, config) is config
    assert randomization_for_robot(spec, randomization) is randomization
    assert design_step_for_robot(spec, 0.15) == 0.15
    assert lift_margin_for_robot(spec, 0.04) == 0.04
    assert Protocol().for_robot(spec) == Protocol()
    assert robot_heights(spec) == PAPER_HEIGHTS
    lift = lift_settings(spec)  # ctbc profile's and ctbc jig's defaults, as they were
    assert (lift.tread, lift.speed, lift.margin, lift.trigger_threshold) == (0.30, 0.5, 0.04, 10.0)
    assert (lift.tread, lift.speed, lift.margin) == (
        LiftProblem.tread, LiftProblem.speed, LiftProblem.margin
    )  # fmt: skip
    assert lift.trigger_threshold == JIG_TRIGGER_THRESHOLD
    setup = resolve_settings(name, (), seed=3)
    assert setup.env == EnvConfig(seed=3, rewards=RewardConfig.for_robot(spec))
    assert setup.instruction == InstructionConfig()


def test_the_optimizer_plans_the_hobby_robots_lift_with_a_margin_of_its_size(
    hobby_file: Path,
) -> None:
    """The default design step (1.2 wheel radii) is above what the hobby leg plans: the error
    names the highest design step both legs plan, and that one then plans.

    Tron1's 4 cm corner margin left no lift onto any step for a 3 cm wheel (not even 1 cm);
    scaled by the standing height it is 1.2 cm. Its default design step, 3.5 cm at the
    commands' mean 0.29 m/s, fails (IPOPT: infeasible); 2.35 cm plans (2026-12-21).
    """
    import re

    from learning.env import build_instructions

    spec = get_robot(str(hobby_file))
    margin = lift_margin_for_robot(spec, 0.04)
    assert margin == pytest.approx(0.04 * size_ratios(spec).height) and margin < 0.015
    config = env_config_for_robot(spec)
    design_step = design_step_for_robot(spec, InstructionConfig.design_step)
    with pytest.raises(InvalidValueError, match=r"instruction\.design_step=") as refused:
        build_instructions(spec, config, "optimized", design_step)
    found = re.search(
        r"highest plannable for both legs: ([0-9.]+) m at ([0-9.]+) m/s; "
        r"set instruction.design_step=\1 or instruction.source=cosine",
        str(refused.value),
    )
    assert found is not None, str(refused.value)
    highest, speed = float(found.group(1)), float(found.group(2))
    assert speed == pytest.approx(float(np.mean(config.commands.vx)), abs=1e-4)
    assert 0.01 < highest < design_step
    instructions = build_instructions(spec, config, "optimized", highest)
    for side in names.SIDES:
        assert instructions[side].method == "optimized"
        assert instructions[side].step.height == highest
        assert instructions[side].min_clearance >= margin - 1e-4


def test_a_file_robot_gets_tron1s_settings_scaled_to_its_size(hobby_file: Path) -> None:
    spec, tron1 = get_robot(str(hobby_file)), get_robot("tron1")
    h = standing_height(spec) / standing_height(tron1)  # 0.28 / 0.907
    r = spec.wheel_radius / tron1.wheel_radius  # 0.03 / 0.127
    m = spec.total_mass / tron1.total_mass  # 2.83 / 22.3
    speed = robot_quantities(spec)["speed"]
    # Its wheels' top rim speed (30 rad/s x 0.03 m) caps the Froude-scaled 0.278 m/s.
    assert speed == pytest.approx(0.25 * 30.0 * 0.03) and speed < 0.5 * math.sqrt(h)
    base, cfg = EnvConfig(), env_config_for_robot(spec)
    assert cfg.min_base_height == pytest.approx(base.min_base_height * h)
    assert cfg.commands.vx == pytest.approx(tuple(v * speed / 0.5 for v in base.commands.vx))
    assert cfg.terrain.easiest == pytest.approx((base.terrain.easiest[0] * r, 0.50 * h))
    assert cfg.terrain.hardest == pytest.approx((base.terrain.hardest[0] * r, MIN_TREAD))
    # The course's lengths: run-up, promotion margin, top platform (Tron1's 1-2, 0.3, 3 m).
    run_up = tuple(x * h for x in base.terrain.start_x)
    assert cfg.terrain.start_x == pytest.approx(run_up) and cfg.terrain.start_x[1] < 0.7
    assert cfg.terrain.promote_margin == pytest.approx(base.terrain.promote_margin * h)
    assert cfg.terrain.platform_length == pytest.approx(base.terrain.platform_length * h)
    assert cfg.trigger.threshold == pytest.approx(30.0 * m)
    assert cfg.contact_termination == pytest.approx(10.0 * m)
    dr = cfg.randomization
    assert dr.payload_mass_range == pytest.approx((-0.5 * m, 2.0 * m))
    assert dr.com_shift_range[0] == pytest.approx((-0.03 * h, 0.03 * h))
    assert dr.push_velocity == pytest.approx(speed / 0.5)
    assert design_step_for_robot(spec, 0.15) == pytest.approx(0.15 * r)
    protocol = Protocol().for_robot(spec)
    assert (protocol.tread, protocol.speed) == pytest.approx((max(MIN_TREAD, 0.30 * h), speed))
    # The first riser's distance and the pass margin are lengths of the body, as the tread.
    assert (protocol.start_x, protocol.pass_margin) == pytest.approx((1.5 * h, 0.3 * h))
    assert protocol.start_x < 0.5 and protocol.pass_margin < 0.1
    lift = lift_settings(spec)  # ctbc profile's and ctbc jig's defaults
    assert (lift.tread, lift.speed) == pytest.approx((max(MIN_TREAD, 0.30 * h), speed))
    assert (lift.margin, lift.trigger_threshold) == pytest.approx((0.04 * h, 10.0 * m))
    assert lift.anchor == "tron1" and lift.ratios == size_ratios(spec)
    assert robot_heights(spec) == pytest.approx((0.015, 0.03, 0.045))
    # A preset with a field changed is another robot: scaled from its own preset.
    wide = get_robot("r0", wheel_radius=0.11)
    assert env_config_for_robot(wide).terrain.hardest[0] == pytest.approx(0.40)


def test_the_hobby_robots_protocol_fits_the_terrain(hobby_file: Path) -> None:
    """Its scaled staircase is placed as the evaluation places it (``place_terrain``), its pass
    margin scored as the evaluation scores it (``BatchTerrain.passed``)."""
    import mujoco
    import mujoco.batch

    from learning.terrain_batch import BatchTerrain
    from models.mjcf import build_mjcf

    spec = get_robot(str(hobby_file))
    protocol = Protocol().for_robot(spec)
    n, heights = 3, np.array(robot_heights(spec))
    terrain = BatchTerrain(TerrainConfig.only("stairs", step_count=protocol.step_count), n)
    model = mujoco.MjModel.from_xml_string(
        build_mjcf(spec, floor=True, world_geoms=terrain.geoms())
    )
    batch = mujoco.batch.Batch(model, n)
    terrain.bind(model, batch)
    ids = np.arange(n)
    tread, start = np.full(n, protocol.tread), np.full(n, protocol.start_x)
    terrain.set_stairs(ids, heights, tread, start)
    assert terrain.start == pytest.approx(start)
    top = terrain.top_edge
    assert top == pytest.approx(protocol.start_x + (protocol.step_count - 1) * protocol.tread)
    y = np.zeros(n)
    assert terrain.passed(ids, top + 1.01 * protocol.pass_margin, y, protocol.pass_margin).all()
    assert not terrain.passed(ids, top + 0.99 * protocol.pass_margin, y, protocol.pass_margin).any()


def test_the_generic_recipe_takes_its_numbers_from_the_robot(hobby_file: Path) -> None:
    for_tron1 = load_recipe("generic", robot="tron1")
    stairs = for_tron1.resolve(for_tron1.stage("stairs-curriculum")).env
    assert stairs.commands.vx == pytest.approx((0.3, 0.7))  # the tron1 recipe's
    assert stairs.terrain.easiest == pytest.approx((0.16 * 0.127, 0.30))
    assert for_tron1.stage("stairs-refine").select.heights == pytest.approx((0.0635, 0.127, 0.1905))
    hobby = load_recipe("generic", robot=str(hobby_file))
    tread = robot_quantities(get_robot(str(hobby_file)))["tread"]
    setup = hobby.resolve(hobby.stage("stairs-curriculum"))
    assert setup.env.terrain.hardest == pytest.approx((1.9 * 0.03, tread))
    assert setup.instruction.design_step == pytest.approx(1.2 * 0.03)
    assert setup.env.min_base_height < 0.1 and setup.env.trigger.threshold < 5.0
    assert hobby.stage("stairs-refine").select.heights == pytest.approx((0.015, 0.03, 0.045))
    unbound = load_recipe("generic")
    assert (unbound.robot, unbound.any_robot, unbound.sha256) == ("any", True, hobby.sha256)
    with pytest.raises(InvalidValueError, match="the recipe's robot 'r0'"):
        load_recipe("r0", robot="tron1")
    doubled = resolve_settings("tron1", ("env.min_base_height=2*wheel_radius",))
    assert doubled.env.min_base_height == pytest.approx(0.254)
    with pytest.raises(InvalidValueError, match="NUMBER\\*QUANTITY"):
        resolve_settings("tron1", ("env.min_base_height=2*wheel_radii",))


def test_the_hobby_robot_stands_on_its_pd_servos_in_the_env(hobby_file: Path) -> None:
    """3 s of the env with zero actions: finite, upright at first, its falls ended by the env.

    Zero actions hold the default pose and stop the wheels; nothing balances the robot, so it
    tips over as an inverted pendulum (Tron1 too, after about 1 s) and the env resets it.
    """
    spec = get_robot(str(hobby_file))
    base = env_config_for_robot(spec)
    config = dataclasses.replace(
        base, num_envs=2, terrain=TerrainConfig.only("flat"), observation_noise=0.0,
        randomization=RandomizationConfig.off(),
    )  # fmt: skip
    env = make_env(spec, config, "cosine", design_step_for_robot(spec, 0.15))
    assert env.config.rewards == RewardConfig.for_robot(spec)
    heights, ended = [], np.zeros(2, dtype=bool)
    for _ in range(round(3.0 / config.dt)):
        _, _, done, info = env.step(np.zeros((2, ClimbEnv.num_actions)))
        ended |= done & ~info["time_outs"]
        heights.append(env.state.base_height.copy())
        assert np.isfinite(env.qpos).all() and np.isfinite(env.qvel).all()
    stand = standing_height(spec)
    upright = np.array(heights[: round(0.4 / config.dt)])
    # Upright for the first 0.4 s: the PD servos (gains scaled from Tron1's by the import) hold
    # the legs under the robot's weight. It sags to 0.91 of its standing height; Tron1 (kp 42)
    # sags to 0.80 in the same 0.4 s (2026-12-20).
    assert 0.85 * stand < upright.min() and upright.max() < 1.1 * stand
    assert ended.all() and env.nonfinite_resets == 0  # its falls end episodes, nothing diverges
    assert np.min(heights) > 0.0  # never through the floor


def test_the_generic_recipe_trains_the_hobby_robot_in_miniature(hobby_file, tmp_path) -> None:
    """``ctbc train --recipe generic --robot FILE.json`` at 0.1 % of its budget on 4 envs.

    One iteration a stage (the recipe's 300, 1250 and 600 scaled), every stage's settings and
    the validation's heights the hobby robot's own, the run recording which robot it trained.
    """
    from learning.recipe_run import run_recipe
    from learning.run_folder import load_run_folder

    out = tmp_path / "run"
    with pytest.raises(InvalidValueError, match="--robot"):  # loaded for no robot
        run_recipe(load_recipe("generic"), out, budget_scale=0.001, progress=False)
    recipe = load_recipe("generic", robot=str(hobby_file))
    extra = ("env.num_envs=4", "train.num_steps_per_env=8")
    provenance = run_recipe(recipe, out, budget_scale=0.001, extra=extra, progress=False)
    assert provenance["complete"] and provenance["policy"] == "stages/stairs-refine/kept"
    assert [s["iterations"] for s in provenance["stages"]] == [1, 1, 1]
    record = json.loads((out / "recipe.json").read_text())
    assert record["robot"] == str(hobby_file)
    assert record["robot_spec"] == get_robot(str(hobby_file)).to_dict()
    spec = get_robot(str(hobby_file))
    stairs = load_run_folder(out / "stages" / "stairs-curriculum" / "run")
    assert stairs.spec == spec
    assert stairs.env_config.min_base_height == pytest.approx(
        env_config_for_robot(spec).min_base_height
    )
    assert stairs.env_config.terrain.hardest[0] == pytest.approx(1.9 * spec.wheel_radius)
    selection = json.loads((out / "stages" / "stairs-refine" / "selection.json").read_text())
    assert selection["select"]["heights"] == pytest.approx([0.015, 0.03, 0.045])
    with pytest.raises(InvalidValueError, match="--robot"):  # another robot's resume
        run_recipe(load_recipe("generic", robot="tron1"), out, resume=True, progress=False)
    # Its deploy contract names each joint as the robot's URDF does, with the import's sign.
    from learning.evaluation import load_policy
    from learning.export import export_policy

    contract = export_policy(load_policy(out), tmp_path / "deploy")
    joints = {j["name"]: (j["robot_joint"], j["robot_sign"]) for j in contract["joints"]}
    assert joints["hip_L_Joint"] == ("left_hip_pitch", -1)
    assert joints["abad_R_Joint"] == ("right_hip_roll", -1)
    # ctbc eval scores it at 0.5/1.0/1.5 wheel radii on its own tread and speed, not Tron1's.
    from ctbc_hybrid.cli import main
    from learning.evaluation import Protocol

    scored = tmp_path / "eval.json"
    assert main(["eval", "--policy", str(out), "--envs", "1", "--json", str(scored)]) == 0
    result = json.loads(scored.read_text())
    assert [r["height_m"] for r in result["rows"]] == pytest.approx([0.015, 0.03, 0.045])
    own = Protocol().for_robot(spec)
    assert own.speed < Protocol().speed
    assert result["protocol"]["speed"] == pytest.approx(own.speed)
    assert result["protocol"]["tread"] == pytest.approx(own.tread)
    assert sorted(joints) == sorted(names.JOINT_NAMES) and contract["robot"] == "hobby"
