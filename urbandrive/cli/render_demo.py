"""``urbandrive render-demo``: a contact sheet of what the renderer draws, front view and
bird's-eye view at several spots of a town, with traffic.

``urbandrive render-demo --net grid --out docs/img/grid.png``

Each tile is the env's own 64x64 camera frame (scaled up, pixels kept square), the
same frame rendered at 256x256, and the bird's-eye view, after the scripted driver
has driven a few seconds from a random spawn among SUMO traffic
(:mod:`urbandrive.diagnostics.contact_sheet`).
"""

from __future__ import annotations

import argparse
import sys

import cv2

from urbandrive.cli import Parser, any_int, positive_int, run_cli, traffic_arg
from urbandrive.diagnostics.contact_sheet import contact_sheet
from urbandrive.io import atomic_write


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="urbandrive render-demo", description=__doc__,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--net", default="grid", help="bundled town name or net path")
    parser.add_argument("--out", required=True, help="PNG to write")
    parser.add_argument("--spots", type=positive_int, default=4)
    parser.add_argument("--traffic", type=traffic_arg, default="auto")
    parser.add_argument("--seed", type=any_int, default=0)
    args = parser.parse_args(argv)
    sheet = contact_sheet(args.net, args.spots, args.traffic, args.seed)
    ok, png = cv2.imencode(".png", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError(f"could not encode {args.out}")
    with atomic_write(args.out) as handle:  # makes the folder
        handle.write(png.tobytes())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
