import pytest

from urbandrive.config import ConfigError, make_config, overlay


def test_defaults_are_valid():
    config = make_config()
    assert config["observation"]["type"] == "camera"
    assert config["sim"]["step_length"] == 0.1


def test_nested_override_keeps_siblings():
    config = make_config({"observation": {"camera": {"width": 96}}})
    assert config["observation"]["camera"]["width"] == 96
    assert config["observation"]["camera"]["height"] == 64


def test_unknown_key_names_it_and_suggests():
    with pytest.raises(ConfigError, match=r"unknown config key 'observation.camera.widht'.*"
                                          r"Did you mean 'width'"):
        make_config({"observation": {"camera": {"widht": 96}}})


def test_unknown_reward_weight_rejected():
    with pytest.raises(ConfigError, match="reward.weights.speed"):
        make_config({"reward": {"weights": {"speed": 1.0}}})


@pytest.mark.parametrize("override, message", [
    ({"sim": {"step_length": 0}}, "sim.step_length"),
    ({"observation": {"camera": {"width": 3.5}}}, "must be an integer"),
    ({"ego": {"vtype": {"max_speed": float("nan")}}}, "finite"),
    ({"termination": {"terminate_on": ["crash"]}}, "unknown infractions"),
    ({"sim": 3}, "must be a mapping"),
])
def test_bad_values_are_named(override, message):
    with pytest.raises(ConfigError, match=message):
        make_config(override)


def test_merge_does_not_mutate_base():
    base = {"a": {"b": 1}}
    merged = overlay(base, {"a": {"b": 2}})
    assert base["a"]["b"] == 1 and merged["a"]["b"] == 2
