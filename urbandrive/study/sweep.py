"""Hyperparameter sweeps with Ray Tune: ``train.py tune --config sweeps/NAME.yml``.

A sweep YAML (read over :class:`SweepConfig`'s defaults) names one agent on one town and a search
space over its hyperparameters and env settings::

    agent: {algo: ddpg, obs: latent, profile: sb2, hyperparams: [...]}
    net: grid
    vae: runs/study_sb2_ddpg/vae.pt
    episodes: 100                  # the budget of every trial
    n_trials: 30
    space:
      hyperparams.learning_rate: {type: loguniform, low: 1.0e-4, high: 3.0e-3}
      hyperparams.action_noise.sigma: {type: uniform, low: 0.05, high: 0.5}
      hyperparams.policy_kwargs.net_arch: {type: choice, values: [[64, 64], [400, 300]]}
      env.ego.max_steer_change: {type: uniform, low: 0.05, high: 1.0}

- Each space key is a dotted path into the trial's hyperparameters (over the agent's
  profile and ``hyperparams``) or its env overrides (over ``env``). Types: ``uniform``,
  ``loguniform``, ``int`` (``low``..``high`` inclusive) and ``choice`` (``values``, any YAML;
  Optuna sees their indices).
- The searcher is Optuna's TPE, seeded with ``seed``, at most ``max_concurrent`` trials at
  once. ASHA stops trials early on ``metric``, the mean training return of the last 10
  episodes, reported after every episode (``grace_period`` and ``reduction_factor`` in
  episodes).
- A trial is a run folder ``out/trials/<trial>/`` trained by :mod:`urbandrive.study.child` in
  a child process, with the sweep's ``seed``: trials differ in their settings only. The child
  dies with its trial, so a trial ASHA stops leaves no process behind.
- Each episode's row goes to Tune in the report, so the outputs are built from Tune's
  results alone: ``<results>/trials.csv`` and ``table.md`` (every trial, its settings, its
  last and best metric, episodes trained, status: done, stopped by ASHA, or error),
  ``raw/<trial>/episodes.csv``,
  ``curves.png``, and the best trial's settings as ``best.yml``, a hyperparameter profile
  that ``train.py agent --profile <results>/best.yml`` reads (with ``best_env.yml`` for
  ``--config`` when the space has env keys). The best trial is the one with the highest
  metric at its last report among the trials that ran the whole budget (all trials if none
  did).
- Tune's state is kept under ``out/tune``; the same command resumes an interrupted sweep
  (unfinished trials start again, from their run folder's checkpoint).

Trials run on a Ray on this machine, or with ``--ray ADDRESS`` on a cluster whose nodes
share the ``out`` path (each trial's run folder lives there).
"""

from __future__ import annotations

import copy
import csv
import io
import json
import logging
import math
import os
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from urbandrive.config import ConfigError, TypedConfig, load_yaml_config, make_config
from urbandrive.errors import InputNotFoundError
from urbandrive.io import atomic_write_text
from urbandrive.results import results_path

logger = logging.getLogger(__name__)


@dataclass(eq=False)
class SweepConfig(TypedConfig):
    """A sweep YAML over these defaults (read like the YAML's mapping, too)."""

    out: str = "runs/sweep"  # trial run folders and Tune's state (git-ignored)
    results: str = "results/sweep"  # the table, curves and best settings (committed)
    agent: dict[str, Any] = field(default_factory=dict)  # {algo, obs, profile,
    #   hyperparams: [key=value, ...]}
    net: str = "grid"
    vae: str | None = None  # the VAE checkpoint, for obs latent
    env: dict[str, Any] = field(default_factory=dict)  # env overrides of every trial
    episodes: int = 100  # the budget of every trial
    n_trials: int = 20
    seed: int = 0  # the searcher's seed and every trial's training seed
    max_concurrent: int = 2  # trials at once (one CPU each)
    metric: str = "return_mean10"  # mean training return of the last 10 episodes
    grace_period: int = 20  # [episodes] ASHA's first rung
    reduction_factor: int = 3
    checkpoint_every: int = 10  # [episodes]
    space: dict[str, Any] = field(default_factory=dict)


SWEEP_DEFAULTS: dict[str, Any] = SweepConfig().to_dict()  # every key, with its default
SPACE_TYPES = {"uniform": ("low", "high"), "loguniform": ("low", "high"),
               "int": ("low", "high"), "choice": ("values",)}
WINDOW = 10  # episodes in the reported means
ROW_FIELDS = ("return", "length", "distance", "road_covered", "success", "reason")


# -- the config -------------------------------------------------------------------------
def load_sweep(path: str | Path) -> SweepConfig:
    """The sweep config over :class:`SweepConfig`'s defaults, checked: unknown keys, the agent, the
    space's types and ranges, and each space key's place (hyperparams or env)."""
    sweep = SweepConfig().update(load_yaml_config(path), str(path))  # unknown keys named
    sweep.results = str(results_path(sweep.results))  # an old docs/results/ path
    agent = sweep["agent"]
    unknown = set(agent) - {"algo", "obs", "profile", "hyperparams"}
    if unknown or "algo" not in agent or "obs" not in agent:
        raise ConfigError(f"{path}: 'agent' needs 'algo' and 'obs' (and may have 'profile',"
                          f" 'hyperparams'); got keys {sorted(agent)}")
    if agent["obs"] == "latent" and not sweep["vae"]:
        raise ConfigError(f"{path}: a latent agent needs 'vae: PATH' (train.py collect, then"
                          " train.py vae)")
    if not sweep["space"]:
        raise ConfigError(f"{path}: 'space' is empty; give at least one key to search")
    for key, spec in sweep["space"].items():
        _check_dimension(path, key, spec)
    if int(sweep["n_trials"]) < 1 or int(sweep["episodes"]) < 1:
        raise ConfigError(f"{path}: n_trials and episodes must be at least 1")
    try:
        make_config(sweep["env"])
    except ConfigError as exc:
        raise ConfigError(f"{path}: env: {exc}") from None
    _check_space_keys(path, sweep)
    return sweep


def _check_space_keys(path, sweep: dict[str, Any]) -> None:
    """Every space key names a hyperparameter the algorithm takes, or an env setting:
    one trial's settings (each dimension at its low end) go through the same checks as
    ``--hyperparams`` and env overrides, before anything starts."""
    from urbandrive.agents.factory import load_hyperparams

    agent = sweep["agent"]
    low = {key: 0 if spec["type"] == "choice" else spec["low"]
           for key, spec in sweep["space"].items()}
    try:
        settings = trial_settings(sweep, low)
        load_hyperparams(agent["algo"], agent["obs"],
                         [f"{k}={json.dumps(v)}" for k, v in settings["hyperparams"].items()],
                         agent.get("profile", "sb3"))
        make_config(settings["env"])
    except (ValueError, TypeError) as exc:  # ConfigError is a ValueError
        raise ConfigError(f"{path}: space: {exc}") from None


def _check_dimension(path, key: str, spec: Any) -> None:
    place = key.split(".")[0]
    if place not in ("hyperparams", "env") or "." not in key:
        raise ConfigError(f"{path}: space key '{key}' must start with 'hyperparams.' or"
                          " 'env.'")
    if not isinstance(spec, dict) or spec.get("type") not in SPACE_TYPES:
        raise ConfigError(f"{path}: space '{key}' needs a type, one of"
                          f" {', '.join(SPACE_TYPES)}")
    needed = SPACE_TYPES[spec["type"]]
    if set(spec) - {"type"} != set(needed):
        raise ConfigError(f"{path}: space '{key}' of type {spec['type']} takes"
                          f" {', '.join(needed)}; got {sorted(set(spec) - {'type'})}")
    if spec["type"] == "choice":
        if not isinstance(spec["values"], list) or not spec["values"]:
            raise ConfigError(f"{path}: space '{key}': values must be a non-empty list")
        return
    low, high = spec["low"], spec["high"]
    if not all(isinstance(v, (int, float)) for v in (low, high)) or not low < high \
            or (spec["type"] == "loguniform" and low <= 0):
        raise ConfigError(f"{path}: space '{key}': need low < high (and low > 0 for"
                          f" loguniform); got {low}, {high}")


def tune_space(space: dict[str, Any]) -> dict[str, Any]:
    """The space as Tune's distributions (choices as indices, which Optuna can take)."""
    from ray import tune

    make = {"uniform": lambda s: tune.uniform(s["low"], s["high"]),
            "loguniform": lambda s: tune.loguniform(s["low"], s["high"]),
            "int": lambda s: tune.randint(s["low"], s["high"] + 1),
            "choice": lambda s: tune.choice(list(range(len(s["values"]))))}
    return {key: make[spec["type"]](spec) for key, spec in space.items()}


def trial_settings(sweep: dict[str, Any], sampled: dict[str, Any]) -> dict[str, Any]:
    """A trial's settings: ``{"hyperparams": {...}, "env": {...}}``, the sampled values (as
    the YAML gives them, choices resolved) set at their dotted paths over the agent's."""
    from urbandrive.agents.factory import load_hyperparams

    agent = sweep["agent"]
    settings = {"hyperparams": load_hyperparams(agent["algo"], agent["obs"],
                                                agent.get("hyperparams", []),
                                                agent.get("profile", "sb3")),
                "env": copy.deepcopy(sweep["env"])}
    for key, value in sampled.items():
        spec = sweep["space"][key]
        if spec["type"] == "choice":
            value = spec["values"][int(value)]
        elif spec["type"] == "int":
            value = int(value)
        else:
            value = float(value)
        target = settings
        *parents, leaf = key.split(".")
        for part in parents:
            target = target.setdefault(part, {})
        target[leaf] = value
    return settings


# -- one trial (runs in Tune's trial process) -------------------------------------------
def run_trial(sampled: dict[str, Any], sweep: dict[str, Any]) -> None:
    """Train one trial's run folder in a child process, reporting each episode to Tune."""
    from ray import tune

    from urbandrive.agents.run import RunDir
    from urbandrive.study.child import child_command
    from urbandrive.study.remote import child_env, die_with_parent

    run = RunDir(Path(sweep["out"]) / "trials" / tune.get_context().get_trial_id())
    if not (run.path / "config.yml").is_file():
        run.create(trial_config(sweep, sampled),
                   ["python", "train.py", "tune", "--config", sweep["path"]])
    log = run.path / "train.log"
    with log.open("a") as handle:
        child = subprocess.Popen(child_command("train", run.path), stdout=handle,
                                 stderr=subprocess.STDOUT, env=child_env(),
                                 preexec_fn=die_with_parent)
        reported = 0
        while True:
            ended = child.poll() is not None
            rows = run.episodes()
            for index in range(reported, len(rows)):
                tune.report(episode_metrics(rows[: index + 1]))
            reported = len(rows)
            if ended:
                break
            time.sleep(1.0)
    if child.returncode != 0:
        tail = log.read_text(errors="replace").replace("\r", "\n").strip().splitlines()[-3:]
        raise RuntimeError(f"trial training failed (exit code {child.returncode}):"
                           f" {' | '.join(tail)}")


def trial_config(sweep: dict[str, Any], sampled: dict[str, Any]):
    """The run config of the trial that ``sampled`` chose: the agent's hyperparameters
    with the sampled ones that differ from them as overrides, and its env settings."""
    from urbandrive.agents.train import agent_config, run_draft

    agent = sweep["agent"]
    settings = trial_settings(sweep, sampled)
    base = trial_settings(sweep, {})["hyperparams"]
    overrides = [f"{k}={json.dumps(v)}" for k, v in settings["hyperparams"].items()
                 if base.get(k) != v]
    draft = run_draft(agent["algo"], agent["obs"], sweep["net"], int(sweep["seed"]),
                      int(sweep["episodes"]), env=settings["env"],
                      checkpoint_every=int(sweep["checkpoint_every"]),
                      profile=agent.get("profile", "sb3"))
    return agent_config(draft, [*agent.get("hyperparams", []), *overrides], sweep["vae"])


def episode_metrics(rows: list[dict[str, str]]) -> dict[str, Any]:
    """What a trial reports after an episode: the episode's row and the means over the last
    :data:`WINDOW` episodes."""
    last = rows[-WINDOW:]
    metrics = {"episode": len(rows),
               "return_mean10": sum(float(r["return"]) for r in last) / len(last),
               "success_mean10": sum(r["success"] in ("1", "True", "true") for r in last)
               / len(last)}
    for name in ROW_FIELDS:
        value = rows[-1].get(name, "")
        metrics[f"row_{name}"] = value if name == "reason" else \
            float(value in ("1", "True", "true")) if name == "success" else _number(value)
    return metrics


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return float("nan")


# -- the sweep --------------------------------------------------------------------------
def run_sweep(config_path: str | Path, address: str | None = None) -> int:
    """Run (or resume) the sweep, then write its outputs; the exit code."""
    from urbandrive.study.cluster import connect_ray, import_ray

    ray = import_ray()
    sweep = load_sweep(config_path)
    sweep = {**sweep, "path": str(config_path), "out": str(Path(sweep["out"]).resolve()),
             "vae": str(Path(sweep["vae"]).resolve()) if sweep["vae"] else None}
    if sweep["vae"] and not Path(sweep["vae"]).is_file():
        raise InputNotFoundError(f"the sweep's VAE {sweep['vae']} does not exist; train one"
                                 " with train.py collect and train.py vae")
    trial_settings(sweep, {})  # a clear error now for a bad agent or profile
    os.environ.setdefault("RAY_CHDIR_TO_TRIAL_DIR", "0")
    connect_ray(ray, address)
    try:
        results = _fit(sweep)
    finally:
        ray.shutdown()
    table = write_sweep_outputs(sweep, results)
    logger.info(table)
    failed = [result for result in results if result.error]
    for result in failed[:3]:  # the first lines of the first few: usually one cause
        lines = [line for line in str(result.error).splitlines() if line.strip()]
        logger.warning(f"failed trial: {lines[-1] if lines else result.error}")
    return 1 if failed else 0


def _fit(sweep: dict[str, Any]):
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search import ConcurrencyLimiter
    from ray.tune.search.optuna import OptunaSearch

    try:
        from optuna.samplers import TPESampler
    except ImportError:
        raise ConfigError("train.py tune needs Optuna: pip install 'urbandrive[ray]'") \
            from None
    storage = Path(sweep["out"]) / "tune"
    name = Path(sweep["path"]).stem
    trainable = tune.with_resources(tune.with_parameters(run_trial, sweep=sweep), {"cpu": 1})
    if tune.Tuner.can_restore(storage / name):
        logger.info(f"resuming the sweep in {storage / name}")
        tuner = tune.Tuner.restore(str(storage / name), trainable, resume_unfinished=True,
                                   resume_errored=False, restart_errored=False)
    else:
        searcher = OptunaSearch(metric=sweep["metric"], mode="max",
                                sampler=TPESampler(seed=int(sweep["seed"])))
        scheduler = ASHAScheduler(time_attr="episode", metric=sweep["metric"], mode="max",
                                  max_t=int(sweep["episodes"]),
                                  grace_period=int(sweep["grace_period"]),
                                  reduction_factor=float(sweep["reduction_factor"]))
        tuner = tune.Tuner(
            trainable, param_space=tune_space(sweep["space"]),
            tune_config=tune.TuneConfig(
                search_alg=ConcurrencyLimiter(searcher, int(sweep["max_concurrent"])),
                scheduler=scheduler, num_samples=int(sweep["n_trials"]), reuse_actors=False),
            run_config=tune.RunConfig(name=name, storage_path=str(storage), verbose=1))
    return tuner.fit()


# -- the outputs ------------------------------------------------------------------------
def trial_rows(sweep: dict[str, Any], results) -> list[dict[str, Any]]:
    """One row per trial from Tune's results: id, status, episodes, last and best metric,
    the sampled settings, and each episode's reported row."""
    rows = []
    for result in results:
        frame = result.metrics_dataframe
        reports = frame.to_dict("records") if frame is not None and len(frame) else []
        sampled = {key: result.config[key] for key in sweep["space"] if key in result.config}
        values = [r[sweep["metric"]] for r in reports]
        trial_id = result.metrics.get("trial_id") if result.metrics else None
        episodes = int(reports[-1]["episode"]) if reports else 0
        status = "error" if result.error else \
            "done" if episodes >= int(sweep["episodes"]) else "stopped"  # by ASHA
        rows.append({"trial": trial_id or Path(result.path).name, "status": status,
                     "episodes": episodes,
                     "last": values[-1] if values else float("nan"),
                     "best": max(values) if values else float("nan"),
                     "settings": _shown(sweep, sampled), "sampled": sampled,
                     "reports": reports})
    return sorted(rows, key=lambda r: (-_finite(r["last"]), r["trial"]))


def _finite(value: float) -> float:
    return value if isinstance(value, (int, float)) and math.isfinite(value) else -math.inf


def _shown(sweep: dict[str, Any], sampled: dict[str, Any]) -> dict[str, Any]:
    """The sampled values as the YAML gives them (choices resolved)."""
    shown = {}
    for key, value in sampled.items():
        spec = sweep["space"][key]
        shown[key] = spec["values"][int(value)] if spec["type"] == "choice" else \
            int(value) if spec["type"] == "int" else float(value)
    return shown


def best_trial(sweep: dict[str, Any], rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    full = [r for r in rows if r["episodes"] >= int(sweep["episodes"])] or rows
    scored = [r for r in full if _finite(r["last"]) > -math.inf]
    return max(scored, key=lambda r: r["last"]) if scored else None


def write_sweep_outputs(sweep: dict[str, Any], results) -> str:
    """trials.csv, table.md, raw/<trial>/episodes.csv, curves.png, best.yml (+ best_env.yml);
    returns the table."""
    from urbandrive.hyperparams import algo_table

    out = Path(sweep["results"])
    rows = trial_rows(sweep, results)
    keys = list(sweep["space"])
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["trial", "status", "episodes", f"last_{sweep['metric']}",
                     f"best_{sweep['metric']}", *keys])
    for row in rows:
        writer.writerow([row["trial"], row["status"], row["episodes"], f"{row['last']:.2f}",
                         f"{row['best']:.2f}", *[json.dumps(row["settings"].get(k))
                                                 for k in keys]])
    atomic_write_text(out / "trials.csv", buffer.getvalue())
    for row in rows:
        _write_episodes(out / "raw" / row["trial"] / "episodes.csv", row["reports"])
    best = best_trial(sweep, rows)
    if best is not None:
        settings = trial_settings(sweep, best["sampled"])
        algo, obs = sweep["agent"]["algo"], sweep["agent"]["obs"]
        paper = algo_table(algo).get(obs, {})
        profile = {algo: {k: v for k, v in settings["hyperparams"].items()
                          if paper.get(k) != v}}
        header = (f"# The best trial ({best['trial']}) of the sweep {sweep['path']}: "
                  f"{sweep['metric']} {best['last']:.1f} after {best['episodes']} episodes.\n"
                  f"# Use it with: python train.py agent --profile {out / 'best.yml'}\n")
        atomic_write_text(out / "best.yml", header + yaml.safe_dump(profile, sort_keys=False))
        if any(key.startswith("env.") for key in keys):
            atomic_write_text(out / "best_env.yml", yaml.safe_dump(settings["env"]))
    table = _table(sweep, rows, best)
    atomic_write_text(out / "table.md", table)
    _plot(rows, best, out / "curves.png", sweep["metric"])
    return table


def _write_episodes(path: Path, reports: list[dict[str, Any]]) -> None:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["episode", *ROW_FIELDS])
    for report in reports:
        writer.writerow([int(report["episode"]), *[report.get(f"row_{f}", "")
                                                   for f in ROW_FIELDS]])
    atomic_write_text(path, buffer.getvalue())


def _table(sweep: dict[str, Any], rows: list[dict[str, Any]], best) -> str:
    keys = list(sweep["space"])
    lines = [f"Sweep `{sweep['path']}`: {len(rows)} trials of {sweep['agent']['algo']} +"
             f" {sweep['agent']['obs']} on {sweep['net']}, up to {sweep['episodes']} episodes"
             f" each, ASHA on {sweep['metric']} (grace {sweep['grace_period']} episodes,"
             f" reduction {sweep['reduction_factor']}). Best: "
             f"{best['trial'] if best else 'none'}.", "",
             "| trial | status | episodes | last | best | " + " | ".join(keys) + " |",
             "|---|---|---|---|---|" + "---|" * len(keys)]
    for row in rows:
        values = [_format(row["settings"].get(k)) for k in keys]
        lines.append(f"| {row['trial']} | {row['status']} | {row['episodes']} |"
                     f" {row['last']:.1f} | {row['best']:.1f} | " + " | ".join(values) + " |")
    return "\n".join(lines) + "\n"


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.3g}"
    return json.dumps(value)


def _plot(rows: list[dict[str, Any]], best, path: Path, metric: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(7, 4))
    for row in rows:
        episodes = [r["episode"] for r in row["reports"]]
        values = [r[metric] for r in row["reports"]]
        is_best = best is not None and row["trial"] == best["trial"]
        axes.plot(episodes, values, color="tab:red" if is_best else "0.6",
                  linewidth=2 if is_best else 0.8, zorder=3 if is_best else 1,
                  label=f"best ({row['trial']})" if is_best else None)
    axes.set_xlabel("episode")
    axes.set_ylabel(metric)
    if best is not None:
        axes.legend()
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    figure.savefig(tmp, dpi=100)
    plt.close(figure)
    os.replace(tmp, path)
