"""The semantic pass: a class image and a depth image aligned pixel for pixel with the
front camera's frame, as CARLA's segmentation and depth cameras give them. Drawn only
when asked (the ``semantic`` observation, frame datasets with ``--semantic``).

**Classes** (:data:`CLASSES`, the value of each pixel is its index): the ground comes
from a class raster of the town, painted from the same plan as the town raster
(terrain, road, sidewalk, marking) without anti-aliasing and sampled at each pixel
centre (nearest sample, no supersampling); on top of that, projected from the net's
geometry, the junction areas (over road), the pedestrian crossings and the signal stop
lines (over road and markings); then the
signal posts and lamp heads (lit heads by state, posts and heads seen from behind as
``pole``) and the other vehicles and pedestrians, in the same painter's order as the
frame. Ground
beyond the camera's haze (``fade_end``) and the sky are ``void``.

**Depth** [m, float32]: the flat-ground forward distance of each ground pixel (from the
lens, along the ego's heading), a vehicle's pixels the distance to its centre, capped at
``DEPTH_MAX``; the sky is ``DEPTH_MAX``. Signal posts keep the ground's depth.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import cv2
import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from urbandrive.render.birdseye import (
    ROAD,
    SIDEWALK,
    STRIP_ROWS,
    WHITE,
    YELLOW,
    TownPlan,
    TownRaster,
    fits_one_raster,
    plan_town_raster,
)
from urbandrive.render.camera import FrontCamera
from urbandrive.render.signals import (
    SIGNAL_GREEN,
    SIGNAL_OFF,
    SIGNAL_RED,
    SIGNAL_YELLOW,
    STOP_LINE_WIDTH,
    Signals,
    draw_signals,
)
from urbandrive.render.tiles import TiledRaster
from urbandrive.render.vehicles import NEAR
from urbandrive.sim import is_person
from urbandrive.sim.network import Network

CLASSES = ("void", "terrain", "road", "junction", "marking", "stop_line", "sidewalk",
           "crossing", "vehicle", "pole", "lamp_red", "lamp_amber", "lamp_green",
           "pedestrian")
CLASS_ID = {name: index for index, name in enumerate(CLASSES)}
DEPTH_MAX = 100.0  # [m]
SIGNAL_CLASSES = {"post": CLASS_ID["pole"], "dark": CLASS_ID["pole"],
                  SIGNAL_OFF: CLASS_ID["pole"], SIGNAL_RED: CLASS_ID["lamp_red"],
                  SIGNAL_YELLOW: CLASS_ID["lamp_amber"], SIGNAL_GREEN: CLASS_ID["lamp_green"]}
RASTER_CLASSES = ((ROAD, "road"), (SIDEWALK, "sidewalk"), (WHITE, "marking"),
                  (YELLOW, "marking"))  # the town raster's stroke colours
_SHIFT = 4  # sub-pixel bits for cv2 polygon filling


def plan_class_raster(network: Network, px_per_m: float) -> TownPlan:
    """The town raster's plan with each stroke's colour replaced by its class id (in
    all three channels), terrain as the background and no anti-aliasing."""
    whole = fits_one_raster(network, px_per_m)
    plan = plan_town_raster(network, px_per_m, whole=whole)
    ids = {tuple(colour): CLASS_ID[name] for colour, name in RASTER_CLASSES}
    strokes = tuple(dataclasses.replace(stroke, color=(ids[stroke.color],) * 3)
                    for stroke in plan.strokes)
    terrain = CLASS_ID["terrain"]
    return dataclasses.replace(plan, strokes=strokes, background=(terrain,) * 3,
                               line_type=cv2.LINE_8)


@functools.lru_cache(maxsize=2)
def class_raster(network: Network, px_per_m: float) -> TownRaster:
    """The town's class raster (made once per net object in a process): one (H, W)
    image of class ids, or for a town too large for one raster a window of tiles
    painted around the ego (three equal channels)."""
    plan = plan_class_raster(network, px_per_m)
    if not fits_one_raster(network, px_per_m):
        return TiledRaster(plan, None)
    image = np.empty(plan.shape[:2], np.uint8)
    for start in range(0, plan.shape[0], STRIP_ROWS):
        strip = np.empty((min(STRIP_ROWS, plan.shape[0] - start), plan.shape[1], 3), np.uint8)
        plan.paint(strip, start)
        image[start:start + len(strip)] = strip[..., 0]
    return TownRaster(image, px_per_m, plan.origin_x, plan.origin_y)


class SemanticCamera:
    """The class and depth images of a :class:`FrontCamera`'s view (module docstring)."""

    def __init__(self, camera: FrontCamera, network: Network) -> None:
        self.camera = camera
        spec = camera.spec
        distance = spec.ground_distance(np.arange(spec.height, dtype=np.float64))
        ground = np.isfinite(distance) & (distance <= spec.fade_end)
        self._first = int(np.argmax(ground)) if ground.any() else spec.height
        self._row_depth = np.minimum(np.where(np.isfinite(distance), distance, DEPTH_MAX),
                                     DEPTH_MAX).astype(np.float32)
        self._ground_rows = ground
        self._image_from_vehicle = camera.spec.ground_to_image()  # ground [m] -> pixel
        self._image_to_vehicle = np.linalg.inv(self._image_from_vehicle)
        self._near = max(nearest_ground(camera) - 1.0, NEAR)  # [m] the view's near edge
        self.raster = class_raster(network, camera.raster.px_per_m)
        self._areas = _ground_areas(network)
        self._reach = spec.fade_end  # [m] the farthest ground drawn
        self._half_fov_tan = math.tan(math.radians(spec.hfov_deg) / 2)

    def render(self, x: float, y: float, yaw: float,
               vehicles: tuple[tuple[str, ...], np.ndarray] | None = None,
               signals: Signals | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(H, W) uint8 classes and (H, W) float32 depth [m] for the vehicle centre (x, y)
        [m] and ``yaw`` [rad], with the same ``vehicles`` and ``signals`` as the frame."""
        camera, spec = self.camera, self.camera.spec
        classes = np.zeros((spec.height, spec.width), np.uint8)
        depth = np.empty((spec.height, spec.width), np.float32)
        depth[:] = self._row_depth[:, None]
        first = self._first
        if first < spec.height:
            raster = self.raster
            raster.follow(x, y)
            to_raster = camera._vehicle_to_raster(x, y, yaw, raster) @ self._image_to_vehicle @ \
                np.array([[1.0, 0.0, 0.0], [0.0, 1.0, first], [0.0, 0.0, 1.0]])
            ground = cv2.warpPerspective(raster.image, to_raster,
                                         (spec.width, spec.height - first),
                                         flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                                         borderMode=cv2.BORDER_CONSTANT,
                                         borderValue=(CLASS_ID["terrain"],) * 3)
            classes[first:] = ground[..., 0] if ground.ndim == 3 else ground
            classes[~self._ground_rows] = CLASS_ID["void"]
            self._overlay_areas(classes, x, y, yaw, signals)
        draw_lights = signals is not None and len(signals)
        draw_vehicles = vehicles is not None and len(vehicles[0])
        if draw_lights or draw_vehicles:
            matrix, lens = camera.world_to_camera(x, y, yaw)
            painter = camera._painter
            if draw_lights:
                draw_signals(classes, painter, matrix, lens, signals, SIGNAL_CLASSES)
            if draw_vehicles:
                vehicle, person = float(CLASS_ID["vehicle"]), float(CLASS_ID["pedestrian"])
                painter.draw(classes, matrix, lens, *vehicles,
                             flat=lambda _d, i: person if is_person(i) else vehicle)
                painter.draw(depth, matrix, lens, *vehicles,
                             flat=lambda d, _i: min(d, DEPTH_MAX))
        return classes, depth

    def _overlay_areas(self, classes: np.ndarray, x: float, y: float, yaw: float,
                       signals: Signals | None) -> None:
        """Junctions over road, crossings and stop lines over road and markings."""
        view = self._view(x, y, yaw)
        areas = self._areas
        under = {"junction": (CLASS_ID["road"],),
                 "crossing": (CLASS_ID["road"], CLASS_ID["marking"]),
                 "stop_line": (CLASS_ID["road"], CLASS_ID["marking"])}
        shapes: dict[str, list] = {"junction": [], "crossing": []}
        for index in areas.tree.query(view):
            shapes[areas.kinds[index]].append(areas.tree.geometries[index])
        if signals is not None and len(signals):
            shapes["stop_line"] = [LineString([(a, b), (c, d)]).buffer(
                STOP_LINE_WIDTH / 2, cap_style="flat")
                for a, b, c, d in signals.lines.tolist()]
        world_to_image = self._image_from_vehicle @ _world_to_vehicle(x, y, yaw)
        for kind in ("junction", "crossing", "stop_line"):
            rings = [ring for shape in shapes.get(kind, ())
                     for ring in _image_rings(shape.intersection(view), world_to_image)]
            if not rings:
                continue
            mask = np.zeros_like(classes)
            cv2.fillPoly(mask, rings, 1, cv2.LINE_8, _SHIFT)
            paint = mask.astype(bool) & np.isin(classes, under[kind])
            classes[paint] = CLASS_ID[kind]

    def _view(self, x: float, y: float, yaw: float) -> Polygon:
        """The ground the camera sees, as a world polygon (the view's trapezoid from the
        near plane to ``fade_end``, a metre wider each side)."""
        spec, far = self.camera.spec, self._reach
        near = self._near
        spread = self._half_fov_tan
        corners = [(near, -near * spread - 1), (far, -far * spread - 1),
                   (far, far * spread + 1), (near, near * spread + 1)]
        c, s = math.cos(yaw), math.sin(yaw)
        ox, oy = spec.offset_x, spec.offset_y
        return Polygon([(x + (f + ox) * c - (left + oy) * s, y + (f + ox) * s + (left + oy) * c)
                        for f, left in corners])


def nearest_ground(camera: FrontCamera) -> float:
    """[m] ahead of the lens, the ground the camera's bottom row sees."""
    spec = camera.spec
    nearest = spec.ground_distance(np.array([spec.height - 1.0]))[0]
    return float(nearest) if np.isfinite(nearest) else 0.0


class _Areas:
    """The junction areas and pedestrian crossings of a net, in one search tree."""

    def __init__(self, network: Network) -> None:
        shapes, kinds = [], []
        for points in network.junction_shapes:
            if len(points) >= 3:
                shapes.append(Polygon(points).buffer(0))
                kinds.append("junction")
        for crossing in network.crossings:
            shapes.append(LineString(crossing.shape).buffer(crossing.width / 2,
                                                            cap_style="flat"))
            kinds.append("crossing")
        self.tree = shapely.STRtree(shapes)
        self.kinds = kinds


@functools.lru_cache(maxsize=4)
def _ground_areas(network: Network) -> _Areas:
    """The net's :class:`_Areas`, made once per net object (nets hash by identity)."""
    return _Areas(network)


def _world_to_vehicle(x: float, y: float, yaw: float) -> np.ndarray:
    """3x3: world ground (x, y, 1) [m] -> the vehicle frame's ground (forward, left, 1)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, s, -c * x - s * y], [-s, c, s * x - c * y], [0.0, 0.0, 1.0]])


def _image_rings(shape, world_to_image: np.ndarray) -> list[np.ndarray]:
    """Fixed-point image rings of a (multi)polygon on the ground, exteriors only."""
    rings = []
    for polygon in getattr(shape, "geoms", [shape]):
        if polygon.is_empty or polygon.geom_type != "Polygon":
            continue
        points = np.asarray(polygon.exterior.coords)
        pixels = np.column_stack([points, np.ones(len(points))]) @ world_to_image.T
        uv = pixels[:, :2] / pixels[:, 2:3]
        rings.append(np.round(uv * (1 << _SHIFT)).astype(np.int32))
    return rings
