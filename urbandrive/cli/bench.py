"""``urbandrive bench``: env steps/s per observation type and town, with a cost breakdown.

``urbandrive bench [--steps 5000] [--out results/bench/bench.json]``

Single process (torch may use both cores for the latent encoder). Actions come from
the noise-free scripted driver, whose own cost is excluded; only ``env.step`` is
timed. The breakdown times the three parts of a step: SUMO (moveToXY +
simulationStep + read-back), checks (off-road, wrong-way, stuck, collision) and the
observation (render). The rest is the env's own Python (reward terms, info). This is
a benchmark, not a test: nothing asserts. The measurements live in
:mod:`urbandrive.diagnostics.throughput`.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from urbandrive.cli import Parser, non_negative_int, positive_int, run_cli
from urbandrive.diagnostics import throughput
from urbandrive.io import atomic_write_text
from urbandrive.sim.network import bundled_towns

SCRATCH = Path(tempfile.gettempdir()) / "urbandrive"  # generated cities for --cameras, --scale


def parser() -> Parser:
    parser = Parser(prog="urbandrive bench", description=__doc__,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=positive_int, default=5000)
    parser.add_argument("--net", action="append", help="towns (default: all bundled)")
    parser.add_argument("--obs", action="append", help="observation types (default: all)")
    parser.add_argument("--vae", help="a VAE checkpoint: adds the latent observation")
    parser.add_argument("--traffic", type=non_negative_int, action="append",
                        help="background vehicles (repeatable; default: 0)")
    parser.add_argument("--out", help="write the results as JSON here")
    parser.add_argument("--table", metavar="JSON", help="print a results file as markdown")
    parser.add_argument("--cameras", action="store_true",
                        help="the camera table instead: frame sizes x grid and a generated"
                             " 3 km city x 0 / 50 vehicles, beside the bare limit")
    parser.add_argument("--agents", action="store_true",
                        help="seconds per gradient step of the study agents (pixel DDPG,"
                             " and with --vae the latent DDPG, SAC and PPO, and the"
                             " encoder's cost per frame)")
    parser.add_argument("--cnn-layouts", action="store_true",
                        help="seconds per pixel-DDPG gradient step with the CNN in"
                             " channels-last memory against NCHW (profiles sb3 and sb2)")
    parser.add_argument("--scale", action="store_true",
                        help="raster build / cached load time and peak memory on a"
                             " generated city (--km), in fresh processes")
    parser.add_argument("--km", type=positive_int, default=3,
                        help="--scale's city side [km] (a town over 1.5 GB of raster is"
                             " tiled)")
    return parser


def write(out: str | None, kind: str | None, **results: object) -> None:
    """The results as JSON at ``out`` (if given), with the machine they ran on."""
    if out:
        head = {"kind": kind} if kind else {}
        payload = {**head, "machine": throughput.machine_summary(), **results}
        atomic_write_text(out, json.dumps(payload, indent=2))


def agents(args: argparse.Namespace) -> None:
    rows = throughput.agent_rows(args.vae)
    encoder = throughput.encoder_rows(args.vae) if args.vae else []
    write(args.out, "agents", rows=rows, encoder=encoder)


def scale(args: argparse.Namespace) -> None:
    net = args.net[0] if args.net else str(throughput.large_net(SCRATCH, args.km))
    rows = throughput.scale_rows(net)
    sumo = throughput.sumo_alone(net)
    print(sumo, flush=True)
    if args.out:  # the net and km go first, as in the committed files
        payload = {"kind": "scale", "net": Path(net).name, "km": None if args.net else args.km,
                   "machine": throughput.machine_summary(), "rows": rows, "sumo_alone": sumo}
        atomic_write_text(args.out, json.dumps(payload, indent=2))


def cameras(args: argparse.Namespace) -> None:
    nets = args.net or ["grid", str(throughput.large_net(SCRATCH))]
    rows = throughput.camera_rows(nets, args.steps)
    write(args.out, "cameras", rows=rows)
    print(throughput.camera_table(rows))


def steps(args: argparse.Namespace) -> None:
    """The default table: steps/s and the cost breakdown per (town, observation, traffic)."""
    print(f"{'town':10s} {'obs':11s} {'veh':>4s} {'steps/s':>8s} {'step us':>8s} {'sumo':>6s} "
          f"{'checks':>6s} {'obs':>6s} {'other':>6s}")
    default_obs = ["camera", "birdseye", "kinematics"] + (["latent"] if args.vae else [])
    cases = [(net, observation, traffic) for net in args.net or bundled_towns()
             for observation in args.obs or default_obs for traffic in args.traffic or [0]]
    rows = []
    for net, observation, traffic in cases:
        row = throughput.bench_one(net, observation, args.steps, args.vae, traffic)
        rows.append(row)
        print(f"{net:10s} {observation:11s} {traffic:4d} {row['steps_per_s']:8.0f}"
              f" {row['step_us']:8.1f} {row['sumo_us']:6.1f} {row['checks_us']:6.1f}"
              f" {row['observe_us']:6.1f} {row['other_us']:6.1f}", flush=True)
    write(args.out, None, rows=rows)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.table:
        print(throughput.results_table(json.loads(Path(args.table).read_text())))
    elif args.agents:
        agents(args)
    elif args.cnn_layouts:
        write(args.out, "cnn_layouts", rows=throughput.cnn_layout_rows())
    elif args.scale:
        scale(args)
    elif args.cameras:
        cameras(args)
    else:
        steps(args)
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
