"""The generalisation report: success on groups of held-out towns against the number of
training towns.

A study with ``eval_groups`` (name -> towns, ``procedural_A-B`` ranges allowed) evaluates
every run on all of those towns (they are its ``eval_nets``). :func:`write_group_report`
then writes, beside the usual report:

- ``matrix.csv``: one row per run and town, its success rate and infractions per km;
- ``groups.md`` / ``groups.json``: per agent and training pool, the success on each group
  (each town weighs the same), its 95 % CI over seeds, the per-seed values, the worst
  town (lowest success of any seed) and infractions per km by type;
- ``generalisation.png``: held-out success against the number of training towns, one line
  per group and one for all held-out towns, with 95 % CIs over seeds.

An agent or driver from outside the study, evaluated on the same towns, episodes and
seed (``evaluate.py --out`` files at ``<results>/references/NAME/*.json``, one per seed:
the scripted driver by ``studies/generalist_scripted.sh``, DAgger by
``studies/generalist_dagger.sh``), is a row of its own, training towns "outside the
study", and a dashed level line in the figure.
"""

from __future__ import annotations

import csv
import io
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from urbandrive.io import atomic_write_text
from urbandrive.netgen import town_label
from urbandrive.study.spec import RunSpec, run_specs
from urbandrive.study.stats import mean_ci
from urbandrive.towns import parse_towns

ALL = "all held-out"


def group_labels(groups: dict[str, list[str]]) -> dict[str, list[str]]:
    """Each group's towns as the labels the evaluation files use (``procedural_<seed>``,
    ``grid``, a real city's name)."""
    labels = {}
    for name, towns in groups.items():
        found = [one.label for town in towns for one in parse_towns(town)]
        labels[name] = list(dict.fromkeys(found))
    return labels


def pool_size(spec: RunSpec) -> int:
    """Towns in a run's training pool (1 for a single named town)."""
    return len(parse_towns(spec.town))


def run_towns(raw: Path, file: str = "eval.json") -> dict[str, dict[str, Any]]:
    """One archived run's evaluation (``raw/file``, an ``evaluate.py --out`` file), per
    town label: success rate, infractions per km."""
    towns = {}
    for per_net in json.loads((raw / file).read_text()).values():
        for net, result in per_net.items():
            summary = result["summary"]
            per_km = {k: v for k, v in summary["infractions_per_km"].items()
                      if v is not None and v == v}
            towns[town_label(net)] = {"success_rate": summary["success_rate"],
                                      "episodes": summary.get("episodes"),
                                      "infractions_per_km": per_km}
    return towns


def write_group_report(results: Path, study: dict[str, Any]) -> str:
    """The files of the module docstring; returns ``groups.md``'s text."""
    specs = {spec.name: spec for spec in run_specs(study)}
    raw = Path(results) / "raw"
    evaluated = {path.name: run_towns(path) for path in sorted(raw.glob("*"))
                 if path.name in specs and (path / "eval.json").is_file()}
    groups = group_labels(study["eval_groups"])
    groups[ALL] = list(dict.fromkeys(label for towns in groups.values() for label in towns))
    references = reference_evaluations(Path(results) / "references")
    _write_matrix(Path(results) / "matrix.csv", {**evaluated, **{
        f"{name}_{i}" if len(seeds) > 1 else name: towns
        for name, seeds in references.items() for i, towns in enumerate(seeds)}})
    rows = _aggregate(evaluated, specs, groups) + reference_rows(references, groups)
    text = _markdown(rows, groups, study)
    atomic_write_text(Path(results) / "groups.md", text)
    atomic_write_text(Path(results) / "groups.json", json.dumps(rows, indent=2))
    _plot(rows, groups, Path(results) / "generalisation.png")
    return text


def _write_matrix(path: Path, evaluated: dict[str, dict[str, dict]]) -> None:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["run", "town", "episodes", "success_rate", "infractions_per_km"])
    for run, towns in evaluated.items():
        for town, result in towns.items():
            writer.writerow([run, town, result["episodes"], f"{result['success_rate']:.3f}",
                             f"{sum(result['infractions_per_km'].values()):.3f}"])
    atomic_write_text(path, buffer.getvalue())


def _aggregate(evaluated: dict[str, dict[str, dict]], specs: dict[str, RunSpec],
               groups: dict[str, list[str]]) -> list[dict[str, Any]]:
    """One row per (agent, training pool): per group, the seeds' success and its CI."""
    by_arm: dict[tuple[str, str], list[str]] = defaultdict(list)
    for run in evaluated:
        by_arm[specs[run].agent, specs[run].town].append(run)
    rows = []
    for (agent, town), runs in sorted(by_arm.items(), key=lambda kv: (
            kv[0][0], pool_size(specs[kv[1][0]]))):
        rows.append({"agent": agent, "training": town, "towns": pool_size(specs[runs[0]]),
                     "seeds": [specs[r].seed for r in runs],
                     "groups": {name: group_summary([evaluated[r] for r in runs], labels)
                                for name, labels in groups.items()}})
    return rows


def reference_evaluations(folder: Path) -> dict[str, list[dict[str, dict]]]:
    """Agents and drivers outside the study: ``folder/NAME/*.json``, each file one seed's
    ``evaluate.py --out`` on the study's towns (:func:`run_towns` of each)."""
    if not folder.is_dir():
        return {}
    return {path.name: [run_towns(path, file.name) for file in sorted(path.glob("*.json"))]
            for path in sorted(folder.iterdir())
            if path.is_dir() and any(path.glob("*.json"))}


def reference_rows(references: dict[str, list[dict[str, dict]]],
                   groups: dict[str, list[str]]) -> list[dict[str, Any]]:
    """One row per agent or driver outside the study (:func:`reference_evaluations`),
    no training pool of the study's."""
    return [{"agent": name, "training": "outside the study", "towns": None,
             "seeds": list(range(len(seeds))),
             "groups": {group: group_summary(seeds, labels) for group, labels in groups.items()}}
            for name, seeds in references.items()]


def group_summary(seeds: list[dict[str, dict]], labels: list[str]) -> dict[str, Any]:
    """One group of towns over one arm's seeds (each an evaluation per town label): the
    mean success and its 95 % CI over seeds, the per-seed values, the worst town (the
    lowest success of any seed) and the infractions per km by type."""
    per_seed, per_km = [], defaultdict(list)
    worst: tuple[float, str] | None = None
    for towns in seeds:
        got = {label: towns[label] for label in labels if label in towns}
        per_seed.append(float(np.mean([g["success_rate"] for g in got.values()])) if got
                        else None)
        for label, result in got.items():
            worst = min(worst or (result["success_rate"], label),
                        (result["success_rate"], label))
        for kind in {k for g in got.values() for k in g["infractions_per_km"]}:
            per_km[kind].append(float(np.mean([g["infractions_per_km"].get(kind, 0.0)
                                               for g in got.values()])))
    mean, half = mean_ci(per_seed)
    return {"success": mean, "ci95": half, "per_seed": per_seed,
            "towns_evaluated": min(sum(label in towns for label in labels) for towns in seeds),
            "worst_town": None if worst is None else {"town": worst[1], "success": worst[0]},
            "infractions_per_km": {k: float(np.mean(v)) for k, v in sorted(per_km.items())}}


def _percent(mean: float, half: float) -> str:
    if mean != mean:
        return "-"
    return f"{mean * 100:.0f} %" + (f" ± {half * 100:.0f}" if half == half else "")


def _markdown(rows: list[dict[str, Any]], groups: dict[str, list[str]],
              study: dict[str, Any]) -> str:
    names = list(groups)
    lines = [f"Success on held-out towns ({study['eval_episodes']} episodes per town and"
             " seed; each town weighs the same; mean over seeds ± 95 % CI), by number of"
             " training towns.", "",
             "| agent | training towns | seeds | " + " | ".join(
                 f"{n} ({len(groups[n])} towns)" for n in names) + " |",
             "|---|---|---|" + "---|" * len(names)]
    for row in rows:
        cells = [_percent(row["groups"][n]["success"], row["groups"][n]["ci95"])
                 for n in names]
        lines.append(f"| {row['agent']} | {_training(row)} | {len(row['seeds'])} | "
                     + " | ".join(cells) + " |")
    lines += ["", "Per seed (seeds in order), all held-out towns, and the infractions per km"
              " that end episodes there:", "",
              "| agent | training towns | success per seed | infractions per km |",
              "|---|---|---|---|"]
    for row in rows:
        every = row["groups"][ALL]
        seeds = ", ".join("-" if v is None else f"{v * 100:.0f}" for v in every["per_seed"])
        kinds = ", ".join(f"{k} {v:.2f}" for k, v in every["infractions_per_km"].items()
                          if v > 0) or "none"
        lines.append(f"| {row['agent']} | {_training(row)} | {seeds or '-'} % | {kinds} |")
    lines += ["", "The worst town of each group (the lowest success of any seed there):", "",
              "| agent | training towns | " + " | ".join(names) + " |",
              "|---|---|" + "---|" * len(names)]
    for row in rows:
        cells = [_worst(row["groups"][n]["worst_town"]) for n in names]
        lines.append(f"| {row['agent']} | {_training(row)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _training(row: dict[str, Any]) -> str:
    return row["training"] if row["towns"] is None else f"{row['towns']} ({row['training']})"


def _worst(worst: dict[str, Any] | None) -> str:
    return "-" if worst is None else f"{worst['success'] * 100:.0f} % ({worst['town']})"


def _plot(rows: list[dict[str, Any]], groups: dict[str, list[str]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(7, 4))
    trained = [row for row in rows if row["towns"] is not None]
    for row in rows:
        if row["towns"] is None:  # from outside the study: a level line, all held-out towns
            axes.axhline(row["groups"][ALL]["success"] * 100, color="grey", linestyle="--",
                         linewidth=1.0, label=f"{row['agent']}: {ALL}")
    agents = sorted({row["agent"] for row in trained})
    for agent in agents:
        mine = sorted((r for r in trained if r["agent"] == agent), key=lambda r: r["towns"])
        for name in groups:
            xs = [r["towns"] for r in mine]
            ys = [r["groups"][name]["success"] * 100 for r in mine]
            errors = [np.nan_to_num(r["groups"][name]["ci95"]) * 100 for r in mine]
            axes.errorbar(xs, ys, yerr=errors, marker="o", capsize=3,
                          linewidth=2.5 if name == ALL else 1.0,
                          label=f"{agent}: {name}" if len(agents) > 1 else name)
    axes.set_xscale("log", base=2)
    axes.set_xlabel("training towns")
    axes.set_ylabel("held-out success [%]")
    axes.set_ylim(-5, 105)
    axes.legend(fontsize=8)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    figure.savefig(tmp, dpi=100)
    plt.close(figure)
    tmp.replace(path)
