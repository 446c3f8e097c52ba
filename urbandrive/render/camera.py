"""Front-view pinhole camera: the town raster projected through the ground homography.

The ground plane z = 0 maps to the image by a 3x3 homography, so the ground rows are
looked up in the town raster with ``cv2.warpPerspective``: one warp per distance band
(see GROUND_BANDS), each supersampled as finely as its pixels need and averaged down.
Rows at or above the horizon show sky; they are never warped, so nothing behind the
camera can leak into the frame. Far ground fades into haze.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from urbandrive.render.birdseye import GRASS, TownRaster
from urbandrive.render.signals import Signals, draw_signals
from urbandrive.render.vehicles import VehiclePainter

SKY_TOP = np.array([92, 140, 205], np.float32)
SKY_HORIZON = np.array([178, 198, 220], np.float32)
HAZE = np.array([150, 170, 160], np.float32)
# Ground bands, far to near: (ground beyond this distance [m], supersampling across and
# in depth as multiples of observation.camera.supersample, raster level: 0 full, 1 half
# resolution). Far pixels squeeze metres of road into one row, so there a thin dash
# falls between samples and flickers unless depth is sampled 3x finer, from the half-
# resolution raster, whose samples touch a quarter of the memory (the step's raster
# reads are cache misses) at the same flicker; near pixels cover centimetres and need
# no extra samples.
GROUND_BANDS = ((12.0, (1.0, 3.0), 1), (5.0, (1.0, 1.0), 0), (0.0, (0.5, 0.5), 0))
_TO_HALF = np.array([[0.5, 0.0, -0.25], [0.0, 0.5, -0.25], [0.0, 0.0, 1.0]])  # level 0 -> 1


@dataclass(frozen=True)
class CameraSpec:
    """Camera settings; see ``observation.camera`` in the config."""

    width: int  # [px]
    height: int  # [px]
    hfov_deg: float  # [deg]
    mount_height: float  # [m]
    pitch_deg: float  # [deg] downwards
    offset_x: float  # [m] forward of the vehicle centre
    offset_y: float  # [m] left of the vehicle centre
    supersample: int
    fade_start: float  # [m]
    fade_end: float  # [m]

    @classmethod
    def from_config(cls, camera: dict) -> CameraSpec:
        return cls(**{key: camera[key] for key in cls.__dataclass_fields__})

    def focal(self, scale: int = 1) -> float:
        """Focal length [px] at ``scale`` times the output size."""
        return (self.width * scale / 2) / math.tan(math.radians(self.hfov_deg) / 2)

    def intrinsics(self, scale: int = 1) -> np.ndarray:
        f = self.focal(scale)
        return np.array([[f, 0.0, (self.width * scale - 1) / 2],
                         [0.0, f, (self.height * scale - 1) / 2],
                         [0.0, 0.0, 1.0]])

    def mount(self) -> tuple[np.ndarray, np.ndarray]:
        """Rotation from the vehicle frame (x forward, y left, z up) to camera axes (x right,
        y down, z forward), and the lens position in the vehicle frame [m]."""
        forward, left, up = np.eye(3)
        pitch = math.radians(self.pitch_deg)
        cp, sp = math.cos(pitch), math.sin(pitch)
        rotation = np.stack([-left, -sp * forward - cp * up, cp * forward - sp * up])
        return rotation, np.array([self.offset_x, self.offset_y, self.mount_height])

    def ground_to_image(self) -> np.ndarray:
        """3x3 homography: ground point in the vehicle frame (x forward, y left) [m] ->
        output image pixel. Constant for a camera rigidly mounted on the car."""
        rotation, centre = self.mount()
        translation = -rotation @ centre
        return self.intrinsics() @ np.column_stack([rotation[:, 0], rotation[:, 1],
                                                    translation])

    def ground_distance(self, rows: np.ndarray, scale: int = 1) -> np.ndarray:
        """Forward ground distance [m] seen by each image row; inf at or above the horizon."""
        f, cy = self.focal(scale), (self.height * scale - 1) / 2
        pitch = math.radians(self.pitch_deg)
        below = pitch + np.arctan((rows - cy) / f)  # ray angle below the horizontal
        with np.errstate(divide="ignore"):
            distance = self.mount_height / np.tan(below)
        return np.where(below > 1e-6, distance, np.inf)


class FrontCamera:
    """Renders the ego's front view from a :class:`TownRaster`."""

    def __init__(self, raster: TownRaster, spec: CameraSpec) -> None:
        self.raster = raster
        self.spec = spec
        self.k = spec.supersample
        self._pitch = math.radians(spec.pitch_deg)
        self._first_ground_row, self._gain, self._bias = self._sky_and_haze()
        self._blend_rows = self._rows_to_blend()
        self._sky = self._bias[: self._first_ground_row].astype(np.uint8)
        self._bands = self._ground_bands()
        self._band_to_vehicle = np.array([band[2] for band in self._bands]).reshape(-1, 3, 3)
        self._samples = [None if size == (spec.width, rows.stop - rows.start)
                         else np.empty((size[1], size[0], 3), np.uint8)
                         for rows, size, _, _ in self._bands]  # reused supersampled warps
        self._sources = [raster.half_resolution() if level else raster.image
                         for *_, level in self._bands]
        rows = self._blend_rows
        self._haze_gain = np.ascontiguousarray(np.broadcast_to(
            self._gain[rows, None, None], (rows.stop - rows.start, spec.width, 3)))
        self._haze_bias = self._bias[rows]
        self._rotation, self._lens = self.spec.mount()
        self._painter = VehiclePainter(spec.intrinsics(), (spec.width, spec.height), HAZE,
                                       spec.fade_start, spec.fade_end)

    def _ground_bands(self) -> list[tuple[slice, tuple[int, int], np.ndarray, int]]:
        """The ground rows split in bands by distance, each sampled as finely as its
        pixels need: (output rows, (width, height) of the warp, warp pixel -> vehicle
        frame ground, raster level). See GROUND_BANDS."""
        spec, first = self.spec, self._first_ground_row
        distance = spec.ground_distance(np.arange(spec.height) + 0.5)  # lower pixel edge
        output_to_vehicle = np.linalg.inv(self.spec.ground_to_image())
        bands, start = [], first
        for beyond, (fx, fy), level in GROUND_BANDS:
            stop = int(np.clip(np.argmax(distance < beyond) if (distance < beyond).any()
                               else spec.height, start, spec.height))
            if beyond <= 0:
                stop = spec.height
            if stop > start:
                kx, ky = max(round(self.k * fx), 1), max(round(self.k * fy), 1)
                band_to_output = np.array([[1 / kx, 0.0, 0.5 / kx - 0.5],
                                           [0.0, 1 / ky, start + 0.5 / ky - 0.5],
                                           [0.0, 0.0, 1.0]])  # sample centres -> output
                bands.append((slice(start, stop), (spec.width * kx, (stop - start) * ky),
                              output_to_vehicle @ band_to_output, level))
            start = stop
        return bands

    def _sky_and_haze(self) -> tuple[int, np.ndarray, np.ndarray]:
        """Per output row: ground gain and a constant (sky + haze) image, and the first row
        that holds any ground. ``frame = ground * gain + bias``."""
        spec, k = self.spec, self.k
        sub_rows = np.arange(spec.height * k, dtype=np.float64)
        distance = spec.ground_distance(sub_rows, k).reshape(spec.height, k)
        is_sky = ~np.isfinite(distance)
        span = max(spec.fade_end - spec.fade_start, 1e-6)
        fade = np.clip((np.where(is_sky, spec.fade_end, distance) - spec.fade_start) / span, 0, 1)
        ground_share = np.where(is_sky, 0.0, 1.0 - fade).mean(axis=1)  # (H,)
        haze_share = np.where(is_sky, 0.0, fade).mean(axis=1)
        sky_share = is_sky.mean(axis=1)
        sky_colour = self._sky_gradient()
        bias = haze_share[:, None, None] * HAZE + sky_share[:, None, None] * sky_colour
        bias = np.ascontiguousarray(np.broadcast_to(bias, (spec.height, spec.width, 3)),
                                    np.float32)  # (a strided sky copies 20x slower)
        first_ground = int(np.argmax(sky_share < 1.0)) if (sky_share < 1.0).any() \
            else spec.height
        return first_ground, ground_share.astype(np.float32), bias

    def _sky_gradient(self) -> np.ndarray:
        """(H, 1, 3) sky colour per row, from the top of the frame to the horizon."""
        spec = self.spec
        horizon = (spec.height - 1) / 2 - spec.focal() * math.tan(self._pitch)
        t = np.clip(np.arange(spec.height) / max(horizon, 1.0), 0.0, 1.0)[:, None, None]
        return (1 - t) * SKY_TOP + t * SKY_HORIZON

    def _rows_to_blend(self) -> slice:
        """The ground rows whose pixels are not plain raster samples (haze or sky share)."""
        plain = (self._gain >= 1.0 - 1e-6) & (self._bias.max(axis=(1, 2)) < 1e-6)
        last = self.spec.height - int(np.argmin(plain[::-1])) if not plain.all() else 0
        return slice(self._first_ground_row, max(last, self._first_ground_row))

    def world_to_camera(self, x: float, y: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """3x4 map from world points [m] to camera coordinates (x right, y down, z forward)
        [m] for the vehicle centre (x, y) and yaw, and the lens position in the world."""
        rotation, centre = self._rotation, self._lens
        c, s = math.cos(yaw), math.sin(yaw)
        world_to_vehicle = np.array([[c, s, 0.0, -c * x - s * y - centre[0]],
                                     [-s, c, 0.0, s * x - c * y - centre[1]],
                                     [0.0, 0.0, 1.0, -centre[2]]])  # lens at the origin
        lens = np.array([x + centre[0] * c - centre[1] * s, y + centre[0] * s + centre[1] * c,
                         centre[2]])
        return rotation @ world_to_vehicle, lens

    def project(self, x: float, y: float, yaw: float, points: np.ndarray) -> np.ndarray:
        """(M, 2) output pixel coordinates (col, row) of world points (M, 3) [m]; points
        behind the lens come out as nan."""
        matrix, _ = self.world_to_camera(x, y, yaw)
        camera = np.asarray(points, np.float64) @ matrix[:, :3].T + matrix[:, 3]
        pixels = camera @ self.spec.intrinsics().T
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = pixels[:, :2] / pixels[:, 2:3]
        return np.where(camera[:, 2:3] > 0, uv, np.nan)

    def homography(self, x: float, y: float, yaw: float) -> np.ndarray:
        """3x3 homography: raster pixel -> output image pixel, for the ego pose."""
        to_vehicle = np.linalg.inv(self.spec.ground_to_image())
        return np.linalg.inv(self._vehicle_to_raster(x, y, yaw) @ to_vehicle)

    def _vehicle_to_raster(self, x: float, y: float, yaw: float,
                           raster: TownRaster | None = None) -> np.ndarray:
        """3x3 map from the vehicle frame's ground [m] to the pixels of ``raster`` (default:
        the camera's own; the semantic pass samples a class raster of the same town)."""
        raster = raster or self.raster
        c, s, k = math.cos(yaw), math.sin(yaw), raster.px_per_m
        ox, oy = raster.origin_x, raster.origin_y
        # vehicle frame -> world -> raster pixel, as one affine matrix
        vehicle_to_raster = np.array([[k * c, -k * s, k * (x - ox)],
                                      [-k * s, -k * c, k * (oy - y)],
                                      [0.0, 0.0, 1.0]])
        return vehicle_to_raster

    def render(self, x: float, y: float, yaw: float,
               vehicles: tuple[tuple[str, ...], np.ndarray] | None = None,
               signals: Signals | None = None) -> np.ndarray:
        """(H, W, 3) uint8 RGB front view for the vehicle centre (x, y) [m] and yaw [rad],
        with other ``vehicles`` (ids, boxes as rows of ``sim.sumo.NEARBY_COLUMNS``) and the
        traffic ``signals`` near the ego (posts and lamps, drawn before the vehicles)."""
        spec = self.spec
        self.raster.follow(x, y)  # a tiled town's window (a no-op for a whole raster)
        frame = np.empty((spec.height, spec.width, 3), np.uint8)
        frame[: self._first_ground_row] = self._sky
        if self._bands:
            band_to_raster = self._vehicle_to_raster(x, y, yaw) @ self._band_to_vehicle
            for (rows, size, _, level), to_raster, samples, source in zip(
                    self._bands, band_to_raster, self._samples, self._sources, strict=True):
                out = frame[rows]  # a contiguous view: OpenCV writes straight into it
                cv2.warpPerspective(source, _TO_HALF @ to_raster if level else to_raster, size,
                                    samples if samples is not None else out,
                                    flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=GRASS)
                if samples is not None:
                    cv2.resize(samples, (spec.width, rows.stop - rows.start), out,
                               interpolation=cv2.INTER_AREA)
            self._apply_haze(frame)
        draw_lights = signals is not None and len(signals)
        draw_vehicles = vehicles is not None and len(vehicles[0])
        if draw_lights or draw_vehicles:
            matrix, lens = self.world_to_camera(x, y, yaw)
            if draw_lights:
                draw_signals(frame, self._painter, matrix, lens, signals)
            if draw_vehicles:
                self._painter.draw(frame, matrix, lens, *vehicles)
        return frame

    def _apply_haze(self, frame: np.ndarray) -> None:
        rows = self._blend_rows
        if rows.stop > rows.start:
            part = frame[rows]
            cv2.add(cv2.multiply(part, self._haze_gain, dtype=cv2.CV_32F), self._haze_bias,
                    part, dtype=cv2.CV_8U)  # rounds and saturates to 0..255
