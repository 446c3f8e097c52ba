"""Build one drivable town from its plain XML: build_town() and dead_end_edges().

build_town() runs junctions.shape_junctions() on the sources, netconvert,
junctions.grow_junctions() until every junction reaches TARGET_RADIUS (at
most GROW_ROUNDS rebuilds), and a last run with a connection file (contPos 0)
that builds every turn as one internal lane.  dead_end_edges() finds the
branches of a raw (e.g. netgenerate) net that end in a dead end, to drop them.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

from urbandrive.netbuild.analysis import load, normal_edges
from urbandrive.netbuild.binaries import NetBuildError, run
from urbandrive.netbuild.junctions import (
    grow_junctions,
    no_internal_junctions,
    shape_junctions,
)

logger = logging.getLogger(__name__)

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
    cmd: list[str],
    cwd: Path,
    sources: tuple[Path, Path],
    drop_edges: frozenset[str] = frozenset(),
    show: bool = False,
    shown: Callable[[Path], str] = str,
) -> None:
    """shape_junctions() the plain nodes / edges ``sources`` (less
    ``drop_edges``) into the files the netconvert command ``cmd`` reads (its
    ``-n`` / ``-e``, relative to ``cwd``), run ``cmd`` and grow_junctions()
    until every junction reaches TARGET_RADIUS (or its cap), then rebuild once
    more without internal junctions.  Prints the command lines and a summary
    if ``show`` (``cwd`` as ``shown(cwd)``); raises NetBuildError if a command
    fails or the last run changes the connections."""
    nod = cwd / cmd[cmd.index("-n") + 1]
    edg = cwd / cmd[cmd.index("-e") + 1]
    out = cwd / cmd[cmd.index("-o") + 1]
    caps = shape_junctions(sources, (nod, edg), drop_edges, show=show)
    for round_ in range(GROW_ROUNDS):
        run(cmd, cwd, show=show and round_ == 0, shown=shown)
        grown = grow_junctions(out, nod, caps)
        if not grown:
            break
        if show:
            logger.info(f"      grew {len(grown)} junctions")
    run(cmd, cwd, shown=shown)
    before = _connections(out)
    con = nod.with_name(nod.name.replace(".nod.xml", ".con.xml"))
    count = no_internal_junctions(out, con)
    final = cmd[:-2] + ["-x", str(con.relative_to(cwd))] + cmd[-2:]
    run(final, cwd, show=show, shown=shown)
    if show:
        logger.info(f"      {count} connections built without internal junction (contPos 0)")
    if _connections(out) != before:
        raise NetBuildError(f"the connections of {out} changed in the last netconvert run")


def dead_end_edges(net_path: Path) -> list[str]:
    """Edges outside the 2-core of the (undirected) street graph, i.e. every
    branch that ends in a dead end.  Removing them leaves a net where every
    junction has >= 2 neighbours, so no edge needs a U-turn."""
    net = load(net_path)
    adj: dict[str, set[str]] = {}
    for e in normal_edges(net):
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
        for e in normal_edges(net)
        if e.getFromNode().getID() not in adj or e.getToNode().getID() not in adj
    )
