"""Runs taken from another study's archive instead of trained again.

A study may name, per agent, another study whose archive holds the same runs::

    reuse:
      ddpg_pixels: studies/paper.yml   # its pixel runs, about 6 core-hours each
      sac_vae: {study: studies/other.yml, accept_metrics_versions: [3]}

Before a run of such an agent would train, the runner checks the other study's archived
run of the same name, and copies its raw files into this study's archive only when

- its ``config.yml`` is the config this study would write for the run (an archive from
  before profiles existed counts as profile ``sb3``, the one it trained with);
- both studies evaluate with the same seed and number of episodes, and its
  ``eval.json`` has every town this study evaluates on, with the current metrics
  (``METRICS_VERSION``), or an older version the entry accepts by name, for when the
  changes since then do not touch these towns (``urbandrive/metrics.py`` says what each
  version changed).

Anything else is refused by name (:class:`~urbandrive.config.ConfigError`), and nothing is
copied. The copy carries ``reused.json`` (where it came from and the urbandrive version that
trained it); the report names the reused runs. A reused run saves its training time, not
its meaning: the same config and seed give the same run only up to float rounding, and
only on the version that trained it, so the report says which version that was.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from urbandrive.config import ConfigError
from urbandrive.hyperparams import DEFAULT_PROFILE
from urbandrive.metrics import METRICS_VERSION
from urbandrive.netgen import town_label
from urbandrive.study.archive import archive_run, is_archived, summary_is_current
from urbandrive.study.spec import RunSpec, load_study

REUSED_FILE = "reused.json"


def import_reused_run(study: dict[str, Any], spec: RunSpec, config: dict[str, Any],
                      eval_nets: list[str], raw: Path) -> None:
    """Copy ``spec``'s run from the study its agent reuses into ``raw`` (this study's
    archive folder of the run), after the checks of the module docstring. ``config`` is
    this study's ``config.yml`` for the run, ``eval_nets`` the towns it evaluates it on."""
    entry = study["reuse"][spec.agent]
    source_path = entry["study"]
    source = load_study(source_path)
    where = f"reuse: {spec.name} from {source_path}"
    source_raw = Path(source["results"]) / "raw" / spec.name
    if not is_archived(source_raw):
        raise ConfigError(f"{where}: {source_raw} holds no archived run; run that study"
                          f" first, or drop '{spec.agent}' from reuse to train it here")
    archived = yaml.safe_load((source_raw / "config.yml").read_text())
    archived.setdefault("profile", DEFAULT_PROFILE)  # an archive without one ran the default
    differences = differing_keys(config, archived)
    if differences:
        raise ConfigError(f"{where}: its config differs from this study's in"
                          f" {', '.join(differences)}; drop '{spec.agent}' from reuse to"
                          " train it here")
    for key in ("eval_seed", "eval_episodes"):
        if study[key] != source[key]:
            raise ConfigError(f"{where}: that study evaluates with {key} {source[key]}, this"
                              f" one with {study[key]}")
    by_net = {net: result["summary"]
              for per_net in json.loads((source_raw / "eval.json").read_text()).values()
              for net, result in per_net.items()}
    summaries = {town_label(net): summary for net, summary in by_net.items()}
    versions = sorted({summary.get("metrics_version", 0) for summary in summaries.values()})
    stale = sorted({summary.get("metrics_version", 0) for net, summary in by_net.items()
                    if not summary_is_current(summary.get("metrics_version", 0), net)
                    and summary.get("metrics_version", 0)
                    not in entry["accept_metrics_versions"]})
    if stale:
        raise ConfigError(f"{where}: its eval.json has metrics version {stale[0]}, not the"
                          f" current {METRICS_VERSION}; run 'train.py study --config"
                          f" {source_path} --reevaluate' first, or accept that version in"
                          f" the entry (accept_metrics_versions: [{stale[0]}]) where the"
                          " versions agree on its towns")
    evaluated = {town: summary["episodes"] for town, summary in summaries.items()}
    missing = [town_label(net) for net in eval_nets
               if evaluated.get(town_label(net)) != study["eval_episodes"]]
    if missing:
        raise ConfigError(f"{where}: its eval.json lacks {study['eval_episodes']} episodes on"
                          f" {', '.join(missing)}")
    provenance = {"study": str(source_path), "raw": str(source_raw),
                  "urbandrive": trained_version(source_raw), "metrics_versions": versions}
    archive_run(source_raw, raw, {REUSED_FILE: json.dumps(provenance, indent=2) + "\n"})


def differing_keys(ours: Any, theirs: Any, prefix: str = "") -> list[str]:
    """Dotted paths where two configs differ."""
    if isinstance(ours, Mapping) and isinstance(theirs, Mapping):  # RunConfig too
        return [path for key in sorted(set(ours) | set(theirs), key=str)
                for path in differing_keys(ours.get(key), theirs.get(key), f"{prefix}{key}.")]
    return [] if ours == theirs else [prefix.rstrip(".")]


def trained_version(raw: Path) -> str | None:
    versions = raw / "versions.json"
    return json.loads(versions.read_text()).get("urbandrive") if versions.is_file() else None


def reused_runs(raw: Path) -> dict[str, dict[str, Any]]:
    """{run: provenance} of the archive's reused runs."""
    return {path.parent.name: json.loads(path.read_text())
            for path in sorted(Path(raw).glob(f"*/{REUSED_FILE}"))}
