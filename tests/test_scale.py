"""A city-sized net (3 km x 3 km, 960 edges) built at test time: the raster is cached on
disk, mapped by later processes, and the env stays under 1 GB."""

import json
import os
import subprocess
import sys

import pytest

from tests.netgen import grid_net

PROBE = """
import json, sys, time
from pathlib import Path
t0 = time.perf_counter()
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.render import cache
from urbandrive.sim.network import load_network
network = load_network(sys.argv[1])
t1 = time.perf_counter()
raster = cache.town_raster(network, 6.0)
t2 = time.perf_counter()
env = LaneFollowEnv(net=sys.argv[1], observation="camera", traffic={"vehicles": 50})
env.reset(seed=0)
for _ in range(300):
    obs, *_ = env.step([0.0, 0.5])
status = dict(line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines())
mapped = hasattr(raster.image, "filename")
print(json.dumps({"net_s": t1 - t0, "raster_s": t2 - t1, "mapped": mapped,
                  "raster_mb": raster.image.nbytes / 1e6,
                  "peak_rss_mb": int(status["VmHWM"].split()[0]) / 1024,
                  "rss_mb": int(status["VmRSS"].split()[0]) / 1024, "std": float(obs.std())}))
"""


@pytest.fixture(scope="module")
def city(tmp_path_factory):
    return grid_net(tmp_path_factory.mktemp("city") / "city.net.xml", "--default.lanenumber",
                    "1", "--default.junctions.radius", "8", number=16, length=200.0)


def _probe(net, cache_dir):
    env = {**os.environ, "URBANDRIVE_CACHE_DIR": str(cache_dir)}
    out = subprocess.run([sys.executable, "-c", PROBE, str(net)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_city_sized_net_is_built_once_then_mapped(city, tmp_path):
    first = _probe(city, tmp_path)
    cached = list((tmp_path / "rasters").glob("*.npy"))
    assert len(cached) == 1 and first["raster_mb"] > 900  # 3 km at 6 px/m: ~1 GB
    stamp = cached[0].stat().st_mtime_ns
    second = _probe(city, tmp_path)
    assert cached[0].stat().st_mtime_ns == stamp  # reused, not rebuilt
    assert second["mapped"] and second["std"] > 5  # and it renders the road
    assert second["peak_rss_mb"] < 1024  # the whole env process, traffic included
    assert second["raster_s"] < first["raster_s"] / 5
