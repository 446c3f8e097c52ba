"""What building a procedural town costs, and whether two checkouts build the same one.

    python benchmarks/netgen_build.py --seeds 2000 2019 --out results/bench/netgen_build.json
    python benchmarks/netgen_build.py --seeds 2000 2019 --against ../old-checkout --out ...

Each town is built from scratch (an empty cache folder each time) in a child process of
this checkout, and with ``--against`` of the other checkout too, one after the other per
seed, so that both see the same load. Per seed: the wall time of each build [s] and
whether the two net files are the same bytes.
"""

from __future__ import annotations

import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from urbandrive.cli import Parser, any_int, run_cli
from urbandrive.io import atomic_write_text

HERE = Path(__file__).resolve().parents[1]
BUILD = ("import sys; from urbandrive.netgen import generate_town;"
         " print(generate_town(int(sys.argv[1])))")


def build(checkout: Path, seed: int) -> tuple[float, str]:
    """(wall time [s], the net file's SHA-256) of one build from scratch."""
    with tempfile.TemporaryDirectory(prefix="netgen-bench-") as cache:
        env = {**os.environ, "URBANDRIVE_CACHE_DIR": cache, "PYTHONPATH": str(checkout)}
        began = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", BUILD, str(seed)], env=env, cwd=checkout,
                              capture_output=True, text=True, check=True)
        elapsed = time.perf_counter() - began
        net = Path(done.stdout.strip().splitlines()[-1])
        return elapsed, hashlib.sha256(net.read_bytes()).hexdigest()


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python benchmarks/netgen_build.py", description=__doc__)
    parser.add_argument("--seeds", nargs=2, type=any_int, metavar=("FIRST", "LAST"),
                        default=[2000, 2019])
    parser.add_argument("--against", type=Path, help="another checkout to build them too")
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    rows = []
    for seed in range(args.seeds[0], args.seeds[1] + 1):
        row: dict = {"seed": seed}
        row["this_s"], ours = build(HERE, seed)
        if args.against:
            row["against_s"], theirs = build(args.against.resolve(), seed)
            row["same_net"] = ours == theirs
        rows.append({k: round(v, 3) if isinstance(v, float) else v for k, v in row.items()})
        print(rows[-1], flush=True)
    summary = {"towns": len(rows), "this_median_s": statistics.median(r["this_s"] for r in rows),
               "this_total_s": round(sum(r["this_s"] for r in rows), 1)}
    if args.against:
        summary.update({"against": str(args.against),
                        "against_median_s": statistics.median(r["against_s"] for r in rows),
                        "against_total_s": round(sum(r["against_s"] for r in rows), 1),
                        "all_same_net": all(r["same_net"] for r in rows)})
    print(json.dumps(summary, indent=2))
    if args.out:
        atomic_write_text(args.out, json.dumps({**summary, "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
