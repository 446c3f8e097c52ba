"""Time the pipeline as a new user runs it: ``python train.py`` in a fresh clone.

    python benchmarks/pipeline_timing.py --seeds 0 1 2 --repeat 2 \\
        --out results/bench/pipeline.json

For each seed, clones the repository's committed HEAD into a temporary folder and runs
``python train.py pipeline --seed N`` there with this interpreter (the install is not
timed), ``--repeat`` times, each in a fresh clone. Records the wall time of the whole
command and of each step (from the pipeline's last line), the evaluation's success rate,
and fingerprints of the VAE's and the agent's weights (sha256 over the tensors, so that
file timestamps do not count), to show whether a seed gives the same VAE and agent run
to run. Run it with nothing else running. The command's output goes to
``<out folder>/pipeline_logs/seed<N>_<k>.log``, a table of the runs to ``<out>.md``.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import torch

from urbandrive.cli import Parser, any_int, positive_int
from urbandrive.io import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]  # the repository root


def tensor_fingerprint(tensors: dict[str, torch.Tensor]) -> str:
    """sha256 over the names, shapes and bytes of the tensors, in name order."""
    digest = hashlib.sha256()
    for name in sorted(tensors):
        value = tensors[name]
        if not isinstance(value, torch.Tensor):
            continue
        digest.update(name.encode())
        digest.update(str(tuple(value.shape)).encode())
        digest.update(value.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def vae_fingerprint(path: Path) -> str:
    """The VAE checkpoint's weights (its metadata holds training times, which vary)."""
    return tensor_fingerprint(torch.load(path, map_location="cpu",
                                         weights_only=True)["state_dict"])


def agent_fingerprint(path: Path) -> str:
    """The policy's weights in an SB3 model zip (``policy.pth``)."""
    with zipfile.ZipFile(path) as archive:
        state = torch.load(io.BytesIO(archive.read("policy.pth")), map_location="cpu",
                           weights_only=True)
    return tensor_fingerprint(state)


def step_times(log: str) -> dict[str, float]:
    """The pipeline's own step times, from its line 'total N s (collect N s, ...)'."""
    match = re.search(r"total (\d+) s \((.*)\)", log)
    if not match:
        return {}
    steps = {name: float(seconds) for name, seconds in
             re.findall(r"(\w+) (\d+) s", match.group(2))}
    return {"total": float(match.group(1)), **steps}


def run_once(seed: int, index: int, logs: Path, extra: list[str]) -> dict:
    """One fresh clone, one pipeline run."""
    with tempfile.TemporaryDirectory(prefix="urbandrive_clone_") as folder:
        clone = Path(folder) / "urbandrive"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        command = [sys.executable, "train.py", "pipeline", "--seed", str(seed), *extra]
        load = os.getloadavg()  # before: anything else running shows here
        start = time.perf_counter()
        result = subprocess.run(command, cwd=clone, capture_output=True, text=True)
        wall = time.perf_counter() - start
        log = result.stdout + result.stderr
        atomic_write_text(logs / f"seed{seed}_{index}.log", log)
        row = {"seed": seed, "repeat": index, "exit_code": result.returncode,
               "wall_s": round(wall, 1), "steps_s": step_times(log),
               "loadavg_before": [round(x, 2) for x in load],
               "loadavg_after": [round(x, 2) for x in os.getloadavg()],
               "commit": _git(clone, "rev-parse", "HEAD")}
        if result.returncode != 0:
            return row
        run = clone / "runs" / f"sac_latent_grid_s{seed}"
        summary = json.loads((run / "eval.json").read_text())
        state = json.loads((run / "state.json").read_text())
        row.update(success_rate=summary["success_rate"], episodes=state["episodes"],
                   competent_at=state.get("competent_at"),
                   vae_sha256=vae_fingerprint(clone / "models" / "vae_grid.pt"),
                   agent_sha256=agent_fingerprint(run / "final.zip"),
                   vae_epochs=len(_vae_history(clone / "models" / "vae_grid.history.csv")))
        return row


def _load(row: dict) -> str:
    before, after = row.get("loadavg_before"), row.get("loadavg_after")
    return f"{before[0]:.1f}, {after[0]:.1f}" if before and after else "-"


def _vae_history(path: Path) -> list[str]:
    return path.read_text().splitlines()[1:] if path.is_file() else []


def _git(folder: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=folder, capture_output=True, text=True,
                          check=True).stdout.strip()


def table(rows: list[dict]) -> str:
    """Markdown: one line per run, and whether each repeat matched its seed's first run."""
    lines = ["| seed | run | whole command [s] | collect [s] | VAE [s] (epochs) | SAC [s]"
             " (competent at episode) | evaluation [s] | success (20 episodes) | same VAE"
             " / agent as run 1 | 1-min load before, after |", "|---" * 10 + "|"]
    first: dict[int, dict] = {}
    for row in rows:
        if row["exit_code"] != 0:
            lines.append(f"| {row['seed']} | {row['repeat'] + 1} | failed (exit"
                         f" {row['exit_code']}) | | | | | | | |")
            continue
        base = first.setdefault(row["seed"], row)
        same = "-" if base is row else "{} / {}".format(
            *("yes" if base[key] == row[key] else "no" for key in ("vae_sha256",
                                                                    "agent_sha256")))
        steps = row["steps_s"]
        lines.append(
            f"| {row['seed']} | {row['repeat'] + 1} | {row['wall_s']:.0f} |"
            f" {steps.get('collect', 0):.0f} | {steps.get('vae', 0):.0f} ({row['vae_epochs']})"
            f" | {steps.get('agent', 0):.0f} ({row['competent_at'] or 'not'}) |"
            f" {steps.get('evaluate', 0):.0f} | {row['success_rate'] * 100:.0f} % | {same} |"
            f" {_load(row)} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python benchmarks/pipeline_timing.py", description=__doc__,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", nargs="+", type=any_int, default=[0, 1, 2])
    parser.add_argument("--repeat", type=positive_int, default=1)
    parser.add_argument("--out", default="results/bench/pipeline.json")
    parser.add_argument("--table", action="store_true",
                        help="only rewrite <out>.md from <out> (the JSON)")
    parser.add_argument("--extra", nargs=argparse.REMAINDER, default=[],
                        help="further pipeline options, e.g. --extra --stop-at-success 0.9")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if args.table:
        atomic_write_text(out.with_suffix(".md"), table(json.loads(out.read_text())["runs"]))
        return 0
    logs = out.parent / "pipeline_logs"
    rows = []
    for seed in args.seeds:  # a seed given twice runs twice, like --repeat
        for _ in range(args.repeat):
            index = sum(row["seed"] == seed for row in rows)
            row = run_once(seed, index, logs, args.extra)
            rows.append(row)
            print(json.dumps(row), flush=True)
            atomic_write_text(out, json.dumps({"extra_options": args.extra, "runs": rows},
                                              indent=2))
            atomic_write_text(out.with_suffix(".md"), table(rows))
    return 0


if __name__ == "__main__":
    from urbandrive.cli import run_cli

    sys.exit(run_cli(main))
