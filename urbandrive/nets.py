"""Bring your own network: check a SUMO net, import one from OpenStreetMap, or
generate one.

``python -m urbandrive.nets check PATH`` reports what the env will see in a net:
drivable km, counts, bounding box, the largest strongly connected drivable part
(where episodes start) and warnings. It exits 2 when the env would refuse the net,
with the same message the env gives.

``python -m urbandrive.nets import-osm map.osm --out mycity.net.xml`` runs netconvert with
options for this task (see :data:`OSM_OPTIONS`), then checks the result.

``python -m urbandrive.nets generate --seed N --out DIR [--ranges FILE.yml]`` builds the
procedural town of seed N (:mod:`urbandrive.netgen`), then checks it.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

from urbandrive.errors import InputNotFoundError
from urbandrive.io import atomic_write
from urbandrive.netbuild.binaries import sumo_tool
from urbandrive.sim.network import Network, NetworkError

SMALL_PART_SHARE = 0.5  # warn when the largest connected part has less of the km than this

# netconvert options for OSM input, chosen for lane following from a camera:
OSM_OPTIONS = [
    "--keep-edges.by-vclass", "passenger",  # roads cars may use; drops rail, paths, ...
    "--remove-edges.isolated", "true",  # pieces no car can reach
    "--junctions.join", "true",  # one junction per cluster of OSM nodes
    "--ramps.guess", "true",  # motorway on/off ramps
    "--roundabouts.guess", "true",
    "--default.junctions.radius", "8",  # [m] corners a car can follow (netconvert's 4 m
    #                                     right turns are tighter than a car can steer)
    "--geometry.remove", "true",  # straight-line nodes that only add geometry points
    "--tls.guess-signals", "true",  # traffic_signals nodes on the approach, as in OSM
    "--tls.join", "true",
    "--no-turnarounds.except-deadend", "true",  # U-turn links only where a road ends
    "--osm.elevation", "false",  # the renderer draws a flat ground plane
    "--output.original-names", "true",
]


def net_report(network: Network) -> dict[str, Any]:
    """What the env sees in ``network``, with warnings; JSON-able."""
    lanes = [lane for lane in network.lanes.values() if not lane.internal]
    spawn = set(network.spawn_lanes)
    main_km = sum(lane.length for lane in lanes if lane.id in spawn) / 1000.0
    xmin, ymin, xmax, ymax = network.bounds
    return {
        "net": str(network.path),
        "drivable_km": round(network.drivable_km, 3),
        "lanes": len(lanes),
        "edges": len(network.edge_lanes),
        "junctions": len(network.junction_shapes),
        "traffic_lights": network.has_traffic_lights,
        "lefthand": network.lefthand,
        "bbox": [round(v, 1) for v in (xmin, ymin, xmax, ymax)],  # [m]
        "size_m": [round(xmax - xmin, 1), round(ymax - ymin, 1)],
        "largest_part": {"lanes": len(spawn), "km": round(main_km, 3)},
        "parts": len(network.component_sizes),
        "warnings": _warnings(network, main_km),
    }


def _warnings(network: Network, main_km: float) -> list[str]:
    found = []
    outside = sum(network.component_sizes[1:])
    if outside:
        found.append(f"{outside} drivable lanes in {len(network.component_sizes) - 1} smaller"
                     " parts cannot be reached from the largest one and back; episodes never"
                     " start there")
    if network.drivable_km > 0 and main_km / network.drivable_km < SMALL_PART_SHARE:
        found.append(f"the largest connected part holds only {main_km:.2f} of"
                     f" {network.drivable_km:.2f} drivable km; check the net for missing"
                     " connections (netconvert --junctions.join, --ramps.guess)")
    dead_ends = sorted(network.dead_end_lanes)
    if dead_ends:
        found.append(f"{len(dead_ends)} lanes end where the net ends for a car, with no way"
                     f" on or only a turnaround (e.g. {dead_ends[0]}); an episode that"
                     " reaches their end is 'arrived'")
    if max(abs(v) for v in network.bounds) > 1e6:
        found.append("coordinates exceed 1000 km from the origin; float32 observations of"
                     " positions lose precision (netconvert --offset.disable-normalization"
                     " false re-centres the net)")
    return found


def format_report(report: dict[str, Any]) -> str:
    """The report as aligned text lines."""
    width, height = report["size_m"]
    lines = [
        f"net               {report['net']}",
        f"drivable          {report['drivable_km']:.2f} km in {report['lanes']} lanes,"
        f" {report['edges']} edges, {report['junctions']} junctions",
        f"bounding box      {report['bbox']}  ({width:.0f} m x {height:.0f} m)",
        f"largest part      {report['largest_part']['lanes']} lanes,"
        f" {report['largest_part']['km']:.2f} km (of {report['parts']} strongly connected"
        " parts); episodes start here",
        f"traffic lights    {'yes' if report['traffic_lights'] else 'no'}",
        f"drives on the     {'left' if report['lefthand'] else 'right'}",
    ]
    lines += [f"warning           {text}" for text in report["warnings"]] or \
        ["warnings          none"]
    return "\n".join(lines)


def import_osm(osm: Path, out: Path, extra: list[str] | None = None) -> Path:
    """Convert an OSM file to a SUMO net at ``out`` (written atomically)."""
    osm = Path(osm)
    if not osm.is_file():
        raise InputNotFoundError(f"OSM file not found: {osm}")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial.net.xml")
    command = [sumo_tool("netconvert"), "--osm-files", str(osm), "-o", str(partial),
               *OSM_OPTIONS, "--no-warnings", "true", *(extra or [])]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    if result.returncode != 0 or not partial.is_file():
        partial.unlink(missing_ok=True)
        detail = (result.stderr or result.stdout).strip().splitlines()
        raise NetworkError(f"netconvert could not convert {osm}: "
                           f"{detail[-1] if detail else 'no output'}")
    with atomic_write(out) as handle:
        handle.write(partial.read_bytes())
    partial.unlink()
    return out


if __name__ == "__main__":  # the command itself lives in urbandrive.cli.nets
    from urbandrive.cli.nets import main

    sys.exit(main())
