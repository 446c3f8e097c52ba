"""Load a SUMO network once: lanes, drivable area, spatial index, spawn points.

This module reads ``.net.xml`` / ``.net.xml.gz`` files with :mod:`urbandrive.sim.netfile`
(a streaming XML reader that keeps what sumolib's ``readNet`` would give us); it never
talks to a running simulation. Only ``sim/sumo.py`` does that.
"""

from __future__ import annotations

import bisect
import functools
import gzip
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from xml.parsers import expat

import networkx as nx
import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.prepared import PreparedGeometry, prep

from urbandrive.errors import NetworkError
from urbandrive.io import file_sha256
from urbandrive.sim.netfile import (
    ConnectionRecord,
    EdgeRecord,
    JunctionRecord,
    LaneRecord,
    NetFile,
    read_net_file,
)

# the bundled towns: package data, a real folder in a source checkout and in an installed wheel
BUNDLED_NETS_DIR = Path(str(resources.files("urbandrive") / "sumo_nets"))
REAL_NETS_DIR = BUNDLED_NETS_DIR / "real"  # published real-city nets (EPL-2.0)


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
    #                           this one starts (the way back)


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
        return _drivable_area(self.lanes.values(), self.junction_shapes)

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


LOCAL_AREA_LANES = 20_000  # a town with more lanes never unions its whole drivable area


@dataclass(frozen=True, eq=False)
class RoadPieces:
    """The drivable area as separate polygons (lane surfaces, then junction areas) and
    an STRtree over them; the union of any region's pieces is the drivable area there."""

    polygons: np.ndarray  # (N,) shapely polygons
    tree: shapely.STRtree

    @classmethod
    def of(cls, lanes, junction_shapes: list[np.ndarray]) -> RoadPieces:
        """The same pieces :func:`_drivable_area` unions: lane surfaces 5 cm wider than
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


def signed_offset(lane: Lane, s: float, x: float, y: float) -> float:
    """Signed distance of (x, y) from the lane centreline at arc length s [m, left +]."""
    return offset_and_heading(lane, s, x, y)[0]


def offset_and_heading(lane: Lane, s: float, x: float, y: float) -> tuple[float, float]:
    """Signed distance of (x, y) from the lane centreline at arc length s [m, left +], and
    the lane's direction there [rad]."""
    px, py, heading = lane.pose_at(s)
    return -(x - px) * math.sin(heading) + (y - py) * math.cos(heading), heading


def resolve_net_path(net: str | Path) -> Path:
    """A bundled town name (``"grid"``), a shipped real city's name (``"wildau"``) or a
    file path -> an existing file path."""
    text = str(net)
    candidate = Path(text).expanduser()
    if not candidate.suffix and "/" not in text and "\\" not in text:
        candidate = BUNDLED_NETS_DIR / f"{text}.net.xml"
        for real in (REAL_NETS_DIR / f"{text}.net.xml", REAL_NETS_DIR / f"{text}.net.xml.gz"):
            if not candidate.is_file() and real.is_file():
                candidate = real
    if not candidate.is_file():
        raise FileNotFoundError(
            f"SUMO network not found: '{text}'. Give a path to a .net.xml or .net.xml.gz file,"
            f" a bundled town name ({', '.join(bundled_towns()) or 'none found'}) or a real"
            f" city's ({', '.join(real_cities()) or 'none found'}).")
    return candidate.resolve()


def bundled_towns() -> list[str]:
    """Names of the towns shipped in ``urbandrive/sumo_nets/``."""
    return sorted(p.name[: -len(".net.xml")] for p in BUNDLED_NETS_DIR.glob("*.net.xml"))


def real_cities() -> list[str]:
    """Names of the published real-city nets shipped in ``urbandrive/sumo_nets/real/``."""
    return sorted(p.name.split(".net.xml")[0] for p in REAL_NETS_DIR.glob("*.net.xml*"))


@dataclass(frozen=True)
class SignalStops:
    """Signal-controlled stop lines: row i is the end of ``lanes[i]``, whose moves the
    traffic light ``tls[i]`` controls at the state-string positions ``links[i]``."""

    lanes: tuple[str, ...]
    tls: tuple[str, ...]
    links: tuple[tuple[int, ...], ...]
    lines: np.ndarray  # (N, 4) x1, y1, x2, y2 [m]: the stop line across the lane's end
    by_lane: dict[str, int]  # lane id -> its row
    poles: np.ndarray  # (N, 5) x, y [m], yaw [rad], level, heads: the post at the kerb of
    #   the lane's edge (yaw: the lane's heading at its end), one per edge; the lane's lamp
    #   head is number ``level`` on it counting from the bottom (the kerb lane first), of
    #   ``heads``


POLE_OFFSET = 0.8  # [m] from the lane's outer edge to the signal post


def signal_stops(network: Network) -> SignalStops:
    """Every normal lane with a traffic-light move, with its stop line and its lamp on
    its edge's post (at the kerb: the right in a right-hand net, the left otherwise)."""
    rows = []
    side = -1.0 if not network.lefthand else 1.0  # the kerb: lane 0's outer edge
    for lane_ids in network.edge_lanes.values():
        signalled = [i for i in lane_ids if any(m.tls for m in network.outgoing.get(i, ()))]
        if not signalled:
            continue
        kerb = network.lanes[lane_ids[0]]
        kerb_yaw = kerb.heading_at(kerb.length)
        kerb_left = np.array([-math.sin(kerb_yaw), math.cos(kerb_yaw)])
        pole = kerb.shape[-1] + kerb_left * side * (kerb.width / 2 + POLE_OFFSET)
        for level, lane_id in enumerate(signalled):
            moves = network.outgoing[lane_id]
            lane = network.lanes[lane_id]
            end, yaw = lane.shape[-1], lane.heading_at(lane.length)
            left = np.array([-math.sin(yaw), math.cos(yaw)]) * lane.width / 2
            rows.append((lane_id, next(m.tls for m in moves if m.tls),
                         tuple(sorted({m.tls_index for m in moves if m.tls})),
                         (*(end + left), *(end - left)),
                         (pole[0], pole[1], kerb_yaw, level, len(signalled))))
    if not rows:
        return SignalStops((), (), (), np.zeros((0, 4)), {}, np.zeros((0, 5)))
    lanes, tls, links, lines, poles = zip(*rows, strict=True)
    return SignalStops(lanes, tls, links, np.array(lines, float),
                       {lane: i for i, lane in enumerate(lanes)}, np.array(poles, float))


def load_network(net: str | Path, vclass: str = "passenger") -> Network:
    """Load (once per process, cached by content hash) a net for vehicles of ``vclass``."""
    path = resolve_net_path(net)
    return _load_cached(path, file_sha256(path), vclass)


@functools.lru_cache(maxsize=8)
def _load_cached(path: Path, sha256: str, vclass: str) -> Network:
    root = _check_is_net_file(path)
    try:
        net = read_net_file(path)
    except (expat.ExpatError, OSError, EOFError, KeyError, ValueError, IndexError) as exc:
        raise NetworkError(f"could not read SUMO network {path}: {type(exc).__name__} {exc}."
                           " Is the file complete? Rebuild it with netconvert.") from None
    return _build_network(net, path, sha256, vclass,
                          lefthand=root.get("lefthand", "false").lower() == "true")


def _check_is_net_file(path: Path) -> dict[str, str]:
    """The root ``<net>`` element's attributes; NetworkError if the root is not ``<net>``."""
    if path.stat().st_size == 0:
        raise NetworkError(f"{path} is empty; pass a .net.xml built by netconvert.")
    opener = gzip.open if _is_gzip(path) else open
    try:
        with opener(path, "rb") as handle:
            for _event, element in ET.iterparse(handle, events=("start",)):
                if element.tag != "net":
                    raise NetworkError(
                        f"{path} is not a SUMO network: its root element is <{element.tag}>,"
                        " not <net>. Pass a .net.xml built by netconvert or netgenerate.")
                return dict(element.attrib)
    except (ET.ParseError, OSError, EOFError) as exc:
        raise NetworkError(f"{path} is not a readable SUMO network ({exc}). Pass a complete"
                           " .net.xml or .net.xml.gz built by netconvert.") from None
    raise NetworkError(f"{path} is empty; pass a .net.xml built by netconvert.")


def _is_gzip(path: Path) -> bool:
    with path.open("rb") as handle:
        return handle.read(2) == b"\x1f\x8b"


def _build_network(net: NetFile, path: Path, sha256: str, vclass: str,
                   lefthand: bool) -> Network:
    lanes = _drivable_lanes(net, vclass)
    if not any(not lane.internal for lane in lanes.values()):
        raise NetworkError(
            f"{path} has no lane that vClass '{vclass}' may use, so the ego cannot drive there."
            " Use a net with road lanes (e.g. netconvert --keep-edges.by-vclass passenger).")
    edge_lanes = _edge_lanes(lanes)
    xmin, ymin, xmax, ymax = net.boundary
    outgoing, junction_links = _connections(net, lanes)
    network = Network(
        path=path, sha256=sha256, vclass=vclass, lanes=lanes,
        outgoing=outgoing, junction_links=junction_links,
        bounds=(float(xmin), float(ymin), float(xmax), float(ymax)),
        junction_shapes=_junction_shapes(net),
        sidewalks=_pedestrian_lanes(net, function="normal"),
        crossings=_pedestrian_lanes(net, function="crossing"),
        edge_lanes=edge_lanes,
        opposite_edge=_opposite_edges(net, edge_lanes),
        lefthand=lefthand,
    )
    components = strongly_connected_lanes(network)
    network.component_sizes = [len(part) for part in components]
    network.spawn_lanes = sorted(components[0] - network.dead_end_lanes
                                 - _turnaround_only_lanes(network))
    _check_has_loop(network, components[0])
    return network


def _turnaround_only_lanes(network: Network) -> set[str]:
    """Lanes whose only moves are turnarounds (a U-turn lane beside lanes that go on): an
    episode does not start there, where a car must change lanes before the junction."""
    return {lane_id for lane_id, moves in network.outgoing.items()
            if moves and all(move.turns_back for move in moves)}


def _check_has_loop(network: Network, part: set[str]) -> None:
    """Refuse a net where no drivable loop exists, turnarounds left out (a car does not
    fit one): every episode would end at a dead end."""
    graph = _lane_graph(network, network.onward).subgraph(part)
    loops = nx.strongly_connected_components(graph)
    has_cycle = any(len({network.lanes[i].edge_id for i in loop}) > 1
                    or any(graph.has_edge(i, i) for i in loop) for loop in loops)
    if network.spawn_lanes and has_cycle:
        return
    raise NetworkError(
        f"{network.path} has no loop of drivable lanes without a turnaround (its largest"
        f" strongly connected part has {len(part)} lanes), so every episode would end at a"
        " dead end. Use a net whose roads connect back (check it with: python -m"
        " urbandrive.nets check PATH).")



def strongly_connected_lanes(network: Network) -> list[set[str]]:
    """Normal drivable lanes grouped into strongly connected parts, largest first. A car
    can reach every lane of its part from every other: along connections through
    junctions, and by changing lanes within an edge."""
    graph = _lane_graph(network, lambda lane_id: network.outgoing[lane_id])
    parts = sorted(nx.strongly_connected_components(graph), key=lambda part: (-len(part),
                                                                              min(part)))
    return [set(part) for part in parts]


def _lane_graph(network: Network, moves_of) -> nx.DiGraph:
    """Normal drivable lanes, linked by the moves ``moves_of(lane_id)`` gives and by lane
    changes within an edge."""
    graph = nx.DiGraph()
    graph.add_nodes_from(network.outgoing)
    for lane_id in network.outgoing:
        graph.add_edges_from((lane_id, move.to_lane) for move in moves_of(lane_id))
    for lane_ids in network.edge_lanes.values():
        for right, left in zip(lane_ids, lane_ids[1:], strict=False):
            graph.add_edges_from([(right, left), (left, right)])
    return graph


def _make_lanes(records: list[tuple[LaneRecord, EdgeRecord]], drivable: bool) -> list[Lane]:
    """Lanes from their records, consecutive duplicate shape points dropped (they make
    zero-length segments) and lanes of fewer than two points left out. Vectorised over
    all lanes at once: a city has hundreds of thousands."""
    if not records:
        return []
    shapes = [record.shape for record, _ in records]
    counts = np.array([len(shape) for shape in shapes], np.int64)
    points = np.array([p for shape in shapes for p in shape], np.float64).reshape(-1, 2)
    del shapes
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    keep = np.ones(len(points), bool)
    if len(points) > 1:
        keep[1:] = np.hypot(*np.diff(points, axis=0).T) > 1e-6
    keep[starts[counts > 0]] = True  # each lane's first point
    lane_of_point = np.repeat(np.arange(len(records)), counts)
    kept = points[keep]
    kept_counts = np.bincount(lane_of_point[keep], minlength=len(records))
    kept_starts = np.concatenate([[0], np.cumsum(kept_counts)[:-1]]).astype(np.int64)
    steps = np.hypot(*np.diff(kept, axis=0).T) if len(kept) > 1 else np.zeros(0)
    lanes = []
    for (record, edge), first, count in zip(records, kept_starts.tolist(),
                                            kept_counts.tolist(), strict=True):
        if count < 2:
            continue
        cum = np.empty(count)
        cum[0] = 0.0
        np.cumsum(steps[first:first + count - 1], out=cum[1:])
        lanes.append(Lane(
            id=record.id, edge_id=edge.id, index=record.index, width=record.width,
            sumo_length=record.length, shape=kept[first:first + count], cum=cum,
            internal=edge.function == "internal", drivable=drivable))
    return lanes


def _allows(lane: LaneRecord, vclass: str) -> bool:
    return vclass in ("", "ignoring") or vclass in lane.allowed


def _drivable_lanes(net: NetFile, vclass: str) -> dict[str, Lane]:
    records = [(record, edge) for edge in net.edges.values()
               if edge.function in ("", "normal", "internal")
               for record in edge.lanes if _allows(record, vclass)]
    return {lane.id: lane for lane in _make_lanes(records, drivable=True)}


def _pedestrian_lanes(net: NetFile, function: str) -> list[Lane]:
    """Sidewalks (``function="normal"``) or crossings that no car may use."""
    records = [(record, edge) for edge in net.edges.values()
               if (edge.function or "normal") == function for record in edge.lanes
               if _allows(record, "pedestrian") and not _allows(record, "passenger")]
    return _make_lanes(records, drivable=False)


def _connections(net: NetFile, lanes: dict[str, Lane]
                 ) -> tuple[dict[str, list[Connection]], dict[str, dict[int, JunctionLink]]]:
    """Every normal drivable lane's moves, with their right of way, and each junction's
    drivable links by link index."""
    rights = _right_of_way(net)
    outgoing: dict[str, list[Connection]] = {}
    links: dict[str, dict[int, JunctionLink]] = {}
    bridges: dict[str, Lane] = {}
    for lane_id, lane in list(lanes.items()):
        if lane.internal:
            continue
        moves = []
        for conn in net.outgoing.get(lane_id, ()):
            via = _via_chain(net, conn.via, conn.to_lane)
            if not via and conn.to_lane in lanes:
                bridge = _bridge_lane(lane, lanes[conn.to_lane])
                if bridge is not None:
                    bridges[bridge.id], via = bridge, (bridge.id,)
            if conn.to_lane in lanes and all(v in lanes or v in bridges for v in via):
                junction, index, yields_to, foes = rights.get(id(conn), ("", -1, (), ()))
                moves.append(Connection(conn.to_lane, via, conn.direction, conn.tls,
                                        conn.tls_index, junction, index, yields_to, foes,
                                        _turns_back(net, lane, lanes[conn.to_lane],
                                                    conn.direction)))
                if junction:
                    links.setdefault(junction, {})[index] = JunctionLink(lane_id, via)
        outgoing[lane_id] = moves
    lanes.update(bridges)
    return outgoing, links


def _bridge_lane(source: Lane, target: Lane) -> Lane | None:
    """For a move with no junction lane (a net built with ``--no-internal-links``), a
    junction lane of our own along :func:`junction_curve`, where SUMO's vehicles jump:
    so that the drivable area, the raster and the drivers hold the path a car takes
    through the junction, as in a net with internal links. None where the lanes meet."""
    curve = junction_curve(source.shape, target.shape)
    if not len(curve):
        return None
    shape = np.vstack([source.shape[-1], curve, target.shape[0]])
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(shape, axis=0).T))])
    name = f":bridge:{source.id}:{target.id}"
    return Lane(id=name, edge_id=name, index=0, width=min(source.width, target.width),
                sumo_length=float(cum[-1]), shape=shape, cum=cum, internal=True, drivable=True)


def junction_curve(before: np.ndarray, after: np.ndarray, count: int = 12) -> np.ndarray:
    """A smooth path from the last point of ``before`` to the first of ``after``,
    leaving and arriving along their directions there, without its end points (empty
    where they meet): a cubic Bezier curve whose control points make it a circular arc
    when the geometry allows one (control length 4/3 tan(turn/4) times the radius)."""
    start, end = before[-1], after[0]
    chord = float(np.hypot(*(end - start)))
    if chord < 0.5:  # [m] the lanes meet: nothing to add
        return np.zeros((0, 2))
    out_dir = _unit(before[-1] - before[-2]) if len(before) > 1 else _unit(end - start)
    in_dir = _unit(after[1] - after[0]) if len(after) > 1 else _unit(end - start)
    turn = abs(math.atan2(out_dir[0] * in_dir[1] - out_dir[1] * in_dir[0],
                          float(out_dir @ in_dir)))  # [rad]
    if turn < 1e-3:
        reach = chord / 3.0
    else:
        radius = chord / (2.0 * math.sin(turn / 2.0))  # [m] of the arc through both ends
        reach = 4.0 / 3.0 * math.tan(turn / 4.0) * radius
    controls = (start, start + reach * out_dir, end - reach * in_dir, end)
    t = np.linspace(0.0, 1.0, count + 2)[1:-1, None]
    weights = ((1 - t) ** 3, 3 * (1 - t) ** 2 * t, 3 * (1 - t) * t ** 2, t ** 3)
    return sum(w * p for w, p in zip(weights, controls, strict=True))


def _unit(vector: np.ndarray) -> np.ndarray:
    return vector / max(float(np.hypot(*vector)), 1e-9)


def _turns_back(net: NetFile, source: Lane, target: Lane, direction: str) -> bool:
    """A turnaround: SUMO's direction "t", or a move onto an edge that ends at the node
    this lane's edge starts from (what sumolib counts as the way back)."""
    if direction == "t":
        return True
    start, end = net.edges[source.edge_id], net.edges[target.edge_id]
    return end.to_node == start.from_node


def _right_of_way(net: NetFile) -> dict[int, tuple[str, int, tuple[int, ...], tuple[int, ...]]]:
    """For each connection (by ``id``): its junction, link index, and the link indices
    it yields to and conflicts with, read from the junction's ``<request>`` rows. A
    junction's links are its incoming lanes' connections in order, pedestrian ones
    left out (as SUMO and sumolib number them)."""
    found = {}
    for junction in net.junctions:
        if not junction.responses:
            continue
        for index, conn in enumerate(_junction_link_order(net, junction)):
            response = junction.responses.get(index, "")
            foe = junction.foes.get(index, "")
            found[id(conn)] = (junction.id, index, _set_bits(response), _set_bits(foe))
    return found


def _junction_link_order(net: NetFile, junction: JunctionRecord) -> list[ConnectionRecord]:
    order = []
    for lane_id in junction.inc_lanes:
        if lane_id.rsplit("_", 1)[0] not in net.edges:
            continue  # a lane of an edge the reader leaves out
        for conn in net.outgoing.get(lane_id, ()):
            source = net.lane_edge[conn.from_lane].function
            target = net.lane_edge[conn.to_lane].function
            if target == "walkingarea" or (source == "walkingarea" and target != "crossing"):
                continue
            order.append(conn)
    return order


def _set_bits(bits: str) -> tuple[int, ...]:
    """Link indices set in a SUMO request bit string (its last character is link 0)."""
    return tuple(i for i, bit in enumerate(reversed(bits)) if bit == "1")


def _via_chain(net: NetFile, first: str, to_lane: str) -> tuple[str, ...]:
    """Internal lanes from ``first`` to ``to_lane``: a turn that waits inside the junction
    (an internal junction) is split into several internal lanes."""
    chain = []
    current = first
    while current and len(chain) < 8:
        chain.append(current)
        onward = [c.via for c in net.outgoing.get(current, ()) if c.to_lane == to_lane]
        current = onward[0] if onward else ""
    return tuple(chain)


def _edge_lanes(lanes: dict[str, Lane]) -> dict[str, list[str]]:
    by_edge: dict[str, list[Lane]] = {}
    for lane in lanes.values():
        if not lane.internal:
            by_edge.setdefault(lane.edge_id, []).append(lane)
    return {edge: [lane.id for lane in sorted(group, key=lambda la: la.index)]
            for edge, group in by_edge.items()}


def _opposite_edges(net: NetFile, edge_lanes: dict[str, list[str]]) -> dict[str, str]:
    """Map each drivable edge to the drivable edge running the other way, if any."""
    by_nodes: dict[tuple[str, str], str] = {}
    for edge_id in edge_lanes:
        edge = net.edges[edge_id]
        by_nodes[(edge.from_node, edge.to_node)] = edge_id
    opposite = {}
    for (start, end), edge_id in by_nodes.items():
        if (end, start) in by_nodes:
            opposite[edge_id] = by_nodes[(end, start)]
    return opposite


def _junction_shapes(net: NetFile) -> list[np.ndarray]:
    shapes = []
    for junction in net.junctions:
        shape = np.asarray(junction.shape, dtype=np.float64).reshape(-1, 2)
        if len(shape) >= 3:
            shapes.append(shape)
    return shapes


def _lane_surfaces(lanes: list[Lane]) -> np.ndarray:
    """Each lane's surface, 5 cm wider on each side (which closes seams between lanes)."""
    lines = [LineString(lane.shape) for lane in lanes]
    widths = np.array([lane.width / 2 + 0.05 for lane in lanes])
    polygons = shapely.buffer(lines, widths, cap_style="flat", join_style="round")
    keep = [isinstance(p, (Polygon, shapely.MultiPolygon)) and not p.is_empty
            for p in polygons]
    return np.asarray(polygons, dtype=object)[np.array(keep, bool)] if len(polygons) \
        else np.zeros(0, dtype=object)


def _drivable_area(lanes, junction_shapes: list[np.ndarray]) -> shapely.Geometry:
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

