"""Verification of the built nets (``python scripts/towns --verify``).

No traffic lights, every drivable lane allows passenger, the passenger
network is strongly connected without U-turns, every junction path a car may
take turns with a radius of at least MIN_RADIUS, `sumo -n NET --end 1` runs
cleanly and libsumo can insert and route passenger cars.
"""

from __future__ import annotations

import random
import subprocess
from pathlib import Path

from scripts.towns.paths import (
    FIXTURES,
    NETS,
    SIDEWALK_ONLY_NET,
    TOWNS,
    WITH_LIGHTS,
    require,
)
from scripts.towns.stats import analyse
from urbandrive.netbuild.analysis import junction_radii, load, min_junction_radius, passenger_graph
from urbandrive.netbuild.binaries import sumo

MIN_RADIUS = 5.0  # [m] verification fails below this


def check_sumo_loads(net: Path) -> list[str]:
    """Problems (at most one) found by running ``sumo -n net --end 1``."""
    res = subprocess.run(
        [sumo(), "-n", str(net), "--end", "1", "--no-step-log", "--duration-log.disable"],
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
    edges = sorted(passenger_graph(load(net)))
    rng = random.Random(seed)
    starts = rng.sample(edges, min(n_cars, len(edges)))
    libsumo.start([sumo(), "-n", str(net), "--no-step-log", "--end", "200"])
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
    """Check every town and test fixture net, print a line per net (and its
    problems); True if all pass."""
    require(NETS, FIXTURES)
    ok = True
    print("verification")
    for name, path in TOWNS.items():
        s = analyse(path)
        problems = []
        lights = WITH_LIGHTS.get(name, 0)
        if not lights and (s["traffic_lights"] or "traffic_light" in path.read_text()):
            problems.append("has traffic lights")
        if lights and s["traffic_lights"] != lights:
            problems.append(f"has {s['traffic_lights']} traffic lights, not {lights}")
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
        radius, lane = min_junction_radius(path)
        if radius < MIN_RADIUS:
            tight = sorted(v for v in junction_radii(path).values() if v[0] < MIN_RADIUS)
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
    s = analyse(SIDEWALK_ONLY_NET)
    sw_ok = s["passenger_edges"] == 0 and s["sidewalk_lanes"] > 0
    sw_ok &= not check_sumo_loads(SIDEWALK_ONLY_NET)
    print(
        f"  {'OK' if sw_ok else 'FAIL':4s} sidewalk_only: {s['sidewalk_lanes']} pedestrian lanes, "
        f"{s['passenger_edges']} passenger edges"
    )
    ok &= sw_ok
    return ok
