"""A net rebuilt by netconvert as other people's nets are built: with netconvert's
default turnarounds, for left-hand traffic, or without internal links.

The bundled and procedural towns are built with ``--no-turnarounds.except-deadend`` and
have no dead end, so they never meet a turnaround. Nets from elsewhere do: netconvert
builds turnarounds unless told not to. :func:`rebuild` writes the net's plain XML
(nodes and edges, not its connections or light programs) and builds it again from that
with netconvert's defaults plus the variant's options, so connections, turnarounds
and light programs are computed afresh, as for a net nobody here wrote.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from urbandrive.errors import ConfigError
from urbandrive.netbuild.binaries import run

VARIANTS: dict[str, list[str]] = {
    "turnarounds": [],  # netconvert's defaults (turnarounds but at geometry-like nodes)
    "lefthand": ["--lefthand", "true"],  # driving on the left, turnarounds too
    "no_internal_links": ["--no-internal-links", "true"],  # moves jump the junction
}


def rebuild(net: str | Path, out: str | Path, variant: str) -> Path:
    """``net`` rebuilt from its nodes and edges as ``variant`` (a key of
    :data:`VARIANTS`) into ``out``, which appears whole or not at all."""
    if variant not in VARIANTS:
        raise ConfigError(f"unknown net variant '{variant}'; the variants are"
                          f" {', '.join(VARIANTS)}")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent) as work:
        folder = Path(work)
        run(["netconvert", "-s", str(Path(net).resolve()), "--plain-output-prefix", "plain"],
            cwd=folder)
        types = ["-t", "plain.typ.xml"] if (folder / "plain.typ.xml").is_file() else []
        partial = folder / "rebuilt.net.xml"
        run(["netconvert", "-n", "plain.nod.xml", "-e", "plain.edg.xml", *types,
             *VARIANTS[variant], "-o", partial.name], cwd=folder)
        os.replace(partial, out)
    return out
