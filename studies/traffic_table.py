"""The NoCrash-style benchmark side by side: the scripted driver, SAC + VAE trained in
empty towns and SAC + VAE trained in the traffic mix (studies/traffic_agent.sh; with a
traffic-weighted VAE loss, studies/traffic_agent_weighted.sh), on the
training town (grid) and the new one (organic), from the committed cells of each benchmark.

    python studies/traffic_table.py --out results/benchmark_traffic/side_by_side.md
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

RESULTS = Path("results")
TOWNS = (("grid", "grid (training town)"), ("organic", "organic (new town)"))
LEVELS = ("empty", "regular", "dense")


def cells(folder: Path) -> dict[tuple[str, str], dict]:
    """The benchmark's finished cells (``cells/*.json``, written as each finishes)."""
    found = [json.loads(path.read_text()) for path in sorted((folder / "cells").glob("*.json"))]
    return {(cell["town"], cell["level"]): cell for cell in found}


def rows() -> list[tuple[str, dict]]:
    """(label, cells) for the scripted driver and every benchmarked seed of each agent."""
    found = [("scripted driver", cells(RESULTS / "benchmark_scripted"))]
    for stem, label in (("sac_latent_grid_s", "SAC + VAE, empty towns"),
                        ("sac_latent_grid_traffic_s", "SAC + VAE, traffic mix"),
                        ("sac_latent_grid_traffic_weighted_s",
                         "SAC + traffic-weighted VAE, traffic mix")):
        for folder in sorted((RESULTS / "benchmark_traffic").glob(f"{stem}*")):
            seed = folder.name.removeprefix(stem)
            if seed.isdigit():
                found.append((f"{label}, seed {seed}", cells(folder)))
    return found


def table() -> str:
    header = ["agent"] + [f"{name}: {level}" for _, name in TOWNS for level in LEVELS]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for label, by_cell in rows():
        parts = [label]
        for town, _ in TOWNS:
            for level in LEVELS:
                cell = by_cell.get((town, level))
                parts.append("-" if cell is None else
                             f"{cell['success_rate'] * 100:.0f} %"
                             f" ({cell['collisions_per_km']:.2f} coll/km)")
        lines.append("| " + " | ".join(parts) + " |")
    return ("Success per cell (25 episodes, seeds 1000-1024) and collisions per km, from"
            " each row's cells/*.json; - is a cell not run.\n\n" + "\n".join(lines) + "\n")


def short_table() -> str:
    """Success only, one column per town (empty / regular / dense), for the README."""
    header = ["agent"] + [f"{name}: empty / regular / dense" for _, name in TOWNS]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for label, by_cell in rows():
        parts = [label]
        for town, _ in TOWNS:
            rates = [by_cell.get((town, level)) for level in LEVELS]
            parts.append(" / ".join("-" if cell is None else
                                    f"{cell['success_rate'] * 100:.0f}" for cell in rates)
                         + " %")
        lines.append("| " + " | ".join(parts) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out")
    parser.add_argument("--short", action="store_true", help="success only (README)")
    args = parser.parse_args()
    text = short_table() if args.short else table()
    print(text)
    if args.out:
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
