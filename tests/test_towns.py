"""One way to name towns (urbandrive.towns): every form reads into Town values, and the
env, the pool and the study take the same names."""

from __future__ import annotations

import gymnasium as gym
import pytest

import urbandrive  # noqa: F401  (registers the ids)
from urbandrive.errors import ConfigError
from urbandrive.netgen import generate_town
from urbandrive.study.spec import expand_towns, town_net
from urbandrive.towns import Town, names_several, parse_towns, procedural_seeds, town_file


def test_every_form_reads_into_towns():
    assert parse_towns("grid") == [Town(net="grid")]
    assert parse_towns("procedural_7") == [Town(seed=7)]
    assert parse_towns("procedural_3-5") == [Town(seed=s) for s in (3, 4, 5)]
    assert parse_towns({"procedural": {"seeds": [3, 4]}}) == [Town(seed=3), Town(seed=4)]
    assert parse_towns(["grid", "procedural_2-3"]) == [Town(net="grid"), Town(seed=2),
                                                       Town(seed=3)]
    assert [t.label for t in parse_towns(["curvy", "procedural_9", "a/b/my.net.xml"])] == \
        ["curvy", "procedural_9", "my"]
    assert not names_several("procedural_7") and names_several("procedural_1-2")
    assert names_several(["grid"]) and not names_several("grid")


@pytest.mark.parametrize("bad", ["procedural_5-2", "procedural_x", "procedural_"])
def test_a_malformed_procedural_name_is_named(bad):
    with pytest.raises(ConfigError, match="procedural_N"):
        procedural_seeds(bad)


def test_empty_lists_and_bad_mappings_are_refused():
    with pytest.raises(ConfigError, match="empty list"):
        parse_towns([])
    with pytest.raises(ConfigError, match="first <= last"):
        parse_towns({"procedural": {"seeds": [4, 3]}})
    with pytest.raises(ConfigError, match="takes"):
        parse_towns({"procedurals": {"seeds": [0, 1]}})


def test_the_env_the_pool_and_the_study_take_the_same_names():
    path = generate_town(3)
    assert town_file("procedural_3") == path
    assert Town(net=str(path)).label == "procedural_3"  # a cached town's file, by seed
    env = gym.make("urbandrive/LaneFollow-v0", net="procedural_3")
    try:
        assert env.unwrapped.network.path == path.resolve()
    finally:
        env.close()
    pool = gym.make("urbandrive/LaneFollow-v0", net="procedural_3-4")
    try:
        assert [t.seed for t in pool.unwrapped.towns] == [3, 4]
    finally:
        pool.close()
    assert town_net("procedural_3-4") == {"procedural": {"seeds": [3, 4]}}  # as archived
    assert expand_towns(["procedural_3-3", "procedural_3"]) == [str(path)]
    with pytest.raises(ConfigError, match="names 2 towns"):
        town_file("procedural_3-4")
