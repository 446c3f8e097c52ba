"""A city-sized net (3 km x 3 km, 960 edges) built at test time: the raster is cached on
disk, mapped by later processes, and the env stays under 1 GB."""

import pytest

from tests.netgen import grid_net
from urbandrive.bench import scale_rows


@pytest.fixture(scope="module")
def city(tmp_path_factory):
    return grid_net(tmp_path_factory.mktemp("city") / "city.net.xml", "--default.lanenumber",
                    "1", "--default.junctions.radius", "8", number=16, length=200.0)


def test_city_sized_net_is_built_once_then_mapped(city):
    first, second = scale_rows(city)  # two fresh processes sharing an empty cache
    assert first["edges"] == 960 and first["raster_mb"] > 900  # 3 km at 6 px/m: ~1 GB
    assert first["mapped"] and second["mapped"]  # written, then memory-mapped
    assert second["raster_s"] < first["raster_s"] / 5  # reused, not rebuilt
    assert second["peak_rss_mb"] < 1024  # the whole env process, 50 vehicles included
