"""Where the towns live: the package data directory and the test fixtures."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the repository root (a source checkout)
NETS = ROOT / "urbandrive" / "sumo_nets"  # the package data
FIXTURES = ROOT / "tests" / "fixtures"  # only present in a source checkout
BUILD_TMP = NETS / ".build"  # scratch dir, removed after the build
FIXTURES_TMP = FIXTURES / ".build"  # scratch dir, removed after the build

TOWNS = {  # name -> net path (drivable nets that must pass every check)
    "grid": NETS / "grid.net.xml",
    "lights": NETS / "lights.net.xml",
    "curvy": NETS / "curvy.net.xml",
    "arterial": NETS / "arterial.net.xml",
    "organic": NETS / "organic.net.xml",
    "tiny": FIXTURES / "tiny.net.xml",
}
SIDEWALK_ONLY_NET = FIXTURES / "sidewalk_only.net.xml"
WITH_LIGHTS = {"lights": 9}  # the towns with traffic lights, and how many junctions have them


def require(*dirs: Path) -> None:
    """Exit with a one-line message if one of ``dirs`` (NETS, FIXTURES) is missing."""
    for d in dirs:
        if d.is_dir():
            continue
        if d == FIXTURES:
            sys.exit(
                f"no test fixtures at {d}: building and verifying the towns needs a "
                "source checkout of urbandrive (tests/fixtures)"
            )
        sys.exit(f"no town directory at {d}: reinstall urbandrive or use a source checkout")


def shown(path: Path) -> str:
    """``path`` relative to the repository root where it lies under it (for messages)."""
    try:
        return str(path.relative_to(ROOT))
    except ValueError:
        return str(path)
