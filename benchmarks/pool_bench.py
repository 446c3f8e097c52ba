"""What a town pool costs: a town switch at reset, first and cached, and the process's
memory while it cycles through many procedural towns.

    python benchmarks/pool_bench.py --towns 200 --out results/bench/town_pool.json

Phase 1 builds (or takes from the cache) ``--towns`` procedural towns. Phase 2 resets a
pool env over them, camera observation, a town drawn each reset, and records per reset
the wall time, whether the town was new to this process, and the resident memory (RSS).
"""

from __future__ import annotations

import json
import resource
import sys
import time
from pathlib import Path

import numpy as np

from urbandrive.cli import Parser, positive_int, run_cli
from urbandrive.io import atomic_write_text


def rss_mb() -> float:
    """[MB] this process's resident memory now (Linux /proc)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def measure(towns: int, resets: int, pool_size: int) -> dict:
    from urbandrive.envs.town_pool import TownPoolEnv
    from urbandrive.netgen import generate_town

    start = time.perf_counter()
    for seed in range(towns):
        generate_town(seed)
    build_s = time.perf_counter() - start
    env = TownPoolEnv(net={"procedural": {"seeds": [0, towns - 1]}}, pool_size=pool_size)
    rows, seen = [], set()
    try:
        for episode in range(resets):
            start = time.perf_counter()
            _, info = env.reset(seed=episode)
            elapsed = time.perf_counter() - start
            for _ in range(10):  # a few steps, so the town's raster is really read
                env.step(np.array([0.0, 0.5], np.float32))
            new = info["town"] not in seen
            seen.add(info["town"])
            rows.append({"reset": episode, "town": Path(info["town"]).parent.name,
                         "first_in_process": new, "reset_ms": round(elapsed * 1000, 2),
                         "rss_mb": round(rss_mb(), 1)})
    finally:
        env.close()
    first = [r["reset_ms"] for r in rows if r["first_in_process"]]
    cached = [r["reset_ms"] for r in rows if not r["first_in_process"]]
    rss = [r["rss_mb"] for r in rows]
    quarter = max(len(rss) // 4, 1)
    return {"towns": towns, "resets": resets, "pool_size": pool_size,
            "build_or_cache_s": round(build_s, 1), "towns_visited": len(seen),
            "first_reset_ms_median": float(np.median(first)) if first else None,
            "cached_reset_ms_median": float(np.median(cached)) if cached else None,
            "rss_mb_first_quarter_mean": float(np.mean(rss[:quarter])),
            "rss_mb_last_quarter_mean": float(np.mean(rss[-quarter:])),
            "rss_mb_max": max(rss), "rows": rows}


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python benchmarks/pool_bench.py", description=__doc__)
    parser.add_argument("--towns", type=positive_int, default=200)
    parser.add_argument("--resets", type=positive_int, default=600)
    parser.add_argument("--pool-size", type=positive_int, default=8)
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    result = measure(args.towns, args.resets, args.pool_size)
    print(json.dumps({k: v for k, v in result.items() if k != "rows"}, indent=2))
    if args.out:
        atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
