"""Measure the towns in urbandrive/sumo_nets/ and write its stats.json.

    python scripts/towns stats                     # sumo_nets/*.net.xml -> stats.json
    python scripts/towns stats my.net.xml[.gz] ... # only print other nets' stats

Per town: km of passenger-drivable lanes, edge / junction counts, bounding
box, roundabouts, max drivable lanes per edge, sidewalks, crossings, traffic
lights, whether the passenger network is strongly connected, and the
tightest turning radius a car has to drive through any junction.  The
measurements themselves (`passenger_graph`, `strongly_connected`,
`junction_radii`, ...) live in urbandrive.netbuild.analysis; `analyse` is
also used by the verify module.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from scripts.towns.paths import NETS, require, shown
from urbandrive.netbuild.analysis import (
    VCLASS,
    drivable_lanes,
    load,
    min_junction_radius,
    normal_edges,
    passenger_graph,
    strongly_connected,
)


def analyse(path: Path | str) -> dict:
    """The statistics of the net at ``path`` (one entry of stats.json)."""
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
    radius, radius_lane = min_junction_radius(path)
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
        "traffic_lights": len({n.getID() for n in tls_junctions}
                              | {tls.getID() for tls in net.getTrafficLights()}),
        "strongly_connected": strongly_connected(g),
        "strongly_connected_without_uturns": strongly_connected(g_no_u),
        "edges_needing_uturn": dead_ends,
        "min_junction_turn_radius_m": round(radius, 1) if math.isfinite(radius) else None,
        "min_junction_turn_radius_lane": radius_lane,
    }


def print_stats(nets: list[str]) -> int:
    """Ad-hoc check of other nets: print their stats as JSON, do not touch stats.json."""
    print(json.dumps({p: analyse(p) for p in nets}, indent=2, sort_keys=True))
    return 0


def write_stats() -> int:
    """Measure every urbandrive/sumo_nets/*.net.xml, print a line per town and
    write urbandrive/sumo_nets/stats.json.  Returns the exit code."""
    require(NETS)
    towns = sorted(NETS.glob("*.net.xml"))
    if not towns:
        print(
            f"no {shown(NETS)}/*.net.xml found - run python scripts/towns",
            file=sys.stderr,
        )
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
            f"tls={s['traffic_lights']}  strongly_connected={s['strongly_connected']}  "
            f"junction_turn_radius>={s['min_junction_turn_radius_m']} m"
        )
    out = NETS / "stats.json"
    out.write_text(json.dumps(stats, indent=2, sort_keys=True) + "\n")
    print(f"wrote {shown(out)}")
    return 0
