"""Loading nets: bundled towns, any path, .gz, and each kind of bad input."""

import gzip
import shutil

import pytest

from tests.conftest import FIXTURES, TINY_NET
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.sim.network import NetworkError, bundled_towns, load_network


def test_at_least_four_bundled_towns():
    assert {"grid", "curvy", "arterial", "organic"} <= set(bundled_towns())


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
