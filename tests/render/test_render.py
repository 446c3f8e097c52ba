"""Camera geometry on synthetic rasters: projection, horizon, vehicles, flicker."""

import math

import cv2
import numpy as np
import pytest

from urbandrive.config import DEFAULT_CONFIG
from urbandrive.render.birdseye import ROAD, WHITE, TownRaster
from urbandrive.render.camera import CameraSpec, FrontCamera
from urbandrive.render.vehicles import NEAR, box_corners_3d

PX_PER_M = 6.0


def _raster(size_m: float = 200.0) -> TownRaster:
    """A road-grey square town of ``size_m`` metres, world origin at its centre."""
    side = int(size_m * PX_PER_M)
    image = np.empty((side, side, 3), np.uint8)
    image[:] = ROAD
    return TownRaster(image, PX_PER_M, -size_m / 2, size_m / 2)


def _camera(raster: TownRaster, **overrides) -> FrontCamera:
    settings = {**DEFAULT_CONFIG["observation"]["camera"], "fade_start": 500.0,
                "fade_end": 600.0, **overrides}
    return FrontCamera(raster, CameraSpec.from_config(settings))


def _paint_square(raster: TownRaster, x: float, y: float, half: float) -> None:
    corners = np.array([[x - half, y - half], [x + half, y - half], [x + half, y + half],
                        [x - half, y + half]])
    cv2.fillPoly(raster.image, [raster.to_pixels(corners)], WHITE, cv2.LINE_AA, 4)


@pytest.mark.parametrize("ahead, left", [(10.0, 0.0), (15.0, 2.0), (8.0, -1.5)])
def test_a_ground_point_lands_on_the_predicted_pixel(ahead, left):
    raster = _raster()
    _paint_square(raster, ahead, left, 0.25)  # the ego sits at the origin facing +x
    camera = _camera(raster, supersample=4)
    plain = _camera(_raster(), supersample=4)
    weights = np.abs(camera.render(0.0, 0.0, 0.0).astype(float)
                     - plain.render(0.0, 0.0, 0.0)).mean(axis=2)  # the square alone
    rows, cols = np.indices(weights.shape)
    found = (np.sum(cols * weights) / weights.sum(), np.sum(rows * weights) / weights.sum())
    predicted = camera.project(0.0, 0.0, 0.0, np.array([[ahead, left, 0.0]]))[0]
    assert math.dist(found, predicted) < 1.0


@pytest.mark.parametrize("pitch", [0.0, 12.0, 25.0])
def test_horizon_row_matches_the_pitch(pitch):
    spec = CameraSpec.from_config({**DEFAULT_CONFIG["observation"]["camera"],
                                   "pitch_deg": pitch})
    horizon = (spec.height - 1) / 2 - spec.focal() * math.tan(math.radians(pitch))
    distance = spec.ground_distance(np.arange(spec.height, dtype=float))
    sky_rows = np.flatnonzero(~np.isfinite(distance))
    assert sky_rows.max() == math.floor(horizon)
    camera = _camera(_raster(), pitch_deg=pitch, fade_start=25.0, fade_end=70.0)
    frame = camera.render(0.0, 0.0, 0.0)
    assert frame[0, :, 2].mean() > frame[0, :, 0].mean() + 40  # blue sky at the top
    assert abs(int(frame[-1].mean()) - int(np.mean(ROAD))) < 6  # road at the bottom


def test_a_vehicle_ahead_covers_the_road_it_should():
    raster = _raster()
    camera = _camera(raster)
    box = np.array([[12.0, 0.0, 0.0, 0.0, 4.5, 1.8, 1.5]])  # 12 m ahead, facing away
    empty = camera.render(0.0, 0.0, 0.0).astype(int)
    with_car = camera.render(0.0, 0.0, 0.0, (("car",), box)).astype(int)
    changed = np.abs(with_car - empty).sum(axis=2) > 30
    rear = box_corners_3d(box)[0][[1, 3, 5, 7]]  # the four corners of the rear face
    cols, rows = camera.project(0.0, 0.0, 0.0, rear).T
    inside = changed[int(rows.min()) + 1:int(rows.max()), int(cols.min()) + 1:int(cols.max())]
    assert inside.mean() > 0.98  # the rear face hides the road behind it
    outside = changed.copy()
    outside[int(rows.min()) - 2:int(rows.max()) + 3, int(cols.min()) - 2:int(cols.max()) + 3] = 0
    assert outside.sum() == 0  # and nothing else changed (the roof is edge-on)


def test_nearer_vehicles_hide_farther_ones_and_nothing_behind_is_drawn():
    camera = _camera(_raster())
    near = np.array([12.0, 0.0, 0.0, 0.0, 4.5, 1.8, 1.5])
    far = np.array([20.0, 0.0, 0.0, 0.0, 4.5, 1.8, 3.0])  # taller, shows above the near
    behind = np.array([-8.0, 0.0, 0.0, 0.0, 4.5, 1.8, 1.5])
    alone = camera.render(0.0, 0.0, 0.0, (("near",), near[None])).astype(int)
    both = camera.render(0.0, 0.0, 0.0, (("near", "far"), np.stack([near, far])))
    swapped = camera.render(0.0, 0.0, 0.0, (("far", "near"), np.stack([far, near])))
    assert np.array_equal(both, swapped)  # painter's order, whatever the input order
    rear = box_corners_3d(near[None])[0][[1, 3, 5, 7]]
    cols, rows = camera.project(0.0, 0.0, 0.0, rear).T
    core = (slice(int(rows.min()) + 1, int(rows.max())), slice(int(cols.min()) + 1,
                                                                int(cols.max())))
    assert np.array_equal(both[core], alone[core].astype(np.uint8))
    empty = camera.render(0.0, 0.0, 0.0)
    assert np.array_equal(camera.render(0.0, 0.0, 0.0, (("b",), behind[None])), empty)
    straddling = np.array([[1.0, 0.0, 0.0, 0.0, 4.5, 1.8, 1.5]])  # around the lens
    frame = camera.render(0.0, 0.0, 0.0, (("s",), straddling))
    assert frame.shape == empty.shape and NEAR > 0  # clipped at the near plane, no error


def test_same_state_same_image_bytes():
    raster = _raster()
    _paint_square(raster, 10.0, 1.0, 0.3)
    camera = _camera(raster, fade_start=25.0, fade_end=70.0)
    box = (("car",), np.array([[15.0, 3.0, 0.4, 0.0, 4.5, 1.8, 1.5]]))
    first = camera.render(1.0, 2.0, 0.1, box)
    assert camera.render(1.0, 2.0, 0.1, box).tobytes() == first.tobytes()


def test_dashed_line_20m_ahead_is_visible_and_steady_while_driving_straight():
    """A 3 m on / 6 m off dashed line 1.75 m to the left, driven past at 30 km/h: dashes
    20 m ahead show in every frame, and the dash energy 12-40 m ahead changes smoothly
    from one step to the next (no aliasing flicker)."""
    raster = _raster(400.0)
    for start in np.arange(-150.0, 150.0, 9.0):
        line = np.array([[start, 1.75], [start + 3.0, 1.75]])
        cv2.polylines(raster.image, [raster.to_pixels(line)], False, WHITE,
                      max(1, round(0.12 * PX_PER_M)), cv2.LINE_AA, 4)
    camera = _camera(raster, fade_start=25.0, fade_end=70.0)
    plain = _camera(_raster(400.0), fade_start=25.0, fade_end=70.0)
    distance = camera.spec.ground_distance(np.arange(camera.spec.height, dtype=float))
    band = (distance > 12.0) & (distance < 40.0)
    near_20 = np.abs(distance - 20.0) < 3.0
    energy, at_20 = [], []
    for step in range(40):
        x = step * 0.833  # [m] 8.33 m/s at 0.1 s per step
        dashes = np.abs(camera.render(x, 0.0, 0.0).astype(float)
                        - plain.render(x, 0.0, 0.0)).mean(axis=2)  # the dashes alone
        energy.append(dashes[band].sum())
        at_20.append(dashes[near_20].sum())
    energy = np.array(energy)
    assert min(at_20) > 3.0  # visible at 64 x 64 in every frame
    assert energy.min() > 0.2 * energy.max()
    assert np.max(np.abs(np.diff(energy)) / energy[:-1]) < 0.75  # no frame-to-frame flicker


def test_domain_randomisation_is_seeded_per_episode_and_off_by_default(make_env):
    plain = make_env()
    first = plain.reset(seed=5)[0]
    assert np.array_equal(plain.reset(seed=5)[0], first)  # off: the same bytes
    on = {"enabled": True, "noise_std": 2.0}
    env = make_env(observation={"type": "camera", "randomize": on})
    a = env.reset(seed=5)[0]
    a_next = env.step([0.0, 0.0])[0]
    b = env.reset(seed=5)[0]
    assert np.array_equal(a, b)  # same seed, same draw
    assert not np.array_equal(a, first)  # randomised
    c = env.reset(seed=6)[0]
    assert np.abs(c.astype(int) - a.astype(int)).mean() > 1.0  # another episode, another look
    assert env.observation_space.contains(a_next)


def test_default_camera_shows_the_near_lane_below_and_the_next_junction_above():
    spec = CameraSpec.from_config(DEFAULT_CONFIG["observation"]["camera"])
    distance = spec.ground_distance(np.arange(spec.height, dtype=float))
    assert distance[spec.height // 2] < 8.0 and distance[-1] < 1.5  # lower half: 1-7 m
    lane_px_at_bottom = 3.2 * spec.focal() / distance[-1]
    assert lane_px_at_bottom > spec.width  # a 3.2 m lane fills the bottom row
    far_rows = np.flatnonzero((distance > 20.0) & (distance < 45.0))
    assert len(far_rows) >= 2  # ground 25 m ahead (3 s at 30 km/h) is in view
