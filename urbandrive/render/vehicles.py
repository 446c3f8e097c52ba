"""Other vehicles and pedestrians as shaded 3-D boxes in the camera, and as footprints
from above (a pedestrian is a walker's box, ``sim.sumo.PERSON_SIZE``, in a colour of
clothes).

Boxes come as rows of ``sim.sumo.NEARBY_COLUMNS`` (centre x, y [m], yaw [rad], speed,
length, width, height [m]). In the camera, each box's faces that look towards the
camera are filled, farthest vehicle first (painter's order), so nearer vehicles
cover farther ones and every vehicle covers the road behind it. Faces are clipped at
a near plane in front of the lens: nothing behind the camera is drawn.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable

import cv2
import numpy as np

from urbandrive.sim import is_person

NEAR = 0.3  # [m] near clipping plane, in front of the lens
_SHIFT = 4  # sub-pixel bits for cv2 polygon filling
_ONE = 1 << _SHIFT
PALETTE = np.array([[200, 200, 205], [40, 60, 130], [150, 30, 30], [48, 48, 54],
                    [230, 230, 225], [90, 110, 90], [190, 150, 40], [110, 110, 120]],
                   np.float64)  # car paints, RGB
CLOTHES = np.array([[60, 60, 70], [170, 40, 40], [40, 90, 160], [200, 170, 60],
                    [90, 70, 50], [220, 220, 215], [50, 120, 70]], np.float64)  # RGB
LIGHT = (0.45, 0.3, 0.84)  # towards the sun (world x, y, z), unit length
# corner k of a box: bit 0 set = back, bit 1 = right, bit 2 = top
_CORNER_SIGNS = np.array([[fx, fy, fz] for fz in (0, 1) for fy in (1, -1) for fx in (1, -1)],
                         np.float64)  # (8, 3): +1 front/left/top, -1 back/right, 0 bottom
# faces as corner indices, counter-clockwise seen from outside, and their local normals
_FACES = np.array([[4, 5, 7, 6],  # top
                   [0, 2, 6, 4],  # front
                   [1, 5, 7, 3],  # back
                   [0, 4, 5, 1],  # left
                   [2, 3, 7, 6]])  # right
_NORMALS = np.array([[0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], np.float64)


def vehicle_colour(vehicle_id: str) -> np.ndarray:
    """A paint colour (RGB, 0-255) that stays the same for a vehicle id in every process;
    a pedestrian's is a colour of clothes."""
    colours = CLOTHES if is_person(vehicle_id) else PALETTE
    return colours[zlib.crc32(vehicle_id.encode()) % len(colours)]


def box_corners_3d(boxes: np.ndarray) -> np.ndarray:
    """(N, 8, 3) world corners [m] of the boxes (rows of NEARBY_COLUMNS)."""
    x, y, yaw, length, width, height = (boxes[:, i] for i in (0, 1, 2, 4, 5, 6))
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    fwd = _CORNER_SIGNS[None, :, 0] * (length / 2)[:, None]
    left = _CORNER_SIGNS[None, :, 1] * (width / 2)[:, None]
    up = _CORNER_SIGNS[None, :, 2] * height[:, None]
    return np.stack([x[:, None] + fwd * c - left * s, y[:, None] + fwd * s + left * c, up],
                    axis=-1)


def _clip_near(points: np.ndarray) -> np.ndarray:
    """Clip a polygon (M, 3) in camera coordinates to z >= NEAR (Sutherland-Hodgman)."""
    out = []
    for i in range(len(points)):
        a, b = points[i], points[(i + 1) % len(points)]
        a_in, b_in = a[2] >= NEAR, b[2] >= NEAR
        if a_in:
            out.append(a)
        if a_in != b_in:
            t = (NEAR - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out)


class VehiclePainter:
    """Draws boxes into a camera frame, given the camera's intrinsics and extrinsics."""

    def __init__(self, intrinsics: np.ndarray, size: tuple[int, int], haze: np.ndarray,
                 fade_start: float, fade_end: float) -> None:
        self.k = intrinsics  # 3x3, pixels of the frame drawn into
        self.width, self.height = size
        self.half_fov_tan = (self.width / 2) / intrinsics[0, 0]  # tan(hfov / 2)
        self.haze = haze.astype(np.float64)
        self.fade_start, self.fade_span = fade_start, max(fade_end - fade_start, 1e-6)

    def draw(self, frame: np.ndarray, world_to_camera: np.ndarray, camera_position: np.ndarray,
             ids: tuple[str, ...], boxes: np.ndarray,
             flat: Callable[[float, str], float] | None = None) -> None:
        """Fill the visible faces of ``boxes`` into ``frame`` (in place).

        ``world_to_camera`` is 3x4 (x right, y down, z forward); ``camera_position`` is the
        lens in world coordinates [m]. Plain-float culling first: most boxes around the
        ego are behind it, beside the view or lost in the haze. ``flat``: each box is
        filled with ``flat(distance [m])`` instead, unshaded, unhazed and without
        anti-aliasing (a class id or a depth, for the semantic pass), given the box's
        distance [m] and id."""
        forward = -world_to_camera[0, 1], world_to_camera[0, 0]  # the lens's heading on
        #                                                          the ground (x, y)
        lens_x, lens_y = float(camera_position[0]), float(camera_position[1])
        shown = []
        for n, (x, y, _yaw, _speed, length, width, _height) in enumerate(boxes.tolist()):
            dx, dy = x - lens_x, y - lens_y
            radius = 0.5 * math.hypot(length, width)
            ahead = dx * forward[0] + dy * forward[1]
            side = abs(dx * forward[1] - dy * forward[0])
            distance = math.hypot(dx, dy)
            if (ahead > -radius and side - radius < max(ahead, 0.0) * self.half_fov_tan + radius
                    and distance - radius < self.fade_start + self.fade_span):
                shown.append((distance, n))
        for distance, n in sorted(shown, reverse=True):  # painter's order: far to near
            if flat is None:
                self._draw_box(frame, world_to_camera, camera_position, ids[n], boxes[n],
                               distance)
            else:
                x, y, yaw, _speed, length, width, height = boxes[n].tolist()
                self.draw_solid(frame, world_to_camera, camera_position,
                                (x, y, yaw, length, width, height), 0.0, None, distance,
                                value=flat(distance, ids[n]))

    def _draw_box(self, frame: np.ndarray, world_to_camera: np.ndarray,
                  camera_position: np.ndarray, vehicle_id: str, box: np.ndarray,
                  distance: float) -> None:
        x, y, yaw, _speed, length, width, height = box.tolist()
        self.draw_solid(frame, world_to_camera, camera_position, (x, y, yaw, length, width,
                        height), 0.0, vehicle_colour(vehicle_id), distance)

    def draw_solid(self, frame: np.ndarray, world_to_camera: np.ndarray,
                   camera_position: np.ndarray, box, base: float, colour: np.ndarray | None,
                   distance: float, lit: bool = False, value: float | None = None) -> None:
        """One box (x, y, yaw, length, width, height) from ``base`` [m] up, its visible
        faces filled in ``colour`` (RGB), shaded by the sun unless ``lit``, hazed with
        distance; with ``value``, filled with it alone (no shade, haze or anti-aliasing)."""
        x, y, yaw, length, width, height = box
        c, s = math.cos(yaw), math.sin(yaw)
        to_world = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        local = _CORNER_SIGNS * (length / 2, width / 2, height) + (0.0, 0.0, base)
        camera = local @ (world_to_camera[:, :3] @ to_world).T + (
            world_to_camera[:, :3] @ (x, y, 0.0) + world_to_camera[:, 3])
        cut = bool((camera[:, 2] < NEAR).any())
        if not cut:  # all eight corners in front of the lens: project them once
            projected = camera @ self.k.T
            pixels = projected[:, :2] / projected[:, 2:3] * _ONE
        # the lens in the box frame decides which faces look towards it
        lx, ly = camera_position[0] - x, camera_position[1] - y
        lens_x, lens_y = lx * c + ly * s, -lx * s + ly * c
        facing = (camera_position[2] > base + height, lens_x > length / 2,
                  lens_x < -length / 2, lens_y > width / 2, lens_y < -width / 2)
        if value is None:
            fade = min(max((distance - self.fade_start) / self.fade_span, 0.0), 1.0)
            paint = (1 - fade) * colour
            haze = fade * self.haze
        for face, (nx, ny, nz), visible in zip(_FACES, _NORMALS.tolist(), facing, strict=False):
            if not visible:
                continue
            polygon = self._clipped_pixels(camera[face]) if cut else pixels[face]
            if polygon is None:
                continue
            if value is not None:
                cv2.fillConvexPoly(frame, np.round(polygon).astype(np.int32),
                                   (value, value, value), cv2.LINE_8, _SHIFT)
                continue
            light = (nx * c - ny * s) * LIGHT[0] + (nx * s + ny * c) * LIGHT[1] + nz * LIGHT[2]
            shade = 1.0 if lit else 0.45 + 0.55 * max(light, 0.0)
            cv2.fillConvexPoly(frame, np.round(polygon).astype(np.int32),
                               (paint * shade + haze).tolist(), cv2.LINE_AA, _SHIFT)

    def _clipped_pixels(self, polygon: np.ndarray) -> np.ndarray | None:
        """Sub-pixel coordinates of a face (camera coordinates) cut at the near plane;
        None when nothing of it is in front of the lens."""
        polygon = _clip_near(polygon)
        if len(polygon) < 3:
            return None
        pixels = polygon @ self.k.T
        return pixels[:, :2] / pixels[:, 2:3] * _ONE


def draw_footprints(view: np.ndarray, world_to_view: np.ndarray, ids: tuple[str, ...],
                    boxes: np.ndarray) -> None:
    """Fill each box's footprint into a top-down ``view`` (in place); ``world_to_view``
    is the 2x3 affine map from world [m] to view pixels."""
    if len(ids) == 0:
        return
    footprints = box_corners_3d(boxes)[:, :4, :2]  # bottom corners, in ring order below
    for vehicle_id, corners in zip(ids, footprints, strict=False):
        ring = corners[[0, 2, 3, 1]] @ world_to_view[:, :2].T + world_to_view[:, 2]
        cv2.fillConvexPoly(view, np.round(ring * _ONE).astype(np.int32),
                           tuple(float(v) for v in vehicle_colour(vehicle_id)), cv2.LINE_AA,
                           _SHIFT)
