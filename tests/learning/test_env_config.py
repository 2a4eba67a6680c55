import dataclasses
import json

import pytest

from controllers.contact_trigger import TriggerConfig
from learning.env_config import (
    CommandConfig,
    EnvConfig,
    env_config_from_dict,
    override_env_config,
)
from learning.randomization import RandomizationConfig
from learning.rewards import RewardConfig
from learning.terrain_batch import TerrainConfig
from models.errors import InvalidValueError


def test_env_config_round_trips_through_json_with_nested_configs():
    config = EnvConfig(
        num_envs=7,
        seed=3,
        trigger=TriggerConfig(threshold=25.0),
        terrain=TerrainConfig(weights=(0.5, 0.0, 0.2, 0.3), easiest=(0.06, 0.4)),
        commands=CommandConfig(vx=(0.4, 0.6)),
        randomization=RandomizationConfig.off(),
        rewards=RewardConfig(tracking_sharpness=4.0, base_height=-5.0),
        penalty_scale=0.3,
    )
    data = json.loads(json.dumps(dataclasses.asdict(config)))
    assert env_config_from_dict(data) == config


def test_missing_keys_keep_defaults_and_unknown_keys_are_ignored():
    config = env_config_from_dict({"num_envs": 5, "no_such_field": 1})
    # A record without rewards ran with the then-default RewardConfig(), and keeps it.
    assert config == EnvConfig(num_envs=5, rewards=RewardConfig())


def test_recorded_rewards_load_as_recorded_and_unset_ones_stay_unset():
    recorded = RewardConfig(feet_contact_force_max=642.3, base_height=-3.0)
    data = json.loads(json.dumps(dataclasses.asdict(EnvConfig(rewards=recorded))))
    assert env_config_from_dict(data).rewards == recorded
    unset = json.loads(json.dumps(dataclasses.asdict(EnvConfig())))
    assert unset["rewards"] is None and env_config_from_dict(unset).rewards is None


@pytest.mark.parametrize("name", ["trigger", "periodic"])
def test_a_lift_schedule_on_another_step_than_the_env_is_refused(name):
    from controllers.contact_trigger import PeriodicConfig

    # decimation=2 halves the policy step; a schedule left at 0.02 s would halve every timing.
    schedules = {"trigger": TriggerConfig(dt=0.01), "periodic": PeriodicConfig(dt=0.01)}
    schedules.pop(name)
    with pytest.raises(InvalidValueError, match=rf"{name}\.dt") as error:
        EnvConfig(decimation=2, **schedules)
    assert error.value.value == 0.02
    both = EnvConfig(decimation=2, trigger=TriggerConfig(dt=0.01), periodic=PeriodicConfig(dt=0.01))
    assert both.dt == both.trigger.dt == both.periodic.dt == 0.01
    overridden = override_env_config(
        EnvConfig(), ["decimation=2", "trigger.dt=0.01", "periodic.dt=0.01"]
    )
    assert overridden == both


def test_penalty_scale_out_of_range_names_the_field():
    with pytest.raises(InvalidValueError, match="penalty_scale"):
        EnvConfig(penalty_scale=1.5)


def test_dotted_overrides_reach_nested_fields_and_name_the_valid_ones():
    config = override_env_config(
        EnvConfig(rewards=RewardConfig()),
        ["commands.vx=0.3,0.6", "terrain.easiest=0.05,0.5", "rewards.base_height=-5", "k_fb=0.5"],
    )
    assert config.commands.vx == (0.3, 0.6) and config.terrain.easiest == (0.05, 0.5)
    assert config.rewards is not None and config.rewards.base_height == -5
    assert config.k_fb == 0.5 and config.trigger == EnvConfig().trigger
    # Unset rewards are the robot's, which the config does not know: say what to set.
    with pytest.raises(InvalidValueError, match="set rewards first"):
        override_env_config(EnvConfig(), ["rewards.base_height=-5"])
    with pytest.raises(InvalidValueError, match="heading_gain"):
        override_env_config(EnvConfig(), ["commands.vz=1"])
    with pytest.raises(InvalidValueError, match="comma-separated numbers"):
        override_env_config(EnvConfig(), ["commands.vx=fast"])
