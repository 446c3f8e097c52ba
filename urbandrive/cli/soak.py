"""``urbandrive soak``: many steps and resets over every bundled town, with traffic,
watching for drift and leaks.

``urbandrive soak --steps 1000000 --out results/soak/soak.json``

What it drives, what it records and its targets (exit code 1 when one is missed) are
in :mod:`urbandrive.diagnostics.soak`, the soak itself.
"""

from __future__ import annotations

import argparse
import json
import sys

from urbandrive.cli import Parser, any_int, positive_int, run_cli
from urbandrive.diagnostics.soak import soak
from urbandrive.io import atomic_write_text
from urbandrive.sim.network import bundled_towns


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="urbandrive soak", description=__doc__,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=positive_int, default=1_000_000)
    parser.add_argument("--every", type=positive_int, default=10_000, help="steps between samples")
    parser.add_argument("--steps-per-town", type=positive_int, default=50_000)
    parser.add_argument("--net", action="append", help="towns (default: all bundled)")
    parser.add_argument("--seed", type=any_int, default=0)
    parser.add_argument("--out", help="write the result as JSON here")
    args = parser.parse_args(argv)
    result = soak(args.steps, args.every, args.net or bundled_towns(), args.steps_per_town,
                  args.seed)
    if args.out:
        atomic_write_text(args.out, json.dumps(result, indent=2))
    print(json.dumps(result["verdict"]))
    return 0 if result["verdict"]["ok"] else 1


if __name__ == "__main__":
    sys.exit(run_cli(main))
