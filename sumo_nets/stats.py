#!/usr/bin/env python3
"""Measure every town in sumo_nets/ and write sumo_nets/stats.json.

    python sumo_nets/stats.py                      # all sumo_nets/*.net.xml -> stats.json
    python sumo_nets/stats.py my.net.xml[.gz] ...  # just print the stats of other nets

Per town: km of passenger-drivable lanes, edge / junction counts, bounding
box, roundabouts, max drivable lanes per edge, sidewalks, crossings, traffic
lights and whether the passenger network is strongly connected.  The helpers
(`analyse`, `passenger_graph`, `strongly_connected`) are also used by
build.py to verify freshly built nets.
"""

from __future__ import annotations

import json
import sys
from collections import deque
from pathlib import Path

import sumolib

HERE = Path(__file__).resolve().parent
VCLASS = "passenger"


def load(path: Path | str) -> sumolib.net.Net:
    return sumolib.net.readNet(str(path), withInternal=True)


def normal_edges(net) -> list:
    """Non-internal edges (no internal / crossing / walkingarea edges)."""
    return [e for e in net.getEdges(withInternal=False) if e.getFunction() == ""]


def drivable_lanes(edge) -> list:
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


def analyse(path: Path | str) -> dict:
    net = load(path)
    edges = normal_edges(net)
    drive_edges = [e for e in edges if drivable_lanes(e)]
    junctions = [
        n for n in net.getNodes() if n.getType() != "internal" and not n.getID().startswith(":")
    ]

    # bounding box of everything drawn: all lane shapes (internal ones
    # included) and junction shapes
    xs: list[float] = []
    ys: list[float] = []
    for e in net.getEdges(withInternal=True):
        for lane in e.getLanes():
            for x, y in lane.getShape():
                xs.append(x)
                ys.append(y)
    for n in junctions:
        for x, y in n.getShape() or [n.getCoord()[:2]]:
            xs.append(x)
            ys.append(y)
    xmin, ymin, xmax, ymax = min(xs), min(ys), max(xs), max(ys)

    sidewalk_lanes = [
        lane
        for e in edges
        for lane in e.getLanes()
        if lane.allows("pedestrian") and not lane.allows(VCLASS)
    ]
    # lanes that are neither passenger-drivable nor pedestrian-only
    other_lanes = [
        lane
        for e in edges
        for lane in e.getLanes()
        if not lane.allows(VCLASS) and not lane.allows("pedestrian")
    ]
    crossings = [e for e in net.getEdges(withInternal=True) if e.getFunction() == "crossing"]
    tls_junctions = [n for n in junctions if "traffic_light" in n.getType()]

    g = passenger_graph(net)
    g_no_u = passenger_graph(net, allow_uturns=False)
    dead_ends = sorted(k for k, v in g_no_u.items() if not v)
    km = sum(lane.getLength() for e in drive_edges for lane in drivable_lanes(e)) / 1000.0
    return {
        "passenger_lane_km": round(km, 3),
        "edges": len(edges),
        "passenger_edges": len(drive_edges),
        "junctions": len(junctions),
        "bbox_m": {
            "xmin": round(xmin, 1),
            "ymin": round(ymin, 1),
            "xmax": round(xmax, 1),
            "ymax": round(ymax, 1),
            "width": round(xmax - xmin, 1),
            "height": round(ymax - ymin, 1),
        },
        "roundabouts": len(net.getRoundabouts()),
        "max_lanes_per_edge": max((len(drivable_lanes(e)) for e in edges), default=0),
        "has_sidewalks": bool(sidewalk_lanes),
        "sidewalk_lanes": len(sidewalk_lanes),
        "other_non_passenger_lanes": len(other_lanes),
        "crossings": len(crossings),
        "traffic_lights": len(tls_junctions) + len(net.getTrafficLights()),
        "strongly_connected": strongly_connected(g),
        "strongly_connected_without_uturns": strongly_connected(g_no_u),
        "edges_needing_uturn": dead_ends,
    }


def main(argv: list[str]) -> int:
    if argv:  # ad-hoc check of other nets: print, do not touch stats.json
        print(json.dumps({p: analyse(p) for p in argv}, indent=2, sort_keys=True))
        return 0
    towns = sorted(HERE.glob("*.net.xml"))
    if not towns:
        print("no sumo_nets/*.net.xml found - run python sumo_nets/build.py", file=sys.stderr)
        return 1
    stats = {}
    for path in towns:
        name = path.name[: -len(".net.xml")]
        stats[name] = analyse(path)
        s = stats[name]
        b = s["bbox_m"]
        print(
            f"{name:10s} {s['passenger_lane_km']:7.3f} km  {s['edges']:4d} edges  "
            f"{s['junctions']:3d} junctions  {b['width']:.0f} x {b['height']:.0f} m  "
            f"roundabouts={s['roundabouts']}  maxlanes={s['max_lanes_per_edge']}  "
            f"sidewalks={s['has_sidewalks']}  crossings={s['crossings']}  "
            f"tls={s['traffic_lights']}  strongly_connected={s['strongly_connected']}"
        )
    out = HERE / "stats.json"
    out.write_text(json.dumps(stats, indent=2, sort_keys=True) + "\n")
    print(f"wrote {out.relative_to(HERE.parent)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
