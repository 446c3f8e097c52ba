"""Compare paired benchmark runs (``<prefix>A<round>.json`` against ``<prefix>B<round>``,
from ``benchmarks/ab_bench.sh``): steps/s per case, median over rounds, and B/A.

    python benchmarks/ab_compare.py results/bench/ab_0.1.0_0.2.0 --prefix focused_
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path

from urbandrive.cli import Parser, run_cli
from urbandrive.io import atomic_write_text


def compare(folder: Path, prefix: str) -> dict:
    cases: dict[str, dict[str, list[float]]] = {}
    for side in "AB":
        for path in sorted(folder.glob(f"{prefix}{side}*.json")):
            for row in json.loads(path.read_text())["rows"]:
                key = f"{row['net']} {row['observation']} {row['traffic']}"
                cases.setdefault(key, {"A": [], "B": []})[side].append(row["steps_per_s"])
    out = {}
    for key, runs in cases.items():
        a, b = statistics.median(runs["A"]), statistics.median(runs["B"])
        out[key] = {"A": runs["A"], "B": runs["B"], "ratio_of_medians": b / a}
    ratios = [case["ratio_of_medians"] for case in out.values()]
    return {"cases": out, "median_ratio": statistics.median(ratios)}


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python benchmarks/ab_compare.py", description=__doc__)
    parser.add_argument("folder", type=Path)
    parser.add_argument("--prefix", default="")
    args = parser.parse_args(argv)
    result = compare(args.folder, args.prefix)
    for key, case in result["cases"].items():
        print(f"{key:28s} A {' '.join(f'{v:6.0f}' for v in case['A'])}   B"
              f" {' '.join(f'{v:6.0f}' for v in case['B'])}   B/A {case['ratio_of_medians']:.2f}")
    print(f"median B/A over the cases: {result['median_ratio']:.3f}")
    atomic_write_text(args.folder / f"{args.prefix}summary.json", json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
