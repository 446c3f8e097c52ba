"""A/B of reading tiles ahead on a tiled town: camera steps per second with and without
it, on a cold and a warm disk cache, alternated in one process so that both see the
same machine.

    python benchmarks/tiles_ab.py --km 20 --rounds 3 --out results/bench/tiles_read_ahead.json

Every block resets the env with the same seed and drives the same 1,000 steps (50
vehicles, a constant action), so it crosses the same tiles; all of them are painted and
cached by a first, untimed block. Before each block the process forgets its tiles in
memory and, for the cold blocks, the OS forgets the cached files' pages (the reads then
come from the disk, as in a later session). Without reading ahead, every tile is read
when the window moves onto it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from urbandrive.cli import Parser, positive_int
from urbandrive.diagnostics.throughput import drop_from_page_cache, large_net, machine_summary
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text
from urbandrive.render.tiles import TiledRaster

ACTION = [0.0, 0.4]  # [steer, throttle] as bench --scale drives


def timed_block(env: LaneFollowEnv, raster: TiledRaster, steps: int) -> float:
    """Steps per second of one block from a fresh reset, the tiles out of memory."""
    raster.forget()
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(ACTION)
    return steps / (time.perf_counter() - start)


def ab_rows(net: str, rounds: int, steps: int, cache_dir: Path) -> list[dict]:
    env = LaneFollowEnv(net=net, observation="camera", traffic={"vehicles": 50},
                        render={"tiles": "always"})
    try:
        env.reset(seed=0)
        raster = env.town_raster()
        if not isinstance(raster, TiledRaster):
            raise ValueError(f"{net} is not tiled")
        timed_block(env, raster, steps)  # paints and caches the route's tiles
        rows = []
        for round_number in range(rounds):
            for disk in ("cold", "warm"):
                for mode in ("read ahead", "on demand"):
                    raster.read_ahead = mode == "read ahead"
                    if disk == "cold":
                        drop_from_page_cache(cache_dir)
                    moves = raster.moves
                    rows.append({"round": round_number, "disk": disk, "mode": mode,
                                 "steps_per_s": timed_block(env, raster, steps),
                                 "window_moves": raster.moves - moves})
                    print(rows[-1], flush=True)
    finally:
        env.close()
    return rows


def summary(rows: list[dict]) -> dict[str, float]:
    """Median steps/s per disk and mode."""
    groups: dict[str, list[float]] = {}
    for row in rows:
        groups.setdefault(f"{row['disk']}, {row['mode']}", []).append(row["steps_per_s"])
    return {key: statistics.median(values) for key, values in groups.items()}


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--km", type=positive_int, default=20, help="generated city's side")
    parser.add_argument("--rounds", type=positive_int, default=3)
    parser.add_argument("--steps", type=positive_int, default=1000)
    parser.add_argument("--out", help="write the rows and medians as JSON here")
    args = parser.parse_args(argv)
    net = str(large_net(Path(tempfile.gettempdir()) / "urbandrive", args.km))
    with tempfile.TemporaryDirectory(prefix="urbandrive-tiles-ab-") as folder:
        os.environ["URBANDRIVE_CACHE_DIR"] = folder
        rows = ab_rows(net, args.rounds, args.steps, Path(folder))
    medians = summary(rows)
    print(json.dumps(medians, indent=2))
    if args.out:
        atomic_write_text(args.out, json.dumps({"kind": "tiles_read_ahead", "km": args.km,
                                                "machine": machine_summary(), "rows": rows,
                                                "median_steps_per_s": medians}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
