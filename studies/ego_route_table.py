"""The table of studies/benchmark_ego_route.sh: per town, success and collisions per km
of the scripted driver with SUMO told the ego's route and not told (vehicles only), and
with the levels' pedestrians where the town has sidewalks, from each arm's cells.

    python studies/ego_route_table.py   # writes results/benchmark_ego_route/table.md
"""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path("results/benchmark_ego_route")
ARMS = (("route", "SUMO holds the route"), ("route_not_in_sumo", "SUMO not told"),
        ("pedestrians", "holds it, with pedestrians"))
LEVELS = ("regular", "dense")


def cells() -> dict[tuple[str, str, str], dict]:
    found = {}
    for arm, _title in ARMS:
        for path in sorted((ROOT / arm / "cells").glob("*.json")):
            cell = json.loads(path.read_text())
            found[(arm, Path(cell["town"]).name.split(".")[0], cell["level"])] = cell
    return found


def main() -> None:
    found = cells()
    towns = list(dict.fromkeys(town for _arm, town, _level in found))
    header = [f"{title}: {level}" for _arm, title in ARMS for level in LEVELS]
    lines = ["The scripted driver with a route, 50 episodes per cell (seeds 1000-1049):"
             " success, collisions per km; - is a cell not run (no sidewalks).", "",
             "| town | " + " | ".join(header) + " |", "|---|" + "---|" * len(header)]
    totals = {arm: [0, 0.0] for arm, _ in ARMS}
    for town in towns:
        row = []
        for arm, _title in ARMS:
            for level in LEVELS:
                cell = found.get((arm, town, level))
                if cell is None:
                    row.append("-")
                    continue
                hits = sum(r["reason"] == "collision" for r in cell["records"])
                totals[arm][0] += hits
                totals[arm][1] += cell["km"]
                row.append(f"{cell['success_rate'] * 100:.0f} %, {cell['collisions_per_km']:.2f}")
        lines.append(f"| {town} | " + " | ".join(row) + " |")
    lines += ["", "Collisions over all its cells: " + "; ".join(
        f"{title}: {totals[arm][0]} in {totals[arm][1]:.0f} km"
        for arm, title in ARMS if totals[arm][1])]
    (ROOT / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
