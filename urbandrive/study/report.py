"""The study's report, computed only from archived raw files.

``python train.py study --config studies/paper.yml --report`` (also run at the end of
every study) reads ``<results>/raw/<run>/{config.yml, episodes.csv, eval.json}`` and
writes ``summary.json`` (every figure, per run and per agent), ``table.md`` and
``curves_<town>.png`` beside them.
"""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from urbandrive.errors import InputNotFoundError
from urbandrive.hyperparams import DEFAULT_PROFILE
from urbandrive.io import atomic_write_text
from urbandrive.metrics import METRICS_VERSION
from urbandrive.netgen import town_label
from urbandrive.study.groups import write_group_report
from urbandrive.study.reuse import reused_runs
from urbandrive.study.spec import run_specs
from urbandrive.study.stats import mean_ci

PAPER_REFERENCE = "paper_reference.yml"  # the paper's figures, package data beside this module


def paper_multiples() -> dict[tuple[str, str], float]:
    """(algo, obs) -> the paper's mean return over its pixel DDPG's, from the package's
    ``study/paper_reference.yml``."""
    text = resources.files("urbandrive.study").joinpath(PAPER_REFERENCE).read_text()
    table = yaml.safe_load(text)
    return {(algo, obs): float(multiple) for algo, by_obs in table["multiples"].items()
            for obs, multiple in by_obs.items()}


PAPER_MULTIPLES = paper_multiples()
GOOD_SUCCESS = 0.8  # a seed "learns" when it succeeds this often on its training town
FIRST_DRIVE = 300.0  # [m] "learning speed": first episode that drives this far along the
# lanes. Measured by the return: the progress term pays 1 per metre along the lane (at up to
# v_target), an episode ends at its first infraction, and every archived log has it. The
# odometer ("distance") is not used: an agent circling on a wide road runs it up too.


def run_metrics(raw: Path) -> dict[str, Any]:
    """Figures of one archived run."""
    config = yaml.safe_load((raw / "config.yml").read_text())
    with (raw / "episodes.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    returns = [float(r["return"]) for r in rows]
    first = next((i for i, r in enumerate(rows) if float(r["return"]) >= FIRST_DRIVE), None)
    wall = float(rows[-1]["wall_time"]) if rows else math.nan
    train = float(rows[-1].get("train_time") or math.nan) if rows else math.nan
    grads = gradient_steps(config["hyperparams"], rows, config.get("n_envs", 1))
    metrics = {
        "episodes": len(rows),
        "mean_return": float(np.mean(returns)) if returns else math.nan,
        "first_300m_episode": first + 1 if first is not None else None,
        "time_to_300m_s": float(rows[first]["wall_time"]) if first is not None else None,
        "seconds_per_episode": wall / len(rows) if rows else math.nan,
        "gradient_steps": grads,
        "seconds_per_gradient_step": train / grads if grads else math.nan,
        "eval": {},
    }
    if (raw / "eval.json").is_file():
        for per_net in json.loads((raw / "eval.json").read_text()).values():
            for net, result in per_net.items():
                summary = result["summary"]
                metrics["eval"][town_label(net)] = {
                    "success_rate": summary["success_rate"],
                    "infractions_per_km": sum(v for v in summary["infractions_per_km"].values()
                                              if v == v and v is not None)}
    return metrics


def gradient_steps(params: dict[str, Any], rows: list[dict[str, str]], n_envs: int) -> int:
    """Gradient updates the run made, from its hyperparameters and episode log."""
    if not rows:
        return 0
    timesteps = int(rows[-1]["timesteps"])
    if "n_epochs" in params:  # PPO: n_epochs passes over each rollout in minibatches
        n_steps = int(params.get("n_steps", 2048)) * n_envs
        per_rollout = int(params.get("n_epochs", 10)) * math.ceil(
            n_steps / int(params.get("batch_size", 64)))
        return timesteps // n_steps * per_rollout
    per_burst = int(params.get("gradient_steps", 1))
    learning_starts = int(params.get("learning_starts", 100))
    every, unit = params.get("train_freq", [1, "step"])
    every = max(int(every), 1)
    if unit == "episode":  # a burst after every ``every`` episodes; none after the last
        trained = [r for r in rows[:-1] if int(r["timesteps"]) > learning_starts]
        bursts = len(trained) // every
        if per_burst < 0:  # as many updates as env steps collected
            return sum(int(r["length"]) for r in trained)
    else:  # a burst every ``every`` env steps (per env)
        bursts = max(timesteps - learning_starts, 0) // (every * n_envs)
        if per_burst < 0:
            return bursts * every
    return per_burst * bursts


def aggregate(per_run: dict[str, dict], specs: dict[str, Any], baseline: str | None
              ) -> list[dict[str, Any]]:
    """One row per (agent, town): means over seeds and the multiple of the baseline."""
    base_kind = next(((s.algo, s.obs) for s in specs.values() if s.agent == baseline), None)
    paper_comparable = base_kind == ("ddpg", "camera")  # the paper's multiples are of it
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for name, metrics in per_run.items():
        spec = specs[name]
        groups[spec.agent, spec.town_name].append({**metrics, "spec": spec})
    rows = []
    for (agent, town), runs in sorted(groups.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        spec = runs[0]["spec"]
        mean, half = mean_ci([r["mean_return"] for r in runs])
        firsts = [r["first_300m_episode"] for r in runs]
        evals = defaultdict(list)
        for r in runs:
            for net, result in r["eval"].items():
                evals[net].append(result)
        rows.append({
            "agent": agent, "algo": spec.algo, "obs": spec.obs, "town": town,
            "profile": spec.profile,
            "seeds": sorted(r["spec"].seed for r in runs),
            "mean_return": mean, "mean_return_ci95": half,
            "paper_multiple": PAPER_MULTIPLES.get((spec.algo, spec.obs))
            if paper_comparable else None,
            "first_300m_episode": [f for f in firsts],
            "seconds_per_episode": mean_ci([r["seconds_per_episode"] for r in runs])[0],
            "seconds_per_gradient_step": mean_ci([r["seconds_per_gradient_step"]
                                                  for r in runs])[0],
            "time_to_300m_s": mean_ci([r["time_to_300m_s"] for r in runs])[0],
            "time_to_300m_s_per_seed": [r["time_to_300m_s"] for r in runs],
            "own_town_success_per_seed": [r["eval"].get(town, {}).get("success_rate")
                                          for r in runs],
            "eval": {net: {"success_rate": float(np.mean([e["success_rate"] for e in got])),
                           "infractions_per_km": float(np.mean([e["infractions_per_km"]
                                                                for e in got]))}
                     for net, got in sorted(evals.items())},
        })
    by_key = {(r["agent"], r["town"]): r for r in rows}
    for row in rows:
        base = by_key.get((baseline, row["town"])) if baseline else None
        row["multiple_of_baseline"] = (row["mean_return"] / base["mean_return"]
                                       if base and base["mean_return"] > 0 else None)
    return rows


def markdown_table(rows: list[dict[str, Any]], eval_episodes: int = 20,
                   matrix: bool = True) -> str:
    """The README tables: training (return, multiples, learning speed, time), then the
    evaluation after training (success rate and infractions per km on every town)."""
    head = ("| agent | town | seeds | mean return (95% CI) | x baseline | paper x |"
            " first 300 m episode | wall time to 300 m [min] | s / episode |"
            " ms / grad step |")
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        ci = f" ± {r['mean_return_ci95']:.0f}" if r["mean_return_ci95"] == \
            r["mean_return_ci95"] else ""
        multiple = f"{r['multiple_of_baseline']:.2f}" if r["multiple_of_baseline"] else "-"
        paper = f"{r['paper_multiple']:.2f}" if r["paper_multiple"] else "-"
        firsts = ", ".join("never" if f is None else str(f) for f in r["first_300m_episode"])
        times = ", ".join("never" if t is None else f"{t / 60:.1f}"
                          for t in r["time_to_300m_s_per_seed"])
        lines.append(f"| {r['agent']} | {r['town']} | {len(r['seeds'])} |"
                     f" {r['mean_return']:.0f}{ci} | {multiple} | {paper} | {firsts} |"
                     f" {times} | {r['seconds_per_episode']:.1f} |"
                     f" {r['seconds_per_gradient_step'] * 1000:.1f} |")
    nets = sorted({net for row in rows for net in row["eval"]})
    if nets and not matrix:
        lines += ["", f"After training: {eval_episodes} episodes on each of {len(nets)} towns"
                      " per seed; success by group of towns in groups.md, per town in"
                      " matrix.csv."]
    elif nets:
        lines += ["", f"After training: success rate and infractions per km from evaluate.py,"
                      f" {eval_episodes} episodes per town and seed, averaged over seeds.", "",
                  "| agent | trained on | " + " | ".join(nets) + " |",
                  "|" + "---|" * (2 + len(nets))]
        for r in rows:
            cells = [f"{r['eval'][n]['success_rate'] * 100:.0f} %,"
                     f" {r['eval'][n]['infractions_per_km']:.1f}/km" if n in r["eval"]
                     else "-" for n in nets]
            lines.append(f"| {r['agent']} | {r['town']} | " + " | ".join(cells) + " |")
        lines += ["", f"Success on the training town per seed (seeds in the order of the"
                      f" first table), and the seeds at {GOOD_SUCCESS * 100:.0f} % or more.", "",
                  "| agent | town | success per seed | seeds at 80 % or more |",
                  "|---|---|---|---|"]
        for r in rows:
            rates = [x for x in r["own_town_success_per_seed"] if x is not None]
            listed = ", ".join(f"{x * 100:.0f}" for x in rates) + " %" if rates else "-"
            good = sum(x >= GOOD_SUCCESS for x in rates)
            lines.append(f"| {r['agent']} | {r['town']} | {listed} | {good} of {len(rates)} |")
    return "\n".join(lines)


def profile_table(rows: list[dict[str, Any]]) -> str | None:
    """Agents that differ only in their hyperparameter profile, side by side: one line per
    (algorithm, observation, town), a column group per profile (None with one profile)."""
    profiles = sorted({r["profile"] for r in rows}, key=lambda p: (p != DEFAULT_PROFILE, p))
    if len(profiles) < 2:
        return None
    pairs: dict[tuple[str, str, str], dict[str, dict]] = defaultdict(dict)
    for r in rows:
        pairs[r["algo"], r["obs"], r["town"]][r["profile"]] = r
    head = "| algorithm | observation | town | " + " | ".join(
        f"{p}: mean return | {p}: success on its town per seed" for p in profiles) + " |"
    lines = [head, "|" + "---|" * (3 + 2 * len(profiles))]
    for (algo, obs, town), by_profile in sorted(pairs.items()):
        cells = []
        for profile in profiles:
            r = by_profile.get(profile)
            rates = [x for x in (r or {}).get("own_town_success_per_seed", []) if x is not None]
            cells += ["-", "-"] if r is None else [
                f"{r['mean_return']:.0f}" + (f" ± {r['mean_return_ci95']:.0f}"
                                             if r["mean_return_ci95"] == r["mean_return_ci95"]
                                             else ""),
                (", ".join(f"{x * 100:.0f}" for x in rates) + " %"
                 f" ({sum(x >= GOOD_SUCCESS for x in rates)} of {len(rates)} at"
                 f" {GOOD_SUCCESS * 100:.0f} %)") if rates else "-"]
        lines.append(f"| {algo} | {obs} | {town} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def reused_note(reused: dict[str, dict[str, Any]]) -> str:
    """A paragraph naming the runs copied from another study's archive, by source."""
    if not reused:
        return ""
    by_source: dict[tuple, list[str]] = defaultdict(list)
    for run, source in reused.items():
        older = tuple(v for v in source.get("metrics_versions", []) if v != METRICS_VERSION)
        by_source[source["study"], source.get("urbandrive"), older].append(run)
    parts = [f"{', '.join(runs)} from {study} (trained with urbandrive {version}"
             + (f"; evaluated with metrics version {', '.join(map(str, older))}" if older
                else "") + ")"
             for (study, version, older), runs in sorted(by_source.items(), key=str)]
    return ("\n\nReused, not trained here (same config.yml and evaluation, checked by"
            " urbandrive/study/reuse.py): " + "; ".join(parts) + ".")


def write_report(results: Path, study: dict[str, Any]) -> str:
    """Compute everything from ``results/raw`` and write the report files; returns the
    markdown table."""
    specs = {spec.name: spec for spec in run_specs(study)}
    raw = Path(results) / "raw"
    per_run = {path.name: run_metrics(path) for path in sorted(raw.glob("*"))
               if path.name in specs and (path / "episodes.csv").is_file()}
    if not per_run:
        raise InputNotFoundError(f"no archived runs in {raw}; run the study first")
    rows = aggregate(per_run, specs, study.get("baseline"))
    grouped = bool(study.get("eval_groups"))
    table = markdown_table(rows, study.get("eval_episodes", 20), matrix=not grouped)
    if grouped:  # too many towns for one table: groups.md, generalisation.png, matrix.csv
        write_group_report(Path(results), study)
    curves = _plot(raw, per_run, specs, Path(results))
    reused = {run: source for run, source in reused_runs(raw).items() if run in per_run}
    atomic_write_text(Path(results) / "summary.json",
                      json.dumps({"agents": rows, "runs": per_run, "curves": curves,
                                  "reused": reused}, indent=2, default=str))
    table += reused_note(reused)
    atomic_write_text(Path(results) / "table.md", table + "\n")
    profiles = profile_table(rows)
    if profiles:
        atomic_write_text(Path(results) / "profiles.md", profiles + "\n")
    return table


def _plot(raw: Path, per_run: dict, specs: dict, results: Path) -> dict[str, dict[str, int]]:
    """curves_<town>.png, one line per study agent; {town: {agent: runs}}."""
    from urbandrive.agents.curves import plot_curves

    drawn = {}
    for town in sorted({specs[name].town_name for name in per_run}):
        names = [name for name in per_run if specs[name].town_name == town]
        drawn[town] = plot_curves([str(raw / name) for name in names],
                                  results / f"curves_{town}.png", window=5,
                                  labels={str(raw / name): specs[name].agent for name in names})
    return drawn
