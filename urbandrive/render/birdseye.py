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

from urbandrive.render.signals import Signals, draw_stop_lines
from urbandrive.render.vehicles import draw_footprints
from urbandrive.sim.network import Lane, Network, NetworkError, RoadPieces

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
SUBPIXEL_BITS = 4  # cv2 fixed-point bits for sub-pixel drawing (render/tiles.py too)
SUBPIXEL_ONE = 1 << SUBPIXEL_BITS  # one raster pixel in fixed point
_SHIFT, _ONE = SUBPIXEL_BITS, SUBPIXEL_ONE


@dataclass(eq=False)
class TownRaster:
    """A top-down RGB image of the whole town and its world -> pixel mapping."""

    image: np.ndarray  # (H, W, 3) uint8
    px_per_m: float  # [px/m]
    origin_x: float  # [m] world x of pixel column 0
    origin_y: float  # [m] world y of pixel row 0 (the top edge)
    half: np.ndarray | None = None  # (H // 2, W // 2, 3): see half_resolution()

    def follow(self, x: float, y: float) -> None:
        """Nothing: the whole town is in the image (a tiled town moves its window here,
        :class:`urbandrive.render.tiles.TiledRaster`)."""

    def half_resolution(self) -> np.ndarray:
        """The image averaged over 2 x 2 pixel blocks (a mip level for far ground, where
        one camera pixel covers metres of road). Made on first use unless given; a
        raster painted after this call must set ``half`` to None again."""
        if self.half is None:
            self.half = half_resolution(self.image)
        return self.half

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


@dataclass(frozen=True)
class _Stroke:
    """One cv2 drawing call in fixed-point raster pixels: a filled set of rings (even-odd,
    so holes stay open) when ``thickness`` is 0, else an open polyline. A stroke with
    ``area`` fills the drivable area's pieces unioned around the painted region only,
    its rings made when that region is painted (a town too large to union whole)."""

    rings: tuple[np.ndarray, ...]
    color: tuple[int, int, int]
    thickness: int = 0
    area: RoadPieces | None = None


@dataclass(frozen=True)
class TownPlan:
    """Everything needed to paint a town raster, in drawing order, before any pixel is
    touched: painting it strip by strip keeps a city's build memory to one strip."""

    shape: tuple[int, int, int]
    px_per_m: float
    origin_x: float  # [m]
    origin_y: float  # [m]
    strokes: tuple[_Stroke, ...]
    background: tuple[int, int, int] = GRASS
    line_type: int = cv2.LINE_AA  # cv2.LINE_8 for a raster of class ids (semantic pass)

    def paint(self, rows: np.ndarray, first_row: int) -> None:
        """Paint raster rows ``first_row:first_row + len(rows)`` into ``rows``."""
        grass_row = np.empty((self.shape[1], 3), np.uint8)
        grass_row[:] = self.background
        rows[:] = grass_row  # row by row: 20x faster than broadcasting a colour tuple
        shift = np.array([0, first_row * _ONE], np.int32)
        for stroke in self.strokes:
            source = stroke.rings if stroke.area is None else self.area_rings(
                stroke.area, 0, first_row * _ONE, self.shape[1] * _ONE,
                (first_row + len(rows)) * _ONE)
            rings = [ring - shift for ring in source]
            if stroke.thickness:
                cv2.polylines(rows, rings, False, stroke.color, stroke.thickness,
                              self.line_type, _SHIFT)
            else:
                cv2.fillPoly(rows, rings, stroke.color, self.line_type, _SHIFT)

    def area_rings(self, pieces: RoadPieces, x0: int, y0: int, x1: int, y1: int
                   ) -> tuple[np.ndarray, ...]:
        """Fixed-point rings of the drivable area over the raster region from (x0, y0) to
        (x1, y1) [fixed-point px], and some way beyond: the union of its pieces there."""
        frame = TownRaster(np.empty((0, 0, 3), np.uint8), self.px_per_m, self.origin_x,
                           self.origin_y)
        scale = 1.0 / (self.px_per_m * _ONE)  # [m per fixed-point px]
        reach = 4.0 / self.px_per_m  # [m] 4 px more, for anti-aliased edges
        area = pieces.union_near(self.origin_x + x0 * scale - reach,
                                 self.origin_y - y1 * scale - reach,
                                 self.origin_x + x1 * scale + reach,
                                 self.origin_y - y0 * scale + reach)
        return _fill(frame, area, ROAD).rings


STRIP_ROWS = 2048  # raster rows painted at once [px]


def raster_shape(network: Network, px_per_m: float) -> tuple[int, int, int]:
    """(rows, cols, 3) of the whole town raster at ``px_per_m``."""
    xmin, ymin, xmax, ymax = network.bounds
    return (int(math.ceil((ymax - ymin + 2 * PAD) * px_per_m)),
            int(math.ceil((xmax - xmin + 2 * PAD) * px_per_m)), 3)


def fits_one_raster(network: Network, px_per_m: float) -> bool:
    """Whether the town's raster stays within MAX_RASTER_BYTES (else it is tiled)."""
    return math.prod(raster_shape(network, px_per_m)) <= MAX_RASTER_BYTES


def plan_town_raster(network: Network, px_per_m: float, whole: bool = True,
                     local: bool | None = None) -> TownPlan:
    """Roads, junctions, sidewalks, crossings and lane markings of ``network`` as strokes;
    NetworkError when the raster is to be ``whole`` (one image) and would be too large.
    ``local`` (default: the network's :attr:`~Network.uses_local_area` for a raster in
    tiles, never for a whole one) fills the road from its pieces unioned per painted
    region instead of from the whole town's union, which a city-sized town cannot afford."""
    local = (not whole and network.uses_local_area) if local is None else local
    xmin, ymin, xmax, ymax = network.bounds
    height, width, _ = raster_shape(network, px_per_m)
    if whole and not fits_one_raster(network, px_per_m):
        raise NetworkError(
            f"{network.path.name} spans {xmax - xmin:.0f} x {ymax - ymin:.0f} m, too large for"
            f" one raster at {px_per_m} px/m; set render.tiles to auto (tiles painted"
            " around the ego) or lower render.px_per_m.")
    frame = TownRaster(np.empty((0, 0, 3), np.uint8), px_per_m, xmin - PAD, ymax + PAD)
    strokes = [_fill(frame, shapely.union_all(
        [LineString(lane.shape).buffer(lane.width / 2, cap_style="flat")
         for lane in network.sidewalks]), SIDEWALK)]
    strokes += [_Stroke((frame.to_pixels(points),), ROAD) for points in network.junction_shapes]
    strokes.append(_Stroke((), ROAD, area=network.road_pieces) if local
                   else _fill(frame, network.drivable_area, ROAD))
    for crossing in network.crossings:
        strokes += _crossing(frame, crossing)
    for edge_id, lane_ids in network.edge_lanes.items():
        strokes += _edge_markings(frame, [network.lanes[i] for i in lane_ids],
                                  has_opposite=edge_id in network.opposite_edge,
                                  lefthand=network.lefthand)
    return TownPlan((height, width, 3), px_per_m, frame.origin_x, frame.origin_y,
                    tuple(stroke for stroke in strokes if stroke.rings or stroke.area))


def half_resolution(image: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``image`` averaged over 2 x 2 blocks, (H // 2, W // 2, 3); an odd last row or
    column is dropped. Pixel i of the result is centred on pixel 2 i + 0.5 of ``image``."""
    rows, cols = image.shape[0] // 2, image.shape[1] // 2
    if out is None:
        out = np.empty((rows, cols, 3), np.uint8)
    if rows and cols:
        cv2.resize(np.asarray(image[: 2 * rows, : 2 * cols]), (cols, rows), out,
                   interpolation=cv2.INTER_AREA)
    return out


def build_town_raster(network: Network, px_per_m: float) -> TownRaster:
    """The town raster in memory (see :mod:`urbandrive.render.cache` for the cached one,
    painted the same way strip by strip, so both are identical)."""
    plan = plan_town_raster(network, px_per_m)
    image = np.empty(plan.shape, np.uint8)
    for start in range(0, plan.shape[0], STRIP_ROWS):
        plan.paint(image[start:start + STRIP_ROWS], start)
    return TownRaster(image, px_per_m, plan.origin_x, plan.origin_y)


def _fill(frame: TownRaster, geometry: shapely.Geometry, color) -> _Stroke:
    """A (multi)polygon, holes included, filled with ``color``."""
    rings = []
    if geometry is not None and not geometry.is_empty:
        for polygon in getattr(geometry, "geoms", [geometry]):
            if polygon.geom_type != "Polygon":
                continue
            rings.append(frame.to_pixels(np.asarray(polygon.exterior.coords)))
            rings.extend(frame.to_pixels(np.asarray(hole.coords)) for hole in polygon.interiors)
    return _Stroke(tuple(rings), color)


def _edge_markings(frame: TownRaster, lanes: list[Lane], has_opposite: bool,
                   lefthand: bool = False) -> list[_Stroke]:
    """Edge lines, dashed dividers between same-direction lanes, and the centre line.
    Lane 0 is the outermost lane: the rightmost, or the leftmost in left-hand nets."""
    inset = MARK_WIDTH
    inward = -1.0 if lefthand else 1.0  # the side of lane 0 that faces the road centre
    outer, inner = lanes[0], lanes[-1]
    strokes = [_line(frame, _offset(outer, inward * (inset - outer.width / 2)), WHITE)]
    for lane in lanes[:-1]:
        strokes += [_line(frame, dash, WHITE)
                    for dash in _dashes(_offset(lane, inward * lane.width / 2), DASH_ON, DASH_OFF)]
    # with an opposite edge each direction paints its half: together a double centre line
    centre_colour = YELLOW if has_opposite else WHITE
    strokes.append(_line(frame, _offset(inner, inward * (inner.width / 2 - inset)), centre_colour))
    return strokes


def _crossing(frame: TownRaster, crossing: Lane) -> list[_Stroke]:
    """Zebra stripes: 0.5 m bars along the crossing, each as wide as the crossing."""
    return [_fill(frame, LineString(dash).buffer(crossing.width / 2, cap_style="flat"), WHITE)
            for dash in _dashes(crossing.shape, 0.5, 0.5)]


def _line(frame: TownRaster, points: np.ndarray, color) -> _Stroke:
    if len(points) < 2:
        return _Stroke((), color)
    thickness = max(1, int(round(MARK_WIDTH * frame.px_per_m)))
    return _Stroke((frame.to_pixels(points),), color, thickness)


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
               vehicles: tuple[tuple[str, ...], np.ndarray] | None = None,
               signals: Signals | None = None) -> np.ndarray:
        """(H, W, 3) uint8 view of the town around the ego centre (x, y) [m], yaw [rad],
        with the footprints of other ``vehicles`` (ids, boxes as in the camera) and the
        stop lines of traffic ``signals`` in their state's colour."""
        self.raster.follow(x, y)
        view = cv2.warpAffine(self.raster.image, self.view_to_raster(x, y, yaw), self.size,
                              flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=GRASS)
        has_vehicles = vehicles is not None and len(vehicles[0])
        if has_vehicles or (signals is not None and len(signals)):
            world_to_view = np.linalg.inv(self.view_to_world(x, y, yaw))[:2]
            if signals is not None and len(signals):
                draw_stop_lines(view, world_to_view, signals, 1.0 / self.m_per_px)
            if has_vehicles:
                draw_footprints(view, world_to_view, *vehicles)
        cv2.fillPoly(view, [self._ego_box], EGO, cv2.LINE_AA, _SHIFT)
        return view
