"""Evaluate runs (or the scripted driver) on nets, as one matrix: every run x net pair in
its own process (one SUMO each), ``jobs`` at a time, reported together.

With ``out``, each finished pair is kept in ``<out>.parts/`` until the whole report is
written, so an interrupted evaluation resumes where it stopped: a pair is reused only
for the same model file, episodes, seed, traffic and metrics version. Model zips are
pickles: evaluate only runs you trust.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import logging
import os
import shutil
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from urbandrive.agents.evaluation import evaluate_run, evaluate_scripted, summary_row
from urbandrive.agents.run import RunDir
from urbandrive.agents.vec import worker_process_setup
from urbandrive.config import TypedConfig, load_yaml_config
from urbandrive.errors import ConfigError, UrbandriveError
from urbandrive.io import atomic_write_text
from urbandrive.metrics import METRICS_VERSION, EpisodeRecord, format_summary, summarize
from urbandrive.netgen import town_label

logger = logging.getLogger(__name__)


@dataclass(eq=False)
class EvalSpec(TypedConfig):
    """What to evaluate, where and how (``evaluate.py``'s options, one field each)."""

    runs: list[str] = field(default_factory=list)  # run directories
    pretrained: list[str] = field(default_factory=list)  # shipped agents, by name
    driver: str | None = None  # "scripted": the scripted driver instead of runs
    net: list[str] | None = None  # default: each run's own
    episodes: int = 20
    seed: int = 1000  # episode i uses seed + i
    config: str | None = None  # YAML env overrides (scripted driver only)
    traffic: Any = None  # vehicles, "auto" or a traffic section; default: as trained
    trust_pickles: bool = False
    video: str | None = None  # an MP4 (or .gif) of the episodes (one pair only)
    out: str | None = None  # eval.json
    csv: str | None = None  # the run x net matrix
    jobs: int = field(default_factory=lambda: os.cpu_count() or 1)  # processes at once


def evaluate_matrix(spec: EvalSpec) -> int:
    """Evaluate every pair of ``spec``, print and write the report; 0, or 1 when a pair
    failed (ValueError when all did)."""
    jobs = jobs_of(spec)
    if spec.video and len(jobs) > 1:
        raise ConfigError("--video records one run on one net; give a single run and net")
    return report_matrix(_run_jobs(jobs, spec), spec)


def jobs_of(spec: EvalSpec) -> list[tuple[str, str | None]]:
    if spec.pretrained:
        from urbandrive.pretrained import pretrained_run

        spec.runs = [*spec.runs, *(str(pretrained_run(name)) for name in spec.pretrained)]
        spec.pretrained = []
    if spec.driver:
        if spec.runs:
            raise ConfigError("give either run directories (or --pretrained) or --driver"
                              " scripted, not both")
        return [("scripted", net) for net in spec.net or ["grid"]]
    if not spec.runs:
        raise ConfigError("nothing to evaluate: give run directories or --driver scripted")
    for run in spec.runs:  # clear errors for a folder that is no run or has no model
        RunDir(run).load_config()
        RunDir(run).model_path()
    return [(run, net) for run in spec.runs for net in (spec.net or [None])]


def _evaluate_job(job: tuple[str, str | None], spec: EvalSpec):
    """(run or driver, net, records, None), or (..., None, the error's line) when this
    one pair fails: the other pairs of a batch are still evaluated and reported. A pair
    kept from an interrupted evaluation of the same model and settings is reused."""
    try:
        part = _part_path(job, spec)
        result = _load_part(part) if part else None
        if result is None:
            result = _evaluate_pair(job, spec)
            if part:
                _save_part(part, result)
        return (*result, None)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:  # SimError is one too
        return job[0], job[1], None, f"{type(exc).__name__}: {exc}"


def _parts_folder(spec: EvalSpec) -> Path | None:
    """Where finished pairs wait for the report (None without --out, or with --video)."""
    if not spec.out or spec.video:
        return None
    out = Path(spec.out)
    return out.with_name(out.name + ".parts")


def _part_path(job: tuple[str, str | None], spec: EvalSpec) -> Path | None:
    """The pair's file, named by everything its records depend on."""
    folder = _parts_folder(spec)
    if folder is None:
        return None
    name, net = job
    what = {"name": name, "net": net, "episodes": spec.episodes, "seed": spec.seed,
            "traffic": spec.traffic, "metrics_version": METRICS_VERSION}
    if name == "scripted":
        what["config"] = Path(spec.config).read_text() if spec.config else None
    else:
        model = RunDir(name).model_path()
        stat = model.stat()
        what["model"] = [str(model.resolve()), stat.st_size, stat.st_mtime_ns]
    key = hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()
    return folder / f"{key[:32]}.json"


def _load_part(path: Path) -> tuple[str, str, list[EpisodeRecord]] | None:
    try:
        data = json.loads(path.read_text())
        return data["name"], data["net"], [EpisodeRecord(**row) for row in data["records"]]
    except (OSError, ValueError, KeyError, TypeError):  # missing or damaged: evaluate again
        return None


def _save_part(path: Path, result: tuple[str, str, list[EpisodeRecord]]) -> None:
    name, net, records = result
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps({"name": name, "net": net,
                                        "records": [r.as_row() for r in records]}))


def _evaluate_pair(job: tuple[str, str | None], spec: EvalSpec):
    name, net = job
    if name == "scripted":
        overrides = load_yaml_config(spec.config) if spec.config else None
        records = evaluate_scripted(net, spec.episodes, spec.seed, overrides, spec.video,
                                    spec.traffic)
    else:
        records = evaluate_run(name, net, spec.episodes, spec.seed, spec.video, spec.traffic,
                               spec.trust_pickles)
        net = net or RunDir(name).load_config()["env"]["net"]
    return name, net, records


def _run_jobs(jobs, spec: EvalSpec):
    if len(jobs) == 1 or spec.jobs <= 1:
        return [_evaluate_job(job, spec) for job in jobs]
    context = get_context("forkserver")
    with ProcessPoolExecutor(max_workers=min(spec.jobs, len(jobs)), mp_context=context,
                             max_tasks_per_child=1, initializer=worker_process_setup) as pool:
        return list(pool.map(_evaluate_job, jobs, [spec] * len(jobs)))


def report_matrix(results, spec: EvalSpec) -> int:
    """Print and write every pair that worked; name each that failed (exit code 1)."""
    failed = [(name, net, error) for name, net, records, error in results if error]
    results = [(name, net, records) for name, net, records, error in results if not error]
    report, rows = {}, []
    for name, net, records in results:
        summary = summarize(records)
        report.setdefault(name, {})[net] = {"summary": summary,
                                            "episodes": [r.as_row() for r in records]}
        rows.append(summary_row(name, net, summary))
        logger.info(f"== {name} on {net}\n{format_summary(summary)}\n")
    if len(rows) > 1:
        logger.info(_matrix(rows))
    if spec.out:
        atomic_write_text(Path(spec.out), json.dumps(report, indent=2))
        logger.info(f"wrote {spec.out}")
        parts = _parts_folder(spec)
        if parts and not failed:  # kept while a pair still has to be redone
            shutil.rmtree(parts, ignore_errors=True)
    if spec.csv and rows:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(Path(spec.csv), buffer.getvalue())
        logger.info(f"wrote {spec.csv}")
    for name, net, error in failed:
        logger.warning(f"failed: {name} on {net}: {error}")
    if failed and not results:
        raise UrbandriveError(f"every evaluation failed; the first: {failed[0][2]}")
    return 1 if failed else 0


def _matrix(rows: list[dict]) -> str:
    """Success rate [%] of each run (rows) on each net (columns)."""
    runs = list(dict.fromkeys(r["run"] for r in rows))
    nets = list(dict.fromkeys(r["net"] for r in rows))
    cell = {(r["run"], r["net"]): r["success_rate"] for r in rows}
    labels = [town_label(n) for n in nets]  # procedural_<seed> for a generated town
    width = max(len(label) for label in labels) + 2
    lines = ["success rate [%]".ljust(40) + "".join(label.rjust(width) for label in labels)]
    for run in runs:
        values = "".join((f"{cell[(run, n)] * 100:.0f}" if (run, n) in cell else "-")
                         .rjust(width) for n in nets)
        lines.append(str(run)[-40:].ljust(40) + values)
    return "\n".join(lines)
