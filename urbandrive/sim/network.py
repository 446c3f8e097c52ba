"""Load a SUMO network once: lanes, drivable area, spatial index, spawn points.

This module reads ``.net.xml`` / ``.net.xml.gz`` files with sumolib (a pure XML
reader); it never talks to a running simulation. Only ``sim/sumo.py`` does that.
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

import networkx as nx
import numpy as np
import shapely
import sumolib
from shapely.geometry import LineString, Point, Polygon
from shapely.prepared import PreparedGeometry, prep

from urbandrive.io import file_sha256

# the bundled towns: package data, a real folder in a source checkout and in an installed wheel
BUNDLED_NETS_DIR = Path(str(resources.files("urbandrive") / "sumo_nets"))
REAL_NETS_DIR = BUNDLED_NETS_DIR / "real"  # published real-city nets (EPL-2.0)


class NetworkError(ValueError):
    """The network file cannot be used for driving."""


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


@dataclass(frozen=True)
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


@dataclass(frozen=True)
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
    drivable_area: shapely.Geometry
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
    _area_cache: dict[float, PreparedGeometry] = field(default_factory=dict, repr=False)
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
        """Normal lanes of edges where no lane has a way on (no connection, not even a
        U-turn): the net ends there, and a vehicle arrives at their end."""
        return frozenset(lane_id for ids in self.edge_lanes.values()
                         if not any(self.outgoing.get(i) for i in ids) for lane_id in ids)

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

    def prepared_area(self, margin: float) -> PreparedGeometry:
        """The drivable area grown by ``margin`` [m], prepared for fast ``contains``."""
        if margin not in self._area_cache:
            area = self.drivable_area.buffer(margin) if margin > 0 else self.drivable_area
            self._area_cache[margin] = prep(area)
        return self._area_cache[margin]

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
        net = sumolib.net.readNet(str(path), withInternal=True)
    except Exception as exc:  # noqa: BLE001 - sumolib raises SAX, OS, value errors alike
        raise NetworkError(f"could not read SUMO network {path}: {exc}. Is the file complete?"
                           " Rebuild it with netconvert.") from None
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


def _build_network(net: sumolib.net.Net, path: Path, sha256: str, vclass: str,
                   lefthand: bool) -> Network:
    lanes = _drivable_lanes(net, vclass)
    if not any(not lane.internal for lane in lanes.values()):
        raise NetworkError(
            f"{path} has no lane that vClass '{vclass}' may use, so the ego cannot drive there."
            " Use a net with road lanes (e.g. netconvert --keep-edges.by-vclass passenger).")
    edge_lanes = _edge_lanes(lanes)
    xmin, ymin, xmax, ymax = net.getBoundary()
    outgoing, junction_links = _connections(net, lanes)
    network = Network(
        path=path, sha256=sha256, vclass=vclass, lanes=lanes,
        outgoing=outgoing, junction_links=junction_links,
        bounds=(float(xmin), float(ymin), float(xmax), float(ymax)),
        drivable_area=_drivable_area(lanes.values(), _junction_shapes(net)),
        junction_shapes=_junction_shapes(net),
        sidewalks=_pedestrian_lanes(net, function="normal"),
        crossings=_pedestrian_lanes(net, function="crossing"),
        edge_lanes=edge_lanes,
        opposite_edge=_opposite_edges(net, edge_lanes),
        lefthand=lefthand,
    )
    components = strongly_connected_lanes(network)
    network.component_sizes = [len(part) for part in components]
    network.spawn_lanes = sorted(components[0])
    _check_has_loop(network)
    return network


def _check_has_loop(network: Network) -> None:
    """Refuse a net where no drivable loop exists: every episode would end at a dead end."""
    if len(network.spawn_lanes) != 1:
        return
    only = network.spawn_lanes[0]
    if all(move.to_lane != only for move in network.outgoing.get(only, ())):
        raise NetworkError(
            f"{network.path} has no loop of drivable lanes (its largest strongly connected"
            f" part is the single lane '{only}'), so every episode would end at a dead end."
            " Use a net whose roads connect back (check it with: python -m urbandrive.nets"
            " check PATH).")


def strongly_connected_lanes(network: Network) -> list[set[str]]:
    """Normal drivable lanes grouped into strongly connected parts, largest first. A car
    can reach every lane of its part from every other: along connections through
    junctions, and by changing lanes within an edge."""
    graph = nx.DiGraph()
    graph.add_nodes_from(network.outgoing)
    for lane_id, moves in network.outgoing.items():
        graph.add_edges_from((lane_id, move.to_lane) for move in moves)
    for lane_ids in network.edge_lanes.values():
        for right, left in zip(lane_ids, lane_ids[1:], strict=False):
            graph.add_edges_from([(right, left), (left, right)])
    parts = sorted(nx.strongly_connected_components(graph), key=lambda part: (-len(part),
                                                                              min(part)))
    return [set(part) for part in parts]


def _make_lane(lane: sumolib.net.lane.Lane, drivable: bool) -> Lane | None:
    shape = _dedupe(np.asarray(lane.getShape(), dtype=np.float64)[:, :2])
    if len(shape) < 2:
        return None
    steps = np.hypot(*np.diff(shape, axis=0).T)
    edge = lane.getEdge()
    return Lane(
        id=lane.getID(), edge_id=edge.getID(), index=lane.getIndex(),
        width=float(lane.getWidth()), sumo_length=float(lane.getLength()), shape=shape,
        cum=np.concatenate([[0.0], np.cumsum(steps)]),
        internal=edge.getFunction() == "internal", drivable=drivable)


def _dedupe(points: np.ndarray) -> np.ndarray:
    """Drop consecutive duplicate points, which make zero-length segments."""
    if len(points) < 2:
        return points
    keep = np.concatenate([[True], np.hypot(*np.diff(points, axis=0).T) > 1e-6])
    return points[keep]


def _drivable_lanes(net: sumolib.net.Net, vclass: str) -> dict[str, Lane]:
    lanes: dict[str, Lane] = {}
    for edge in net.getEdges(withInternal=True):
        if edge.getFunction() not in ("", "normal", "internal"):
            continue
        for sumo_lane in edge.getLanes():
            if sumo_lane.allows(vclass):
                lane = _make_lane(sumo_lane, drivable=True)
                if lane is not None:
                    lanes[lane.id] = lane
    return lanes


def _pedestrian_lanes(net: sumolib.net.Net, function: str) -> list[Lane]:
    """Sidewalks (``function="normal"``) or crossings that no car may use."""
    found = []
    for edge in net.getEdges(withInternal=True):
        if (edge.getFunction() or "normal") != function:
            continue
        for sumo_lane in edge.getLanes():
            if sumo_lane.allows("pedestrian") and not sumo_lane.allows("passenger"):
                lane = _make_lane(sumo_lane, drivable=False)
                if lane is not None:
                    found.append(lane)
    return found


def _connections(net: sumolib.net.Net, lanes: dict[str, Lane]
                 ) -> tuple[dict[str, list[Connection]], dict[str, dict[int, JunctionLink]]]:
    """Every normal drivable lane's moves, with their right of way, and each junction's
    drivable links by link index."""
    rights = _right_of_way(net)
    outgoing: dict[str, list[Connection]] = {}
    links: dict[str, dict[int, JunctionLink]] = {}
    for lane_id, lane in lanes.items():
        if lane.internal:
            continue
        moves = []
        for conn in net.getLane(lane_id).getOutgoing():
            to_id = conn.getToLane().getID()
            via = _via_chain(net, conn.getViaLaneID(), to_id)
            if to_id in lanes and all(v in lanes for v in via):
                junction, index, yields_to, foes = rights.get(id(conn), ("", -1, (), ()))
                moves.append(Connection(to_id, via, conn.getDirection(), conn.getTLSID() or "",
                                        int(conn.getTLLinkIndex()), junction, index,
                                        yields_to, foes))
                if junction:
                    links.setdefault(junction, {})[index] = JunctionLink(lane_id, via)
        outgoing[lane_id] = moves
    return outgoing, links


def _right_of_way(net: sumolib.net.Net) -> dict[int, tuple[str, int, tuple[int, ...],
                                                          tuple[int, ...]]]:
    """For each connection (by ``id``): its junction, link index, and the link indices
    it yields to and conflicts with, read from the junction's ``<request>`` rows. A
    junction's links are its incoming lanes' connections in order, pedestrian ones
    left out (as SUMO and sumolib number them)."""
    found = {}
    for node in net.getNodes():
        responses, foes = getattr(node, "_prohibits", {}), getattr(node, "_foes", {})
        if not responses:
            continue
        for index, conn in enumerate(_junction_link_order(net, node)):
            response, foe = responses.get(index, ""), foes.get(index, "")
            found[id(conn)] = (node.getID(), index, _set_bits(response), _set_bits(foe))
    return found


def _junction_link_order(net: sumolib.net.Net, node: sumolib.net.node.Node) -> list:
    order = []
    for lane_id in getattr(node, "_incLanes", []):
        if not net.hasEdge(lane_id.rsplit("_", 1)[0]):
            continue  # a crossing or walking area: no connections of its own here
        for conn in net.getLane(lane_id).getOutgoing():
            source = conn.getFromLane().getEdge().getFunction()
            target = conn.getToLane().getEdge().getFunction()
            if target == "walkingarea" or (source == "walkingarea" and target != "crossing"):
                continue
            order.append(conn)
    return order


def _set_bits(bits: str) -> tuple[int, ...]:
    """Link indices set in a SUMO request bit string (its last character is link 0)."""
    return tuple(i for i, bit in enumerate(reversed(bits)) if bit == "1")


def _via_chain(net: sumolib.net.Net, first: str, to_lane: str) -> tuple[str, ...]:
    """Internal lanes from ``first`` to ``to_lane``: a turn that waits inside the junction
    (an internal junction) is split into several internal lanes."""
    chain = []
    current = first
    while current and len(chain) < 8:
        chain.append(current)
        onward = [c.getViaLaneID() for c in net.getLane(current).getOutgoing()
                  if c.getToLane().getID() == to_lane]
        current = onward[0] if onward else ""
    return tuple(chain)


def _edge_lanes(lanes: dict[str, Lane]) -> dict[str, list[str]]:
    by_edge: dict[str, list[Lane]] = {}
    for lane in lanes.values():
        if not lane.internal:
            by_edge.setdefault(lane.edge_id, []).append(lane)
    return {edge: [lane.id for lane in sorted(group, key=lambda la: la.index)]
            for edge, group in by_edge.items()}


def _opposite_edges(net: sumolib.net.Net, edge_lanes: dict[str, list[str]]) -> dict[str, str]:
    """Map each drivable edge to the drivable edge running the other way, if any."""
    by_nodes: dict[tuple[str, str], str] = {}
    for edge_id in edge_lanes:
        edge = net.getEdge(edge_id)
        by_nodes[(edge.getFromNode().getID(), edge.getToNode().getID())] = edge_id
    opposite = {}
    for (start, end), edge_id in by_nodes.items():
        if (end, start) in by_nodes:
            opposite[edge_id] = by_nodes[(end, start)]
    return opposite


def _junction_shapes(net: sumolib.net.Net) -> list[np.ndarray]:
    shapes = []
    for node in net.getNodes():
        shape = np.asarray(node.getShape() or [], dtype=np.float64)
        if len(shape) >= 3:
            shapes.append(shape[:, :2])
    return shapes


def _drivable_area(lanes, junction_shapes: list[np.ndarray]) -> shapely.Geometry:
    """Union of every drivable lane's surface (a 5 cm overlap closes seams between lanes)
    and the paved junction areas they cross."""
    lanes = list(lanes)
    lines = [LineString(lane.shape) for lane in lanes]
    widths = np.array([lane.width / 2 + 0.05 for lane in lanes])
    polygons = shapely.buffer(lines, widths, cap_style="flat", join_style="round")
    polygons = [p for p in polygons if isinstance(p, (Polygon, shapely.MultiPolygon))
                and not p.is_empty]
    junctions = np.array([Polygon(shape).buffer(0) for shape in junction_shapes], dtype=object)
    road = shapely.union_all(polygons)
    if len(junctions):
        shapely.prepare(road)  # one big polygon against thousands of junctions
        keep = shapely.is_valid(junctions) & ~shapely.is_empty(junctions) \
            & shapely.intersects(road, junctions)
        shapely.destroy_prepared(road)
        junctions = junctions[keep]
    return shapely.union_all([road, *junctions])

