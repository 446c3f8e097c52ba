"""Where the generalisation study's chosen arm still fails on its held-out towns, by town
feature and by how its episodes end (issue 16, item 8).

    python studies/generalist_failures.py

Reads the held-out evaluations of the arm that ``train.py study --validate`` chose
(``results/generalist/validation.json``; all its seeds, from ``raw/<run>/eval.json``)
and writes ``results/generalist/failures.json`` and ``failures.md``:

- the procedural held-out towns grouped by each generator choice (layout, lanes per
  direction, lane width, roundabout and curved-street shares, sidewalks, left-hand traffic;
  from :func:`urbandrive.netgen.draw_spec`), with success pooled over the arm's seeds;
- how many of the arm's training towns have each choice;
- how the episodes end, per held-out group (``time_limit`` and ``arrived`` are the
  endings that can succeed).

It only reads results; no town or run is chosen on it.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from pathlib import Path

import yaml

from urbandrive.netgen import draw_spec, town_label

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results/generalist"
STUDY = ROOT / "studies/generalist.yml"


def arm_runs() -> list[str]:
    """The chosen arm's run names (``validation.json``)."""
    choice = json.loads((RESULTS / "validation.json").read_text())
    return next(a["runs"] for a in choice["arms"] if choice["chosen_run"] in a["runs"])


def episodes_by_town(run: str) -> dict[str, list[dict]]:
    (per_net,) = json.loads((RESULTS / "raw" / run / "eval.json").read_text()).values()
    return {town_label(net): report["episodes"] for net, report in per_net.items()}


def features(seed: int) -> dict[str, str]:
    """The generator's choices for town ``seed``, as table groups."""
    spec = draw_spec(seed)
    return {
        "layout": spec.layout,
        "lanes per direction": str(spec.lanes),
        "lane width": "under 3.2 m" if spec.lane_width < 3.2 else "3.2 m or more",
        # the shares' ranges halved: roundabout_share [0, 0.4], curved_share [0, 0.5]
        "junctions made roundabouts": "under 20 %" if spec.roundabout_share < 0.2
        else "20 % or more",
        "streets curved": "under 25 %" if spec.curved_share < 0.25 else "25 % or more",
        "sidewalks": "yes" if spec.sidewalks else "no",
        "left-hand traffic": "yes" if spec.lefthand else "no",
    }


def by_feature(towns: dict[str, list[dict]]) -> dict[str, dict[str, dict]]:
    """Per feature and value: towns, episodes, success rate, and the endings."""
    table: dict[str, dict[str, dict]] = defaultdict(dict)
    for town, episodes in towns.items():
        for feature, value in features(int(town.split("_")[1])).items():
            cell = table[feature].setdefault(value, {"towns": 0, "episodes": 0, "successes": 0,
                                                     "endings": Counter()})
            cell["towns"] += 1
            cell["episodes"] += len(episodes)
            cell["successes"] += sum(bool(e["success"]) for e in episodes)
            cell["endings"].update(e["reason"] for e in episodes)
    return table


def training_towns(runs: list[str]) -> range:
    """The procedural seeds the arm trained on, from a run name like
    ``sac_vae_procedural_0-63_s2``."""
    first, last = runs[0].split("procedural_")[1].rsplit("_s", 1)[0].split("-")
    return range(int(first), int(last) + 1)


def training_counts(seeds: range) -> dict[str, Counter]:
    """Per feature, how many training towns have each value."""
    counts: dict[str, Counter] = defaultdict(Counter)
    for seed in seeds:
        for feature, value in features(seed).items():
            counts[feature][value] += 1
    return counts


def endings(towns: dict[str, list[dict]]) -> dict:
    episodes = [e for group in towns.values() for e in group]
    return {"episodes": len(episodes), "success_rate": sum(bool(e["success"]) for e in episodes)
            / len(episodes), "endings": dict(Counter(e["reason"] for e in episodes))}


def analyse() -> dict:
    runs = arm_runs()
    groups = yaml.safe_load(STUDY.read_text())["eval_groups"]
    pooled: dict[str, list[dict]] = defaultdict(list)
    for run in runs:
        for town, episodes in episodes_by_town(run).items():
            pooled[town] += episodes
    procedural = {t: e for t, e in pooled.items() if t.startswith("procedural_")}
    per_group = {"procedural": endings(procedural)}
    for group in ("bundled", "real cities"):
        per_group[group] = endings({t: pooled[t] for t in groups[group]})
    per_named = {t: endings({t: pooled[t]}) for g in ("bundled", "real cities")
                 for t in groups[g]}
    trained = training_counts(training_towns(runs))
    return {"runs": runs, "groups": per_group, "named_towns": per_named,
            "procedural_by_feature": {f: {v: {**c, "endings": dict(c["endings"]),
                                              "training_towns": trained[f][v]}
                                          for v, c in sorted(values.items())}
                                      for f, values in by_feature(procedural).items()}}


def _endings(counts: dict[str, int], episodes: int) -> str:
    failed = {k: v for k, v in counts.items() if k not in ("time_limit", "arrived")}
    return ", ".join(f"{k} {100 * v / episodes:.0f} %" for k, v in
                     sorted(failed.items(), key=lambda kv: -kv[1])) or "none"


def markdown(report: dict) -> str:
    lines = [f"Held-out episodes of the chosen arm's runs ({', '.join(report['runs'])}),"
             " pooled over its seeds. Failed endings as a share of the episodes.", "",
             "| held-out towns | episodes | success | failed endings |", "|---|---|---|---|"]
    for name, r in {**report["groups"], **report["named_towns"]}.items():
        lines.append(f"| {name} | {r['episodes']} | {100 * r['success_rate']:.0f} % |"
                     f" {_endings(r['endings'], r['episodes'])} |")
    lines += ["", "Procedural held-out towns by generator choice:", "",
              "| choice | value | training towns | held-out towns | episodes | success |"
              " failed endings |", "|---|---|---|---|---|---|---|"]
    for feature, values in report["procedural_by_feature"].items():
        for value, c in values.items():
            lines.append(f"| {feature} | {value} | {c['training_towns']} | {c['towns']} |"
                         f" {c['episodes']} |"
                         f" {100 * c['successes'] / c['episodes']:.0f} % |"
                         f" {_endings(c['endings'], c['episodes'])} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    report = analyse()
    (RESULTS / "failures.json").write_text(json.dumps(report, indent=1))
    (RESULTS / "failures.md").write_text(markdown(report))
    print(markdown(report))


if __name__ == "__main__":
    main()
