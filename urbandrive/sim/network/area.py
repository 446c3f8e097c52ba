"""The drivable area: every drivable lane's surface and the junction areas they cross,
as one union (:func:`drivable_area_of`) or as indexed pieces unioned only locally
(:class:`RoadPieces`, :class:`LocalArea`) for a city-sized town."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.prepared import PreparedGeometry, prep

if TYPE_CHECKING:
    from urbandrive.sim.network.model import Lane

LOCAL_AREA_LANES = 20_000  # a town with more lanes never unions its whole drivable area


@dataclass(frozen=True, eq=False)
class RoadPieces:
    """The drivable area as separate polygons (lane surfaces, then junction areas) and
    an STRtree over them; the union of any region's pieces is the drivable area there."""

    polygons: np.ndarray  # (N,) shapely polygons
    tree: shapely.STRtree

    @classmethod
    def of(cls, lanes, junction_shapes: list[np.ndarray]) -> RoadPieces:
        """The same pieces :func:`drivable_area_of` unions: lane surfaces 5 cm wider than
        the lane, and the valid junction shapes that touch one of them."""
        surfaces = _lane_surfaces(list(lanes))
        tree = shapely.STRtree(surfaces)
        junctions = np.array([Polygon(shape).buffer(0) for shape in junction_shapes],
                             dtype=object)
        if len(junctions):
            junctions = junctions[shapely.is_valid(junctions) & ~shapely.is_empty(junctions)]
            touching = np.unique(tree.query(junctions, predicate="intersects")[0])
            junctions = junctions[touching]
        polygons = np.concatenate([surfaces, junctions]) if len(junctions) else surfaces
        return cls(polygons, shapely.STRtree(polygons))

    def near(self, xmin: float, ymin: float, xmax: float, ymax: float) -> np.ndarray:
        """Indices of the pieces whose bounding boxes meet the box [m], ascending."""
        return np.sort(self.tree.query(shapely.box(xmin, ymin, xmax, ymax)))

    def union_near(self, xmin: float, ymin: float, xmax: float, ymax: float
                   ) -> shapely.Geometry:
        """The drivable area inside the box [m] and some way beyond it."""
        return shapely.union_all(self.polygons[self.near(xmin, ymin, xmax, ymax)])


class LocalArea:
    """``contains`` against the drivable area grown by ``margin`` [m], from the union of
    only the pieces within ``margin`` of the tested shape's bounding box: a piece
    farther away cannot cover any of it, so the answer is the whole union's. Recent
    unions are kept, since a car stays among the same pieces for many steps."""

    KEPT = 64  # unions kept

    def __init__(self, pieces: RoadPieces, margin: float) -> None:
        self.pieces, self.margin = pieces, margin
        self._kept: dict[tuple[int, ...], PreparedGeometry] = {}

    def contains(self, shape: shapely.Geometry) -> bool:
        area = self._near(shape)
        return area is not None and area.contains(shape)

    def overhang(self, shape: shapely.Geometry) -> shapely.Geometry:
        """The part of ``shape`` outside the grown drivable area."""
        area = self._near(shape)
        return shape if area is None else shape.difference(area.context)

    def _near(self, shape: shapely.Geometry) -> PreparedGeometry | None:
        xmin, ymin, xmax, ymax = shape.bounds
        m = self.margin + 1e-6
        near = tuple(self.pieces.near(xmin - m, ymin - m, xmax + m, ymax + m).tolist())
        if not near:
            return None
        area = self._kept.pop(near, None)
        if area is None:
            union = shapely.union_all(self.pieces.polygons[list(near)])
            area = prep(union.buffer(self.margin) if self.margin > 0 else union)
            if len(self._kept) >= self.KEPT:
                self._kept.pop(next(iter(self._kept)))
        self._kept[near] = area  # most recently used last
        return area


def overhang(area: PreparedGeometry | LocalArea, shape: shapely.Geometry) -> shapely.Geometry:
    """The part of ``shape`` outside ``area`` (a :meth:`Network.prepared_area`)."""
    if isinstance(area, LocalArea):
        return area.overhang(shape)
    return shape.difference(area.context)


def _lane_surfaces(lanes: list[Lane]) -> np.ndarray:
    """Each lane's surface, 5 cm wider on each side (which closes seams between lanes)."""
    lines = [LineString(lane.shape) for lane in lanes]
    widths = np.array([lane.width / 2 + 0.05 for lane in lanes])
    polygons = shapely.buffer(lines, widths, cap_style="flat", join_style="round")
    keep = [isinstance(p, (Polygon, shapely.MultiPolygon)) and not p.is_empty
            for p in polygons]
    return np.asarray(polygons, dtype=object)[np.array(keep, bool)] if len(polygons) \
        else np.zeros(0, dtype=object)


def drivable_area_of(lanes, junction_shapes: list[np.ndarray]) -> shapely.Geometry:
    """Union of every drivable lane's surface (a 5 cm overlap closes seams between lanes)
    and the paved junction areas they cross."""
    polygons = list(_lane_surfaces(list(lanes)))
    junctions = np.array([Polygon(shape).buffer(0) for shape in junction_shapes], dtype=object)
    road = shapely.union_all(polygons)
    if len(junctions):
        shapely.prepare(road)  # one big polygon against thousands of junctions
        keep = shapely.is_valid(junctions) & ~shapely.is_empty(junctions) \
            & shapely.intersects(road, junctions)
        shapely.destroy_prepared(road)
        junctions = junctions[keep]
    return shapely.union_all([road, *junctions])
