#!/usr/bin/env python3
"""Regenerate every urbandrive town network from its sources, then verify.

    python sumo_nets/build.py              # rebuild all nets + verify
    python sumo_nets/build.py --verify     # only verify the committed nets

Sources
  grid      the netgenerate command in GRID below
  curvy     sumo_nets/curvy.nod.xml + curvy.edg.xml        (netconvert)
  arterial  sumo_nets/arterial.nod.xml + .edg.xml + .typ.xml (netconvert)
  organic   the netgenerate command in ORGANIC_RAW below; its dead-end
            branches (everything outside the 2-core of the street graph,
            computed with sumolib) are then dropped by the netconvert run in
            ORGANIC, which rebuilds the net from netgenerate's plain output
  tests/fixtures/tiny, tests/fixtures/sidewalk_only: .nod.xml + .edg.xml

The curvy / arterial plain XML is itself written by make_plain.py (only needed
when a design changes).  Everything is deterministic (fixed seed, no
randomness elsewhere); the timestamp netconvert / netgenerate put in the
header comment is removed so that a rebuild produces byte-identical files.

Verification (also run with --verify): no traffic lights, every drivable lane
allows passenger, the passenger network is strongly connected without using
U-turns, `sumo -n NET --end 1` runs cleanly, and libsumo can insert a
passenger car on random edges and route it to other random edges.
"""

from __future__ import annotations

import argparse
import random
import re
import shutil
import subprocess
import sys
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
    found = shutil.which(name)
    if found:
        return found
    try:
        import sumo  # eclipse-sumo wheel

        cand = Path(sumo.SUMO_HOME) / "bin" / name
        if cand.exists():
            return str(cand)
    except ImportError:
        pass
    sys.exit(f"cannot find {name}: activate the venv (eclipse-sumo) or put SUMO's bin/ on PATH")


NETGENERATE = tool("netgenerate")
NETCONVERT = tool("netconvert")
SUMO = tool("sumo")

# Options shared by every town: no traffic lights, turnarounds only where a
# road really ends (none of our towns has a dead end, so: no U-turn links).
# Internal junction links are kept (netconvert default).
NO_TLS = ["--tls.guess", "false", "--no-turnarounds.except-deadend"]

# fmt: off
# ----------------------------------------------------------------------------
# the command lines (run with cwd = the output directory, relative paths only,
# so the configuration echoed into the net header is machine independent)
# ----------------------------------------------------------------------------
GRID = [
    NETGENERATE, "--grid",
    "--grid.number", "5", "--grid.length", "120",      # 5x5 junctions, 120 m blocks
    "--default.lanenumber", "1", "--default.speed", "13.89",
    "--default.junctions.type", "priority",
    *NO_TLS, "--seed", "42",
    "-o", "grid.net.xml",
]

CURVY = [
    NETCONVERT, "-n", "curvy.nod.xml", "-e", "curvy.edg.xml",
    "--roundabouts.guess",                              # (also declared in curvy.edg.xml)
    *NO_TLS,
    "-o", "curvy.net.xml",
]

ARTERIAL = [
    NETCONVERT, "-n", "arterial.nod.xml", "-e", "arterial.edg.xml", "-t", "arterial.typ.xml",
    "--sidewalks.guess", "--crossings.guess",           # sidewalk lanes + crossings + walkingareas
    *NO_TLS,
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
ORGANIC = [  # rebuild from the plain output without the dead-end branches
    NETCONVERT, "-n", ".build/organic_raw.nod.xml", "-e", ".build/organic_raw.edg.xml",
    "--remove-edges.input-file", ".build/organic_deadends.txt",
    "--remove-edges.isolated",
    *NO_TLS,
    "-o", "organic.net.xml",
]

TINY = [
    NETCONVERT, "-n", "tiny.nod.xml", "-e", "tiny.edg.xml",
    *NO_TLS,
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


def run(cmd: list[str], cwd: Path) -> None:
    shown = " ".join([Path(cmd[0]).name] + cmd[1:])
    print(f"  [{cwd.relative_to(ROOT)}] $ {shown}")
    res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    for line in (res.stdout + res.stderr).splitlines():
        if line.strip() and line.strip() != "Success.":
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
    BUILD_TMP.mkdir(exist_ok=True)
    try:
        print("grid")
        run(GRID, HERE)
        print("curvy")
        run(CURVY, HERE)
        print("arterial")
        run(ARTERIAL, HERE)
        print("organic")
        run(ORGANIC_RAW, HERE)
        removed = dead_end_edges(BUILD_TMP / "organic_raw.net.xml")
        (BUILD_TMP / "organic_deadends.txt").write_text("\n".join(removed) + "\n")
        print(f"      pruning {len(removed)} dead-end edges")
        run(ORGANIC, HERE)
        print("tests/fixtures")
        run(TINY, FIXTURES)
        run(SIDEWALK_ONLY, FIXTURES)
    finally:
        shutil.rmtree(BUILD_TMP, ignore_errors=True)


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
        problems += check_sumo_loads(path)
        problems += check_libsumo(path)
        status = "OK" if not problems else "FAIL"
        print(
            f"  {status:4s} {name:9s} strongly_connected={s['strongly_connected']} "
            f"(without U-turns: {s['strongly_connected_without_uturns']}), "
            f"{s['passenger_edges']} passenger edges, {s['junctions']} junctions, "
            f"tls={s['traffic_lights']}, sumo + libsumo insert OK={not problems}"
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
