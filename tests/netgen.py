"""Nets built at test time with SUMO's own tools (nothing large is committed)."""

from __future__ import annotations

import subprocess
from pathlib import Path

from urbandrive.netbuild.binaries import sumo_tool


def netgenerate(out: Path, *options: str) -> Path:
    """Run netgenerate with ``options`` and return the written net."""
    subprocess.run([sumo_tool("netgenerate"), *options, "--no-turnarounds", "true",
                    "-o", str(out)], check=True, capture_output=True)
    return out


def grid_net(out: Path, *options: str, number: int = 3, length: float = 100.0) -> Path:
    """A number x number junction grid of two-way single-lane streets."""
    return netgenerate(out, "--grid", "--grid.number", str(number), "--grid.length",
                       str(length), "--junctions.corner-detail", "5", *options)


def plain_net(directory: Path, name: str, nodes: str, edges: str) -> Path:
    """A net from plain node and edge XML bodies, through netconvert (with its default
    U-turn links, so a two-way street is a loop)."""
    nod, edg = directory / f"{name}.nod.xml", directory / f"{name}.edg.xml"
    nod.write_text(f"<nodes>{nodes}</nodes>")
    edg.write_text(f"<edges>{edges}</edges>")
    out = directory / f"{name}.net.xml"
    subprocess.run([sumo_tool("netconvert"), "-n", str(nod), "-e", str(edg), "-o", str(out)],
                   check=True, capture_output=True)
    return out


def lefthand_copy(source: Path, out: Path) -> Path:
    """The same town rebuilt by netconvert for left-hand traffic."""
    subprocess.run([sumo_tool("netconvert"), "-s", str(source), "--lefthand", "true",
                    "-o", str(out)], check=True, capture_output=True)
    return out
