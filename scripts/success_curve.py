"""Training success and return per window of episodes, from archived runs' episodes.csv.

    python scripts/success_curve.py results/ppo_budget/raw/* --window 50 \
        --out results/ppo_budget/success_curve.json

Training episodes act stochastically (SAC, PPO) or with exploration noise (DDPG), so
their success is a lower bound of what the deterministic policy does; the first window
whose success reaches ``--threshold`` is reported per run.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

from urbandrive.cli import Parser, fraction, positive_int, run_cli
from urbandrive.io import atomic_write_text


def windows(rows: list[dict[str, str]], size: int) -> list[dict]:
    out = []
    for start in range(0, len(rows), size):
        part = rows[start:start + size]
        out.append({"episodes": f"{start + 1}-{start + len(part)}",
                    "success": float(np.mean([r["success"] == "True" for r in part])),
                    "return_mean": float(np.mean([float(r["return"]) for r in part])),
                    "length_mean": float(np.mean([int(r["length"]) for r in part])),
                    "reasons": {k: sum(r["reason"] == k for r in part)
                                for k in sorted({r["reason"] for r in part})}})
    return out


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python scripts/success_curve.py", description=__doc__)
    parser.add_argument("runs", nargs="+", type=Path, help="archived run folders")
    parser.add_argument("--window", type=positive_int, default=50, help="[episodes]")
    parser.add_argument("--threshold", type=fraction, default=0.8)
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    result = {"window": args.window, "threshold": args.threshold, "runs": {}}
    for run in args.runs:
        with (run / "episodes.csv").open(newline="") as handle:
            rows = list(csv.DictReader(handle))
        curve = windows(rows, args.window)
        first = next((w["episodes"] for w in curve if w["success"] >= args.threshold), None)
        result["runs"][run.name] = {"episodes": len(rows), "first_window_at_threshold": first,
                                    "windows": curve}
        print(f"{run.name}: " + " ".join(f"{w['success'] * 100:.0f}%/{w['return_mean']:.0f}"
                                         for w in curve) + f"  (first >= threshold: {first})")
    if args.out:
        atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
