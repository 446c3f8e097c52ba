"""World -> map raster (roads, markings, sidewalks) and the ego-centred bird's-eye view.

The town is rasterised once per net from SUMO lane geometry. Colours are RGB.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import shapely
from shapely.geometry import LineString
from shapely.ops import substring

from urbandrive.render.vehicles import draw_footprints
from urbandrive.sim.network import Lane, Network, NetworkError

GRASS = (72, 118, 58)
ROAD = (78, 78, 82)
SIDEWALK = (158, 156, 150)
WHITE = (235, 235, 235)
YELLOW = (225, 190, 50)
EGO = (215, 40, 40)

MARK_WIDTH = 0.12  # [m] painted line width
DASH_ON, DASH_OFF = 3.0, 6.0  # [m] lane-divider dash pattern
PAD = 20.0  # [m] grass border around the net
MAX_RASTER_BYTES = 1_500_000_000  # one raster above this needs a lower px_per_m
_SHIFT = 4  # cv2 fixed-point bits for sub-pixel drawing
_ONE = 1 << _SHIFT


@dataclass(eq=False)
class TownRaster:
    """A top-down RGB image of the whole town and its world -> pixel mapping."""

    image: np.ndarray  # (H, W, 3) uint8
    px_per_m: float  # [px/m]
    origin_x: float  # [m] world x of pixel column 0
    origin_y: float  # [m] world y of pixel row 0 (the top edge)

    def world_to_pixel_matrix(self) -> np.ndarray:
        """3x3 affine matrix taking world (x, y, 1) [m] to raster (col, row, 1) [px]."""
        s = self.px_per_m
        return np.array([[s, 0.0, -s * self.origin_x],
                         [0.0, -s, s * self.origin_y],
                         [0.0, 0.0, 1.0]])

    def to_pixels(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 2) [m] -> fixed-point raster points for cv2 drawing."""
        cols = (points[:, 0] - self.origin_x) * self.px_per_m
        rows = (self.origin_y - points[:, 1]) * self.px_per_m
        return np.round(np.stack([cols, rows], axis=1) * _ONE).astype(np.int32)


def build_town_raster(network: Network, px_per_m: float) -> TownRaster:
    """Rasterise roads, junctions, sidewalks, crossings and lane markings."""
    xmin, ymin, xmax, ymax = network.bounds
    width = int(math.ceil((xmax - xmin + 2 * PAD) * px_per_m))
    height = int(math.ceil((ymax - ymin + 2 * PAD) * px_per_m))
    if width * height * 3 > MAX_RASTER_BYTES:
        raise NetworkError(
            f"{network.path.name} spans {xmax - xmin:.0f} x {ymax - ymin:.0f} m, too large for"
            f" one raster at {px_per_m} px/m; lower render.px_per_m.")
    raster = TownRaster(np.empty((height, width, 3), np.uint8), px_per_m, xmin - PAD, ymax + PAD)
    grass_row = np.empty((width, 3), np.uint8)
    grass_row[:] = GRASS
    raster.image[:] = grass_row  # row by row: 20x faster than broadcasting a colour tuple
    _fill_geometry(raster, shapely.union_all(
        [LineString(lane.shape).buffer(lane.width / 2, cap_style="flat")
         for lane in network.sidewalks]), SIDEWALK)
    for shape in network.junction_shapes:
        cv2.fillPoly(raster.image, [raster.to_pixels(shape)], ROAD, cv2.LINE_AA, _SHIFT)
    _fill_geometry(raster, network.drivable_area, ROAD)
    for crossing in network.crossings:
        _draw_crossing(raster, crossing)
    for edge_id, lane_ids in network.edge_lanes.items():
        _draw_edge_markings(raster, [network.lanes[i] for i in lane_ids],
                            has_opposite=edge_id in network.opposite_edge,
                            lefthand=network.lefthand)
    return raster


def _fill_geometry(raster: TownRaster, geometry: shapely.Geometry, color) -> None:
    """Fill a (multi)polygon, holes included, with ``color``."""
    if geometry is None or geometry.is_empty:
        return
    rings = []
    for polygon in getattr(geometry, "geoms", [geometry]):
        if polygon.geom_type != "Polygon":
            continue
        rings.append(raster.to_pixels(np.asarray(polygon.exterior.coords)))
        rings.extend(raster.to_pixels(np.asarray(hole.coords)) for hole in polygon.interiors)
    if rings:
        cv2.fillPoly(raster.image, rings, color, cv2.LINE_AA, _SHIFT)


def _draw_edge_markings(raster: TownRaster, lanes: list[Lane], has_opposite: bool,
                        lefthand: bool = False) -> None:
    """Edge lines, dashed dividers between same-direction lanes, and the centre line.
    Lane 0 is the outermost lane: the rightmost, or the leftmost in left-hand nets."""
    inset = MARK_WIDTH
    inward = -1.0 if lefthand else 1.0  # the side of lane 0 that faces the road centre
    outer, inner = lanes[0], lanes[-1]
    _draw_line(raster, _offset(outer, inward * (inset - outer.width / 2)), WHITE)
    for lane in lanes[:-1]:
        for dash in _dashes(_offset(lane, inward * lane.width / 2), DASH_ON, DASH_OFF):
            _draw_line(raster, dash, WHITE)
    # with an opposite edge each direction paints its half: together a double centre line
    centre_colour = YELLOW if has_opposite else WHITE
    _draw_line(raster, _offset(inner, inward * (inner.width / 2 - inset)), centre_colour)


def _draw_crossing(raster: TownRaster, crossing: Lane) -> None:
    """Zebra stripes: 0.5 m bars along the crossing, each as wide as the crossing."""
    for dash in _dashes(crossing.shape, 0.5, 0.5):
        bar = LineString(dash).buffer(crossing.width / 2, cap_style="flat")
        _fill_geometry(raster, bar, WHITE)


def _draw_line(raster: TownRaster, points: np.ndarray, color) -> None:
    if len(points) < 2:
        return
    thickness = max(1, int(round(MARK_WIDTH * raster.px_per_m)))
    cv2.polylines(raster.image, [raster.to_pixels(points)], False, color, thickness,
                  cv2.LINE_AA, _SHIFT)


def _offset(lane: Lane, distance: float) -> np.ndarray:
    """The lane centreline shifted ``distance`` [m] to its left (negative: right)."""
    if abs(distance) < 1e-9:
        return lane.shape
    curve = LineString(lane.shape).offset_curve(distance, join_style="mitre", mitre_limit=3.0)
    parts = getattr(curve, "geoms", [curve])
    longest = max(parts, key=lambda part: part.length)
    return np.asarray(longest.coords) if not longest.is_empty else lane.shape


def _dashes(points: np.ndarray, on: float, off: float) -> list[np.ndarray]:
    """Cut a polyline into dashes ``on`` [m] long with ``off`` [m] gaps, centred on it."""
    line = LineString(points)
    total = line.length
    period = on + off
    count = int((total + off) // period)
    if count <= 0:
        return []
    start = (total - (count * period - off)) / 2
    return [np.asarray(substring(line, start + k * period,
                                             start + k * period + on).coords)
            for k in range(count)]


class BirdseyeView:
    """Top-down raster centred on the ego, heading up, with the ego's footprint drawn."""

    def __init__(self, raster: TownRaster, width: int, height: int, m_per_px: float,
                 ego_row_frac: float, ego_length: float, ego_width: float) -> None:
        self.raster = raster
        self.size = (width, height)
        self.m_per_px = m_per_px  # [m/px]
        self.ego_col = (width - 1) / 2
        self.ego_row = ego_row_frac * (height - 1)
        self._ego_box = self._footprint_pixels(ego_length, ego_width)

    def _footprint_pixels(self, length: float, width: float) -> np.ndarray:
        half_l, half_w = length / 2 / self.m_per_px, width / 2 / self.m_per_px
        corners = np.array([[-half_w, -half_l], [half_w, -half_l], [half_w, half_l],
                            [-half_w, half_l]]) + [self.ego_col, self.ego_row]
        return np.round(corners * _ONE).astype(np.int32)

    def view_to_raster(self, x: float, y: float, yaw: float) -> np.ndarray:
        """2x3 matrix mapping view pixels (col, row) to raster pixels, for the ego pose."""
        return (self.raster.world_to_pixel_matrix() @ self.view_to_world(x, y, yaw))[:2]

    def view_to_world(self, x: float, y: float, yaw: float) -> np.ndarray:
        """3x3 matrix mapping view pixels (col, row) to world [m], for the ego pose."""
        fx, fy = math.cos(yaw), math.sin(yaw)  # forward (up in the view)
        rx, ry = fy, -fx  # right of the heading
        m = self.m_per_px
        # world = ego + (col - c0) * m * right + (r0 - row) * m * forward
        return np.array([[m * rx, -m * fx, x - m * (rx * self.ego_col - fx * self.ego_row)],
                         [m * ry, -m * fy, y - m * (ry * self.ego_col - fy * self.ego_row)],
                         [0.0, 0.0, 1.0]])

    def render(self, x: float, y: float, yaw: float,
               vehicles: tuple[tuple[str, ...], np.ndarray] | None = None) -> np.ndarray:
        """(H, W, 3) uint8 view of the town around the ego centre (x, y) [m], yaw [rad],
        with the footprints of other ``vehicles`` (ids, boxes as in the camera)."""
        view = cv2.warpAffine(self.raster.image, self.view_to_raster(x, y, yaw), self.size,
                              flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=GRASS)
        if vehicles is not None and len(vehicles[0]):
            world_to_view = np.linalg.inv(self.view_to_world(x, y, yaw))[:2]
            draw_footprints(view, world_to_view, *vehicles)
        cv2.fillPoly(view, [self._ego_box], EGO, cv2.LINE_AA, _SHIFT)
        return view
