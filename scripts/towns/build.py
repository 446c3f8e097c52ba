"""Rebuild every town network from its sources (see the package docstring).

build() runs the command lines of the recipes module in order: grid, lights, curvy,
arterial, organic, then the test fixtures tiny and sidewalk_only.  Every
drivable town goes through urbandrive.netbuild.town.build_town():
shape_junctions(), netconvert, grow_junctions() until every junction reaches
TARGET_RADIUS, and a last run without internal junctions.  Scratch files go to
.build/ folders that are removed afterwards.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from scripts.towns import recipes
from scripts.towns.paths import BUILD_TMP, FIXTURES, FIXTURES_TMP, NETS, require, shown
from urbandrive.netbuild.binaries import NetBuildError, netconvert, netgenerate, run
from urbandrive.netbuild.town import build_town, dead_end_edges


def _run(cmd: list[str], cwd: Path) -> None:
    """run() ``cmd`` in ``cwd``, printing its command line and output."""
    run(cmd, cwd, show=True, shown=shown)


def _build_town(
    cmd: list[str], cwd: Path, sources: tuple[Path, Path], drop_edges: frozenset[str] = frozenset()
) -> None:
    """build_town(), printing its command lines and summaries."""
    build_town(cmd, cwd, sources, drop_edges, show=True, shown=shown)


def build() -> None:
    """Rebuild every town and test fixture net in place (byte-identical if
    nothing changed); exits with the failed command's output if one fails."""
    require(NETS, FIXTURES)
    print(f"netgenerate: {netgenerate()}\nnetconvert:  {netconvert()}")
    for d in (BUILD_TMP, FIXTURES_TMP):
        d.mkdir(exist_ok=True)
    try:
        print("grid")
        _run(recipes.GRID_RAW, NETS)
        _build_town(
            recipes.GRID, NETS, (BUILD_TMP / "grid_raw.nod.xml", BUILD_TMP / "grid_raw.edg.xml")
        )
        print("lights")
        _build_town(
            recipes.LIGHTS, NETS, (BUILD_TMP / "grid_raw.nod.xml", BUILD_TMP / "grid_raw.edg.xml")
        )
        print("curvy")
        _build_town(recipes.CURVY, NETS, (NETS / "curvy.nod.xml", NETS / "curvy.edg.xml"))
        print("arterial")
        _build_town(recipes.ARTERIAL, NETS, (NETS / "arterial.nod.xml", NETS / "arterial.edg.xml"))
        print("organic")
        _run(recipes.ORGANIC_RAW, NETS)
        removed = dead_end_edges(BUILD_TMP / "organic_raw.net.xml")
        print(f"      pruning {len(removed)} dead-end edges")
        _build_town(
            recipes.ORGANIC,
            NETS,
            (BUILD_TMP / "organic_raw.nod.xml", BUILD_TMP / "organic_raw.edg.xml"),
            drop_edges=frozenset(removed),
        )
        print("tests/fixtures")
        _build_town(recipes.TINY, FIXTURES, (FIXTURES / "tiny.nod.xml", FIXTURES / "tiny.edg.xml"))
        _run(recipes.SIDEWALK_ONLY, FIXTURES)
    except NetBuildError as exc:
        sys.exit(str(exc))
    finally:
        for d in (BUILD_TMP, FIXTURES_TMP):
            shutil.rmtree(d, ignore_errors=True)
