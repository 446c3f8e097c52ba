"""The same toy study under the local runner and under Ray: are the results the same, and
what does Ray cost?

    python benchmarks/ray_overhead.py --out results/bench/ray_overhead.json

A toy study (SAC + VAE and DDPG + VAE, 2 seeds each, a few short episodes on ``grid``)
runs first with ``train.py study`` (2 runs at once), then with ``train.py study --ray``
(a Ray started on this machine, 2 CPUs) on the same frames and VAE, each from a fresh
``out``. Written: whether every archived ``episodes.csv`` row (but its wall-clock columns)
and every evaluation summary are the same; the wall time of both commands; Ray's start
(``ray.init`` of a local Ray, timed alone); and the overhead, the difference of the two
wall times, per study and as a share of the runs' wall time. Run it with nothing else
running.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from urbandrive.cli import positive_int
from urbandrive.io import atomic_write_text

CLOCK_COLUMNS = {"wall_time", "train_time"}  # differ run to run by nature
FAST = ["gradient_steps=20", "learning_starts=50", "buffer_size=2000", "batch_size=32"]


def toy_study(folder: Path, name: str, episodes: int, steps: int, net: str) -> Path:
    config = {
        "out": str(folder / name / "runs"), "results": str(folder / name / "results"),
        "frames": 500, "vae_options": {"epochs": 1, "lr": 1e-3}, "episodes": episodes,
        "checkpoint_every": 2, "eval_episodes": 2, "jobs": 2,
        "env": {"termination": {"max_episode_steps": steps},
                "observation": {"latent_extras": ["speed"]}},
        "agents": {"sac_vae": {"algo": "sac", "obs": "latent", "hyperparams": FAST},
                   "ddpg_vae": {"algo": "ddpg", "obs": "latent", "hyperparams": FAST}},
        "runs": [{"towns": [net], "agents": ["sac_vae", "ddpg_vae"], "seeds": [0, 1]}],
    }
    path = folder / f"{name}.yml"
    path.write_text(yaml.safe_dump(config))
    return path


def _study(path: Path, *extra: str) -> float:
    """Wall time [s] of ``train.py study --config path``; RuntimeError if it fails."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "urbandrive.cli.train", "study", "--config",
                           str(path), *extra], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"study {path} failed: {done.stdout[-2000:]} {done.stderr[-2000:]}")
    return time.perf_counter() - start


def archived(results: Path) -> dict[str, dict]:
    """Per run: its episode rows without the clock columns, and its evaluation summaries."""
    runs = {}
    for raw in sorted((results / "raw").iterdir()):
        with (raw / "episodes.csv").open(newline="") as handle:
            rows = [{k: v for k, v in row.items() if k not in CLOCK_COLUMNS}
                    for row in csv.DictReader(handle)]
        report = json.loads((raw / "eval.json").read_text())
        summaries = {Path(net).name: result["summary"] for per_net in report.values()
                     for net, result in per_net.items()}
        runs[raw.name] = {"rows": rows, "eval": summaries}
    return runs


def run_wall(results: Path) -> float:
    """The runs' own training wall time [s], summed (the last wall_time of each)."""
    total = 0.0
    for raw in (results / "raw").iterdir():
        with (raw / "episodes.csv").open(newline="") as handle:
            rows = list(csv.DictReader(handle))
        total += float(rows[-1]["wall_time"]) if rows else 0.0
    return total


def ray_start_seconds() -> float:
    """``ray.init`` of a local Ray with 2 CPUs, timed, then shut down."""
    code = ("import time, ray; t = time.perf_counter();"
            " ray.init(num_cpus=2, include_dashboard=False, configure_logging=False);"
            " print(time.perf_counter() - t); ray.shutdown()")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    return float(done.stdout.strip().splitlines()[-1])


def compare(folder: Path, episodes: int = 4, steps: int = 100, net: str = "grid") -> dict:
    """Run the toy study both ways in ``folder``; the measurements (see the docstring)."""
    local = toy_study(folder, "local", episodes, steps, net)
    on_ray = toy_study(folder, "ray", episodes, steps, net)
    local_out, ray_out = folder / "local" / "runs", folder / "ray" / "runs"
    # the frames and the VAE once, so both runners train on the same ones
    subprocess.run([sys.executable, "-m", "urbandrive.cli.train", "collect", "--net", net,
                    "--frames", "500", "--out", str(local_out / "frames.npz")],
                   capture_output=True, check=True)
    subprocess.run([sys.executable, "-m", "urbandrive.cli.train", "vae", "--data",
                    str(local_out / "frames.npz"), "--out", str(local_out / "vae.pt"),
                    "--epochs", "1", "--lr", "1e-3"], capture_output=True, check=True)
    ray_out.mkdir(parents=True)
    for name in ("frames.npz", "vae.pt"):
        shutil.copy2(local_out / name, ray_out / name)
    local_wall = _study(local)
    ray_wall = _study(on_ray, "--ray")
    a, b = archived(folder / "local" / "results"), archived(folder / "ray" / "results")
    same_rows = {run: a[run]["rows"] == b.get(run, {}).get("rows") for run in a}
    same_eval = {run: a[run]["eval"] == b.get(run, {}).get("eval") for run in a}
    runs_wall = run_wall(folder / "local" / "results")
    return {
        "runs": sorted(a), "episodes_per_run": episodes, "steps_per_episode": steps,
        "same_episode_rows": same_rows, "same_evaluation": same_eval,
        "identical": all(same_rows.values()) and all(same_eval.values()) and set(a) == set(b),
        "local_study_s": round(local_wall, 1), "ray_study_s": round(ray_wall, 1),
        "ray_start_s": round(ray_start_seconds(), 2),
        "overhead_s": round(ray_wall - local_wall, 1),
        "runs_training_wall_s": round(runs_wall, 1),
        "overhead_share_of_study": round((ray_wall - local_wall) / local_wall, 3),
        "cpus": os.cpu_count(),
    }


def markdown(result: dict) -> str:
    return "\n".join([
        "| runs | local study [s] | Ray study [s] | Ray start [s] | overhead [s] |"
        " overhead / local wall | same rows and evaluation |",
        "|---|---|---|---|---|---|---|",
        f"| {len(result['runs'])} x {result['episodes_per_run']} episodes of"
        f" {result['steps_per_episode']} steps | {result['local_study_s']} |"
        f" {result['ray_study_s']} | {result['ray_start_s']} | {result['overhead_s']} |"
        f" {result['overhead_share_of_study'] * 100:.0f} % |"
        f" {'yes' if result['identical'] else 'no'} |"]) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python benchmarks/ray_overhead.py",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=positive_int, default=6)
    parser.add_argument("--steps", type=positive_int, default=200)
    parser.add_argument("--out", default="results/bench/ray_overhead.json")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="ray-overhead-") as scratch:
        result = compare(Path(scratch), args.episodes, args.steps)
    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    atomic_write_text(Path(args.out).with_suffix(".md"), markdown(result))
    print(markdown(result))
    return 0 if result["identical"] else 1


if __name__ == "__main__":
    from urbandrive.cli import run_cli

    sys.exit(run_cli(main))
