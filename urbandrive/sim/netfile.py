"""A lean, streaming reader of SUMO ``.net.xml`` files: only what urbandrive uses.

sumolib's ``readNet`` builds a full object graph (edges, lanes, nodes, connections with
back references) through SAX callbacks; on a 20 x 20 km city of 81 MB that takes about a
minute and over a gigabyte. This reader parses the same file with expat in one pass and
keeps plain records: edges and their lanes, junctions with their right-of-way rows, and
connections. It reads what ``sumolib.net.readNet(path, withInternal=True)`` reads for
those elements, in the same order, with the same defaults (lane width 3.2 m, sumolib's
``get_allowed`` for permissions), so the :class:`~urbandrive.sim.network.Network` built
from it is the same (tested on the bundled towns, the real cities and procedural towns).
"""

from __future__ import annotations

import gzip
from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

from sumolib.net.lane import get_allowed

DEFAULT_LANE_WIDTH = 3.2  # [m] SUMO's and sumolib's default
KEPT_FUNCTIONS = ("", "internal", "crossing", "walkingarea")  # edges sumolib keeps


@dataclass(eq=False, slots=True)
class LaneRecord:
    id: str
    index: int  # position in its edge, 0 first
    length: float  # [m] SUMO's lane length
    width: float  # [m]
    allowed: frozenset[str]  # vehicle classes that may use it
    shape_text: str  # centreline as in the file, parsed on use (a city has 10^5 lanes)

    @property
    def shape(self) -> list[tuple[float, float]]:
        """The centreline [m]."""
        return parse_shape(self.shape_text)


@dataclass(eq=False, slots=True)
class EdgeRecord:
    id: str
    function: str  # "" for a normal edge, else SUMO's function
    from_node: str
    to_node: str
    lanes: list[LaneRecord] = field(default_factory=list)


@dataclass(frozen=True, slots=True)
class ConnectionRecord:
    from_lane: str
    to_lane: str
    via: str  # first junction-internal lane, "" if none
    direction: str
    tls: str  # "" if no traffic light
    tls_index: int  # -1 if no traffic light


@dataclass(eq=False, slots=True)
class JunctionRecord:
    id: str
    shape: list[tuple[float, float]]  # [m]
    inc_lanes: list[str]
    responses: dict[int, str] = field(default_factory=dict)  # link index -> bits
    foes: dict[int, str] = field(default_factory=dict)  # link index -> bits


@dataclass(eq=False)
class NetFile:
    """The parts of one net file urbandrive reads, each in file order."""

    boundary: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax [m] (convBoundary)
    edges: dict[str, EdgeRecord]
    lanes: dict[str, LaneRecord]
    lane_edge: dict[str, EdgeRecord]  # lane id -> its edge
    junctions: list[JunctionRecord]  # normal junctions (internal ones left out), in
    #                                  sumolib's node order: first mentioned by an edge
    outgoing: dict[str, list[ConnectionRecord]]  # from lane -> its connections


def parse_shape(text: str) -> list[tuple[float, float]]:
    """SUMO's ``"x,y[,z] x,y[,z] ..."`` -> 2D points [m]."""
    points = []
    for point in text.split():
        parts = point.split(",")
        points.append((float(parts[0]), float(parts[1])))
    return points


class _Reader:
    """expat callbacks that fill a :class:`NetFile`."""

    def __init__(self) -> None:
        self.boundary = (0.0, 0.0, 0.0, 0.0)
        self.edges: dict[str, EdgeRecord] = {}
        self.lanes: dict[str, LaneRecord] = {}
        self.lane_edge: dict[str, EdgeRecord] = {}
        self.junctions: dict[str, JunctionRecord] = {}
        self.node_order: dict[str, None] = {}  # node ids, first mentioned first (sumolib's)
        self.outgoing: dict[str, list[ConnectionRecord]] = {}
        self._edge: EdgeRecord | None = None
        self._junction: JunctionRecord | None = None
        self._allowed: dict[tuple[str | None, str | None], frozenset[str]] = {}

    def start(self, name: str, attrs: dict[str, str]) -> None:
        handler = getattr(self, "on_" + name, None)
        if handler is not None:
            handler(attrs)

    def on_location(self, attrs: dict[str, str]) -> None:
        xmin, ymin, xmax, ymax = (float(v) for v in attrs["convBoundary"].split(","))
        self.boundary = (xmin, ymin, xmax, ymax)

    def on_edge(self, attrs: dict[str, str]) -> None:
        function = attrs.get("function", "")
        if function not in KEPT_FUNCTIONS:
            self._edge = None
            return
        edge_id = attrs["id"]
        if function:  # sumolib gives junction-internal edges their junction as both nodes
            start = end = edge_id[1:edge_id.rfind("_")]
        else:
            start, end = attrs.get("from", ""), attrs.get("to", "")
        self._edge = self.edges[edge_id] = EdgeRecord(edge_id, function, start, end)
        self.node_order.update(dict.fromkeys(node for node in (start, end) if node))

    def on_lane(self, attrs: dict[str, str]) -> None:
        edge = self._edge
        if edge is None:
            return
        key = (attrs.get("allow"), attrs.get("disallow"))
        if key not in self._allowed:
            self._allowed[key] = frozenset(get_allowed(*key))
        lane = LaneRecord(attrs["id"], len(edge.lanes), float(attrs["length"]),
                          float(attrs.get("width", DEFAULT_LANE_WIDTH)), self._allowed[key],
                          attrs.get("shape", ""))
        edge.lanes.append(lane)
        self.lanes[lane.id] = lane
        self.lane_edge[lane.id] = edge

    def on_junction(self, attrs: dict[str, str]) -> None:
        if attrs["id"].startswith(":"):
            return  # an internal junction: its rows, if any, stay with the last normal one
        self._junction = JunctionRecord(attrs["id"], parse_shape(attrs.get("shape", "")),
                                        attrs["incLanes"].split(" "))
        self.junctions[self._junction.id] = self._junction
        self.node_order[self._junction.id] = None

    def on_request(self, attrs: dict[str, str]) -> None:
        if self._junction is not None:
            index = int(attrs["index"])
            self._junction.foes[index] = attrs["foes"]
            self._junction.responses[index] = attrs["response"]

    def on_connection(self, attrs: dict[str, str]) -> None:
        from_edge, to_edge = self.edges.get(attrs["from"]), self.edges.get(attrs["to"])
        if from_edge is None or to_edge is None:
            return  # an edge sumolib leaves out (a macro connector)
        from_lane = from_edge.lanes[int(attrs["fromLane"])].id
        to_lane = to_edge.lanes[int(attrs["toLane"])].id
        tls = attrs.get("tl", "")
        self.outgoing.setdefault(from_lane, []).append(ConnectionRecord(
            from_lane, to_lane, attrs.get("via", ""), attrs["dir"], tls,
            int(attrs["linkIndex"]) if tls else -1))


def read_net_file(path: Path) -> NetFile:
    """Parse ``path`` (plain or gzipped) in one streaming pass. Raises ``expat.ExpatError``
    for malformed XML and ``KeyError``/``ValueError``/``IndexError`` for a net whose
    elements lack what SUMO always writes."""
    reader = _Reader()
    parser = expat.ParserCreate()
    parser.buffer_text = True
    parser.StartElementHandler = reader.start
    with path.open("rb") as probe:
        gzipped = probe.read(2) == b"\x1f\x8b"
    with (gzip.open(path, "rb") if gzipped else path.open("rb")) as handle:
        parser.ParseFile(handle)
    junctions = [reader.junctions[node] for node in reader.node_order
                 if node in reader.junctions]
    return NetFile(reader.boundary, reader.edges, reader.lanes, reader.lane_edge, junctions,
                   reader.outgoing)
