"""Design tool: writes the plain-XML sources of the hand-designed towns.

    python scripts/towns plain

Writes ``curvy.nod.xml`` / ``curvy.edg.xml`` and ``arterial.nod.xml`` /
``arterial.edg.xml`` / ``arterial.typ.xml`` into ``urbandrive/sumo_nets/``.
The output is fully deterministic (no randomness).  The plain XML files are
committed and are the sources that the build feeds to netconvert; you only
need to run this when you change a design here.  (``tiny`` and
``sidewalk_only`` are small enough to be edited by hand and are not produced
here.)
"""

from __future__ import annotations

import math

from scripts.towns.paths import NETS, require

WRITTEN_BY = "scripts/towns/plain.py"  # named in the header of every file written

Point = tuple[float, float]


# --------------------------------------------------------------------------
# small geometry helpers
# --------------------------------------------------------------------------
def fmt(pts: list[Point]) -> str:
    """Points as a SUMO ``shape`` attribute, to the centimetre."""
    return " ".join(f"{x:.2f},{y:.2f}" for x, y in pts)


def lerp(a: Point, b: Point, t: float) -> Point:
    """The point a share ``t`` of the way from ``a`` to ``b``."""
    return (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t)


def s_curve(a: Point, b: Point, amp: float, n: int = 24) -> list[Point]:
    """Straight line a->b with a full wave (amplitude amp) across it: one bump to
    each side, sin(u) * |sin(u)| shaped, so the curve leaves a, crosses the chord
    half way and reaches b along the chord.  Roads that meet there do so at the
    angle of the chords, not skewed by the wave (skewed, acute junction corners
    need very large junctions for car-sized turning radii)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length = math.hypot(dx, dy)
    nx, ny = -dy / length, dx / length
    pts = []
    for i in range(n + 1):
        t = i / n
        wave = math.sin(2 * math.pi * t)
        off = amp * wave * abs(wave)
        x, y = lerp(a, b, t)
        pts.append((x + nx * off, y + ny * off))
    return pts


def bulge(a: Point, b: Point, amount: float, n: int = 16) -> list[Point]:
    """Quadratic Bezier a->b whose control point is pushed `amount` metres to
    the right of the chord (negative = left)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length = math.hypot(dx, dy)
    rx, ry = dy / length, -dx / length  # right-hand normal
    m = lerp(a, b, 0.5)
    c = (m[0] + rx * 2 * amount, m[1] + ry * 2 * amount)  # curve peak = amount
    pts = []
    for i in range(n + 1):
        t = i / n
        u = 1 - t
        pts.append(
            (
                u * u * a[0] + 2 * u * t * c[0] + t * t * b[0],
                u * u * a[1] + 2 * u * t * c[1] + t * t * b[1],
            )
        )
    return pts


def polar_arc(
    c: Point, r0: float, a0: float, r1: float, a1: float, step_deg: float = 5.0
) -> list[Point]:
    """Arc around c from (r0, a0) to (r1, a1) (degrees, CCW if a1 > a0),
    radius interpolated linearly."""
    n = max(2, int(abs(a1 - a0) / step_deg))
    pts = []
    for i in range(n + 1):
        t = i / n
        ang = math.radians(a0 + (a1 - a0) * t)
        r = r0 + (r1 - r0) * t
        pts.append((c[0] + r * math.cos(ang), c[1] + r * math.sin(ang)))
    return pts


class Plain:
    """The nodes, edges and roundabouts of one town, written as plain XML."""

    def __init__(self, name: str, comment: str):
        self.name = name
        self.comment = comment
        self.nodes: dict[str, Point] = {}
        self.edges: list[str] = []
        self.roundabouts: list[str] = []

    def node(self, nid: str, p: Point) -> str:
        """Add node ``nid`` at ``p`` [m]; returns its id."""
        self.nodes[nid] = p
        return nid

    def edge(self, eid: str, a: str, b: str, shape: list[Point] | None, **attrs) -> None:
        """Add edge ``eid`` from node ``a`` to ``b`` (its shape's ends snapped to them)."""
        s = f'    <edge id="{eid}" from="{a}" to="{b}"'
        for k, v in attrs.items():
            s += f' {k}="{v}"'
        if shape:
            shape = [self.nodes[a]] + list(shape[1:-1]) + [self.nodes[b]]
            s += f' shape="{fmt(shape)}"'
        self.edges.append(s + "/>")

    def two_way(self, eid: str, a: str, b: str, shape: list[Point] | None, **attrs) -> None:
        """Two opposite edges sharing one centre line (spreadType=right)."""
        self.edge(eid, a, b, shape, **attrs)
        self.edge(f"-{eid}", b, a, list(reversed(shape)) if shape else None, **attrs)

    def write(self) -> None:
        """Write <name>.nod.xml and <name>.edg.xml into urbandrive/sumo_nets/."""
        head = (
            '<?xml version="1.0" encoding="UTF-8"?>\n'
            + f"<!-- {self.name}: {self.comment}\n"
            + f"     Written by {WRITTEN_BY} - edit that module, not this file. -->\n"
        )
        nod = [
            head,
            '<nodes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
            'xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/nodes_file.xsd">',
        ]
        for nid, (x, y) in self.nodes.items():
            nod.append(f'    <node id="{nid}" x="{x:.2f}" y="{y:.2f}" type="priority"/>')
        nod.append("</nodes>\n")
        edg = [
            head,
            '<edges xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
            'xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/edges_file.xsd">',
        ]
        edg += self.edges + self.roundabouts
        edg.append("</edges>\n")
        (NETS / f"{self.name}.nod.xml").write_text("\n".join(nod))
        (NETS / f"{self.name}.edg.xml").write_text("\n".join(edg))


# --------------------------------------------------------------------------
# curvy: winding roads, two roundabouts
# --------------------------------------------------------------------------
def roundabout(
    p: Plain, prefix: str, c: Point, r: float, arms: dict[str, float], speed: float
) -> dict[str, str]:
    """Adds a one-lane CCW ring with one node per arm (arm name -> angle in
    degrees).  Returns arm name -> ring node id."""
    ids = {}
    for arm, ang in arms.items():
        a = math.radians(ang)
        ids[arm] = p.node(f"{prefix}_{arm}", (c[0] + r * math.cos(a), c[1] + r * math.sin(a)))
    order = sorted(arms, key=lambda k: arms[k] % 360)
    ring_edges = []
    for i, arm in enumerate(order):
        nxt = order[(i + 1) % len(order)]
        a0 = arms[arm] % 360
        a1 = arms[nxt] % 360
        if a1 <= a0:
            a1 += 360
        eid = f"{prefix}_{arm}_{nxt}"
        p.edge(
            eid, ids[arm], ids[nxt], polar_arc(c, r, a0, r, a1), numLanes=1, speed=speed, priority=3
        )
        ring_edges.append(eid)
    nodes = " ".join(ids[k] for k in order)
    p.roundabouts.append(f'    <roundabout nodes="{nodes}" edges="{" ".join(ring_edges)}"/>')
    return ids


def make_curvy() -> None:
    """Write curvy.nod.xml / curvy.edg.xml."""
    p = Plain("curvy", "winding one-lane roads, two roundabouts, ~900 x 780 m")
    road = dict(numLanes=1, speed=11.11, priority=2)
    lane = dict(numLanes=1, speed=11.11, priority=1)

    # central roundabout (4 arms, slightly rotated so nothing is axis aligned)
    C = (450.0, 380.0)
    R = 28.0
    ring = roundabout(p, "rb", C, R, {"e": -8.0, "n": 82.0, "w": 172.0, "s": 262.0}, speed=8.33)

    # outer nodes; the east one is a small 3-arm roundabout
    N = p.node("N", (420.0, 770.0))
    S = p.node("S", (480.0, 0.0))
    W = p.node("W", (0.0, 360.0))
    NE = p.node("NE", (770.0, 690.0))
    SE = p.node("SE", (810.0, 70.0))
    SW = p.node("SW", (90.0, 60.0))
    NW = p.node("NW", (70.0, 700.0))
    EC = (870.0, 400.0)
    east = roundabout(p, "rbE", EC, 20.0, {"ne": 100.0, "w": 180.0, "se": 255.0}, speed=8.33)

    # radials: S-curves from the central ring to the outer nodes, with a
    # junction half way (where the sine crosses the chord)
    radials = {
        "n": (ring["n"], N, 38.0),
        "e": (ring["e"], east["w"], -32.0),
        "s": (ring["s"], S, 40.0),
        "w": (ring["w"], W, -36.0),
    }
    mids = {}
    for k, (a, b, amp) in radials.items():
        full = s_curve(p.nodes[a], p.nodes[b], amp, n=32)
        mid = p.node(f"M{k}", full[16])
        mids[k] = mid
        p.two_way(f"rad_{k}_in", a, mid, full[:17], **road)
        p.two_way(f"rad_{k}_out", mid, b, full[16:], **road)

    # middle ring: arcs around the centre linking the radial mid points
    def ang_rad(nid: str) -> tuple[float, float]:
        x, y = p.nodes[nid]
        return math.degrees(math.atan2(y - C[1], x - C[0])), math.hypot(x - C[0], y - C[1])

    order = ["e", "n", "w", "s"]
    split = {"n": "NW", "s": "SE"}  # arcs that get a junction half way
    for i, k in enumerate(order):
        k2 = order[(i + 1) % 4]
        a0, r0 = ang_rad(mids[k])
        a1, r1 = ang_rad(mids[k2])
        if a1 <= a0:
            a1 += 360
        arc = polar_arc(C, r0, a0, r1, a1, step_deg=4.0)
        if k in split:
            h = len(arc) // 2
            m = p.node(f"M{k}{k2}", arc[h])
            p.two_way(f"mid_{k}{k2}_a", mids[k], m, arc[: h + 1], **lane)
            p.two_way(f"mid_{k}{k2}_b", m, mids[k2], arc[h:], **lane)
            # winding lane from the split point out to the outer corner
            p.two_way(
                f"lane_{split[k]}", m, split[k], s_curve(arc[h], p.nodes[split[k]], 22.0), **lane
            )
        else:
            p.two_way(f"mid_{k}{k2}", mids[k], mids[k2], arc, **lane)

    # outer loop: bulging Bezier curves, listed clockwise (N -> NE -> E -> ...),
    # so the outward side is left of the chord: negative bulge
    loop = [N, NE, east["ne"], None, east["se"], SE, S, SW, W, NW, N]
    bulges = [45.0, 55.0, None, None, 60.0, 50.0, 45.0, 55.0, 45.0, 40.0]
    for i in range(len(loop) - 1):
        a, b = loop[i], loop[i + 1]
        if a is None or b is None:
            continue
        p.two_way(f"out_{a}_{b}", a, b, bulge(p.nodes[a], p.nodes[b], -bulges[i]), **lane)
    p.write()


# --------------------------------------------------------------------------
# arterial: 3+3 lane east-west avenue, 2+2 lane north-south avenue, one-lane
# side streets on an irregular grid; sidewalks/crossings are guessed by
# netconvert (see recipes.ARTERIAL)
# --------------------------------------------------------------------------
def make_arterial() -> None:
    """Write arterial.nod.xml / .edg.xml / .typ.xml."""
    p = Plain(
        "arterial", "two multi-lane arterials crossing a one-lane side-street grid, ~900 x 700 m"
    )
    xs = [0.0, 140.0, 300.0, 450.0, 610.0, 760.0, 900.0]
    ys = [0.0, 180.0, 350.0, 520.0, 700.0]
    AX, AY = 3, 2  # indices of the north-south / east-west arterial
    # side streets north and south of the avenue are slightly staggered to
    # give T-junctions and unequal blocks
    stagger = {1: 45.0, 2: 0.0, 4: -50.0, 5: 40.0}

    def nid(i: int, j: int) -> str:
        return f"n{i}_{j}"

    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            dx = stagger.get(i, 0.0) if j > AY else 0.0
            if j == AY and i not in (0, AX, len(xs) - 1):
                # the avenue only meets the staggered streets
                p.node(nid(i, j) + "s", (x, y))
                if i in stagger and stagger[i] != 0.0:
                    p.node(nid(i, j) + "n", (x + stagger[i], y))
                continue
            p.node(nid(i, j), (x + dx, y))

    def nodes_on_row(j: int) -> list[str]:
        out = []
        for i in range(len(xs)):
            if j == AY and i not in (0, AX, len(xs) - 1):
                out.append(nid(i, j) + "s")
                if nid(i, j) + "n" in p.nodes:
                    out.append(nid(i, j) + "n")
            else:
                out.append(nid(i, j))
        return sorted(out, key=lambda k: p.nodes[k][0])

    # east-west streets
    for j in range(len(ys)):
        row = nodes_on_row(j)
        typ = "avenue3" if j == AY else "local"
        for a, b in zip(row, row[1:], strict=False):
            p.two_way(f"ew_{a}_{b}", a, b, None, type=typ)

    # north-south streets
    for i in range(len(xs)):
        col = []
        for j in range(len(ys)):
            if j == AY and i not in (0, AX, len(xs) - 1):
                continue
            col.append(nid(i, j))
        typ = "avenue2" if i == AX else "local"
        if i in (0, AX, len(xs) - 1):
            for a, b in zip(col, col[1:], strict=False):
                p.two_way(f"ns_{a}_{b}", a, b, None, type=typ)
        else:
            south = [c for c in col if int(c.split("_")[1]) < AY] + [nid(i, AY) + "s"]
            north = [nid(i, AY) + ("n" if nid(i, AY) + "n" in p.nodes else "s")] + [
                c for c in col if int(c.split("_")[1]) > AY
            ]
            for seq in (south, north):
                for a, b in zip(seq, seq[1:], strict=False):
                    p.two_way(f"ns_{a}_{b}", a, b, None, type=typ)
    p.write()
    (NETS / "arterial.typ.xml").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f"<!-- arterial: edge types. Written by {WRITTEN_BY} -->\n"
        '<types xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
        'xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/types_file.xsd">\n'
        '    <type id="avenue3" numLanes="3" speed="13.89" priority="3"/>\n'
        '    <type id="avenue2" numLanes="2" speed="13.89" priority="2"/>\n'
        '    <type id="local" numLanes="1" speed="8.33" priority="1"/>\n'
        "</types>\n"
    )


def write_plain() -> None:
    """Write the plain XML of curvy and arterial."""
    require(NETS)
    make_curvy()
    make_arterial()
    print("wrote curvy.{nod,edg}.xml and arterial.{nod,edg,typ}.xml")
