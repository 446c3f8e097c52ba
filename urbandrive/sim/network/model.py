"""The network model: lanes, the moves between them, and :class:`Network`, everything
the env, the renderer and the drivers need from one net file (built by
:mod:`~urbandrive.sim.network.loading`)."""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import LineString, Point
from shapely.prepared import PreparedGeometry, prep

from urbandrive.sim.network.area import LOCAL_AREA_LANES, LocalArea, RoadPieces, drivable_area_of
from urbandrive.sim.network.signals import SignalStops, signal_stops


@dataclass(frozen=True, eq=False)
class Lane:
    """One lane's geometry. Arc lengths are geometric (along ``shape``) in metres."""

    id: str
    edge_id: str
    index: int  # 0 is the rightmost lane of its edge
    width: float  # [m]
    sumo_length: float  # [m] SUMO's lane length (may differ from the shape length)
    shape: np.ndarray  # (N, 2) centreline [m]
    cum: np.ndarray  # (N,) arc length at each shape point [m]
    internal: bool  # junction-internal lane
    drivable: bool  # the ego's vClass may use it

    @property
    def length(self) -> float:
        """Geometric length of the centreline [m]."""
        return float(self.cum[-1])

    @functools.cached_property
    def _segments(self) -> tuple[list[float], list[tuple[float, float, float]]]:
        """Plain floats for the step's hot path: arc length at each shape point, and each
        segment's start (x, y) [m] and heading [rad]."""
        starts = [(float(a[0]), float(a[1]), math.atan2(b[1] - a[1], b[0] - a[0]))
                  for a, b in zip(self.shape[:-1], self.shape[1:], strict=True)]
        return [float(c) for c in self.cum], starts

    def segment_at(self, s: float) -> int:
        """Index i of the shape segment [i, i+1] that holds arc length ``s``."""
        cum = self._segments[0]
        return min(max(bisect.bisect_right(cum, s) - 1, 0), len(cum) - 2)

    def heading_at(self, s: float) -> float:
        """Direction of travel at arc length ``s`` [rad, counter-clockwise from +x]."""
        return self._segments[1][self.segment_at(s)][2]

    def pose_at(self, s: float) -> tuple[float, float, float]:
        """Centreline point (x, y) [m] at arc length ``s`` (clamped to the lane) and the
        direction of travel there [rad]."""
        cum, starts = self._segments
        s = min(max(s, 0.0), cum[-1])
        i = self.segment_at(s)
        x0, y0, heading = starts[i]
        along = s - cum[i]
        return x0 + along * math.cos(heading), y0 + along * math.sin(heading), heading

    def beyond_ends(self, x: float, y: float) -> bool:
        """Whether (x, y) [m] lies before the lane's start or past its end, along its
        first or last segment: in the junction there (of a net without internal lanes,
        where SUMO maps a vehicle in a junction onto one of the lanes around it)."""
        _cum, starts = self._segments
        x0, y0, first = starts[0]
        if (x - x0) * math.cos(first) + (y - y0) * math.sin(first) < 0.0:
            return True
        xe, ye = (float(v) for v in self.shape[-1])
        last = starts[-1][2]
        return (x - xe) * math.cos(last) + (y - ye) * math.sin(last) > 0.0

    def surely_holds(self, box: tuple[float, float, float, float, float], s: float) -> bool:
        """True when ``box`` (centre x, y [m], yaw [rad], length, width [m]) lies inside
        this lane's surface along the straight shape segment at arc length ``s``. A
        cheap, conservative test: False says nothing (the box may straddle a bend or
        leave the lane)."""
        cum, starts = self._segments
        i = self.segment_at(s)
        x0, y0, heading = starts[i]
        x, y, yaw, length, width = box
        c, s_ = math.cos(heading), math.sin(heading)
        along = (x - x0) * c + (y - y0) * s_  # [m] from the segment's start
        left = -(x - x0) * s_ + (y - y0) * c  # [m] from the centreline
        turn_c, turn_s = abs(math.cos(yaw - heading)), abs(math.sin(yaw - heading))
        reach_along = 0.5 * (length * turn_c + width * turn_s)  # the box's half extents
        reach_left = 0.5 * (length * turn_s + width * turn_c)  # in the segment's frame
        return (along >= reach_along and along + reach_along <= cum[i + 1] - cum[i]
                and abs(left) + reach_left <= 0.5 * self.width)

    def project(self, x: float, y: float) -> tuple[float, float]:
        """Arc length [m] of the centreline point nearest (x, y), and its distance [m]."""
        starts = self.shape[:-1]
        steps = np.diff(self.shape, axis=0)
        length2 = np.maximum((steps * steps).sum(axis=1), 1e-12)
        t = np.clip(((np.array([x, y]) - starts) * steps).sum(axis=1) / length2, 0.0, 1.0)
        distance = np.hypot(*(starts + t[:, None] * steps - (x, y)).T)
        i = int(np.argmin(distance))
        return float(self.cum[i] + t[i] * math.sqrt(length2[i])), float(distance[i])

    def point_at(self, s: float) -> np.ndarray:
        """Centreline point at arc length ``s`` [m], clamped to the lane."""
        x, y, _ = self.pose_at(s)
        return np.array([x, y])

    def geometric_pos(self, sumo_pos: float) -> float:
        """Convert SUMO's lane position to an arc length along ``shape``."""
        if self.sumo_length <= 0:
            return 0.0
        return sumo_pos * self.length / self.sumo_length


@dataclass(frozen=True, slots=True)
class Connection:
    """A legal move from the end of one lane onto the next, maybe via a junction lane."""

    to_lane: str
    via_lanes: tuple[str, ...]  # junction-internal lanes in driving order (maybe none)
    direction: str  # SUMO's: s straight, l/r left/right, L/R sharp, t turnaround
    tls: str = ""  # id of the traffic light controlling this move, "" if none
    tls_index: int = -1  # the move's index in that light's state string
    junction: str = ""  # the junction it crosses
    link_index: int = -1  # its index among that junction's links (SUMO's request index)
    yields_to: tuple[int, ...] = ()  # links of the junction it must give way to
    foes: tuple[int, ...] = ()  # links of the junction whose paths cross or merge with it
    turns_back: bool = False  # a turnaround: SUMO's "t", or onto an edge that ends where

    @property
    def first_lane(self) -> str:
        """The lane the move enters first: its first junction lane, or its target."""
        return self.via_lanes[0] if self.via_lanes else self.to_lane


@dataclass(frozen=True, slots=True)
class JunctionLink:
    """One drivable link of a junction, as the right-of-way rules see it."""

    from_lane: str
    via_lanes: tuple[str, ...]


@dataclass(eq=False)
class Network:
    """Everything the env, renderer and drivers need from one net file."""

    path: Path
    sha256: str
    vclass: str
    lanes: dict[str, Lane]  # drivable lanes, junction-internal ones included
    outgoing: dict[str, list[Connection]]  # normal drivable lane -> its connections
    bounds: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax [m]
    junction_shapes: list[np.ndarray]
    sidewalks: list[Lane]  # pedestrian-only lanes, for rendering
    crossings: list[Lane]  # pedestrian crossings over the road, for rendering
    edge_lanes: dict[str, list[str]]  # normal drivable edge -> lane ids by index
    opposite_edge: dict[str, str]  # edge -> edge between the same junctions, reversed
    lefthand: bool = False  # the net drives on the left
    # junction -> {link index: its drivable link}, from the net's right-of-way requests
    junction_links: dict[str, dict[int, JunctionLink]] = field(default_factory=dict)
    # junction -> {link index: the pedestrian crossing lane of that link}; a move whose
    # foes hold the index crosses that crossing
    crossing_links: dict[str, dict[int, str]] = field(default_factory=dict)
    spawn_lanes: list[str] = field(default_factory=list)  # largest strongly connected part
    component_sizes: list[int] = field(default_factory=list)  # lanes per strongly connected
    #                                                           part, largest first
    _lane_ids: list[str] = field(default_factory=list, repr=False)
    _lane_tree: shapely.STRtree | None = field(default=None, repr=False)
    _area_cache: dict[float, PreparedGeometry | LocalArea] = field(default_factory=dict,
                                                                   repr=False)
    _junction_lanes: dict[str, frozenset[str]] = field(default_factory=dict, repr=False)

    @property
    def has_traffic_lights(self) -> bool:
        return any(move.tls for moves in self.outgoing.values() for move in moves)

    @functools.cached_property
    def signal_stops(self) -> SignalStops:
        """The stop lines of the lanes that traffic lights control, one per lane."""
        return signal_stops(self)

    @functools.cached_property
    def dead_end_lanes(self) -> frozenset[str]:
        """Normal lanes of edges where no lane has a way on but back: no connection, or
        only turnarounds (netconvert's ``--no-turnarounds.except-deadend``, common in OSM
        imports, leaves exactly these at the fringe of a city cut out of a map). The net
        ends there for a car (it cannot turn within a street), and a vehicle arrives at
        their end."""
        return frozenset(lane_id for ids in self.edge_lanes.values()
                         if not any(self.onward(i) for i in ids) for lane_id in ids)

    def onward(self, lane_id: str) -> list[Connection]:
        """The moves from the end of ``lane_id`` that do not turn back."""
        return [move for move in self.outgoing.get(lane_id, ()) if not move.turns_back]

    @functools.cached_property
    def junction_exits(self) -> dict[str, str]:
        """Junction lane -> the normal lane its move leads to."""
        return {via: move.to_lane for moves in self.outgoing.values() for move in moves
                for via in move.via_lanes}

    @functools.cached_property
    def move_by_via(self) -> dict[str, Connection]:
        """Junction lane -> the move it belongs to."""
        return {via: move for moves in self.outgoing.values() for move in moves
                for via in move.via_lanes}

    def after_junction_lane(self, lane_id: str) -> str | None:
        """The lane after junction lane ``lane_id`` along its move (the move's next
        junction lane, or its target); None for a lane of no move."""
        move = self.move_by_via.get(lane_id)
        if move is None:
            return None
        rest = move.via_lanes[move.via_lanes.index(lane_id) + 1:]
        return rest[0] if rest else move.to_lane

    def junction_lanes(self, lane_id: str) -> frozenset[str]:
        """The lanes of the junctions at the end of ``lane_id``: every drivable link's
        incoming lane and junction lanes (empty at the end of the net)."""
        if lane_id not in self._junction_lanes:
            junctions = {move.junction for move in self.outgoing.get(lane_id, [])}
            self._junction_lanes[lane_id] = frozenset(
                lane for junction in junctions if junction
                for link in self.junction_links.get(junction, {}).values()
                for lane in (link.from_lane, *link.via_lanes))
        return self._junction_lanes[lane_id]

    @functools.cached_property
    def crossing_lanes(self) -> dict[str, Lane]:
        """The pedestrian crossings by lane id."""
        return {lane.id: lane for lane in self.crossings}

    def move_crossings(self, move: Connection) -> dict[str, int]:
        """The pedestrian crossings ``move`` crosses: crossing lane -> its link index."""
        links = self.crossing_links.get(move.junction)
        if not links:
            return {}
        return {links[i]: i for i in move.foes if i in links}

    @property
    def spawn_edges(self) -> list[str]:
        """Normal edges of the largest strongly connected part, where traffic departs."""
        return sorted({self.lanes[lane_id].edge_id for lane_id in self.spawn_lanes})

    @property
    def drivable_km(self) -> float:
        """Length of all normal drivable lanes [km]."""
        return sum(lane.length for lane in self.lanes.values() if not lane.internal) / 1000.0

    @functools.cached_property
    def drivable_area(self) -> shapely.Geometry:
        """Union of every drivable lane's surface and the junction areas they cross: one
        polygon for the whole town (made on first use; on a city of 100,000 lanes that
        takes most of a minute, so such a town uses :attr:`road_pieces` instead)."""
        return drivable_area_of(self.lanes.values(), self.junction_shapes)

    @functools.cached_property
    def road_pieces(self) -> RoadPieces:
        """The drivable area's pieces, not unioned: every lane's surface and the junction
        areas they cross, with a spatial index."""
        return RoadPieces.of(self.lanes.values(), self.junction_shapes)

    @property
    def uses_local_area(self) -> bool:
        """A town so large (over :data:`LOCAL_AREA_LANES` lanes) that its drivable area is
        only ever unioned locally, around the ego or a raster tile."""
        return len(self.lanes) > LOCAL_AREA_LANES

    def prepared_area(self, margin: float, local: bool | None = None
                      ) -> PreparedGeometry | LocalArea:
        """The drivable area grown by ``margin`` [m], ready for fast ``contains``: the
        prepared union, or for a town that :attr:`uses_local_area` (or ``local=True``) a
        :class:`LocalArea` that unions only the pieces near the shape it tests (the same
        answer)."""
        local = self.uses_local_area if local is None else local
        key = (margin, local)
        if key not in self._area_cache:
            if local:
                self._area_cache[key] = LocalArea(self.road_pieces, margin)
            else:
                area = self.drivable_area.buffer(margin) if margin > 0 else self.drivable_area
                self._area_cache[key] = prep(area)
        return self._area_cache[key]

    def nearest_lane(self, x: float, y: float) -> tuple[Lane, float, float]:
        """Nearest drivable lane to (x, y): the lane, arc length [m], signed offset [m, left +]."""
        if self._lane_tree is None:
            self._lane_ids = list(self.lanes)
            lines = [LineString(self.lanes[i].shape) for i in self._lane_ids]
            self._lane_tree = shapely.STRtree(lines)
        point = Point(x, y)
        index = int(self._lane_tree.query_nearest(point)[0])
        lane = self.lanes[self._lane_ids[index]]
        line = self._lane_tree.geometries[index]
        s = float(line.project(point))
        return lane, s, signed_offset(lane, s, x, y)

    def sample_spawn(self, rng: np.random.Generator, margin: float) -> tuple[Lane, float]:
        """A random lane, weighted by its length, and an arc length away from its ends."""
        lanes = [self.lanes[i] for i in self.spawn_lanes]
        usable = np.array([max(lane.length - 2 * margin, 0.0) for lane in lanes])
        if usable.sum() <= 0:  # tiny net: fall back to lane middles
            lane = lanes[int(rng.integers(len(lanes)))]
            return lane, lane.length / 2
        lane = lanes[int(rng.choice(len(lanes), p=usable / usable.sum()))]
        return lane, float(margin + rng.uniform(0.0, max(lane.length - 2 * margin, 0.0)))


def signed_offset(lane: Lane, s: float, x: float, y: float) -> float:
    """Signed distance of (x, y) from the lane centreline at arc length s [m, left +]."""
    return offset_and_heading(lane, s, x, y)[0]


def offset_and_heading(lane: Lane, s: float, x: float, y: float) -> tuple[float, float]:
    """Signed distance of (x, y) from the lane centreline at arc length s [m, left +], and
    the lane's direction there [rad]."""
    px, py, heading = lane.pose_at(s)
    return -(x - px) * math.sin(heading) + (y - py) * math.cos(heading), heading
