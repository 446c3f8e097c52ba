"""Procedural towns: the draw is deterministic per seed, the ranges are checked, a town
is built once and cached, its bytes do not depend on the machine's cache, and each
layout gives a net that passes `nets check` and that the scripted driver drives 1 km in
without an infraction."""

import numpy as np
import pytest

from urbandrive.cli.nets import main as nets_main
from urbandrive.config import ConfigError
from urbandrive.netgen import LAYOUTS, draw_spec, generate_town


def test_the_draw_is_deterministic_and_varies_with_the_seed():
    assert draw_spec(3) == draw_spec(3)
    specs = [draw_spec(seed) for seed in range(40)]
    assert {s.layout for s in specs} == set(LAYOUTS)
    assert {s.lanes for s in specs} == {1, 2, 3}
    assert all(2.8 <= s.lane_width <= 3.75 for s in specs)
    assert any(s.sidewalks for s in specs) and not all(s.sidewalks for s in specs)
    assert any(s.curved_share > 0.2 for s in specs)
    assert all(0.0 <= s.roundabout_share <= 0.4 for s in specs)
    assert draw_spec(3, {"layouts": ["spider"]}).layout == "spider"


@pytest.mark.parametrize(("ranges", "named"), [
    ({"layouts": []}, "layouts"),
    ({"layouts": ["hexagon"]}, "layouts"),
    ({"lanes": [0, 2]}, "lanes"),
    ({"lane_width": [3.5, 3.0]}, "lane_width"),
    ({"lefthand": 1.5}, "lefthand"),
    ({"block_size": [1, 2]}, "block_size"),
])
def test_bad_ranges_are_named(ranges, named):
    with pytest.raises(ConfigError, match=named):
        draw_spec(0, ranges)


def _drive(net: str, metres: float = 1000.0,
           lanes: set[str] | None = None) -> tuple[float, list[str]]:
    """The scripted driver over episodes of this town until it has driven ``metres``;
    returns the distance and the reasons of episodes that ended early (``lanes``
    collects the lanes it drove on)."""
    from urbandrive.drivers import ScriptedDriver
    from urbandrive.envs.lane_follow import LaneFollowEnv

    env = LaneFollowEnv(net=net, observation="kinematics")
    driver = ScriptedDriver(env)
    distance, endings, seed = 0.0, [], 0
    try:
        while distance < metres and seed < 10:
            env.reset(seed=seed)
            driver.reset()
            done, info = False, {}
            while not done:
                _, _, terminated, truncated, info = env.step(driver.act())
                done = terminated or truncated
                if lanes is not None:
                    lanes.add(info["lane_id"])
            distance += info["distance"]
            if terminated:
                endings.append(info["reason"])
            seed += 1
    finally:
        env.close()
    return distance, endings


@pytest.mark.parametrize("layout", LAYOUTS)
def test_each_layout_builds_checks_and_drives(layout, tmp_path, monkeypatch, capsys):
    ranges = {"layouts": [layout], "sidewalks": 0.5}
    net = generate_town(11, ranges)
    assert net.is_file() and (net.parent / "spec.json").is_file()
    assert generate_town(11, ranges) == net  # cached: the same file, not rebuilt
    assert nets_main(["check", str(net)]) == 0
    capsys.readouterr()
    distance, endings = _drive(str(net))
    assert distance >= 1000.0 and not endings, (distance, endings)
    # the same seed in an empty cache gives the same bytes
    monkeypatch.setenv("URBANDRIVE_CACHE_DIR", str(tmp_path / "other-cache"))
    again = generate_town(11, ranges)
    assert again != net and again.read_bytes() == net.read_bytes()


def test_generate_cli_writes_the_town_and_its_spec(tmp_path, capsys):
    assert nets_main(["generate", "--seed", "4", "--out", str(tmp_path)]) == 0
    assert "drivable" in capsys.readouterr().out
    assert (tmp_path / "town_s4.net.xml").is_file() and (tmp_path / "town_s4.json").is_file()
    with pytest.raises(SystemExit) as refused:  # argparse: one line, exit 2
        nets_main(["generate", "--seed", "x", "--out", str(tmp_path)])
    assert refused.value.code == 2
    bad = tmp_path / "ranges.yml"
    bad.write_text("lanes: [0, 9]\n")
    assert nets_main(["generate", "--seed", "1", "--out", str(tmp_path), "--ranges",
                      str(bad)]) == 2
    assert "generator option 'lanes'" in capsys.readouterr().err


def test_left_hand_towns_drive_on_the_left():
    net = generate_town(5, {"layouts": ["grid"], "lefthand": 1.0, "curved_share": [0.0, 0.0]})
    from urbandrive.sim.network import load_network

    assert load_network(net).lefthand
    distance, endings = _drive(str(net), 500.0)
    assert distance >= 500.0 and not endings, (distance, endings)
    assert np.isfinite(distance)


def test_a_town_with_lights_signals_every_junction_of_three_streets():
    from urbandrive.sim.network import load_network

    ranges = {"layouts": ["grid"], "grid_junctions": [3, 3], "traffic_lights": 1.0,
              "curved_share": [0.0, 0.0]}
    network = load_network(generate_town(2, ranges))
    assert network.has_traffic_lights and len(network.signal_stops.lanes) >= 12
    assert not load_network(generate_town(2, {**ranges, "traffic_lights": 0.0})
                            ).has_traffic_lights


@pytest.mark.parametrize("lefthand", [0.0, 1.0])
def test_roundabouts_are_built_checked_and_driven(lefthand, capsys):
    ranges = {"layouts": ["grid"], "grid_junctions": [3, 3], "block_length": [150, 150],
              "roundabout_share": [1.0, 1.0], "lefthand": lefthand,
              "curved_share": [0.0, 0.0]}
    net = generate_town(3, ranges)
    assert net.read_text().count("<roundabout ") >= 1
    assert nets_main(["check", str(net)]) == 0
    capsys.readouterr()
    lanes: set[str] = set()
    distance, endings = _drive(str(net), lanes=lanes)
    assert distance >= 1000.0 and not endings, (distance, endings)
    assert any(lane.startswith("rb") for lane in lanes)  # it drove on a ring


def test_a_roundabout_gives_way_rather_than_signals():
    from urbandrive.sim.network import load_network

    ranges = {"layouts": ["grid"], "grid_junctions": [3, 3], "block_length": [150, 150],
              "roundabout_share": [1.0, 1.0], "traffic_lights": 1.0,
              "curved_share": [0.0, 0.0]}
    net = generate_town(3, ranges)
    network = load_network(net)
    assert net.read_text().count("<roundabout ") >= 1
    assert network.has_traffic_lights  # the junctions that are not rings
    assert not any(tls.startswith("rb") for tls in network.signal_stops.tls)
