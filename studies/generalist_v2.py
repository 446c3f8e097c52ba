"""The generalist's second approach: the camera student against the number of training
towns (``studies/generalist_v2.yml``, which fixes every choice; read it first).

    python studies/generalist_v2.py run [--arms towns_64 ...] [--seeds 0 ...]
    python studies/generalist_v2.py validate [--arms ...] [--seeds ...]
    python studies/generalist_v2.py report

``run`` trains each chosen (arm, seed) by DAgger (``train.py agent``; a stopped run
resumes from its last iteration) and evaluates it on the held-out groups
(``evaluate.py``; resumes from its ``.parts`` folder). Two processes on the 2 cores:
give them different ``--arms`` or ``--seeds`` (a run another process holds is skipped,
by a lock file in the run folder). Raw output, per run, in
``results/generalist_v2/raw/<arm>_s<seed>/``: ``eval.json`` (held out), ``imitation.csv``
(DAgger's log with its wall time), ``config.yml`` and ``validation.json``. ``run``
validates each run as soon as it is trained, before the held-out evaluation, so that its
figures outlive its run folder; ``validate`` does it for runs trained before that.
``report`` writes ``groups.md`` and ``groups.json`` from those files and
the references' (``urbandrive/study/groups.py``'s group summary: each town weighs the
same, mean over seeds with a 95 % CI).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from urbandrive.io import atomic_write_text  # noqa: E402
from urbandrive.study.groups import ALL, group_labels, group_summary, run_towns  # noqa: E402
from urbandrive.towns import parse_towns  # noqa: E402

SPEC = ROOT / "studies/generalist_v2.yml"
TARGET = 0.9  # the held-out success target, on every town


def load_spec() -> dict[str, Any]:
    spec = yaml.safe_load(SPEC.read_text())
    spec["groups"] = group_labels(spec["eval_groups"])
    spec["groups"][ALL] = [t for towns in spec["groups"].values() for t in towns]
    return spec


def arm_towns(spec: dict[str, Any], arm: str) -> list[str]:
    """An arm's training towns: its list, or its mapping's ``towns``."""
    value = spec["arms"][arm]
    return list(value["towns"] if isinstance(value, dict) else value)


def arm_policy(spec: dict[str, Any], arm: str) -> str:
    """The kept privileged policy of an arm: its mapping's ``policy``, else the study's."""
    value = spec["arms"][arm]
    return value.get("policy", spec["policy"]) if isinstance(value, dict) else spec["policy"]


def run_name(arm: str, seed: int) -> str:
    return f"{arm}_s{seed}"


def held_out_towns(spec: dict[str, Any]) -> list[str]:
    return [town.label for towns in spec["eval_groups"].values() for name in towns
            for town in parse_towns(name)]


def train(spec: dict[str, Any], arm: str, seed: int) -> Path:
    """DAgger for one run, or its resumption; the run folder."""
    run = ROOT / spec["out"] / run_name(arm, seed)
    if (run / "final.zip").is_file():
        return run
    if (run / "config.yml").is_file():
        subprocess.run([sys.executable, "train.py", "agent", "--resume", str(run)], cwd=ROOT,
                       check=True)
        return run
    run.parent.mkdir(parents=True, exist_ok=True)
    config = yaml.safe_load((ROOT / spec["config"]).read_text())
    config["net"] = arm_towns(spec, arm)
    arm_config = run.parent / f"{run.name}.config.yml"
    atomic_write_text(arm_config, yaml.safe_dump(config, sort_keys=False))
    subprocess.run([sys.executable, "train.py", "agent", *spec["train_flags"], "--seed",
                    str(seed), "--imitate-policy", str(ROOT / arm_policy(spec, arm)), "--config",
                    str(arm_config), "--out", str(run)], cwd=ROOT, check=True)
    return run


def evaluate(run: Path, towns: list[str], episodes: int, seed: int, out: Path) -> None:
    if out.is_file():
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    nets = [word for town in towns for word in ("--net", town)]
    subprocess.run([sys.executable, "evaluate.py", str(run), *nets, "--episodes",
                    str(episodes), "--seed", str(seed), "--jobs", "2", "--out", str(out)],
                   cwd=ROOT, check=True)


def archive(spec: dict[str, Any], run: Path) -> None:
    raw = ROOT / spec["results"] / "raw" / run.name
    raw.mkdir(parents=True, exist_ok=True)
    for name in ("imitation.csv", "config.yml"):
        shutil.copyfile(run / name, raw / name)


class Lock:
    """A run held by one process: ``<run>.lock`` beside the run folder, with its pid."""

    def __init__(self, run: Path) -> None:
        self.path = run.parent / f"{run.name}.lock"

    def __enter__(self) -> bool:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            descriptor = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pid = int(self.path.read_text() or 0)
            if pid and _alive(pid):
                return False
            self.path.unlink()  # a stale lock of a process that died
            return self.__enter__()
        os.write(descriptor, str(os.getpid()).encode())
        os.close(descriptor)
        self.held = True
        return True

    def __exit__(self, *_exc) -> None:
        if getattr(self, "held", False):
            self.path.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def chosen(spec: dict[str, Any], args: argparse.Namespace) -> list[tuple[str, int]]:
    arms = args.arms or list(spec["arms"])
    unknown = sorted(set(arms) - set(spec["arms"]))
    if unknown:
        raise SystemExit(f"unknown arms {unknown}; the study's are {list(spec['arms'])}")
    seeds = args.seeds if args.seeds is not None else spec["seeds"]
    return [(arm, seed) for seed in seeds for arm in arms]


def run_all(spec: dict[str, Any], args: argparse.Namespace) -> None:
    towns = held_out_towns(spec)
    for arm, seed in chosen(spec, args):
        run = ROOT / spec["out"] / run_name(arm, seed)
        eval_file = ROOT / spec["results"] / "raw" / run.name / "eval.json"
        if eval_file.is_file():
            continue
        with Lock(run) as held:
            if not held:
                print(f"skip {run.name}: another process holds it", flush=True)
                continue
            print(f"train {run.name}", flush=True)
            train(spec, arm, seed)
            archive(spec, run)
            print(f"validate {run.name}", flush=True)
            validate(spec, run)
            print(f"evaluate {run.name}", flush=True)
            evaluate(run, towns, spec["eval_episodes"], spec["eval_seed"], eval_file)


def validate(spec: dict[str, Any], run: Path) -> None:
    """The run's validation figures (the ship rule's), beside its held-out ones."""
    towns = [t.label for name in spec["validation_nets"] for t in parse_towns(name)]
    out = ROOT / spec["results"] / "raw" / run.name / "validation.json"
    evaluate(run, towns, spec["validation_episodes"], spec["eval_seed"], out)


def validate_all(spec: dict[str, Any], args: argparse.Namespace) -> None:
    for arm, seed in chosen(spec, args):
        run = ROOT / spec["out"] / run_name(arm, seed)
        if (run / "final.zip").is_file():
            validate(spec, run)


def training_time(raw: Path) -> float | None:
    """DAgger's wall time [s] (collection and fitting; the log's last row)."""
    log = raw / "imitation.csv"
    if not log.is_file():
        return None
    rows = list(csv.DictReader(log.open()))
    return float(rows[-1]["wall_time"]) if rows else None


def report(spec: dict[str, Any]) -> str:
    results = ROOT / spec["results"]
    groups = spec["groups"]
    rows = []
    for arm in spec["arms"]:
        pool = arm_towns(spec, arm)
        raws = [results / "raw" / run_name(arm, s) for s in spec["seeds"]]
        done = [raw for raw in raws if (raw / "eval.json").is_file()]
        if not done:
            continue
        evaluations = [run_towns(raw) for raw in done]
        rows.append({"arm": arm, "training": pool,
                     "towns": sum(len(parse_towns(t)) for t in pool),
                     "seeds": [int(raw.name.rsplit("_s", 1)[1]) for raw in done],
                     "train_s": [training_time(raw) for raw in done],
                     "groups": {name: group_summary(evaluations, labels)
                                for name, labels in groups.items()}})
    for name, files in spec["references"].items():
        evaluations = [run_towns((ROOT / f).parent, Path(f).name) for f in files]
        rows.append({"arm": name, "training": "reference", "towns": None,
                     "seeds": list(range(len(files))), "train_s": [],
                     "groups": {g: group_summary(evaluations, labels)
                                for g, labels in groups.items()}})
    text = markdown(rows, groups, spec)
    atomic_write_text(results / "groups.md", text)
    atomic_write_text(results / "groups.json", json.dumps(rows, indent=2))
    return text


def _percent(summary: dict[str, Any]) -> str:
    mean, half = summary["success"], summary["ci95"]
    if mean != mean:
        return "-"
    return f"{mean * 100:.0f} %" + (f" ± {half * 100:.0f}" if half == half else "")


def markdown(rows: list[dict[str, Any]], groups: dict[str, list[str]],
             spec: dict[str, Any]) -> str:
    names = list(groups)
    lines = [f"Held-out success ({spec['eval_episodes']} episodes per town and seed for the"
             " arms, 20 for the references; each town weighs the same; mean over seeds"
             " ± 95 % CI). DAgger's wall time per seed [min], collection and fitting.", "",
             "| arm | training towns | seeds | DAgger [min] | " + " | ".join(
                 f"{n} ({len(groups[n])} towns)" for n in names) + " | towns at 90 % |",
             "|---|---|---|---|" + "---|" * len(names) + "---|"]
    for row in rows:
        minutes = ", ".join(f"{s / 60:.0f}" for s in row["train_s"] if s) or "-"
        every = row["groups"][ALL]
        worst_ok = ("-" if every["worst_town"] is None else
                    "all" if every["worst_town"]["success"] >= TARGET else "no")
        cells = [_percent(row["groups"][n]) for n in names]
        lines.append(f"| {row['arm']} | {row['towns'] or row['training']} |"
                     f" {len(row['seeds'])} | {minutes} | " + " | ".join(cells)
                     + f" | {worst_ok} |")
    lines += ["", "Per seed, all held-out towns, the worst town, and the infractions per km"
              " that end episodes:", "",
              "| arm | success per seed | worst town | infractions per km |",
              "|---|---|---|---|"]
    for row in rows:
        every = row["groups"][ALL]
        seeds = ", ".join("-" if v is None else f"{v * 100:.0f}" for v in every["per_seed"])
        worst = every["worst_town"]
        kinds = ", ".join(f"{k} {v:.2f}" for k, v in every["infractions_per_km"].items()
                          if v > 0) or "none"
        lines.append(f"| {row['arm']} | {seeds} % | {worst['town']}"
                     f" ({worst['success'] * 100:.0f} %) | {kinds} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=["run", "validate", "report"])
    parser.add_argument("--arms", nargs="+")
    parser.add_argument("--seeds", nargs="+", type=int)
    args = parser.parse_args()
    spec = load_spec()
    try:
        if args.action == "run":
            run_all(spec, args)
        elif args.action == "validate":
            validate_all(spec, args)
    except subprocess.CalledProcessError as failed:  # the child said why, above
        raise SystemExit(f"stopped: {' '.join(failed.cmd[1:4])} ... exited with"
                         f" {failed.returncode}") from None
    print(report(spec), end="")


if __name__ == "__main__":
    main()
