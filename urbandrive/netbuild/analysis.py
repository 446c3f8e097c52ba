"""Measurements of a built net (sumolib and its XML), used to build and check towns.

The passenger network as an edge-level graph (passenger_graph) and whether
it is strongly connected, and the turning radius [m] of every path a
passenger car can take through a junction (junction_paths, junction_radii:
arc length / heading change over RADIUS_WINDOW metres of the path, its
vertices rounded off so that a sampled curve measures as that curve).
"""

from __future__ import annotations

import functools
import gzip
import math
import xml.etree.ElementTree as ET
from collections import deque
from pathlib import Path

import numpy as np
import sumolib

VCLASS = "passenger"
RADIUS_WINDOW = 2.0  # [m] arc length over which a turning radius is measured


def load(path: Path | str) -> sumolib.net.Net:
    """The net at ``path`` (.net.xml or .net.xml.gz), internal edges included."""
    return sumolib.net.readNet(str(path), withInternal=True)


def normal_edges(net) -> list:
    """Non-internal edges (no internal / crossing / walkingarea edges)."""
    return [e for e in net.getEdges(withInternal=False) if e.getFunction() == ""]


def drivable_lanes(edge) -> list:
    """The lanes of ``edge`` that allow passenger cars."""
    return [lane for lane in edge.getLanes() if lane.allows(VCLASS)]


def passenger_graph(net, allow_uturns: bool = True) -> dict[str, set[str]]:
    """Edge-level successor graph of the passenger network.  A connection
    counts if both its lanes allow passenger cars; with allow_uturns=False
    turnaround ('t') connections are ignored."""
    graph: dict[str, set[str]] = {}
    for e in normal_edges(net):
        if not drivable_lanes(e):
            continue
        succ = graph.setdefault(e.getID(), set())
        for to_edge, conns in e.getOutgoing().items():
            for c in conns:
                if not (c.getFromLane().allows(VCLASS) and c.getToLane().allows(VCLASS)):
                    continue
                if not allow_uturns and c.getDirection() == "t":
                    continue
                succ.add(to_edge.getID())
    return graph


def _reach(graph: dict[str, set[str]], start: str) -> set[str]:
    """Every node of ``graph`` reachable from ``start`` (BFS)."""
    seen = {start}
    todo = deque([start])
    while todo:
        for nxt in graph.get(todo.popleft(), ()):
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def strongly_connected(graph: dict[str, set[str]]) -> bool:
    """True iff every edge can reach every other edge (forward BFS from one
    edge reaches all, and so does a BFS on the reversed graph)."""
    if not graph:
        return False
    start = min(graph)
    if len(_reach(graph, start)) != len(graph):
        return False
    rev: dict[str, set[str]] = {k: set() for k in graph}
    for a, succ in graph.items():
        for b in succ:
            rev.setdefault(b, set()).add(a)
    return len(_reach(rev, start)) == len(graph)


# ----------------------------------------------------------------------------
# curvature of the paths a car follows through junctions
# ----------------------------------------------------------------------------
def _resample(points: np.ndarray, step: float) -> np.ndarray:
    """Points every ``step`` metres along a polyline (its last point included)."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-6])
    points = points[keep]
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    if cum[-1] <= 0:
        return points[:1]
    s = np.arange(0.0, cum[-1] - 0.5 * step, step)
    s = np.append(s, cum[-1])  # the last step is 0.5 to 1.5 steps long
    return np.column_stack([np.interp(s, cum, points[:, 0]), np.interp(s, cum, points[:, 1])])


def _fillet(points: np.ndarray, tolerance: float, step: float) -> np.ndarray:
    """The polyline with every vertex rounded by a circular arc (sampled every
    ``step`` m): the largest arc that uses at most half of each adjacent segment
    and passes within ``tolerance`` m of the vertex.  A polyline that samples a
    curve (SUMO writes curves as polylines, coordinates rounded to 1 cm) becomes
    that curve again; a real kink stays a kink."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    points = points[np.concatenate([[True], seg > 1e-6])]
    if len(points) < 3:
        return points
    out = [points[0]]
    for i in range(1, len(points) - 1):
        a, v, b = points[i - 1], points[i], points[i + 1]
        u0, u1 = v - a, b - v
        l0, l1 = float(np.hypot(*u0)), float(np.hypot(*u1))
        u0, u1 = u0 / l0, u1 / l1
        turn = math.atan2(u0[0] * u1[1] - u0[1] * u1[0], float(u0 @ u1))
        half = abs(turn) / 2
        if half < 1e-9:
            out.append(v)
            continue
        t = min(l0 / 2, l1 / 2)
        if half < math.pi / 2 - 1e-9:  # tangent length of the arc `tolerance` off the vertex
            t = min(t, tolerance * math.tan(half) / (1 / math.cos(half) - 1))
        else:
            t = 0.0
        radius = t / math.tan(half) if t > 0 else 0.0
        n = max(int(math.ceil(radius * abs(turn) / step)), 1)
        p0 = v - t * u0
        normal = np.array([-u0[1], u0[0]]) * math.copysign(1.0, turn)
        centre = p0 + radius * normal
        out.extend(_arc(centre, p0 - centre, turn, n))
    out.append(points[-1])
    return np.array(out)


def _arc(centre: np.ndarray, r0: np.ndarray, turn: float, n: int) -> np.ndarray:
    """``n + 1`` points of the arc about ``centre`` from ``centre + r0`` through ``turn``
    [rad]; the angles' cosines and sines by ``math``, one by one, so that the points are
    bit for bit those of a loop over them."""
    angles = [turn * k / n for k in range(n + 1)]
    c = np.array([math.cos(a) for a in angles])
    s = np.array([math.sin(a) for a in angles])
    return centre + np.column_stack([c * r0[0] - s * r0[1], s * r0[0] + c * r0[1]])


def min_turn_radius(
    points, window: float = RADIUS_WINDOW, step: float = 0.1, tolerance: float = 0.1
) -> float:
    """Smallest turning radius [m] along a polyline: arc length / |heading change|
    over every ``window`` m (slid in ``step`` increments) of the polyline with its
    vertices rounded off (see _fillet: a sampled circle measures as that circle, a
    kink of angle a as about window / a).  inf if straight."""
    pts = _fillet(np.asarray(points, dtype=float), tolerance, step / 2)
    pts = _resample(pts, step)
    if len(pts) < 3:
        return math.inf
    d = np.diff(pts, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    n = max(int(round(window / step)), 1)
    if len(heading) <= n:
        turn, arc = abs(heading[-1] - heading[0]), float(np.hypot(*d.T).sum())
    else:
        turn, arc = float(np.abs(heading[n:] - heading[:-n]).max()), n * step
    return arc / turn if turn > 1e-9 else math.inf


def _shape(text: str) -> np.ndarray:
    """A SUMO ``shape`` attribute ("x,y x,y ...") as an (n, 2) array [m]."""
    return np.array([[float(v) for v in p.split(",")[:2]] for p in text.split()])


def junction_paths(path: Path | str) -> list[tuple[str, np.ndarray]]:
    """Every path a passenger car can take through a junction: for each connection
    between two passenger lanes that runs over internal lanes, the last
    RADIUS_WINDOW metres of the incoming lane, the internal lane(s) (following
    the via chain through internal junctions) and the first RADIUS_WINDOW metres of
    the outgoing lane.  Returned as (first internal lane id, points)."""
    with open(path, "rb") as f:
        gz = f.read(2) == b"\x1f\x8b"
    with (gzip.open if gz else open)(path, "rb") as f:
        root = ET.parse(f).getroot()
    lanes: dict[str, np.ndarray] = {}
    allowed: dict[str, bool] = {}
    for edge in root.iter("edge"):
        if edge.get("function") in ("crossing", "walkingarea"):
            continue
        for lane in edge.iter("lane"):
            lanes[lane.get("id")] = _shape(lane.get("shape"))
            allow, disallow = lane.get("allow"), lane.get("disallow")
            ok = True
            if allow is not None:
                ok = VCLASS in allow.split() or "all" in allow.split()
            elif disallow is not None:
                ok = VCLASS not in disallow.split() and disallow != "all"
            allowed[lane.get("id")] = ok
    nxt: dict[str, tuple[str, str | None]] = {}  # internal lane -> (to lane, via)
    starts = []
    for c in root.iter("connection"):
        frm = f"{c.get('from')}_{c.get('fromLane')}"
        to = f"{c.get('to')}_{c.get('toLane')}"
        if frm not in lanes or to not in lanes:
            continue  # pedestrian links
        if c.get("from").startswith(":"):
            nxt[frm] = (to, c.get("via"))
        elif c.get("via") and c.get("dir") != "t":
            starts.append((frm, c.get("via"), to))
    out = []
    for frm, via, to in starts:
        chain = [via]
        while chain[-1] in nxt and nxt[chain[-1]][1]:
            chain.append(nxt[chain[-1]][1])
        if not all(allowed.get(i, False) for i in (frm, to, *chain)):
            continue
        pieces = [_tail(lanes[frm], RADIUS_WINDOW)]
        pieces += [lanes[i] for i in chain]
        pieces.append(_tail(lanes[to][::-1], RADIUS_WINDOW)[::-1])
        out.append((via, np.concatenate(pieces)))
    return out


def _tail(points: np.ndarray, length: float) -> np.ndarray:
    """The last ``length`` metres of a polyline."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    rev = np.concatenate([[0.0], np.cumsum(seg[::-1])])  # distance from the end
    k = int(np.searchsorted(rev, length))
    if k >= len(rev):
        return points
    i = len(points) - 1 - k  # points[i] lies >= length before the end
    t = (rev[k] - length) / max(rev[k] - rev[k - 1], 1e-12)
    start = points[i] + t * (points[i + 1] - points[i])
    return np.vstack([start, points[i + 1 :]])


def junction_radii(path: Path | str) -> dict[str, tuple[float, str]]:
    """Junction id -> (smallest turning radius [m] of the paths through it, the
    first internal lane of that path)."""
    out: dict[str, tuple[float, str]] = {}
    for lane_id, pts in junction_paths(path):
        node = lane_id[1:].rsplit("_", 2)[0]  # internal lane ids are :NODE_INDEX_LANE
        pts = np.ascontiguousarray(pts, dtype=float)
        r = _path_turn_radius(pts.tobytes(), len(pts))
        if node not in out or r < out[node][0]:
            out[node] = (r, lane_id)
    return out


@functools.lru_cache(maxsize=50_000)
def _path_turn_radius(raw: bytes, count: int) -> float:
    """min_turn_radius of a junction path given as its points' bytes: the junctions a
    growth round left as they were are measured once, not again each round."""
    return min_turn_radius(np.frombuffer(raw).reshape(count, 2))


def min_junction_radius(path: Path | str) -> tuple[float, str]:
    """(smallest turning radius [m] over all junction paths, its internal lane)."""
    return min(junction_radii(path).values(), default=(math.inf, ""))


def min_lane_radius(path: Path | str) -> tuple[float, str]:
    """(smallest turning radius [m] along the normal passenger lanes, that lane)."""
    net = load(path)
    best = (math.inf, "")
    for e in normal_edges(net):
        for lane in drivable_lanes(e):
            r = min_turn_radius(lane.getShape())
            if r < best[0]:
                best = (r, lane.getID())
    return best

