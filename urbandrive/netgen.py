"""Procedural towns: a random, drivable SUMO town from a seed, built with SUMO's tools.

``python -m urbandrive.nets generate --seed N --out DIR`` or :func:`generate_town`.

A seed draws a :class:`TownSpec` from the ranges of :data:`GENERATOR_RANGES` (each
overridable): the layout (``netgenerate --grid``, ``--spider`` or ``--rand``), lanes per
direction and their width, block lengths, curved streets (a bulge written into the plain
XML's edge shapes, the same centre line for both directions), sidewalks and crossings,
left-hand traffic, traffic lights. The plain XML then goes through the bundled towns'
junction shaping (:mod:`urbandrive.netbuild`: bends become arcs, junctions grow until
their tightest turn is car-sized), and random layouts lose their dead-end branches, so
that every town is strongly connected without U-turns.

Generation is deterministic per (seed, ranges, :data:`GENERATOR_VERSION`, SUMO
version): the draws come from ``numpy.random.default_rng(seed)`` and netgenerate gets
the seed too. Towns are cached like rasters, in ``<cache_dir>/towns/<key>/``
(``URBANDRIVE_CACHE_DIR``), the net written atomically and its ``spec.json`` last.
Roundabouts replace a drawn share of the junctions of three or more long enough streets
(:func:`make_roundabouts`). Not built: a per-town junction radius (the shaping sets it
from each junction's sharpest corner).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from urbandrive.config import ConfigError, overlay

GENERATOR_VERSION = 4  # bump when the same seed and ranges give another town (3: lights
#                         at every junction of 3+ streets when traffic_lights is drawn;
#                         4: roundabouts)
LAYOUTS = ("grid", "spider", "random")
GENERATOR_RANGES: dict[str, Any] = {
    "layouts": list(LAYOUTS),  # drawn uniformly from these
    "lanes": [1, 3],  # lanes per direction, inclusive
    "lane_width": [2.8, 3.75],  # [m]
    "block_length": [70.0, 150.0],  # [m] grid blocks, spider ring spacing, random edges
    "grid_junctions": [3, 6],  # per side
    "spider_arms": [4, 7],
    "spider_circles": [2, 4],
    "random_iterations": [40, 120],  # netgenerate --rand.iterations
    "curved_share": [0.0, 0.5],  # share of streets given a bulge
    "curve_offset": [0.05, 0.15],  # bump at the street's middle, as a share of its length
    "sidewalks": 0.5,  # probability of sidewalks (and then, with this too, crossings)
    "lefthand": 0.1,  # probability of left-hand traffic
    "traffic_lights": 0.0,  # probability of lights at every junction of 3+ streets
    "roundabout_share": [0.0, 0.4],  # share of the eligible junctions made roundabouts
}
SPEED = 13.89  # [m/s] 50 km/h on every street
MIN_CURVE_LENGTH = 60.0  # [m] shorter streets stay straight
STRAIGHT_END = 0.25  # share of a curved street kept straight at each end
MIN_CURVE_RADIUS = 20.0  # [m] a bump is made no tighter than this
ROUNDABOUT_RADIUS = (12.0, 25.0)  # [m] of the ring's centre line, at least and at most:
ROUNDABOUT_GAP = 12.0  # [m] of ring left between two streets' roadsides
ROUNDABOUT_CLEARANCE = 30.0  # [m] a street into a roundabout keeps at least this length
ROUNDABOUT_SPEED = 8.33  # [m/s] 30 km/h on the ring
RING_POINTS_PER_RAD = 8  # shape points of a ring edge
RING_PREFIX = "rb"  # of a roundabout's node and edge ids


@dataclass(frozen=True)
class TownSpec:
    """Everything one seed decided about a town."""

    seed: int
    layout: str
    lanes: int
    lane_width: float  # [m]
    block_length: float  # [m]
    size: int  # grid junctions per side, spider circles, or random iterations
    arms: int  # spider only (0 otherwise)
    curved_share: float
    curve_offset: float
    sidewalks: bool
    crossings: bool
    lefthand: bool
    traffic_lights: bool
    roundabout_share: float = 0.0


def check_ranges(ranges: dict[str, Any] | None) -> dict[str, Any]:
    """:data:`GENERATOR_RANGES` with ``ranges`` over it, each checked; ConfigError names a
    range that is unknown, empty or out of bounds."""
    merged = overlay(GENERATOR_RANGES, ranges or {})
    bad = set(merged["layouts"]) - set(LAYOUTS)
    if not merged["layouts"] or bad:
        raise ConfigError(f"generator option 'layouts' must name some of {list(LAYOUTS)},"
                          f" got {merged['layouts']!r}")
    bounds = {"lanes": (1, 4), "lane_width": (2.5, 4.5), "block_length": (30.0, 500.0),
              "grid_junctions": (2, 12), "spider_arms": (3, 12), "spider_circles": (1, 8),
              "random_iterations": (10, 500), "curved_share": (0.0, 1.0),
              "curve_offset": (0.0, 0.25), "roundabout_share": (0.0, 1.0)}
    for key, (low, high) in bounds.items():
        value = merged[key]
        if (not isinstance(value, list) or len(value) != 2 or isinstance(value[0], bool)
                or not all(isinstance(v, (int, float)) for v in value)
                or not low <= value[0] <= value[1] <= high):
            raise ConfigError(f"generator option '{key}' must be [low, high] with"
                              f" {low} <= low <= high <= {high}, got {value!r}")
    for key in ("sidewalks", "lefthand", "traffic_lights"):
        value = merged[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                not 0.0 <= value <= 1.0:
            raise ConfigError(f"generator option '{key}' is a probability in [0, 1], got"
                              f" {value!r}")
    return merged


def draw_spec(seed: int, ranges: dict[str, Any] | None = None) -> TownSpec:
    """The town of ``seed``: every choice drawn, in a fixed order, from
    ``numpy.random.default_rng(seed)``."""
    r = check_ranges(ranges)
    rng = np.random.default_rng(seed)

    def uniform(key: str) -> float:
        return round(float(rng.uniform(*r[key])), 2)

    def integer(key: str) -> int:
        return int(rng.integers(r[key][0], r[key][1] + 1))

    layout = str(r["layouts"][int(rng.integers(len(r["layouts"])))])
    lanes, lane_width, block = integer("lanes"), uniform("lane_width"), uniform("block_length")
    size = {"grid": integer("grid_junctions"), "spider": integer("spider_circles"),
            "random": integer("random_iterations")}[layout]
    arms = integer("spider_arms") if layout == "spider" else 0
    curved, offset = uniform("curved_share"), uniform("curve_offset")
    sidewalks = bool(rng.random() < r["sidewalks"])
    crossings = sidewalks and bool(rng.random() < r["sidewalks"])
    lefthand = bool(rng.random() < r["lefthand"])
    lights = bool(rng.random() < r["traffic_lights"])
    roundabouts = uniform("roundabout_share")  # drawn last: the draws before stay as they were
    return TownSpec(seed, layout, lanes, lane_width, block, size, arms, curved, offset,
                    sidewalks, crossings, lefthand, lights, roundabouts)


def town_key(spec: TownSpec) -> str:
    """The cache key: the spec, the generator version and the SUMO version."""
    from importlib.metadata import version

    text = json.dumps({"spec": asdict(spec), "generator": GENERATOR_VERSION,
                       "sumo": version("eclipse-sumo")}, sort_keys=True)
    return f"s{spec.seed}_{hashlib.sha256(text.encode()).hexdigest()[:12]}"


def generate_town(seed: int, ranges: dict[str, Any] | None = None,
                  out: str | Path | None = None) -> Path:
    """The net file of ``seed``'s town, built on first use and cached. With ``out`` (a
    folder) the net and its spec are copied there as ``town_s<seed>.net.xml``."""
    from urbandrive.render.cache import cache_dir

    spec = draw_spec(seed, ranges)
    folder = cache_dir() / "towns" / town_key(spec)
    net = folder / "town.net.xml"
    if not (folder / "spec.json").is_file():
        _build(spec, folder)
    if out is None:
        return net
    target = Path(out)
    target.mkdir(parents=True, exist_ok=True)
    copy = target / f"town_s{seed}.net.xml"
    shutil.copyfile(net, copy)
    shutil.copyfile(folder / "spec.json", target / f"town_s{seed}.json")
    return copy


def town_label(net: str | Path) -> str:
    """A short name for a net in tables: ``procedural_<seed>`` for a cached procedural
    town (``.../s<seed>_<key>/town.net.xml``), else the file's stem (``grid``)."""
    path = Path(str(net))
    match = re.fullmatch(r"s(\d+)_[0-9a-f]+", path.parent.name)
    if path.name == "town.net.xml" and match:
        return f"procedural_{match[1]}"
    return path.name.split(".")[0]


def _build(spec: TownSpec, folder: Path) -> None:
    """Build into a scratch folder, then move the net and (last) its spec into place."""
    from urbandrive.io import atomic_write_text

    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="build-", dir=folder) as scratch:
        work = Path(scratch)
        built = build_in(spec, work)
        shutil.move(str(built), folder / "town.net.xml")
    atomic_write_text(folder / "spec.json", json.dumps(asdict(spec), indent=2) + "\n")


def build_in(spec: TownSpec, work: Path) -> Path:
    """netgenerate, curves, dead-end pruning and the junction shaping, in ``work``."""
    from urbandrive.netbuild.binaries import run
    from urbandrive.netbuild.town import build_town, dead_end_edges

    run(netgenerate_command(spec), work)
    drop = frozenset(dead_end_edges(work / "raw.net.xml")) if spec.layout == "random" \
        else frozenset()
    bend_streets(work / "raw.edg.xml", work / "raw.nod.xml", spec, drop)
    make_roundabouts(work / "raw.nod.xml", work / "raw.edg.xml", spec, drop)
    if spec.traffic_lights:
        signal_junctions(work / "raw.nod.xml", work / "raw.edg.xml", drop)
    build_town(netconvert_command(spec), work, (work / "raw.nod.xml", work / "raw.edg.xml"),
               drop)
    return work / "town.net.xml"


def netgenerate_command(spec: TownSpec) -> list[str]:
    """The netgenerate command line of ``spec`` (plain output for the next steps)."""
    block = f"{spec.block_length}"
    layout = {
        "grid": ["--grid", "--grid.number", str(spec.size), "--grid.length", block],
        "spider": ["--spider", "--spider.arm-number", str(spec.arms), "--spider.circle-number",
                   str(spec.size), "--spider.space-radius", block, "--spider.omit-center"],
        "random": ["--rand", "--rand.iterations", str(spec.size), "--rand.min-distance",
                   str(round(spec.block_length * 0.6, 2)), "--rand.max-distance", block,
                   "--rand.min-angle", "60", "--rand.neighbor-dist1", "0",
                   "--rand.neighbor-dist2", "0", "--rand.neighbor-dist3", "3",
                   "--rand.neighbor-dist4", "6", "--rand.neighbor-dist5", "0",
                   "--rand.neighbor-dist6", "0"],
    }[spec.layout]
    return ["netgenerate", *layout, "--seed", str(spec.seed),
            "--default.lanenumber", str(spec.lanes), "--default.lanewidth",
            str(spec.lane_width), "--default.speed", str(SPEED),
            "--default.junctions.type", "priority", "--tls.guess", "false",
            "--no-turnarounds.except-deadend", "--plain-output-prefix", "raw",
            "-o", "raw.net.xml"]


def netconvert_command(spec: TownSpec) -> list[str]:
    """The final netconvert command line (build_town reads its -n / -e / -o)."""
    options = ["--tls.guess", "false",
               "--no-turnarounds.except-deadend", "--remove-edges.isolated",
               "--junctions.internal-link-detail", "16", "--junctions.corner-detail", "10"]
    if spec.sidewalks:
        options += ["--sidewalks.guess"] + (["--crossings.guess"] if spec.crossings else [])
    if spec.lefthand:
        options += ["--lefthand"]
    return ["netconvert", "-n", "shaped.nod.xml", "-e", "shaped.edg.xml", *options,
            "-o", "town.net.xml"]


def signal_junctions(nod: Path, edg: Path, skip: frozenset[str]) -> int:
    """Make every junction of three or more streets a traffic light (netconvert builds its
    program), but a roundabout's, where traffic entering gives way; returns their number."""
    neighbours: dict[str, set[str]] = {}
    for edge in ET.parse(edg).getroot().iter("edge"):
        if edge.get("id") in skip:
            continue
        a, b = edge.get("from"), edge.get("to")
        neighbours.setdefault(a, set()).add(b)
        neighbours.setdefault(b, set()).add(a)
    tree = ET.parse(nod)
    count = 0
    for node in tree.getroot().iter("node"):
        node_id = node.get("id")
        if len(neighbours.get(node_id, ())) >= 3 and not node_id.startswith(RING_PREFIX):
            node.set("type", "traffic_light")
            count += 1
    tree.write(nod, encoding="UTF-8", xml_declaration=True)
    return count


def make_roundabouts(nod: Path, edg: Path, spec: TownSpec, skip: frozenset[str]) -> int:
    """Turn ``spec.roundabout_share`` of the eligible junctions into one-lane roundabouts:
    the junction's node becomes a ring (:func:`_ring_radius`), one node where each street
    meets it, joined by arc edges (anticlockwise, clockwise in a left-hand town) and
    declared as a ``<roundabout>`` for netconvert. Eligible: three or more streets, each
    long enough to keep ROUNDABOUT_CLEARANCE, and no street shared with another
    roundabout. Returns the number built."""
    if spec.roundabout_share <= 0.0:
        return 0
    rng = np.random.default_rng([spec.seed, 2])
    nod_tree, edg_tree = ET.parse(nod), ET.parse(edg)
    nodes = {n.get("id"): n for n in nod_tree.getroot().iter("node")}
    pos = {k: (float(n.get("x")), float(n.get("y"))) for k, n in nodes.items()}
    edges = [e for e in edg_tree.getroot().iter("edge") if e.get("id") not in skip]
    streets: dict[str, set[str]] = {}
    for edge in edges:
        a, b = edge.get("from"), edge.get("to")
        streets.setdefault(a, set()).add(b)
        streets.setdefault(b, set()).add(a)
    chosen: dict[str, float] = {}  # node -> ring radius [m]
    for node in sorted(streets):
        others = streets[node]
        radius = _ring_radius(pos[node], [pos[o] for o in others], spec)
        long_enough = all(math.dist(pos[node], pos[o]) >= 2 * radius + ROUNDABOUT_CLEARANCE
                          for o in others)
        if (rng.random() < spec.roundabout_share and len(others) >= 3 and long_enough
                and radius <= ROUNDABOUT_RADIUS[1] and not others & set(chosen)):
            chosen[node] = radius
    for number, node in enumerate(sorted(chosen)):
        _ring(node, number, chosen[node], pos, nodes, edges, nod_tree.getroot(),
              edg_tree.getroot(), spec)
    nod_tree.write(nod, encoding="UTF-8", xml_declaration=True)
    edg_tree.write(edg, encoding="UTF-8", xml_declaration=True)
    return len(chosen)


def _ring_radius(centre: tuple[float, float], others: list[tuple[float, float]],
                 spec: TownSpec) -> float:
    """[m] a ring that leaves ROUNDABOUT_GAP between the roadsides of its two closest
    streets (inf when it would exceed the largest radius)."""
    angles = sorted(math.atan2(o[1] - centre[1], o[0] - centre[0]) for o in others)
    gaps = [(b - a) % math.tau for a, b in zip(angles, angles[1:] + angles[:1], strict=True)]
    width = 2 * spec.lanes * spec.lane_width  # [m] both directions of a street
    radius = max((width + ROUNDABOUT_GAP) / max(min(gaps), 1e-6), ROUNDABOUT_RADIUS[0])
    return radius if radius <= ROUNDABOUT_RADIUS[1] else math.inf


def _ring(node: str, number: int, radius: float, pos: dict, nodes: dict, edges: list,
          nod_root: ET.Element, edg_root: ET.Element, spec: TownSpec) -> None:
    """Replace ``node`` by a ring: move each street's end to where it meets the ring."""
    centre, ring_nodes = pos[node], {}
    for edge in edges:
        for end, other in (("from", "to"), ("to", "from")):
            if edge.get(end) != node:
                continue
            shape = [tuple(map(float, p.split(","))) for p in edge.get("shape", "").split()]
            toward = (shape[1] if end == "from" else shape[-2]) if shape else \
                pos[edge.get(other)]
            angle = math.atan2(toward[1] - centre[1], toward[0] - centre[0])
            key = round(angle, 3)
            if key not in ring_nodes:
                ring_id = f"{RING_PREFIX}{number}_{len(ring_nodes)}"
                point = (centre[0] + radius * math.cos(angle),
                         centre[1] + radius * math.sin(angle))
                ring_nodes[key] = (ring_id, angle, point)
                ET.SubElement(nod_root, "node", id=ring_id, x=f"{point[0]:.2f}",
                              y=f"{point[1]:.2f}", type="priority")
            ring_id, _angle, point = ring_nodes[key]
            edge.set(end, ring_id)
            if shape:
                kept = [p for p in shape if math.dist(p, centre) > radius + 1.0]
                ends = [point, *kept] if end == "from" else [*kept, point]
                edge.set("shape", " ".join(f"{x:.2f},{y:.2f}" for x, y in ends))
    nod_root.remove(nodes[node])
    around = sorted(ring_nodes.values(), key=lambda r: r[1])
    if spec.lefthand:
        around = around[::-1]
    ring_edges = []
    for i, (ring_id, angle, _point) in enumerate(around):
        next_id, next_angle, _ = around[(i + 1) % len(around)]
        sweep = (next_angle - angle) % math.tau if not spec.lefthand else \
            -((angle - next_angle) % math.tau)
        steps = max(int(abs(sweep) * RING_POINTS_PER_RAD), 2)
        arc = [(centre[0] + radius * math.cos(angle + sweep * k / steps),
                centre[1] + radius * math.sin(angle + sweep * k / steps))
               for k in range(steps + 1)]
        edge_id = f"{ring_id}_{next_id}"
        ET.SubElement(edg_root, "edge", id=edge_id, attrib={"from": ring_id, "to": next_id},
                      numLanes="1", speed=f"{ROUNDABOUT_SPEED}", priority="3",
                      shape=" ".join(f"{x:.2f},{y:.2f}" for x, y in arc))
        ring_edges.append(edge_id)
    ET.SubElement(edg_root, "roundabout", nodes=" ".join(r[0] for r in around),
                  edges=" ".join(ring_edges))


def bend_streets(edg: Path, nod: Path, spec: TownSpec, skip: frozenset[str]) -> int:
    """Give a share of the streets (both directions of a node pair alike) a bulge: a
    smooth arc whose middle is ``curve_offset`` x length off the straight line. Returns
    the number of streets bent."""
    rng = np.random.default_rng([spec.seed, 1])
    nodes = {n.get("id"): (float(n.get("x")), float(n.get("y")))
             for n in ET.parse(nod).getroot().iter("node")}
    tree = ET.parse(edg)
    streets: dict[tuple[str, str], list[ET.Element]] = {}
    for edge in tree.getroot().iter("edge"):
        if edge.get("id") in skip or edge.get("shape"):
            continue
        pair = tuple(sorted((edge.get("from"), edge.get("to"))))
        streets.setdefault(pair, []).append(edge)
    bent = 0
    for (a, b), edges in sorted(streets.items()):
        length = math.dist(nodes[a], nodes[b])
        if rng.random() >= spec.curved_share or length < MIN_CURVE_LENGTH:
            continue
        side = 1.0 if rng.random() < 0.5 else -1.0
        # the bump's tightest radius is (L/2)^2 / (2 pi^2 offset): keep it car-sized
        offset = min(spec.curve_offset * length, length**2 / (8 * math.pi**2 * MIN_CURVE_RADIUS))
        points = bulge(nodes[a], nodes[b], side * offset)
        for edge in edges:
            forward = edge.get("from") == a
            shape = points if forward else points[::-1]
            edge.set("shape", " ".join(f"{x:.2f},{y:.2f}" for x, y in shape))
        bent += 1
    tree.write(edg, encoding="UTF-8", xml_declaration=True)
    return bent


def bulge(a: tuple[float, float], b: tuple[float, float], offset: float,
          points: int = 10) -> list[tuple[float, float]]:
    """A curve from ``a`` to ``b``: straight for the first and last quarter (so that the
    junction shaping sees the street's real direction and length at both ends), between
    them a smooth bump whose middle is ``offset`` metres to the left of the straight line
    (right for a negative offset), with no kink where it starts and ends."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length = math.hypot(dx, dy)
    nx, ny = -dy / length, dx / length  # unit normal, to the left of a -> b
    curve = [a]
    for i in range(points + 1):
        t = STRAIGHT_END + (1.0 - 2 * STRAIGHT_END) * i / points
        lateral = offset * math.sin(math.pi * i / points) ** 2
        curve.append((a[0] + dx * t + nx * lateral, a[1] + dy * t + ny * lateral))
    return [*curve, b]
