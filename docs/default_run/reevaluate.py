"""Evaluate the default run's three agents again, as the pipeline does (20 episodes,
seeds 1000-1019), after a change of the metrics; rewrites each run's eval.json and keeps
the per-episode records beside it. Then run summarize.py. From the repo root:

    python docs/default_run/reevaluate.py && python docs/default_run/summarize.py
"""

import json
from pathlib import Path

from urbandrive.agents.evaluation import evaluate_run
from urbandrive.io import atomic_write_text
from urbandrive.metrics import summarize

HERE = Path(__file__).resolve().parent
SEEDS = (0, 1, 2)


def main() -> None:
    for seed in SEEDS:
        run = Path("runs") / f"sac_latent_grid_s{seed}"
        records = evaluate_run(run, None, 20, 1000)
        summary = summarize(records)
        atomic_write_text(run / "eval.json", json.dumps(summary, indent=2))
        atomic_write_text(HERE / f"eval_s{seed}_episodes.json",
                          json.dumps([r.as_row() for r in records], indent=2))
        print(f"seed {seed}: success {summary['success_rate'] * 100:.0f} %,"
              f" road covered {summary['road_covered_mean']:.0f} m per episode")


if __name__ == "__main__":
    main()
