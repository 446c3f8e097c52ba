"""``urbandrive probe`` (``python -m urbandrive.vae.probe``): the linear probe of a VAE's
latent (:mod:`urbandrive.vae.probe`), printed and optionally written as JSON."""

from __future__ import annotations

import argparse
import json
import sys

from urbandrive.cli import Parser, any_int, run_cli
from urbandrive.io import atomic_write_text
from urbandrive.vae import probe as probe_module
from urbandrive.vae.probe import probe


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python -m urbandrive.vae.probe", description=probe_module.__doc__,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--vae", required=True)
    parser.add_argument("--data", action="append", required=True)
    parser.add_argument("--seed", type=any_int, default=0)
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    report = probe(args.vae, args.data, args.seed)
    for path, row in report["results"].items():
        traffic = "".join(f", {key} {row[key]:.3f}" for key in ("r2_lead_gap", "signal_accuracy")
                          if row.get(key) is not None)
        print(f"{path}: R2 lateral offset {row['r2_lateral_offset']:.3f},"
              f" heading error {row['r2_heading_error']:.3f} ({row['test_frames']} frames)"
              f"{traffic}")
    if args.out:
        atomic_write_text(args.out, json.dumps(report, indent=2))
    return 0


def entry() -> None:
    sys.exit(run_cli(main))
