"""``urbandrive nets`` (``python -m urbandrive.nets``): check a SUMO net, import one from
OpenStreetMap, or generate one; the work is done in :mod:`urbandrive.nets`."""

from __future__ import annotations

import json
from pathlib import Path

from urbandrive import nets
from urbandrive.cli import Parser, Subcommand, any_int, dispatch, run_cli
from urbandrive.config import load_yaml_config
from urbandrive.netgen import generate_town
from urbandrive.nets import format_report, import_osm, net_report
from urbandrive.sim.network import load_network


def main(argv: list[str] | None = None) -> int:
    return run_cli(_main, argv)


PROG = "python -m urbandrive.nets"


def _main(argv: list[str] | None) -> int:
    commands = {
        "check": Subcommand("report on a .net.xml[.gz] (exit 2: unusable)", check_main),
        "import-osm": Subcommand("convert an OSM file with netconvert, then check it",
                                 import_osm_main),
        "generate": Subcommand("build a procedural town from a seed (cached), then check it",
                               generate_main),
    }
    return dispatch(PROG, commands, argv, description=nets.__doc__)


def check_main(argv: list[str]) -> int:
    parser = Parser(prog=f"{PROG} check", description="report on a .net.xml[.gz]")
    parser.add_argument("net", help="a .net.xml / .net.xml.gz path or a bundled town name")
    parser.add_argument("--vclass", default="passenger", help="the ego's SUMO vClass")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    args = parser.parse_args(argv)
    return _print_report(args.net, args.vclass, args.json)


def import_osm_main(argv: list[str]) -> int:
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
