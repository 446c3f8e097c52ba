"""Rebuild every town network from its sources (see the package docstring).

build() runs the command lines of the recipes module in order: grid, curvy,
arterial, organic, then the test fixtures tiny and sidewalk_only.  Every
drivable town goes through build_town(): junctions.shape_junctions(), netconvert,
junctions.grow_junctions() until every junction reaches TARGET_RADIUS, and a
last run without internal junctions.  Scratch files go to .build/ folders
that are removed afterwards.
"""

from __future__ import annotations

import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from urbandrive.tools.towns import recipes, stats
from urbandrive.tools.towns.binaries import netconvert, netgenerate, run
from urbandrive.tools.towns.junctions import (
    grow_junctions,
    no_internal_junctions,
    shape_junctions,
)
from urbandrive.tools.towns.paths import BUILD_TMP, FIXTURES, FIXTURES_TMP, NETS, require

GROW_ROUNDS = 8  # at most this many rebuilds to grow junctions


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
    """Rebuild every town and test fixture net in place (byte-identical if
    nothing changed)."""
    require(NETS, FIXTURES)
    print(f"netgenerate: {netgenerate()}\nnetconvert:  {netconvert()}")
    for d in (BUILD_TMP, FIXTURES_TMP):
        d.mkdir(exist_ok=True)
    try:
        print("grid")
        run(recipes.GRID_RAW, NETS)
        build_town(
            recipes.GRID, NETS, (BUILD_TMP / "grid_raw.nod.xml", BUILD_TMP / "grid_raw.edg.xml")
        )
        print("curvy")
        build_town(recipes.CURVY, NETS, (NETS / "curvy.nod.xml", NETS / "curvy.edg.xml"))
        print("arterial")
        build_town(recipes.ARTERIAL, NETS, (NETS / "arterial.nod.xml", NETS / "arterial.edg.xml"))
        print("organic")
        run(recipes.ORGANIC_RAW, NETS)
        removed = dead_end_edges(BUILD_TMP / "organic_raw.net.xml")
        print(f"      pruning {len(removed)} dead-end edges")
        build_town(
            recipes.ORGANIC,
            NETS,
            (BUILD_TMP / "organic_raw.nod.xml", BUILD_TMP / "organic_raw.edg.xml"),
            drop_edges=frozenset(removed),
        )
        print("tests/fixtures")
        build_town(recipes.TINY, FIXTURES, (FIXTURES / "tiny.nod.xml", FIXTURES / "tiny.edg.xml"))
        run(recipes.SIDEWALK_ONLY, FIXTURES)
    finally:
        for d in (BUILD_TMP, FIXTURES_TMP):
            shutil.rmtree(d, ignore_errors=True)
