"""Collect the default run's results (python train.py, seeds 0-2) into summary.json and
the README table (table.md, also printed). Run from the repo root after the three
pipelines finished:

    python docs/default_run/summarize.py
"""

import json
import re
import shutil
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SEEDS = (0, 1, 2)


def main() -> None:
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

if __name__ == "__main__":
    main()
