"""The pipeline's results (``python train.py``, seeds 0-2), from the repo root:

    python scripts/pipeline_runs.py reevaluate   # evaluate the three agents again
    python scripts/pipeline_runs.py summarize    # summary.json + table.md

``reevaluate`` evaluates the runs as the pipeline does (20 episodes, seeds 1000-1019),
after a change of the metrics, and rewrites each run's eval.json, keeping the
per-episode records in results/pipeline/. ``summarize`` collects the runs' results
(``runs/sac_latent_grid_s{0,1,2}``, with the pipelines' logs ``results/pipeline/seed{N}.log``)
into results/pipeline/summary.json and the table table.md.
"""

import argparse
import json
import re
import shutil
from pathlib import Path

import numpy as np

from urbandrive.agents.evaluation import evaluate_run
from urbandrive.cli import Parser
from urbandrive.io import atomic_write_text
from urbandrive.metrics import summarize

HERE = Path("results/pipeline")
SEEDS = (0, 1, 2)


def reevaluate() -> None:
    """Each run's eval.json again, with the per-episode records beside it."""
    for seed in SEEDS:
        run = Path("runs") / f"sac_latent_grid_s{seed}"
        records = evaluate_run(run, None, 20, 1000)
        summary = summarize(records)
        atomic_write_text(run / "eval.json", json.dumps(summary, indent=2))
        atomic_write_text(HERE / f"eval_s{seed}_episodes.json",
                          json.dumps([r.as_row() for r in records], indent=2))
        print(f"seed {seed}: success {summary['success_rate'] * 100:.0f} %,"
              f" road covered {summary['road_covered_mean']:.0f} m per episode")



def summarize_runs() -> None:
    """summary.json and table.md from the three runs' files (also printed)."""
    rows = []
    for seed in SEEDS:
        run = Path("runs") / f"sac_latent_grid_s{seed}"
        summary = json.loads((run / "eval.json").read_text())
        shutil.copy(run / "eval.json", HERE / f"eval_s{seed}.json")
        shutil.copy(run / "episodes.csv", HERE / f"episodes_s{seed}.csv")
        log = (HERE / f"seed{seed}.log").read_text()
        total = float(re.search(r"total (\d+) s", log).group(1))
        state = json.loads((run / "state.json").read_text())
        rows.append({"seed": seed, "success_rate": summary["success_rate"],
                     "return_mean": summary["return_mean"],
                     "distance_mean": summary["distance_mean"],
                     "mean_speed_kmh": summary["mean_speed"] * 3.6,
                     "infractions_per_km": summary["infractions_per_km"],
                     "agent_wall_time_s": state["wall_time"], "pipeline_total_s": total,
                     "reused_frames_and_vae": "reusing VAE" in log})
    (HERE / "summary.json").write_text(json.dumps(rows, indent=2))
    lines = ["| seed | success (20 episodes) | return | distance [m] | speed [km/h] |"
             " SAC training [s] | whole command [s] |", "|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        note = " (frames and VAE reused)" if r["reused_frames_and_vae"] else ""
        lines.append(f"| {r['seed']} | {r['success_rate'] * 100:.0f} % | {r['return_mean']:.0f} |"
                     f" {r['distance_mean']:.0f} | {r['mean_speed_kmh']:.1f} |"
                     f" {r['agent_wall_time_s']:.0f} | {r['pipeline_total_s']:.0f}{note} |")
    rates = np.array([r["success_rate"] for r in rows])
    lines += ["", f"mean success {rates.mean() * 100:.0f} % (min {rates.min() * 100:.0f} %)"]
    (HERE / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python scripts/pipeline_runs.py",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("step", choices=["reevaluate", "summarize"])
    args = parser.parse_args(argv)
    (reevaluate if args.step == "reevaluate" else summarize_runs)()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
