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
    assert config == EnvConfig(num_envs=5)


def test_penalty_scale_out_of_range_names_the_field():
    with pytest.raises(InvalidValueError, match="penalty_scale"):
        EnvConfig(penalty_scale=1.5)


def test_dotted_overrides_reach_nested_fields_and_name_the_valid_ones():
    config = override_env_config(
        EnvConfig(),
        ["commands.vx=0.3,0.6", "terrain.easiest=0.05,0.5", "rewards.base_height=-5", "k_fb=0.5"],
    )
    assert config.commands.vx == (0.3, 0.6) and config.terrain.easiest == (0.05, 0.5)
    assert config.rewards.base_height == -5 and config.k_fb == 0.5
    assert config.trigger == EnvConfig().trigger
    with pytest.raises(InvalidValueError, match="heading_gain"):
        override_env_config(EnvConfig(), ["commands.vz=1"])
    with pytest.raises(InvalidValueError, match="comma-separated numbers"):
        override_env_config(EnvConfig(), ["commands.vx=fast"])
