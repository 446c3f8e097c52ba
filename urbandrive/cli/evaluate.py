"""``python evaluate.py``: evaluate runs headless and report metrics.

  python evaluate.py runs/NAME [runs/OTHER ...] [--net PATH ...] --episodes 20 --seed 1000
                     [--video out.mp4] [--out eval.json] [--csv matrix.csv] [--jobs N]
  python evaluate.py --pretrained generalist --net ANY.net.xml   a shipped agent, any town
  python evaluate.py --driver scripted --net grid          the scripted reference driver
  python evaluate.py curves runs/A* runs/B* --out curves.png   learning curves

(also ``urbandrive evaluate ...``)

Several runs x several nets are evaluated in parallel processes (one SUMO each) and
reported as one matrix. With ``--out``, each finished run x net pair is kept in
``<out>.parts/`` until the whole report is written, so an interrupted evaluation (Ctrl-C,
a study stopped at the end of a session) resumes where it stopped: a pair is reused only
for the same model file, episodes, seed, traffic and metrics version. Model zips are
pickles: evaluate only runs you trust.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import os
import shutil
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from urbandrive.agents.evaluation import evaluate_run, evaluate_scripted, summary_row
from urbandrive.agents.run import RunDir
from urbandrive.agents.vec import worker_process_setup
from urbandrive.cli import (
    Parser,
    Subcommand,
    any_int,
    dispatch,
    positive_int,
    run_cli,
    traffic_arg,
)
from urbandrive.config import load_yaml_config
from urbandrive.errors import ConfigError, UrbandriveError
from urbandrive.io import atomic_write_text
from urbandrive.metrics import METRICS_VERSION, EpisodeRecord, format_summary, summarize
from urbandrive.netgen import town_label


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="evaluate.py", description=__doc__,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="*", help="run directories made by 'train.py agent'")
    parser.add_argument("--pretrained", action="append", default=[], metavar="NAME",
                        help="a trained agent shipped with urbandrive (e.g. generalist);"
                             " repeatable, beside or instead of run directories")
    parser.add_argument("--driver", choices=["scripted"],
                        help="evaluate the scripted driver instead of runs")
    parser.add_argument("--net", action="append",
                        help="town name or net path; repeatable (default: each run's own)")
    parser.add_argument("--episodes", type=positive_int, default=20)
    parser.add_argument("--seed", type=any_int, default=1000)
    parser.add_argument("--config", help="YAML env overrides (scripted driver only)")
    parser.add_argument("--traffic", type=traffic_arg, metavar="N",
                        help="background SUMO vehicles: a number, 'auto' for the town's"
                             " default density, or a level (empty, regular, dense);"
                             " default: as the run was trained")
    parser.add_argument("--trust-pickles", action="store_true",
                        help="load the model zips' pickled fields as they are (only for"
                             " runs you trust); by default they are rebuilt from config")
    parser.add_argument("--video", help="write an MP4 (or .gif) of the episodes (one job only)")
    parser.add_argument("--out", help="write eval.json here")
    parser.add_argument("--csv", help="write the run x net matrix as CSV here")
    parser.add_argument("--jobs", type=positive_int, default=os.cpu_count() or 1,
                        help="parallel processes for several runs/nets")
    return parser


def curves_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="evaluate.py curves", description=COMMANDS["curves"].help)
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--out", required=True, help="PNG path")
    parser.add_argument("--window", type=positive_int, default=1, help="moving-average window")
    return parser


def main(argv: list[str] | None = None) -> int:
    return dispatch("evaluate.py", COMMANDS, argv, default="episodes", description=__doc__,
                    default_takes_words=True)


def curves_main(argv: list[str]) -> int:
    from urbandrive.agents.curves import plot_curves

    args = curves_parser().parse_args(argv)
    groups = plot_curves(args.runs, args.out, args.window)
    print(f"wrote {args.out}: " + ", ".join(f"{k} ({n} runs)" for k, n in groups.items()))
    return 0


def episodes_main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    jobs = _jobs(args)
    if args.video and len(jobs) > 1:
        raise ConfigError("--video records one run on one net; give a single run and net")
    results = _run_jobs(jobs, args)
    return _report(results, args)


def benchmark_main(argv: list[str]) -> int:
    from urbandrive.agents.benchmark import run_benchmark, training_town
    from urbandrive.config import TRAFFIC_LEVELS, traffic_level

    parser = Parser(prog="evaluate.py benchmark", description=COMMANDS["benchmark"].help)
    parser.add_argument("subject", help="a run folder, or 'scripted' for the scripted driver")
    parser.add_argument("--out", required=True, help="folder for the cells and the table")
    parser.add_argument("--net", action="append",
                        help="towns (default: the training town and a new one)")
    parser.add_argument("--traffic", action="append", choices=list(TRAFFIC_LEVELS),
                        help="levels (default: all)")
    parser.add_argument("--episodes", type=positive_int, default=25, help="per cell")
    parser.add_argument("--seed", type=any_int, default=1000)
    args = parser.parse_args(argv)
    if args.subject != "scripted":
        RunDir(args.subject).load_config()  # a clear error for a folder that is no run
    levels = args.traffic or list(TRAFFIC_LEVELS)
    for level in levels:
        traffic_level(level)
    own = training_town(args.subject)
    towns = args.net or list(dict.fromkeys([own, "organic" if own != "organic" else "grid"]))
    run_benchmark(args.subject, towns, levels, args.episodes, args.seed, Path(args.out))
    return 0


COMMANDS = {
    "episodes": Subcommand("evaluate run folders, or --driver scripted, on nets", episodes_main),
    "benchmark": Subcommand("a NoCrash-style benchmark: success per town and traffic level"
                            " (empty, regular, dense), resumable cell by cell",
                            benchmark_main),
    "curves": Subcommand("learning curves from episodes.csv: return against episode, mean and"
                         " 95 % CI across seeds", curves_main),
}


def _jobs(args: argparse.Namespace) -> list[tuple[str, str | None]]:
    if args.pretrained:
        from urbandrive.pretrained import pretrained_run

        args.runs = [*args.runs, *(str(pretrained_run(name)) for name in args.pretrained)]
    if args.driver:
        if args.runs:
            raise ConfigError("give either run directories (or --pretrained) or --driver"
                              " scripted, not both")
        return [("scripted", net) for net in args.net or ["grid"]]
    if not args.runs:
        raise ConfigError("nothing to evaluate: give run directories or --driver scripted")
    for run in args.runs:  # clear errors for a folder that is no run or has no model
        RunDir(run).load_config()
        RunDir(run).model_path()
    return [(run, net) for run in args.runs for net in (args.net or [None])]


def _evaluate_job(job: tuple[str, str | None], args: argparse.Namespace):
    """(run or driver, net, records, None), or (..., None, the error's line) when this
    one pair fails: the other pairs of a batch are still evaluated and reported. A pair
    kept from an interrupted evaluation of the same model and settings is reused."""
    try:
        part = _part_path(job, args)
        result = _load_part(part) if part else None
        if result is None:
            result = _evaluate_pair(job, args)
            if part:
                _save_part(part, result)
        return (*result, None)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:  # SimError is one too
        return job[0], job[1], None, f"{type(exc).__name__}: {exc}"


def _parts_folder(args: argparse.Namespace) -> Path | None:
    """Where finished pairs wait for the report (None without --out, or with --video)."""
    if not args.out or args.video:
        return None
    out = Path(args.out)
    return out.with_name(out.name + ".parts")


def _part_path(job: tuple[str, str | None], args: argparse.Namespace) -> Path | None:
    """The pair's file, named by everything its records depend on."""
    folder = _parts_folder(args)
    if folder is None:
        return None
    name, net = job
    what = {"name": name, "net": net, "episodes": args.episodes, "seed": args.seed,
            "traffic": args.traffic, "metrics_version": METRICS_VERSION}
    if name == "scripted":
        what["config"] = Path(args.config).read_text() if args.config else None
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


def _evaluate_pair(job: tuple[str, str | None], args: argparse.Namespace):
    name, net = job
    if name == "scripted":
        overrides = load_yaml_config(args.config) if args.config else None
        records = evaluate_scripted(net, args.episodes, args.seed, overrides, args.video,
                                    args.traffic)
    else:
        records = evaluate_run(name, net, args.episodes, args.seed, args.video, args.traffic,
                               args.trust_pickles)
        net = net or RunDir(name).load_config()["env"]["net"]
    return name, net, records


def _run_jobs(jobs, args):
    if len(jobs) == 1 or args.jobs <= 1:
        return [_evaluate_job(job, args) for job in jobs]
    context = get_context("forkserver")
    with ProcessPoolExecutor(max_workers=min(args.jobs, len(jobs)), mp_context=context,
                             max_tasks_per_child=1, initializer=worker_process_setup) as pool:
        return list(pool.map(_evaluate_job, jobs, [args] * len(jobs)))


def _report(results, args: argparse.Namespace) -> int:
    """Print and write every pair that worked; name each that failed (exit code 1)."""
    failed = [(name, net, error) for name, net, records, error in results if error]
    results = [(name, net, records) for name, net, records, error in results if not error]
    report, rows = {}, []
    for name, net, records in results:
        summary = summarize(records)
        report.setdefault(name, {})[net] = {"summary": summary,
                                            "episodes": [r.as_row() for r in records]}
        rows.append(summary_row(name, net, summary))
        print(f"== {name} on {net}\n{format_summary(summary)}\n")
    if len(rows) > 1:
        print(_matrix(rows))
    if args.out:
        atomic_write_text(Path(args.out), json.dumps(report, indent=2))
        print(f"wrote {args.out}")
        parts = _parts_folder(args)
        if parts and not failed:  # kept while a pair still has to be redone
            shutil.rmtree(parts, ignore_errors=True)
    if args.csv and rows:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(Path(args.csv), buffer.getvalue())
        print(f"wrote {args.csv}")
    for name, net, error in failed:
        print(f"failed: {name} on {net}: {error}", file=sys.stderr)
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


if __name__ == "__main__":
    sys.exit(run_cli(main))
