"""Lanes, their moves and the junctions' right of way, from the records of a net file
(:mod:`urbandrive.sim.netfile`)."""

from __future__ import annotations

import math

import numpy as np

from urbandrive.sim.netfile import ConnectionRecord, EdgeRecord, JunctionRecord, LaneRecord, NetFile
from urbandrive.sim.network.model import Connection, JunctionLink, Lane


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


def drivable_lanes(net: NetFile, vclass: str) -> dict[str, Lane]:
    records = [(record, edge) for edge in net.edges.values()
               if edge.function in ("", "normal", "internal")
               for record in edge.lanes if _allows(record, vclass)]
    return {lane.id: lane for lane in _make_lanes(records, drivable=True)}


def pedestrian_lanes(net: NetFile, function: str) -> list[Lane]:
    """Sidewalks (``function="normal"``) or crossings that no car may use."""
    records = [(record, edge) for edge in net.edges.values()
               if (edge.function or "normal") == function for record in edge.lanes
               if _allows(record, "pedestrian") and not _allows(record, "passenger")]
    return _make_lanes(records, drivable=False)


def connections(net: NetFile, lanes: dict[str, Lane]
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


def crossing_links(net: NetFile) -> dict[str, dict[int, str]]:
    """Each junction's pedestrian crossings by link index (the crossing lane each
    walking area's link enters), in SUMO's link numbering."""
    found: dict[str, dict[int, str]] = {}
    for junction in net.junctions:
        if not junction.responses:
            continue
        for index, conn in enumerate(_junction_link_order(net, junction)):
            if net.lane_edge[conn.to_lane].function == "crossing":
                found.setdefault(junction.id, {})[index] = conn.to_lane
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


def lanes_by_edge(lanes: dict[str, Lane]) -> dict[str, list[str]]:
    by_edge: dict[str, list[Lane]] = {}
    for lane in lanes.values():
        if not lane.internal:
            by_edge.setdefault(lane.edge_id, []).append(lane)
    return {edge: [lane.id for lane in sorted(group, key=lambda la: la.index)]
            for edge, group in by_edge.items()}


def opposite_edges(net: NetFile, edge_lanes: dict[str, list[str]]) -> dict[str, str]:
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


def junction_shapes(net: NetFile) -> list[np.ndarray]:
    shapes = []
    for junction in net.junctions:
        shape = np.asarray(junction.shape, dtype=np.float64).reshape(-1, 2)
        if len(shape) >= 3:
            shapes.append(shape)
    return shapes
