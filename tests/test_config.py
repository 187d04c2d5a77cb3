import tomllib

import pytest

from sgim.algorithms import resolve_config
from sgim.config import ConfigError, parse_overrides, to_toml


def test_defaults_and_presets():
    assert resolve_config("arm-pen-joysticks", "sagg-riac")["explore.max_primitives"] == 1
    assert resolve_config("arm-pen-joysticks", "random")["explore.max_primitives"] == 4


def test_overrides_are_typed():
    c = resolve_config("arm-pen-joysticks", "sagg-riac", parse_overrides(
        ["explore.noise=0.1", "interest.split_threshold=80", "env.pen=[0.1, 0.5]"]))
    assert c["explore.noise"] == 0.1 and c["interest.split_threshold"] == 80 and c["env.pen"] == [0.1, 0.5]


@pytest.mark.parametrize("items, message", [
    (["nope=1"], "unknown parameter 'nope'"),
    (["explore.noise=abc"], "explore.noise: expected a float"),
    (["explore.noise=-0.1"], "explore.noise must be >= 0.0"),
    (["interest.split_threshold=2.5"], "interest.split_threshold: expected an int"),
    (["interest.p_random=0.5"], "must sum to 1"),
    (["env.pen=[1]"], "env.pen: expected a list of 2"),
    (["explore.noise"], "key=value"),
])
def test_bad_overrides_name_the_key(items, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[")):
        resolve_config("arm-pen-joysticks", "sagg-riac", parse_overrides(items))


def test_toml_round_trip():
    config = resolve_config("arm-pen-joysticks", "sagg-riac")
    text = to_toml({"run": {"env": "arm-pen-joysticks", "seed": 3}, "parameters": config})
    back = tomllib.loads(text)
    assert back["parameters"] == config and back["run"]["seed"] == 3
