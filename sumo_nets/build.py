#!/usr/bin/env python3
"""Regenerate every urbandrive town network from its sources, then verify.

    python sumo_nets/build.py              # rebuild all nets + verify
    python sumo_nets/build.py --verify     # only verify the committed nets

Sources
  grid      the netgenerate command in GRID_RAW below (plain output)
  curvy     sumo_nets/curvy.nod.xml + curvy.edg.xml
  arterial  sumo_nets/arterial.nod.xml + .edg.xml + .typ.xml
  organic   the netgenerate command in ORGANIC_RAW below (plain output); its
            dead-end branches (everything outside the 2-core of the street
            graph, computed with sumolib) are dropped
  tests/fixtures/tiny, tests/fixtures/sidewalk_only: .nod.xml + .edg.xml

Every drivable town (not sidewalk_only) is then built by build_town(): its
plain XML goes through shape_junctions() (bends rounded into arcs, a radius
per junction, see "junction geometry" below) into .build/, netconvert runs
(GRID / CURVY / ARTERIAL / ORGANIC / TINY), junctions whose tightest internal
lane is below TARGET_RADIUS are grown and the net rebuilt, and a last run
with a connection file (contPos 0) builds every turn as one internal lane.

The curvy / arterial plain XML is itself written by make_plain.py (only needed
when a design changes).  Everything is deterministic (fixed seed, no
randomness elsewhere); the timestamp netconvert / netgenerate put in the
header comment is removed so that a rebuild produces byte-identical files.

Verification (also run with --verify): no traffic lights, every drivable lane
allows passenger, the passenger network is strongly connected without using
U-turns, every path through a junction that a car may take turns with a
radius of at least MIN_RADIUS (stats.junction_radii: arc length / heading
change over 2 m windows), `sumo -n NET --end 1` runs cleanly, and libsumo can
insert a passenger car on random edges and route it to other random edges.
"""

from __future__ import annotations

import argparse
import math
import random
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

HERE = Path(__file__).resolve().parent  # sumo_nets/
ROOT = HERE.parent
FIXTURES = ROOT / "tests" / "fixtures"
BUILD_TMP = HERE / ".build"  # scratch dir, removed after the build

sys.dont_write_bytecode = True  # keep sumo_nets/ free of __pycache__
sys.path.insert(0, str(HERE))
import stats  # noqa: E402  (sibling module: analysis helpers)


def tool(name: str) -> str:
    """Locate a SUMO binary: PATH first, then the eclipse-sumo wheel's bin/."""
    from urbandrive.nets import sumo_tool

    try:
        return sumo_tool(name)
    except FileNotFoundError as exc:
        sys.exit(str(exc))


NETGENERATE = tool("netgenerate")
NETCONVERT = tool("netconvert")
SUMO = tool("sumo")

# Options shared by every town: no traffic lights, turnarounds only where a
# road really ends (none of our towns has a dead end, so: no U-turn links).
# Internal junction links are kept (netconvert default).
NO_TLS = ["--tls.guess", "false", "--no-turnarounds.except-deadend"]
# Junction geometry (see "junction geometry" below): smoother internal lanes
# (points per internal lane, default 5) and rounder junction corners (default 5).
GEOMETRY = ["--junctions.internal-link-detail", "16", "--junctions.corner-detail", "10"]

BASE_RADIUS = 10.0  # [m] junction radius for right-angle corners (netconvert default: 4)
BEND_RADIUS = 15.0  # [m] arc radius that replaces the corner of a bend (a 2-way node)
TARGET_RADIUS = 7.0  # [m] junctions grow until their tightest internal lane reaches this
MIN_RADIUS = 5.0  # [m] verification fails below this

# fmt: off
# ----------------------------------------------------------------------------
# the command lines (run with cwd = the output directory, relative paths only,
# so the configuration echoed into the net header is machine independent).
# The final netconvert runs read .build/<town>.nod.xml / .edg.xml, which
# shape_junctions() writes from the sources, and (last run only) the
# .build/<town>.con.xml that no_internal_junctions() writes.
# ----------------------------------------------------------------------------
GRID_RAW = [
    NETGENERATE, "--grid",
    "--grid.number", "5", "--grid.length", "120",      # 5x5 junctions, 120 m blocks
    "--default.lanenumber", "1", "--default.speed", "13.89",
    "--default.junctions.type", "priority",
    *NO_TLS, "--seed", "42",
    "--plain-output-prefix", ".build/grid_raw",         # .nod.xml/.edg.xml for netconvert
    "-o", ".build/grid_raw.net.xml",
]
GRID = [
    NETCONVERT, "-n", ".build/grid.nod.xml", "-e", ".build/grid.edg.xml",
    *NO_TLS, *GEOMETRY,
    "-o", "grid.net.xml",
]

CURVY = [
    NETCONVERT, "-n", ".build/curvy.nod.xml", "-e", ".build/curvy.edg.xml",
    "--roundabouts.guess",                              # (also declared in curvy.edg.xml)
    *NO_TLS, *GEOMETRY,
    "-o", "curvy.net.xml",
]

ARTERIAL = [
    NETCONVERT, "-n", ".build/arterial.nod.xml", "-e", ".build/arterial.edg.xml",
    "-t", "arterial.typ.xml",
    "--sidewalks.guess", "--crossings.guess",           # sidewalk lanes + crossings + walkingareas
    *NO_TLS, *GEOMETRY,
    "-o", "arterial.net.xml",
]

ORGANIC_RAW = [
    NETGENERATE, "--rand", "--seed", "7",
    "--rand.iterations", "90", "--rand.min-distance", "50", "--rand.max-distance", "120",
    "--rand.min-angle", "60",
    "--rand.neighbor-dist1", "0", "--rand.neighbor-dist2", "0", "--rand.neighbor-dist3", "3",
    "--rand.neighbor-dist4", "6", "--rand.neighbor-dist5", "0", "--rand.neighbor-dist6", "0",
    "--default.lanenumber", "1", "--default.speed", "11.11",
    "--default.junctions.type", "priority",
    *NO_TLS,
    "--plain-output-prefix", ".build/organic_raw",       # .nod.xml/.edg.xml for the second pass
    "-o", ".build/organic_raw.net.xml",                 # only analysed (dead ends)
]
ORGANIC = [  # rebuilt from the plain output, dead-end branches dropped by shape_junctions
    NETCONVERT, "-n", ".build/organic.nod.xml", "-e", ".build/organic.edg.xml",
    "--remove-edges.isolated",
    *NO_TLS, *GEOMETRY,
    "-o", "organic.net.xml",
]

TINY = [  # cwd tests/fixtures
    NETCONVERT, "-n", ".build/tiny.nod.xml", "-e", ".build/tiny.edg.xml",
    *NO_TLS, *GEOMETRY,
    "-o", "tiny.net.xml",
]

SIDEWALK_ONLY = [
    NETCONVERT, "-n", "sidewalk_only.nod.xml", "-e", "sidewalk_only.edg.xml",
    "--tls.guess", "false",
    "-o", "sidewalk_only.net.xml",
]

# fmt: on

TOWNS = {  # name -> net path (drivable nets that must pass every check)
    "grid": HERE / "grid.net.xml",
    "curvy": HERE / "curvy.net.xml",
    "arterial": HERE / "arterial.net.xml",
    "organic": HERE / "organic.net.xml",
    "tiny": FIXTURES / "tiny.net.xml",
}
SIDEWALK_ONLY_NET = FIXTURES / "sidewalk_only.net.xml"

_STAMP = re.compile(r"<!-- generated on \S+ by (Eclipse SUMO \w+ [^\n]*)")


# ----------------------------------------------------------------------------
# junction geometry: every town's plain XML goes through shape_junctions()
# before its final netconvert runs
# ----------------------------------------------------------------------------
# netconvert draws each junction-internal lane as a quadratic Bezier from the
# cut-back end of the incoming lane to the cut-back start of the outgoing one.
# Its tightest radius is roughly d * cos^2(a/2) / sin(a/2) for a turn by a with
# legs of d metres: a car-sized radius needs a junction that is large for a
# sharp turn.  The default junction radius (4 m) gives ~1.5-3 m turns.  Two
# things no netconvert option does:
#  * a node with exactly two neighbours (a bend, e.g. a grid corner) is a
#    "simple continuation": its junction stays tiny whatever the radius, so a
#    90 degree bend is a ~1.5 m kink.  shape_junctions() replaces the corner
#    with a circular arc (BEND_RADIUS) in the edge geometry; the node moves onto
#    the middle of the arc, where the two roads are now collinear.
#  * one radius for every junction: a turn through an acute corner needs a
#    much larger junction than one through a right angle.  shape_junctions()
#    gives each node a radius from its sharpest corner (junction_radius()),
#    grow_junctions() then enlarges every junction whose tightest internal lane
#    is still below TARGET_RADIUS, and the net is rebuilt (a few rounds).
# Finally no_internal_junctions() asks for no internal junction (contPos 0)
# on every connection that has one, so each turn is one internal lane (cars
# that yield wait at the stop line); see the README.
BEND_MIN_DEG = 1.0  # bends below this are left alone
BEND_SEGMENT_SHARE = 0.4  # an arc uses at most this share of each adjacent segment
BEND_GAP = 3.0  # [m] of arc left to the junction, so that its internal lanes are not empty
RADIUS_SHARE = 0.4  # a junction radius is at most this share of its shortest road
GROW_ROUNDS = 8  # at most this many rebuilds to grow junctions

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
    return [(float(a), float(b)) for a, b in (p.split(",")[:2] for p in text.split())]


def _fmt(pts: list[Pt]) -> str:
    return " ".join(f"{x:.2f},{y:.2f}" for x, y in pts)


def _unit(a: Pt, b: Pt) -> tuple[Pt, float]:
    dx, dy = b[0] - a[0], b[1] - a[1]
    n = math.hypot(dx, dy)
    return (dx / n, dy / n), n


def _length(line: list[Pt]) -> float:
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
    ET.indent(tree, space="    ")
    tree.write(path, encoding="UTF-8", xml_declaration=True)
    with path.open("a") as f:
        f.write("\n")


def shape_junctions(
    src: tuple[Path, Path], dst: tuple[Path, Path], drop_edges: frozenset[str] = frozenset()
) -> dict[str, float]:
    """Read the plain nodes / edges ``src`` (less ``drop_edges`` and the nodes
    left without an edge), round the bends, give every junction of three or
    more roads a radius, write ``dst``.  Prints a summary; returns node ->
    largest radius grow_junctions() may give it."""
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
    sharp = sorted((math.degrees(b), n, r) for n, _, _, r, b in plans if math.degrees(b) >= 20)
    print(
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
    radii = stats.junction_radii(net)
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


def _connections(net: Path) -> list[tuple[str, ...]]:
    """Every connection from a normal edge (to normal edges, walking areas,
    crossings), without the internal lanes it runs on."""
    return sorted(
        tuple(c.get(k) or "" for k in ("from", "to", "fromLane", "toLane", "dir"))
        for c in ET.parse(net).getroot().iter("connection")
        if not c.get("from").startswith(":")
    )


def build_town(
    cmd: list[str], cwd: Path, sources: tuple[Path, Path], drop_edges: frozenset[str] = frozenset()
) -> None:
    """shape_junctions() the sources into the files ``cmd`` reads, run ``cmd``
    and grow_junctions() until every junction reaches TARGET_RADIUS (or its
    cap), then rebuild once more without internal junctions."""
    nod = cwd / cmd[cmd.index("-n") + 1]
    edg = cwd / cmd[cmd.index("-e") + 1]
    out = cwd / cmd[cmd.index("-o") + 1]
    caps = shape_junctions(sources, (nod, edg), drop_edges)
    for round_ in range(GROW_ROUNDS):
        run(cmd, cwd, show=round_ == 0)
        grown = grow_junctions(out, nod, caps)
        if not grown:
            break
        print(f"      grew {len(grown)} junctions")
    run(cmd, cwd, show=False)
    before = _connections(out)
    con = nod.with_name(nod.name.replace(".nod.xml", ".con.xml"))
    count = no_internal_junctions(out, con)
    final = cmd[:-2] + ["-x", str(con.relative_to(cwd))] + cmd[-2:]
    run(final, cwd)
    print(f"      {count} connections built without internal junction (contPos 0)")
    if _connections(out) != before:
        sys.exit("the connections changed in the last netconvert run")


def run(cmd: list[str], cwd: Path, show: bool = True) -> None:
    shown = " ".join([Path(cmd[0]).name] + cmd[1:])
    if show:
        print(f"  [{cwd.relative_to(ROOT)}] $ {shown}")
    res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    for line in (res.stdout + res.stderr).splitlines():
        if (show or res.returncode) and line.strip() and line.strip() != "Success.":
            print(f"      {line}")
    if res.returncode != 0:
        sys.exit(f"command failed with exit code {res.returncode}")
    out = Path(cwd, cmd[cmd.index("-o") + 1])
    if out.suffix == ".xml":  # drop the timestamp -> reproducible output
        text = out.read_text()
        out.write_text(_STAMP.sub(r"<!-- generated by \1", text, count=1))


def dead_end_edges(net_path: Path) -> list[str]:
    """Edges outside the 2-core of the (undirected) street graph, i.e. every
    branch that ends in a dead end.  Removing them leaves a net where every
    junction has >= 2 neighbours, so no edge needs a U-turn."""
    net = stats.load(net_path)
    adj: dict[str, set[str]] = {}
    for e in stats.normal_edges(net):
        a, b = e.getFromNode().getID(), e.getToNode().getID()
        adj.setdefault(a, set()).add(b)
        adj.setdefault(b, set()).add(a)
    changed = True
    while changed:
        changed = False
        for node in sorted(adj):
            if node in adj and len(adj[node]) < 2:
                for other in adj.pop(node):
                    adj[other].discard(node)
                changed = True
    return sorted(
        e.getID()
        for e in stats.normal_edges(net)
        if e.getFromNode().getID() not in adj or e.getToNode().getID() not in adj
    )


def build() -> None:
    print(f"netgenerate: {NETGENERATE}\nnetconvert:  {NETCONVERT}")
    fixtures_tmp = FIXTURES / ".build"
    for d in (BUILD_TMP, fixtures_tmp):
        d.mkdir(exist_ok=True)
    try:
        print("grid")
        run(GRID_RAW, HERE)
        build_town(GRID, HERE, (BUILD_TMP / "grid_raw.nod.xml", BUILD_TMP / "grid_raw.edg.xml"))
        print("curvy")
        build_town(CURVY, HERE, (HERE / "curvy.nod.xml", HERE / "curvy.edg.xml"))
        print("arterial")
        build_town(ARTERIAL, HERE, (HERE / "arterial.nod.xml", HERE / "arterial.edg.xml"))
        print("organic")
        run(ORGANIC_RAW, HERE)
        removed = dead_end_edges(BUILD_TMP / "organic_raw.net.xml")
        print(f"      pruning {len(removed)} dead-end edges")
        build_town(
            ORGANIC,
            HERE,
            (BUILD_TMP / "organic_raw.nod.xml", BUILD_TMP / "organic_raw.edg.xml"),
            drop_edges=frozenset(removed),
        )
        print("tests/fixtures")
        build_town(TINY, FIXTURES, (FIXTURES / "tiny.nod.xml", FIXTURES / "tiny.edg.xml"))
        run(SIDEWALK_ONLY, FIXTURES)
    finally:
        for d in (BUILD_TMP, fixtures_tmp):
            shutil.rmtree(d, ignore_errors=True)


# ----------------------------------------------------------------------------
# verification
# ----------------------------------------------------------------------------
def check_sumo_loads(net: Path) -> list[str]:
    res = subprocess.run(
        [SUMO, "-n", str(net), "--end", "1", "--no-step-log", "--duration-log.disable"],
        capture_output=True,
        text=True,
    )
    out = (res.stdout + res.stderr).strip()
    problems = []
    if res.returncode != 0 or "Error" in out:
        problems.append(f"sumo failed (rc={res.returncode}): {out[-500:]}")
    elif out:
        print(f"      sumo says: {out}")
    return problems


def check_libsumo(net: Path, n_cars: int = 8, seed: int = 0) -> list[str]:
    """Insert passenger cars mid-edge on distinct random edges, route each to
    another random edge, check they are inserted where asked and drive for
    a minute without teleports."""
    import libsumo

    problems = []
    edges = sorted(stats.passenger_graph(stats.load(net)))
    rng = random.Random(seed)
    starts = rng.sample(edges, min(n_cars, len(edges)))
    libsumo.start([SUMO, "-n", str(net), "--no-step-log", "--end", "200"])
    try:
        if libsumo.vehicletype.getVehicleClass("DEFAULT_VEHTYPE") != "passenger":
            problems.append("DEFAULT_VEHTYPE is not a passenger car")
        for i, start in enumerate(starts):
            length = libsumo.lane.getLength(f"{start}_0")
            route = libsumo.simulation.findRoute(start, rng.choice(edges), vType="DEFAULT_VEHTYPE")
            if not route.edges:
                problems.append(f"no route from {start}")
                continue
            libsumo.route.add(f"r{i}", list(route.edges))
            libsumo.vehicle.add(
                f"v{i}",
                f"r{i}",
                typeID="DEFAULT_VEHTYPE",
                departPos=f"{length / 2:.2f}",
                departLane="best",
            )
        libsumo.simulationStep()
        for i, start in enumerate(starts):
            if f"v{i}" not in libsumo.vehicle.getIDList():
                problems.append(f"v{i} not inserted on {start}")
            elif libsumo.vehicle.getRoadID(f"v{i}") != start:
                problems.append(
                    f"v{i} inserted on {libsumo.vehicle.getRoadID(f'v{i}')}, not {start}"
                )
        teleports = 0
        for _ in range(60):
            libsumo.simulationStep()
            teleports += libsumo.simulation.getStartingTeleportNumber()
        if teleports:
            problems.append(f"{teleports} teleports in 60 s")
    finally:
        libsumo.close()
    return problems


def verify() -> bool:
    ok = True
    print("verification")
    for name, path in TOWNS.items():
        s = stats.analyse(path)
        problems = []
        if s["traffic_lights"] or "traffic_light" in path.read_text():
            problems.append("has traffic lights")
        if s["other_non_passenger_lanes"]:
            problems.append(
                f"{s['other_non_passenger_lanes']} lanes allow neither cars nor pedestrians"
            )
        if not s["strongly_connected"]:
            problems.append("passenger network NOT strongly connected")
        if not s["strongly_connected_without_uturns"]:
            problems.append("not strongly connected without U-turns")
        if s["edges_needing_uturn"]:
            problems.append(f"edges that can only be left by a U-turn: {s['edges_needing_uturn']}")
        radius, lane = stats.min_junction_radius(path)
        if radius < MIN_RADIUS:
            tight = sorted(v for v in stats.junction_radii(path).values() if v[0] < MIN_RADIUS)
            problems.append(
                f"{len(tight)} junctions have internal lanes tighter than {MIN_RADIUS} m: "
                + ", ".join(f"{lane_id} ({r:.1f} m)" for r, lane_id in tight)
            )
        sim_problems = check_sumo_loads(path) + check_libsumo(path)
        problems += sim_problems
        status = "OK" if not problems else "FAIL"
        print(
            f"  {status:4s} {name:9s} strongly_connected={s['strongly_connected']} "
            f"(without U-turns: {s['strongly_connected_without_uturns']}), "
            f"{s['passenger_edges']} passenger edges, {s['junctions']} junctions, "
            f"tls={s['traffic_lights']}, tightest junction turn {radius:.1f} m ({lane}), "
            f"sumo + libsumo insert OK={not sim_problems}"
        )
        for p in problems:
            print(f"       - {p}")
        ok &= not problems
    s = stats.analyse(SIDEWALK_ONLY_NET)
    sw_ok = s["passenger_edges"] == 0 and s["sidewalk_lanes"] > 0
    sw_ok &= not check_sumo_loads(SIDEWALK_ONLY_NET)
    print(
        f"  {'OK' if sw_ok else 'FAIL':4s} sidewalk_only: {s['sidewalk_lanes']} pedestrian lanes, "
        f"{s['passenger_edges']} passenger edges"
    )
    ok &= sw_ok
    return ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--verify", action="store_true", help="only verify the existing nets")
    args = ap.parse_args()
    if not args.verify:
        build()
    ok = verify()
    print("all checks passed" if ok else "SOME CHECKS FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
