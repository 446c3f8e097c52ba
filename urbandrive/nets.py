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

import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

from urbandrive.io import atomic_write
from urbandrive.sim.network import Network, NetworkError, load_network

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


def sumo_tool(name: str) -> str:
    """Path of a SUMO command-line tool (netconvert, netgenerate, ...)."""
    found = shutil.which(name)
    if found:
        return found
    try:
        import sumo  # the eclipse-sumo wheel ships the binaries

        candidate = Path(sumo.SUMO_HOME) / "bin" / name
        if candidate.exists():
            return str(candidate)
    except ImportError:
        pass
    raise FileNotFoundError(f"cannot find SUMO's '{name}': install the requirements"
                            " (eclipse-sumo) or put SUMO's bin/ directory on PATH")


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
        raise FileNotFoundError(f"OSM file not found: {osm}")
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


def main(argv: list[str] | None = None) -> int:
    from urbandrive.cli import run_cli

    return run_cli(_main, argv)


PROG = "python -m urbandrive.nets"


def _main(argv: list[str] | None) -> int:
    from urbandrive.cli import Subcommand, dispatch

    commands = {
        "check": Subcommand("report on a .net.xml[.gz] (exit 2: unusable)", check_main),
        "import-osm": Subcommand("convert an OSM file with netconvert, then check it",
                                 import_osm_main),
        "generate": Subcommand("build a procedural town from a seed (cached), then check it",
                               generate_main),
    }
    return dispatch(PROG, commands, argv, description=__doc__)


def check_main(argv: list[str]) -> int:
    from urbandrive.cli import Parser

    parser = Parser(prog=f"{PROG} check", description="report on a .net.xml[.gz]")
    parser.add_argument("net", help="a .net.xml / .net.xml.gz path or a bundled town name")
    parser.add_argument("--vclass", default="passenger", help="the ego's SUMO vClass")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    args = parser.parse_args(argv)
    return _print_report(args.net, args.vclass, args.json)


def import_osm_main(argv: list[str]) -> int:
    from urbandrive.cli import Parser

    parser = Parser(prog=f"{PROG} import-osm", description="convert an OSM file with"
                    " netconvert")
    parser.add_argument("osm", type=Path,
                        help="an .osm file (e.g. exported from openstreetmap.org)")
    parser.add_argument("--out", type=Path, required=True, help="the .net.xml to write")
    parser.add_argument("netconvert_options", nargs="*",
                        help="extra netconvert options after '--'")
    args = parser.parse_args(argv)
    import_osm(args.osm, args.out, args.netconvert_options)
    print(f"wrote {args.out}")
    return _print_report(args.out, "passenger", False)


def generate_main(argv: list[str]) -> int:
    from urbandrive.cli import Parser, any_int
    from urbandrive.config import load_yaml_config
    from urbandrive.netgen import generate_town

    parser = Parser(prog=f"{PROG} generate", description="a procedural town from a seed,"
                    " built with netgenerate and netconvert (see urbandrive.netgen)")
    parser.add_argument("--seed", type=any_int, required=True)
    parser.add_argument("--out", type=Path, required=True,
                        help="folder for town_s<seed>.net.xml and its spec")
    parser.add_argument("--ranges", type=Path,
                        help="YAML of generator ranges over urbandrive.netgen.GENERATOR_RANGES")
    args = parser.parse_args(argv)
    ranges = load_yaml_config(args.ranges) if args.ranges else None
    net = generate_town(args.seed, ranges, args.out)
    print(f"wrote {net}")
    return _print_report(net, "passenger", False)


def _print_report(net: str | Path, vclass: str, as_json: bool) -> int:
    report = net_report(load_network(net, vclass))
    print(json.dumps(report, indent=2) if as_json else format_report(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
