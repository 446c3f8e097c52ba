"""Cities of any size at grid speed: start time, peak memory and camera steps/s of a
20 x 20 km grid and of Bad Hersfeld against ``grid``, in one run.

    python scripts/big_nets.py [--steps 3000] [--vehicles 0] [--out results/big_nets/bench.json]

The 20 km grid is ``netgenerate --grid --grid.number 41 --grid.length 500
--default.lanenumber 2`` (41 x 41 junctions, 500 m blocks, 2 lanes each way). Each net
runs in fresh processes with an empty raster cache: the first start builds what it
needs (the raster, or the tiles it visits), the second finds it cached. Each process
starts the env (net load, raster, SUMO, first reset), then drives ``--steps`` camera
steps with the scripted driver (so the ego stays in the town; a car driving straight
off the road leaves the raster, where the camera's warps cost nothing), timing only
``env.step``; its peak resident memory is the process's. ``grid`` runs the same way
between the big nets, so each ratio is against a figure of the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from urbandrive.io import atomic_write_text
from urbandrive.netbuild.binaries import sumo_tool
from urbandrive.render.cache import cache_dir

PROBE = r"""
import json, sys, time
from pathlib import Path
t0 = time.perf_counter()
import numpy as np
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
net, steps, vehicles = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
profile = len(sys.argv) > 4
if profile:
    import cProfile, pstats
    profiler = cProfile.Profile()
t_import = time.perf_counter()
env = LaneFollowEnv(net=net, observation="camera", traffic={"vehicles": vehicles})
env.reset(seed=0)
started = time.perf_counter()
driver = ScriptedDriver(env, np.random.default_rng(0))
driver.reset()
stepping, resets, seed = 0.0, 0, 0
for _ in range(steps):
    action = driver.act()
    t = time.perf_counter()
    if profile:
        profiler.enable()
    _, _, terminated, truncated, _ = env.step(action)
    if profile:
        profiler.disable()
    stepping += time.perf_counter() - t
    if terminated or truncated:
        seed += 1
        env.reset(seed=seed)
        driver.reset()
        resets += 1
raster = env.town_raster()
status = dict(line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines())
parts = {}
if profile:  # own time per step [us] of where a step's time goes
    groups = {"SUMO step": ("simulation_step",), "SUMO moveToXY and reads": ("_libsumo.",),
              "camera warps": ("warpPerspective",), "tiles (window, reads, paints)": ("tiles.py",),
              "drivable area (shapely)": ("shapely",),
              "waiting for the tile thread": ("acquire",)}
    for (path, _line, name), row in pstats.Stats(profiler).stats.items():
        where = f"{path}:{name}"
        group = next((g for g, keys in groups.items() if any(k in where for k in keys)), "rest")
        parts[group] = parts.get(group, 0.0) + row[2] / steps * 1e6
print(json.dumps({"start_s": started - t_import, "steps_per_s": steps / stepping, "parts_us": parts,
                  "resets": resets, "peak_rss_mb": int(status["VmHWM"].split()[0]) / 1024,
                  "tiled": type(raster).__name__ == "TiledRaster",
                  "tiles_painted": getattr(raster, "tiles_painted", 0),
                  "window_moves": getattr(raster, "moves", 0)}))
"""


def big_grid(folder: Path) -> Path:
    """The 20 x 20 km grid (built once into ``folder``)."""
    out = folder / "grid_20km_41x41_2lanes.net.xml"
    if not out.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        partial = out.with_suffix(".partial.xml")
        subprocess.run([sumo_tool("netgenerate"), "--grid", "--grid.number", "41",
                        "--grid.length", "500", "--default.lanenumber", "2",
                        "-o", str(partial)], check=True, capture_output=True)
        os.replace(partial, out)
    return out


def probe(net: str, steps: int, vehicles: int, cache: Path, profile: bool = False) -> dict:
    env = {**os.environ, "URBANDRIVE_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", PROBE, net, str(steps), str(vehicles),
                          *(["profile"] if profile else [])],
                         env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def table(rows: list[dict]) -> str:
    lines = ["| net | start | env start [s] | peak RSS [MB] | camera steps/s | times slower"
             " than grid (same run) | tiles painted | window moves |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['net']} | {r['start']} | {r['start_s']:.1f} |"
                     f" {r['peak_rss_mb']:,.0f} | {r['steps_per_s']:.0f} |"
                     f" {r['x_grid']:.2f} | {r['tiles_painted']} | {r['window_moves']} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--vehicles", type=int, default=0)
    parser.add_argument("--out", default="results/big_nets/bench.json")
    parser.add_argument("--profile", action="store_true",
                        help="instead: where a step's time goes (cProfile's own time per"
                             " part), first and cached start, grid beside")
    args = parser.parse_args()
    if args.profile:
        return profile_main(args)
    from urbandrive.sim.network import resolve_net_path

    nets = {"grid_20km": str(big_grid(cache_dir() / "big_nets")),
            "bad_hersfeld": str(resolve_net_path("bad_hersfeld"))}
    rows = []
    for name, net in nets.items():
        with tempfile.TemporaryDirectory(prefix="urbandrive-big-") as folder:
            for start in ("first (empty cache)", "second (cached)"):
                grid = probe("grid", args.steps, args.vehicles, Path(folder))
                row = {"net": name, "start": start,
                       **probe(net, args.steps, args.vehicles, Path(folder))}
                row["grid_steps_per_s"] = grid["steps_per_s"]
                row["x_grid"] = grid["steps_per_s"] / row["steps_per_s"]
                rows.append(row)
                print(row, flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, json.dumps({"steps": args.steps, "vehicles": args.vehicles,
                                            "rows": rows}, indent=2) + "\n")
    atomic_write_text(Path(args.out).with_suffix(".md"), table(rows))
    print(table(rows))
    return 0


def profile_main(args: argparse.Namespace) -> int:
    from urbandrive.sim.network import resolve_net_path

    nets = {"grid": "grid", "grid_20km": str(big_grid(cache_dir() / "big_nets")),
            "bad_hersfeld": str(resolve_net_path("bad_hersfeld"))}
    rows = []
    with tempfile.TemporaryDirectory(prefix="urbandrive-big-") as folder:
        for name, net in nets.items():
            for start in ("first (empty cache)", "second (cached)"):
                row = {"net": name, "start": start,
                       **probe(net, args.steps, args.vehicles, Path(folder), profile=True)}
                rows.append(row)
                print(row, flush=True)
    out = Path(args.out).with_name("profile.json")
    atomic_write_text(out, json.dumps({"steps": args.steps, "vehicles": args.vehicles,
                                       "rows": rows}, indent=2) + "\n")
    parts = sorted({p for r in rows for p in r["parts_us"]})
    lines = ["| net | start | " + " | ".join(parts) + " |", "|---|---|" + "---:|" * len(parts)]
    lines += [f"| {r['net']} | {r['start']} | "
              + " | ".join(f"{r['parts_us'].get(p, 0.0):.0f}" for p in parts) + " |"
              for r in rows]
    atomic_write_text(out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
