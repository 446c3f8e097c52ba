"""Bring your own net: `urbandrive.nets check`, OSM import, left-hand traffic, islands."""

import json

import numpy as np
import pytest

from tests.conftest import FIXTURES, TINY_NET
from tests.netgen import lefthand_copy, plain_net
from urbandrive.cli.nets import main as nets_main
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.metrics import METRICS_VERSION
from urbandrive.sim.network import NetworkError, load_network


def test_check_reports_a_bundled_town(capsys):
    assert nets_main(["check", "grid", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["lanes"] == 80 and report["edges"] == 80
    assert report["largest_part"]["lanes"] == 80 and report["parts"] == 1
    assert report["drivable_km"] == pytest.approx(7.62, abs=0.01)
    assert report["bbox"] == [0.0, 0.0, 480.0, 480.0]
    assert report["warnings"] == []


@pytest.mark.parametrize("net, message", [
    (str(FIXTURES / "sidewalk_only.net.xml"), "no lane that vClass 'passenger' may use"),
    (str(FIXTURES / "not_a_net.xml"), "is not a SUMO network"),
    ("/no/such/file.net.xml", "SUMO network not found"),
])
def test_check_refuses_unusable_nets_like_the_env(net, message, capsys):
    assert nets_main(["check", net]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    with pytest.raises((NetworkError, FileNotFoundError), match=message):
        LaneFollowEnv(net=net)


@pytest.fixture(scope="module")
def island_net(tmp_path_factory):
    """A 2x2 loop of two-way streets, plus a one-way spur to a dead end and a separate
    two-way street that no road joins."""
    nodes = ('<node id="a" x="0" y="0"/><node id="b" x="100" y="0"/>'
             '<node id="c" x="100" y="100"/><node id="d" x="0" y="100"/>'
             '<node id="e" x="200" y="0"/>'
             '<node id="f" x="0" y="300"/><node id="g" x="100" y="300"/>')
    two_way = "".join(f'<edge id="{u}{v}" from="{u}" to="{v}" numLanes="1"/>'
                      f'<edge id="{v}{u}" from="{v}" to="{u}" numLanes="1"/>'
                      for u, v in ("ab", "bc", "cd", "da", "fg"))
    spur = '<edge id="be" from="b" to="e" numLanes="1"/>'
    return plain_net(tmp_path_factory.mktemp("island"), "island", nodes, two_way + spur)


def test_spawns_only_on_the_largest_connected_part(island_net, capsys):
    network = load_network(island_net)
    assert network.component_sizes[0] == 8 and len(network.component_sizes) > 1
    assert {network.lanes[i].edge_id for i in network.spawn_lanes} == {
        "ab", "ba", "bc", "cb", "cd", "dc", "da", "ad"}
    env = LaneFollowEnv(net=str(island_net), observation="kinematics")
    try:
        env.reset(seed=0)
        edges = set()
        for _ in range(50):
            env.reset()
            edges.add(env.lane.edge_id)
    finally:
        env.close()
    assert edges <= {"ab", "ba", "bc", "cb", "cd", "dc", "da", "ad"}
    assert nets_main(["check", str(island_net)]) == 0
    out = capsys.readouterr().out
    assert "smaller parts" in out and "episodes never start there" in out


def test_a_single_lane_net_is_refused(tmp_path):
    net = plain_net(tmp_path, "one", '<node id="a" x="0" y="0"/><node id="b" x="200" y="0"/>',
                    '<edge id="ab" from="a" to="b" numLanes="1"/>')
    with pytest.raises(NetworkError, match="no loop of drivable lanes"):
        load_network(net)


def test_huge_coordinate_offsets_work(tmp_path):
    offset = 5.0e5  # [m] like a UTM net kept in projected coordinates
    corners = {"a": (0, 0), "b": (100, 0), "c": (100, 100), "d": (0, 100)}
    nodes = "".join(f'<node id="{n}" x="{offset + x}" y="{offset + y}"/>'
                    for n, (x, y) in corners.items())
    edges = "".join(f'<edge id="{u}{v}" from="{u}" to="{v}" numLanes="1"/>'
                    f'<edge id="{v}{u}" from="{v}" to="{u}" numLanes="1"/>'
                    for u, v in ("ab", "bc", "cd", "da"))
    net = plain_net(tmp_path, "far", nodes, edges)
    env = LaneFollowEnv(net=str(net), observation="camera")
    try:
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        assert obs.std() > 5  # the road is drawn, not an empty frame
    finally:
        env.close()


@pytest.fixture(scope="module")
def lefthand_net(tmp_path_factory):
    from urbandrive.sim.network import BUNDLED_NETS_DIR

    return lefthand_copy(BUNDLED_NETS_DIR / "grid.net.xml",
                         tmp_path_factory.mktemp("left") / "left.net.xml")


def test_lefthand_net_drives_and_detects_wrong_way(lefthand_net):
    network = load_network(lefthand_net)
    assert network.lefthand
    env = LaneFollowEnv(net=str(lefthand_net), observation="kinematics")
    try:
        env.reset(seed=2)
        driver = ScriptedDriver(env, np.random.default_rng(2))
        driver.reset()
        for _ in range(1000):
            _, _, terminated, _, info = env.step(driver.act())
            assert not terminated, info["reason"]
        assert info["distance"] > 500
        # a spawn turned around faces against its lane: wrong way after the grace time
        lane_id = network.spawn_lanes[0]
        env.reset(options={"spawn": {"lane": lane_id, "heading_offset": np.pi}})
        for _ in range(30):
            _, _, terminated, _, info = env.step([0.0, 0.2])
            if terminated:
                break
        assert info["reason"] == "wrong_way"
    finally:
        env.close()


def _yellow_column(env) -> float:
    """Mean column of the yellow centre line in the lower half of the front view."""
    env.reset(seed=0, options={"spawn": {"lane": "A0A1_0", "s": 30.0}})
    frame = env.step([0.0, 0.0])[0][32:].astype(int)
    yellow = (frame[..., 0] > 140) & (frame[..., 1] > 110) & (frame[..., 2] < 90)
    assert yellow.sum() > 10
    return float(np.nonzero(yellow)[1].mean())


def test_lefthand_centre_line_is_on_the_right(lefthand_net):
    left, right = (LaneFollowEnv(net=net, observation="camera")
                   for net in (str(lefthand_net), "grid"))
    try:
        assert _yellow_column(left) > 40 and _yellow_column(right) < 24
    finally:
        left.close()
        right.close()


def _osm_file(path):
    """A 3x3 block of residential streets around (52.52 N, 13.40 E), a footway and a
    railway, as OpenStreetMap XML."""
    nodes, ways = [], []
    ids = {}
    for row in range(3):
        for col in range(3):
            node_id = 100 + row * 3 + col
            ids[row, col] = node_id
            nodes.append(f'<node id="{node_id}" lat="{52.52 + row * 0.0012:.6f}"'
                         f' lon="{13.40 + col * 0.0018:.6f}" version="1"/>')
    way_id = 1
    for row in range(3):
        refs = "".join(f'<nd ref="{ids[row, c]}"/>' for c in range(3))
        ways.append(f'<way id="{way_id}" version="1">{refs}'
                    '<tag k="highway" v="residential"/></way>')
        way_id += 1
    for col in range(3):
        refs = "".join(f'<nd ref="{ids[r, col]}"/>' for r in range(3))
        ways.append(f'<way id="{way_id}" version="1">{refs}'
                    '<tag k="highway" v="residential"/></way>')
        way_id += 1
    ways.append(f'<way id="{way_id}" version="1"><nd ref="{ids[0, 0]}"/><nd ref="{ids[1, 1]}"/>'
                '<tag k="highway" v="footway"/></way>')
    ways.append(f'<way id="{way_id + 1}" version="1"><nd ref="{ids[2, 0]}"/>'
                f'<nd ref="{ids[0, 2]}"/><tag k="railway" v="rail"/></way>')
    path.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<osm version="0.6">'
                    + "".join(nodes) + "".join(ways) + "</osm>\n")
    return path


def test_import_osm_then_drive(tmp_path, capsys):
    osm = _osm_file(tmp_path / "block.osm")
    out = tmp_path / "nets" / "block.net.xml"
    assert nets_main(["import-osm", str(osm), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    network = load_network(out)
    assert 235 < network.bounds[2] - network.bounds[0] < 265  # 2 x 0.0018 deg of longitude
    assert all(lane.drivable for lane in network.lanes.values())
    assert not list(out.parent.glob("*.partial*"))
    env = LaneFollowEnv(net=str(out), observation="camera")
    try:
        obs, _ = env.reset(seed=0)
        for _ in range(50):
            obs, _, terminated, _, _ = env.step([0.0, 0.3])
            assert not terminated
    finally:
        env.close()


def test_import_osm_bad_input(tmp_path, capsys):
    assert nets_main(["import-osm", str(tmp_path / "missing.osm"), "--out",
                      str(tmp_path / "x.net.xml")]) == 2
    assert "OSM file not found" in capsys.readouterr().err
    bad = tmp_path / "bad.osm"
    bad.write_text("<osm><way id='1'></osm>")
    assert nets_main(["import-osm", str(bad), "--out", str(tmp_path / "y.net.xml")]) == 2
    assert "netconvert could not convert" in capsys.readouterr().err
    assert not (tmp_path / "y.net.xml").exists()


def test_tiny_fixture_has_one_part():
    assert load_network(TINY_NET).component_sizes == [24]


def test_the_end_of_a_dead_end_lane_is_an_arrival(island_net):
    network = load_network(island_net)
    # the spur ends with no way on; the lone street fg only turns back at either end
    assert network.dead_end_lanes == {"be_0", "fg_0", "gf_0"}
    env = LaneFollowEnv(net=str(island_net), observation="kinematics")
    try:
        env.reset(seed=0, options={"spawn": {"lane": "be_0", "s": 20.0}})
        for _ in range(400):
            _, _, terminated, truncated, info = env.step(np.array([0.0, 0.4], np.float32))
            if terminated or truncated:
                break
        assert truncated and not terminated and info["reason"] == "arrived", info["reason"]
        assert info["success"] is True  # the road ended, not the driver (under 100 m covered)
    finally:
        env.close()


def test_the_scripted_driver_arrives_at_a_dead_end_instead_of_raising(island_net):
    from urbandrive.agents.evaluation import evaluate_scripted
    from urbandrive.metrics import summarize

    records = evaluate_scripted(str(island_net), 12, 0)  # netconvert's tight junctions
    summary = summarize(records)  # end other episodes too; none may raise
    assert len(records) == 12 and summary["metrics_version"] == METRICS_VERSION
    assert summary["arrivals"] >= 1


def test_the_bundled_towns_have_no_dead_end_lanes():
    """So metrics versions 3 and 4 (arrivals at dead ends) agree on them, which lets
    studies/paper_profiles.yml reuse the paper study's version-3 pixel evaluations."""
    from urbandrive.sim.network import bundled_towns

    for town in bundled_towns():
        assert load_network(town).dead_end_lanes == set(), town
