"""Tiled town rasters: a town that fits one raster is not tiled (its pixels are the whole
raster's), a tiled town's pixels match the whole raster's but for anti-aliasing levels,
tiles are cached on disk whole, and a published city too large for one raster drives."""

import numpy as np
import pytest

from urbandrive.config import ConfigError, make_config
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.render.birdseye import (
    STRIP_ROWS,
    TownRaster,
    build_town_raster,
    plan_town_raster,
)
from urbandrive.render.camera import CameraSpec, FrontCamera
from urbandrive.render.tiles import TILE_PX, TiledRaster, TilePainter
from urbandrive.sim.network import NetworkError, load_network


def _drive(net: str, tiles: str, steps: int, seed: int = 3) -> tuple[np.ndarray, LaneFollowEnv]:
    """Camera frames of the scripted driver; the env is returned closed."""
    env = LaneFollowEnv(net=net, render={"tiles": tiles})
    try:
        frame, _ = env.reset(seed=seed)
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        frames = [frame]
        for _ in range(steps):
            frame, _, terminated, truncated, _ = env.step(driver.act())
            frames.append(frame)
            if terminated or truncated:
                frame, _ = env.reset()
                driver.reset()
                frames.append(frame)
    finally:
        env.close()
    return np.array(frames), env


def test_a_town_that_fits_is_one_raster_with_its_pixels():
    env = LaneFollowEnv(net="curvy")
    try:
        env.reset(seed=2)
        raster = env.town_raster()
        assert type(raster) is TownRaster  # "auto" tiles only a town too large for one
        reference = build_town_raster(env.network, raster.px_per_m)  # painted in memory
        assert np.array_equal(np.asarray(raster.image), reference.image)
        spec = CameraSpec.from_config(env.config["observation"]["camera"])
        camera = FrontCamera(reference, spec)
        for _ in range(50):
            frame, *_ = env.step([0.0, 0.5])
            assert np.array_equal(frame, camera.render(env.ego.x, env.ego.y, env.ego.yaw))
    finally:
        env.close()


def test_tiles_match_the_whole_raster_but_for_antialiasing():
    env = LaneFollowEnv(net="organic", render={"tiles": "always"})
    try:
        env.reset(seed=0)
        tiled = env.town_raster()
        assert isinstance(tiled, TiledRaster) and tiled.tile_rows * tiled.tile_cols >= 25
        whole = build_town_raster(env.network, tiled.px_per_m).image
    finally:
        env.close()
    differing = total = 0
    size = tiled.tile_px
    for row in range(tiled.tile_rows):
        for col in range(tiled.tile_cols):
            tile, half = tiled._tile(row, col)
            part = whole[row * size:(row + 1) * size, col * size:(col + 1) * size]
            diff = np.abs(tile[:part.shape[0], :part.shape[1]].astype(int)
                          - part.astype(int)).max(axis=2)
            # the whole raster's own strip seams are painted differently (RASTER_VERSION 2)
            diff[(np.arange(part.shape[0]) + row * size) % STRIP_ROWS == 0] = 0
            assert diff.max() <= 32, (row, col, diff.max())
            differing += int((diff > 0).sum())
            total += diff.size
            assert half.shape == (size // 2, size // 2, 3)
    assert differing / total < 1e-4


def test_tiles_filled_from_local_unions_match_the_whole_union():
    """A city-sized town fills its road per tile from the drivable area's pieces near
    the tile (never unioning the whole town): the tiles are the union-filled ones but
    for anti-aliasing levels where GEOS places a union's vertices slightly otherwise."""
    network = load_network("organic")
    painters = [TilePainter(plan_town_raster(network, 6.0, whole=False, local=local))
                for local in (False, True)]
    assert any(stroke.area is not None for stroke in painters[1].plan.strokes)
    assert all(stroke.area is None for stroke in painters[0].plan.strokes)
    differing = total = 0
    rows, cols = (-(-n // TILE_PX) for n in painters[0].plan.shape[:2])
    for row in range(rows):
        for col in range(cols):
            union, local = (painter.paint(row, col).astype(int) for painter in painters)
            diff = np.abs(union - local).max(axis=2)
            assert diff.max() <= 32, (row, col, diff.max())
            differing += int((diff > 0).sum())
            total += diff.size
    assert differing / total < 5e-4


def test_tiled_camera_frames_match_the_whole_raster():
    whole, _ = _drive("organic", "never", 300)
    tiled, _ = _drive("organic", "always", 300)
    assert whole.shape == tiled.shape
    # the edge columns are left out: OpenCV's warp of a source this large returns the
    # border colour for some of them (see docs/camera.md), the window's does not
    diff = np.abs(whole.astype(int) - tiled.astype(int)).max(axis=3)[:, :, 1:-1]
    assert (diff > 0).mean() < 0.01
    assert np.median(diff) == 0


def test_tiles_are_cached_on_disk_and_reused(tmp_path):
    env = LaneFollowEnv(net="arterial", render={"tiles": "always"})
    try:
        env.reset(seed=1)
        plan_raster = env.town_raster()
        folder = tmp_path / "tiles"
        first = TiledRaster(plan_raster.plan, folder)
        first.follow(env.ego.x, env.ego.y)
        assert first.tiles_painted > 0
        saved = sorted(p.name for p in folder.iterdir())
        assert saved and all(name.endswith(".zlib") for name in saved)  # no partial file
        second = TiledRaster(plan_raster.plan, folder)
        second.follow(env.ego.x, env.ego.y)
        assert second.tiles_painted == 0
        assert np.array_equal(first.image, second.image)
        assert np.array_equal(first.half, second.half)
        assert (first.origin_x, first.origin_y) == (second.origin_x, second.origin_y)
        (folder / saved[0]).write_bytes(b"not a tile")  # a damaged cache file is repainted
        third = TiledRaster(plan_raster.plan, folder)
        third.follow(env.ego.x, env.ego.y)
        assert third.tiles_painted == 1 and np.array_equal(first.image, third.image)
        # the window moves only when the ego is well out of its middle tile
        metres = first.tile_px / first.px_per_m  # [m] a tile's side
        centre_row, centre_col = first._centre
        west = first.plan.origin_x + centre_col * metres  # [m] the middle tile's west edge
        north = first.plan.origin_y - centre_row * metres
        for x in (west + 0.5, west - 0.2 * metres, west + 1.2 * metres):
            first.follow(x, north - 0.5 * metres)
        assert first.moves == 1
        first.follow(west - 0.3 * metres, north - 0.5 * metres)
        assert first.moves == 2 and first._centre == (centre_row, centre_col - 1)
    finally:
        env.close()


def test_cached_tiles_are_read_ahead_and_moves_keep_the_pixels(tmp_path):
    env = LaneFollowEnv(net="arterial", render={"tiles": "always"})  # 5 x 6 tiles
    try:
        env.reset(seed=1)
        plan = env.town_raster().plan
    finally:
        env.close()
    folder = tmp_path / "tiles"
    painter = TiledRaster(plan, folder)
    for row in range(painter.tile_rows):
        for col in range(painter.tile_cols):
            painter._tile(row, col)  # paints and caches every tile
    metres = painter.tile_px / painter.px_per_m  # [m] a tile's side

    def point(row: float, col: float) -> tuple[float, float]:  # [m] of a tile position
        return plan.origin_x + col * metres, plan.origin_y - row * metres

    reader = TiledRaster(plan, folder)
    reader.follow(*point(2.6, 1.8))  # middle tile (2, 1), nearest its east side
    ahead = {(1, 3), (2, 3), (3, 3), (4, 3)}  # beyond the east side, and the south-east corner
    assert set(reader._pending) == ahead
    for future in list(reader._pending.values()):
        future.result()
    reader.follow(*point(2.6, 2.3))  # out of the middle tile: the window moves east
    assert reader.moves == 2 and reader.tiles_painted == 0
    assert ahead <= set(reader._tiles)  # the move used the tiles read ahead
    fresh = TiledRaster(plan, None)  # paints its own, reads nothing ahead
    fresh.follow(*point(2.6, 2.3))
    assert np.array_equal(reader.image, fresh.image)
    assert np.array_equal(reader.half, fresh.half)
    assert (reader.origin_x, reader.origin_y) == (fresh.origin_x, fresh.origin_y)


def test_a_city_too_large_for_one_raster_is_tiled_and_driven():
    frames, env = _drive("wildau", "auto", 300, seed=0)
    raster = env.town_raster()
    assert isinstance(raster, TiledRaster) and raster.tile_rows >= 30
    road = (np.abs(frames.astype(int) - (78, 78, 82)).max(axis=3) < 20).mean()
    assert road > 0.1  # the ego sees its road
    with pytest.raises(NetworkError, match="render.tiles"):
        LaneFollowEnv(net="wildau", render={"tiles": "never"}).reset(seed=0)


def test_an_unknown_tiles_mode_is_named():
    with pytest.raises(ConfigError, match="render.tiles"):
        make_config({"render": {"tiles": "sometimes"}})
