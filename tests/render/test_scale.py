"""A city-sized net (3 km x 3 km, 960 edges) built at test time: the raster is cached on
disk, mapped by later processes, and the env stays under 1 GB."""

import os

import numpy as np
import pytest

from tests.netgen import grid_net
from urbandrive.diagnostics.throughput import scale_rows
from urbandrive.render import cache
from urbandrive.render.birdseye import STRIP_ROWS, TownPlan, build_town_raster
from urbandrive.sim.network import load_network


@pytest.fixture(scope="module")
def city(tmp_path_factory):
    return grid_net(tmp_path_factory.mktemp("city") / "city.net.xml", "--default.lanenumber",
                    "1", "--default.junctions.radius", "8", number=16, length=200.0)


@pytest.mark.slow  # the default run stays under 10 min on 2 cores
def test_city_sized_net_is_built_once_then_mapped(city):
    # three fresh processes sharing an empty cache (the third after the cache's pages
    first, second, cold, grid = scale_rows(city)  # are dropped), then grid's, for reference
    assert grid["start"].startswith("grid") and cold["start"].startswith("third")
    assert not first["tiled"] and not second["tiled"]  # 1 GB: one raster, not tiled
    assert first["edges"] == 960 and first["raster_mb"] > 900  # 3 km at 6 px/m: ~1 GB
    assert first["mapped"] and second["mapped"] and cold["mapped"]  # written, then mapped
    assert max(second["raster_s"], cold["raster_s"]) < first["raster_s"] / 5  # not rebuilt
    # the whole env process, 50 vehicles included; the build paints one strip at a time
    assert first["peak_rss_mb"] < 1024 and second["peak_rss_mb"] < 1024


@pytest.mark.parametrize("fallocate", [True, False])  # False: macOS, zeros are written
def test_cached_raster_is_the_in_memory_one_byte_for_byte(tmp_path, monkeypatch, fallocate):
    if not fallocate:
        monkeypatch.delattr(os, "posix_fallocate", raising=False)
    monkeypatch.setenv("URBANDRIVE_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(cache, "_IN_PROCESS", {})
    network = load_network("organic")  # 5,233 rows: three strips
    cached = cache.town_raster(network, 6.0)
    assert isinstance(cached.image, np.memmap) and not cached.image.flags.writeable
    in_memory = build_town_raster(network, 6.0)
    assert np.array_equal(np.asarray(cached.image), in_memory.image)
    assert isinstance(cached.half, np.memmap)  # the far ground's level, halved strip-wise
    assert np.array_equal(np.asarray(cached.half), in_memory.half_resolution())
    assert not list(tmp_path.rglob("*.partial"))


def test_an_interrupted_build_leaves_no_cache_file(tmp_path, monkeypatch):
    monkeypatch.setenv("URBANDRIVE_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(cache, "_IN_PROCESS", {})
    painted = []

    def paint_then_interrupt(self, rows, first_row):
        painted.append(first_row)
        if len(painted) == 2:
            raise KeyboardInterrupt  # Ctrl-C in the middle of the second strip
        original_paint(self, rows, first_row)

    original_paint = TownPlan.paint
    monkeypatch.setattr(TownPlan, "paint", paint_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        cache.town_raster(load_network("organic"), 6.0)
    assert painted == [0, STRIP_ROWS]
    assert not [p for p in tmp_path.rglob("*") if p.is_file() and p.suffix != ".lock"]


def test_an_interrupted_halving_leaves_no_cache_file(tmp_path, monkeypatch):
    """Ctrl-C while the half-resolution level is written: neither file is left."""
    monkeypatch.setenv("URBANDRIVE_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(cache, "_IN_PROCESS", {})
    halved = []

    def halve_then_interrupt(image, out=None):
        halved.append(len(image))
        if len(halved) == 2:
            raise KeyboardInterrupt
        return original_halve(image, out)

    original_halve = cache.half_resolution
    monkeypatch.setattr(cache, "half_resolution", halve_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        cache.town_raster(load_network("organic"), 6.0)
    assert len(halved) == 2
    assert not [p for p in tmp_path.rglob("*") if p.is_file() and p.suffix != ".lock"]
