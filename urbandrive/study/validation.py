"""Choosing among a study's trained runs on validation towns, never on held-out ones.

A study's ``validation_nets`` (towns, ``procedural_A-B`` ranges allowed) are for choices:
which arm is the final configuration, and which of its runs is shipped. They must share
no town with the held-out ``eval_nets`` (:func:`check_validation_nets`), and the study
never evaluates on them itself. ``train.py study --config X --validate`` evaluates every
trained run on them, ``validation_episodes`` per town from ``eval_seed``, into
``<results>/validation/<run>.json`` (resumable like any ``evaluate.py --out``), then
:func:`write_validation_report` writes ``validation.md`` and ``validation.json``:

- per agent and training pool, the validation success (each town weighs the same), mean
  over seeds with its 95 % CI, the per-seed values, the worst town and the infractions
  per km (:func:`urbandrive.study.groups.group_summary`);
- the choice, by a rule fixed before any validation result is seen: the arm with the
  highest mean validation success (ties: the larger pool, then config order), and within
  it the run with the highest validation success (ties: the lower seed). Agents trained
  outside the study (``validation/outside/NAME/*.json``, e.g. DAgger by
  ``studies/generalist_dagger.sh``) compete as arms of their own.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from urbandrive.errors import ConfigError, RunDirError
from urbandrive.io import atomic_write_text
from urbandrive.study.groups import group_summary, pool_size, run_towns
from urbandrive.study.spec import RunSpec, expand_towns, run_specs


def check_validation_nets(study: dict[str, Any]) -> list[str]:
    """The validation towns' nets; ValueError naming any town also held out or trained on."""
    nets = expand_towns(study["validation_nets"])
    held_out = set(expand_towns(study["eval_nets"]))
    trained = set(expand_towns([t for group in study["runs"] for t in group["towns"]]))
    for name, towns in (("held out (eval_nets)", held_out), ("trained on (runs)", trained)):
        both = sorted(set(nets) & towns)
        if both:
            raise ConfigError(f"validation_nets: {', '.join(both[:3])} also "
                              f"{name}; a validation town must be neither")
    return nets


def validation_file(results: Path, spec: RunSpec) -> Path:
    return Path(results) / "validation" / f"{spec.name}.json"


def write_validation_report(results: Path, study: dict[str, Any]) -> dict[str, Any]:
    """``validation.md`` and ``validation.json`` (module docstring); returns the latter.
    Agents from outside the study (``validation/outside/NAME/*.json``, one
    ``evaluate.py --out`` file per run, on the same towns) are arms of their own."""
    folder = Path(results) / "validation"
    runs = [{"arm": (s.agent, s.town), "towns": pool_size(s), "name": s.name, "seed": s.seed,
             "dir": str(Path(study["out"]) / s.name),
             "evaluation": run_towns(folder, f"{s.name}.json")}
            for s in run_specs(study) if validation_file(results, s).is_file()]
    outside = sorted(p for p in (folder / "outside").glob("*") if p.is_dir()) \
        if (folder / "outside").is_dir() else []
    for arm in outside:
        for seed, file in enumerate(sorted(arm.glob("*.json"))):
            runs.append({"arm": (arm.name, "outside the study"), "towns": None,
                         "name": file.stem, "seed": seed,
                         "dir": next(iter(json.loads(file.read_text()))),
                         "evaluation": run_towns(arm, file.name)})
    if not runs:
        raise RunDirError(f"no validation evaluations in {folder}; run"
                          " train.py study --config ... --validate first")
    labels = list(dict.fromkeys(label for run in runs for label in run["evaluation"]))
    arms: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for run in runs:
        arms.setdefault(run["arm"], []).append(run)
        run["success"] = group_summary([run["evaluation"]], labels)["success"]
    rows = [{"agent": agent, "training": town, "towns": members[0]["towns"],
             "runs": [m["name"] for m in members], "first": i,
             **group_summary([m["evaluation"] for m in members], labels)}
            for i, ((agent, town), members) in enumerate(arms.items())]
    best = max(rows, key=lambda r: (r["success"], r["towns"] or 0, -r["first"]))
    chosen = max(arms[best["agent"], best["training"]],
                 key=lambda r: (r["success"], -r["seed"]))
    validated = sum(run["towns"] is not None for run in runs)
    report = {"validation_nets": study["validation_nets"],
              "study_runs_validated": [validated, len(run_specs(study))],
              "episodes_per_town": study["validation_episodes"],
              "arms": [{k: v for k, v in r.items() if k != "first"} for r in rows],
              "chosen_arm": {"agent": best["agent"], "training": best["training"]},
              "chosen_run": chosen["name"], "chosen_run_dir": chosen["dir"]}
    atomic_write_text(Path(results) / "validation.json", json.dumps(report, indent=2))
    atomic_write_text(Path(results) / "validation.md", _markdown(report))
    return report


def _markdown(report: dict[str, Any]) -> str:
    lines = [f"Validation success ({', '.join(report['validation_nets'])};"
             f" {report['episodes_per_town']} episodes per town and seed; each town weighs"
             " the same; mean over seeds ± 95 % CI). These towns are for choices only; none"
             " is held out.", "",
             "| agent | training towns | seeds | success | per seed | worst town |"
             " infractions per km |", "|---|---|---|---|---|---|---|"]
    for arm in report["arms"]:
        half = "" if arm["ci95"] != arm["ci95"] else f" ± {arm['ci95'] * 100:.0f}"
        seeds = ", ".join(f"{v * 100:.0f}" for v in arm["per_seed"])
        worst = arm["worst_town"]
        per_km = ", ".join(f"{k} {v:.2f}" for k, v in arm["infractions_per_km"].items()
                           if v > 0) or "none"
        training = arm["training"] if arm["towns"] is None else \
            f"{arm['towns']} ({arm['training']})"
        lines.append(f"| {arm['agent']} | {training} |"
                     f" {len(arm['runs'])} | {arm['success'] * 100:.0f} %{half} | {seeds} % |"
                     f" {worst['success'] * 100:.0f} % ({worst['town']}) | {per_km} |")
    chosen = report["chosen_arm"]
    done, total = report["study_runs_validated"]
    lines += ["", f"Study runs validated: {done} of {total}"
              + (" (the others are not trained yet, so the choice is not final)."
                 if done < total else "."), "",
              f"Chosen arm: {chosen['agent']} ({chosen['training']}); chosen run:"
              f" {report['chosen_run']} (the rule in urbandrive/study/validation.py)."]
    return "\n".join(lines) + "\n"
