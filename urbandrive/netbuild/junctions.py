"""Junction geometry: a town's plain XML goes through shape_junctions()
before its final netconvert runs (see town.build_town()).

netconvert draws each junction-internal lane as a quadratic Bezier from the
cut-back end of the incoming lane to the cut-back start of the outgoing one.
Its tightest radius is roughly d * cos^2(a/2) / sin(a/2) for a turn by a with
legs of d metres: a car-sized radius needs a junction that is large for a
sharp turn.  The default junction radius (4 m) gives ~1.5-3 m turns.  Two
things no netconvert option does:

 * a node with exactly two neighbours (a bend, e.g. a grid corner) is a
   "simple continuation": its junction stays tiny whatever the radius, so a
   90 degree bend is a ~1.5 m kink.  shape_junctions() replaces the corner
   with a circular arc (BEND_RADIUS) in the edge geometry; the node moves onto
   the middle of the arc, where the two roads are now collinear.
 * one radius for every junction: a turn through an acute corner needs a
   much larger junction than one through a right angle.  shape_junctions()
   gives each node a radius from its sharpest corner (junction_radius()),
   grow_junctions() then enlarges every junction whose tightest internal lane
   is still below TARGET_RADIUS, and the net is rebuilt (a few rounds, see
   town.build_town()).

Finally no_internal_junctions() asks for no internal junction (contPos 0)
on every connection that has one, so each turn is one internal lane (cars
that yield wait at the stop line); see urbandrive/sumo_nets/README.md.
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from pathlib import Path

from urbandrive.netbuild.analysis import junction_radii

logger = logging.getLogger(__name__)

BASE_RADIUS = 10.0  # [m] junction radius for right-angle corners (netconvert default: 4)
BEND_RADIUS = 15.0  # [m] arc radius that replaces the corner of a bend (a 2-way node)
TARGET_RADIUS = 7.0  # [m] junctions grow until their tightest internal lane reaches this
BEND_MIN_DEG = 1.0  # bends below this are left alone
BEND_SEGMENT_SHARE = 0.4  # an arc uses at most this share of each adjacent segment
BEND_GAP = 3.0  # [m] of arc left to the junction, so that its internal lanes are not empty
RADIUS_SHARE = 0.4  # a junction radius is at most this share of its shortest road

Pt = tuple[float, float]


def junction_radius(base: float, corner_deg: float) -> float:
    """First guess at the junction radius [m] of a node whose sharpest corner
    (smallest angle between two neighbouring roads, measured 1.5 * base
    metres out) is corner_deg: ``base`` for right angles and wider, up to ~2.3
    times that for 60 degrees (fitted on straight roads so that the right turn
    through the corner keeps ~0.8 * base)."""
    x = max(0.0, 90.0 - corner_deg)
    return base * (1.0 + 0.024 * x + 0.0006 * x * x)


def _pts(text: str) -> list[Pt]:
    """A SUMO ``shape`` attribute ("x,y x,y ...") as points [m]."""
    return [(float(a), float(b)) for a, b in (p.split(",")[:2] for p in text.split())]


def _fmt(pts: list[Pt]) -> str:
    """Points as a SUMO ``shape`` attribute, to the centimetre."""
    return " ".join(f"{x:.2f},{y:.2f}" for x, y in pts)


def _unit(a: Pt, b: Pt) -> tuple[Pt, float]:
    """The unit vector from ``a`` to ``b`` and their distance [m]."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    n = math.hypot(dx, dy)
    return (dx / n, dy / n), n


def _length(line: list[Pt]) -> float:
    """Length [m] of a polyline."""
    return sum(math.dist(p, q) for p, q in zip(line, line[1:], strict=False))


def _point_along(line: list[Pt], dist: float) -> Pt:
    """The point ``dist`` metres along a polyline."""
    for p, q in zip(line, line[1:], strict=False):
        seg = math.dist(p, q)
        if dist <= seg and seg > 0:
            return (p[0] + (q[0] - p[0]) * dist / seg, p[1] + (q[1] - p[1]) * dist / seg)
        dist -= seg
    return line[-1]


def _write_plain(tree: ET.ElementTree, path: Path) -> None:
    """Write plain XML (nodes or edges) indented by 4 spaces, newline at the end."""
    ET.indent(tree, space="    ")
    tree.write(path, encoding="UTF-8", xml_declaration=True)
    with path.open("a") as f:
        f.write("\n")


def shape_junctions(
    src: tuple[Path, Path],
    dst: tuple[Path, Path],
    drop_edges: frozenset[str] = frozenset(),
    show: bool = False,
) -> dict[str, float]:
    """Read the plain nodes / edges ``src`` (less ``drop_edges`` and the nodes
    left without an edge), round the bends, give every junction of three or
    more roads a radius, write ``dst``.  Prints a summary if ``show``; returns
    node -> largest radius grow_junctions() may give it."""
    nod_tree, edg_tree = ET.parse(src[0]), ET.parse(src[1])
    nod_root, edg_root = nod_tree.getroot(), edg_tree.getroot()
    for e in list(edg_root.iter("edge")):
        if e.get("id") in drop_edges:
            edg_root.remove(e)
    edges = {e.get("id"): e for e in edg_root.iter("edge")}
    used = {e.get(k) for e in edges.values() for k in ("from", "to")}
    for n in list(nod_root.iter("node")):
        if n.get("id") not in used:
            nod_root.remove(n)
    nodes = {n.get("id"): n for n in nod_root.iter("node")}
    pos = {k: (float(n.get("x")), float(n.get("y"))) for k, n in nodes.items()}
    geom = {}  # edge id -> full polyline, from-node first
    for eid, e in edges.items():
        a, b = pos[e.get("from")], pos[e.get("to")]
        shape = _pts(e.get("shape")) if e.get("shape") else []
        geom[eid] = [a] + shape[1:-1] + [b] if shape else [a, b]
    on_ring = {n for r in edg_root.iter("roundabout") for n in r.get("nodes").split()}
    # node -> neighbour node -> [(edge, edge starts at node)]
    nbrs: dict[str, dict[str, list[tuple[str, bool]]]] = {k: {} for k in sorted(nodes)}
    for eid, e in edges.items():
        a, b = e.get("from"), e.get("to")
        nbrs[a].setdefault(b, []).append((eid, True))
        nbrs[b].setdefault(a, []).append((eid, False))

    def leg(eid: str, starts: bool) -> list[Pt]:
        """The edge's polyline seen from the node (node first)."""
        return geom[eid] if starts else geom[eid][::-1]

    # 1. bends: plan every arc on the original geometry, then apply them all
    plans = []  # (node, arc middle, neighbour -> arc points, radius, bend)
    for node, nb in nbrs.items():
        if len(nb) != 2 or node in on_ring:
            continue
        (na, la), (nb_, lb) = sorted(nb.items())
        v = pos[node]
        ua, sa = _unit(v, leg(*la[0])[1])
        ub, sb = _unit(v, leg(*lb[0])[1])
        bend = math.pi - math.acos(max(-1.0, min(1.0, ua[0] * ub[0] + ua[1] * ub[1])))
        if math.degrees(bend) < BEND_MIN_DEG:
            continue
        tangent = max(BEND_RADIUS * math.tan(bend / 2), BEND_GAP)  # corner to arc start
        tangent = min(tangent, BEND_SEGMENT_SHARE * min(sa, sb))
        radius = tangent / math.tan(bend / 2)
        bis, _ = _unit((0.0, 0.0), (ua[0] + ub[0], ua[1] + ub[1]))
        off = radius / math.cos(bend / 2)
        centre = (v[0] + bis[0] * off, v[1] + bis[1] * off)
        mid = (centre[0] - bis[0] * radius, centre[1] - bis[1] * radius)
        arcs = {}
        for other, u in ((na, ua), (nb_, ub)):
            end = (v[0] + u[0] * tangent, v[1] + u[1] * tangent)
            a0 = math.atan2(mid[1] - centre[1], mid[0] - centre[0])
            da = math.remainder(math.atan2(end[1] - centre[1], end[0] - centre[0]) - a0, math.tau)
            # leave BEND_GAP of arc around the middle to the junction
            start = math.copysign(min(BEND_GAP / 2 / radius, abs(da) / 2), da)
            n = max(2, math.ceil(abs(da - start) * radius))  # a point every metre or so
            arcs[other] = [
                (
                    centre[0] + radius * math.cos(a0 + start + (da - start) * i / n),
                    centre[1] + radius * math.sin(a0 + start + (da - start) * i / n),
                )
                for i in range(n + 1)
            ]
        plans.append((node, mid, arcs, radius, bend))
    for node, mid, arcs, _, _ in plans:
        for other, legs in nbrs[node].items():
            for eid, starts in legs:
                g = arcs[other] + leg(eid, starts)[1:]  # the arc ends on the first segment
                geom[eid] = g if starts else g[::-1]
        pos[node] = mid
        nodes[node].set("x", f"{mid[0]:.2f}")
        nodes[node].set("y", f"{mid[1]:.2f}")
    rounded = {p[0] for p in plans}
    for eid, e in edges.items():
        # an edge at a rounded bend stops BEND_GAP / 2 short of the node, on the
        # arc (netconvert takes a shape end off the node as the junction border)
        g = geom[eid]
        a, b = e.get("from"), e.get("to")
        g = [g[0] if a in rounded else pos[a]] + g[1:-1] + [g[-1] if b in rounded else pos[b]]
        if len(g) > 2 or e.get("shape") or a in rounded or b in rounded:
            e.set("shape", _fmt(g))
    # 2. a radius for every junction of three or more roads
    caps = {}
    for node, nb in nbrs.items():
        if len(nb) < 3:
            continue
        dirs, shortest = [], math.inf
        for legs in nb.values():
            g = leg(*legs[0])
            length = _length(g)
            u, _ = _unit(pos[node], _point_along(g, min(1.5 * BASE_RADIUS, length)))
            dirs.append(math.degrees(math.atan2(u[1], u[0])) % 360)
            shortest = min(shortest, length)
        dirs.sort()
        corner = min((b - a) % 360 for a, b in zip(dirs, dirs[1:] + dirs[:1], strict=True))
        caps[node] = RADIUS_SHARE * shortest
        nodes[node].set("radius", f"{min(junction_radius(BASE_RADIUS, corner), caps[node]):.2f}")
    _write_plain(nod_tree, dst[0])
    _write_plain(edg_tree, dst[1])
    if show:
        sharp = sorted(
            (math.degrees(b), n, r) for n, _, _, r, b in plans if math.degrees(b) >= 20
        )
        logger.info(
            f"      rounded {len(plans)} bends ({len(plans) - len(sharp)} under 20 deg"
            + (
                f", {len(sharp)} of {sharp[0][0]:.0f}..{sharp[-1][0]:.0f} deg with r = "
                f"{min(r for *_, r in sharp):.1f}..{max(r for *_, r in sharp):.1f} m"
                if sharp
                else ""
            )
            + f"), {len(caps)} junctions of 3+ roads"
        )
    return caps


def grow_junctions(net: Path, nod: Path, caps: dict[str, float]) -> list[str]:
    """Enlarge (in the plain nodes ``nod``) the radius of every junction of
    ``net`` whose tightest internal lane is below TARGET_RADIUS, in proportion
    (within 1.1 to 1.5 times), up to its cap.  Returns the grown nodes."""
    radii = junction_radii(net)
    tree = ET.parse(nod)
    grown = []
    for n in tree.getroot().iter("node"):
        node = n.get("id")
        if node not in caps or node not in radii or radii[node][0] >= TARGET_RADIUS:
            continue
        r = float(n.get("radius"))
        new = min(caps[node], r * min(1.5, max(1.1, TARGET_RADIUS / max(radii[node][0], 0.1))))
        if new > r + 0.005:
            n.set("radius", f"{new:.2f}")
            grown.append(node)
    if grown:
        _write_plain(tree, nod)
    return grown


def no_internal_junctions(net: Path, con: Path) -> int:
    """Write a connection file that repeats every connection of ``net`` between
    normal edges (netconvert only keeps the listed connections of an edge that
    has any listed; those to walking areas are rebuilt anyway), with
    contPos="0" on those that have an internal junction.  Lane indices are
    those of the plain edges (before guessed sidewalks).
    Returns how many had one."""
    root = ET.parse(net).getroot()
    split = {
        f"{c.get('from')}_{c.get('fromLane')}"
        for c in root.iter("connection")
        if c.get("from").startswith(":") and c.get("via")
    }
    # connection files count lanes before --sidewalks.guess adds lane 0
    shift = {
        e.get("id"): sum(1 for lane in e.iter("lane") if lane.get("allow") == "pedestrian")
        for e in root.iter("edge")
        if not e.get("function")
    }
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<connections>"]
    count = 0
    for c in root.iter("connection"):
        a, b = c.get("from"), c.get("to")
        if a.startswith(":") or b.startswith(":"):
            continue  # internal lanes, walking areas
        cont = c.get("via") in split
        count += cont
        lines.append(
            f'    <connection from="{a}" to="{b}" '
            f'fromLane="{int(c.get("fromLane")) - shift[a]}" '
            f'toLane="{int(c.get("toLane")) - shift[b]}"' + (' contPos="0"' if cont else "") + "/>"
        )
    con.write_text("\n".join(lines + ["</connections>", ""]))
    return count
