"""Loading nets: bundled towns, any path, .gz, and each kind of bad input."""

import gzip
import math
import shutil

import numpy as np
import pytest
from shapely.geometry import Polygon

from tests.conftest import FIXTURES, TINY_NET
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.sim.network import NetworkError, bundled_towns, load_network


def test_at_least_four_bundled_towns():
    assert {"grid", "curvy", "arterial", "organic"} <= set(bundled_towns())


def test_the_lights_town_has_lights_at_its_four_way_junctions():
    lights, grid = load_network("lights"), load_network("grid")
    signalised = {move.junction for moves in lights.outgoing.values() for move in moves
                  if move.tls}
    assert signalised == {f"{c}{r}" for c in "BCD" for r in "123"}
    assert len(lights.signal_stops.lanes) == 9 * 4  # one lane in from each of four sides
    assert not grid.has_traffic_lights and lights.drivable_km == grid.drivable_km


@pytest.mark.parametrize("town", bundled_towns())
def test_bundled_town_has_drivable_lanes_and_connections(town):
    network = load_network(town)
    assert network.drivable_km > 1.0
    assert network.spawn_lanes
    normal = [i for i in network.outgoing if not network.lanes[i].internal]
    assert sum(bool(network.outgoing[i]) for i in normal) > 0.8 * len(normal)
    assert network.drivable_area.area > 0


def test_gzipped_net_loads_and_drives(tmp_path):
    path = tmp_path / "tiny.net.xml.gz"
    with TINY_NET.open("rb") as src, gzip.open(path, "wb") as dst:
        shutil.copyfileobj(src, dst)
    env = LaneFollowEnv(net=str(path), observation="kinematics")
    try:
        env.reset(seed=0)
        _, _, terminated, _, _ = env.step([0.0, 0.5])
        assert not terminated
    finally:
        env.close()


def test_missing_file():
    with pytest.raises(FileNotFoundError, match="SUMO network not found: 'nowhere.net.xml'"):
        load_network("nowhere.net.xml")


def test_unknown_town_name_lists_bundled():
    with pytest.raises(FileNotFoundError, match="grid"):
        load_network("atlantis")


def test_not_a_net():
    with pytest.raises(NetworkError, match="root element is <routes>"):
        load_network(FIXTURES / "not_a_net.xml")


def test_no_drivable_lane():
    with pytest.raises(NetworkError, match="no lane that vClass 'passenger' may use"):
        load_network(FIXTURES / "sidewalk_only.net.xml")


@pytest.mark.parametrize("content", [b"", b"<net version='1.20'><edge id='a'", b"garbage"])
def test_empty_or_truncated_xml(tmp_path, content):
    path = tmp_path / "broken.net.xml"
    path.write_bytes(content)
    with pytest.raises(NetworkError, match="not a readable SUMO network|is empty|could not"):
        load_network(path)


def test_truncated_gz(tmp_path):
    path = tmp_path / "cut.net.xml.gz"
    data = gzip.compress(TINY_NET.read_bytes())
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(NetworkError):
        load_network(path)


def test_errors_are_value_errors():
    assert issubclass(NetworkError, ValueError)


@pytest.mark.parametrize("town, least_held", [("grid", 150), ("organic", 50)])
def test_lane_fast_footprint_test_never_accepts_a_box_off_the_drivable_area(town, least_held):
    """The step's shortcut (``Lane.surely_holds``) is conservative against the exact
    polygon test, and still takes a fair share of these noisy boxes, even on organic's
    curves (shapes of 1-3 m segments)."""
    network = load_network(town)
    area = network.drivable_area
    rng = np.random.default_rng(0)
    lanes = list(network.lanes.values())
    held = 0
    for _ in range(2000):
        lane = lanes[rng.integers(len(lanes))]
        s = rng.uniform(0.0, lane.length)
        x, y, heading = lane.pose_at(s)
        left = rng.normal(0.0, 0.8)  # [m]
        x, y = x - left * math.sin(heading), y + left * math.cos(heading)
        box = (x, y, heading + rng.normal(0.0, 0.3), 4.5, 1.8)
        if lane.surely_holds(box, s):
            held += 1
            assert area.contains(_box_polygon(box)), (lane.id, box)
    assert held >= least_held


def _box_polygon(box):
    x, y, yaw, length, width = box
    c, s = math.cos(yaw), math.sin(yaw)
    return Polygon([(x + dx * c - dy * s, y + dx * s + dy * c)
                    for dx, dy in ((length / 2, width / 2), (length / 2, -width / 2),
                                   (-length / 2, -width / 2), (-length / 2, width / 2))])


@pytest.mark.parametrize("town", ["organic", "bologna_pasubio"])
def test_the_local_drivable_area_answers_as_the_whole_union(town):
    """A city-sized town never unions its whole drivable area: ``LocalArea`` unions the
    pieces near each tested footprint. On noisy footprints around the lanes (about a
    third of them off the road) it agrees with the whole union every time."""
    network = load_network(town)
    whole, local = (network.prepared_area(0.25, local=flag) for flag in (False, True))
    rng = np.random.default_rng(1)
    lanes = list(network.lanes.values())
    inside = 0
    for _ in range(1500):
        lane = lanes[rng.integers(len(lanes))]
        x, y, heading = lane.pose_at(rng.uniform(0.0, lane.length))
        box = (x + rng.normal(0.0, 2.0), y + rng.normal(0.0, 2.0),
               heading + rng.normal(0.0, 0.5), 4.5, 1.8)
        footprint = _box_polygon(box)
        assert local.contains(footprint) == whole.contains(footprint), box
        inside += whole.contains(footprint)
    assert 500 < inside < 1400  # both answers were tested often
