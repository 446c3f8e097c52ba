"""The distillation arms side by side: every ``results/privileged_student/ARM/eval.json``
(scripts/privileged_student.sh, scripts/scripted_reference.sh) summed per held-out
group (the bundled towns, procedural towns 1000-1019, the real cities), with its
endings, its DAgger wall time and its score on four of its own training towns.

    python scripts/privileged_table.py   # results/privileged_student/table.md, summary.json
"""

from __future__ import annotations

import csv
import json
from collections import Counter
from pathlib import Path

from urbandrive.io import atomic_write_text
from urbandrive.sim.network import bundled_towns, real_cities

FOLDER = Path("results/privileged_student")


def group(net: str) -> str:
    if net.startswith("procedural_"):
        return "procedural"
    if net in real_cities():
        return "real"
    return "bundled" if net in bundled_towns() else "other"


def summarise(path: Path) -> dict:
    runs = json.loads(path.read_text())
    nets = next(iter(runs.values()))
    successes, episodes, endings, worst = Counter(), Counter(), Counter(), {}
    for net, result in nets.items():
        found = [bool(e["success"]) for e in result["episodes"]]
        successes[group(net)] += sum(found)
        episodes[group(net)] += len(found)
        endings.update(e["reason"] for e in result["episodes"] if not e["success"])
        worst[net] = sum(found) / len(found)
    row = {"arm": path.parent.name,
           "groups": {g: [successes[g], episodes[g]] for g in sorted(episodes)},
           "all": [sum(successes.values()), sum(episodes.values())],
           "worst_net": min(worst.values()), "failures": dict(endings.most_common())}
    log = path.parent / "imitation.csv"  # DAgger's own wall time, kept across resumes
    if log.is_file():
        rows = list(csv.DictReader(log.open()))
        row["dagger_s"] = round(float(rows[-1]["wall_time"])) if rows else None
    own = path.parent / "train_towns.json"
    if own.is_file():
        own_nets = next(iter(json.loads(own.read_text()).values()))
        row["own_towns"] = [sum(bool(e["success"]) for r in own_nets.values()
                                for e in r["episodes"]),
                            sum(len(r["episodes"]) for r in own_nets.values())]
    return row


def percent(pair: list[int]) -> str:
    return f"{pair[0]} / {pair[1]} ({100 * pair[0] / pair[1]:.0f} %)" if pair[1] else "-"


def main() -> int:
    rows = [summarise(p) for p in sorted(FOLDER.glob("*/eval.json"))]
    lines = ["| arm | bundled | procedural | real | all | worst net | own towns | DAgger [s] |"
             " failures |", "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        g = row["groups"]
        lines.append(f"| `{row['arm']}` | {percent(g.get('bundled', [0, 0]))} |"
                     f" {percent(g.get('procedural', [0, 0]))} | {percent(g.get('real', [0, 0]))}"
                     f" | {percent(row['all'])} | {100 * row['worst_net']:.0f} % |"
                     f" {percent(row['own_towns']) if 'own_towns' in row else '-'} |"
                     f" {row.get('dagger_s', '-')} |"
                     f" {', '.join(f'{k} {v}' for k, v in row['failures'].items())} |")
    atomic_write_text(FOLDER / "table.md", "\n".join(lines) + "\n")
    atomic_write_text(FOLDER / "summary.json", json.dumps(rows, indent=2) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
