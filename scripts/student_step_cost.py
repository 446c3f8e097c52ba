"""What a trained student costs per step, on one core: its deterministic action from one
observation (the policy alone, not the env's step), timed over real observations of one
of its towns (issue 40's target: at most 1 ms). Two ways: SB3's ``model.predict``, and
the evaluation's own path (:func:`urbandrive.agents.evaluation.deterministic_policy`,
which sets the modules' mode once instead of on every call).

    python scripts/student_step_cost.py RUN [RUN ...] --out results/.../step_cost.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from urbandrive.agents.evaluation import deterministic_policy, load_agent
from urbandrive.agents.run import RunDir
from urbandrive.envs.town_pool import make_lane_follow

WARMUP, TIMED = 50, 1000


def observations(config: dict, count: int) -> list:
    """``count`` observations of the run's env, driven by random actions from seed 0."""
    env = make_lane_follow(config)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    found = []
    while len(found) < count:
        found.append(obs)
        obs, _, terminated, truncated, _ = env.step(rng.uniform([-0.2, 0.0], [0.2, 1.0]))
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    return found


def timed(act, found: list) -> dict:
    """Median, mean and 95th percentile [ms] of ``act`` over ``found`` after a warm-up."""
    times = []
    with torch.no_grad():
        for index, obs in enumerate(found):
            began = time.perf_counter()
            act(obs)
            if index >= WARMUP:
                times.append(time.perf_counter() - began)
    return {"median_ms": round(1e3 * statistics.median(times), 3),
            "mean_ms": round(1e3 * statistics.fmean(times), 3),
            "p95_ms": round(1e3 * sorted(times)[int(0.95 * len(times))], 3),
            "steps": len(times)}


def step_cost(run: Path) -> dict:
    model, _ = load_agent(RunDir(run))
    config = RunDir(run).load_config().env
    config = {**config, "net": "grid"}
    found = observations(config, WARMUP + TIMED)
    predict = timed(lambda obs: model.predict(obs, deterministic=True), found)
    evaluation = timed(deterministic_policy(model), found)
    return {"run": str(run), "observation": config["observation"]["type"], **predict,
            "evaluation_path": evaluation}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = [step_cost(run) for run in args.runs]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"threads": 1, "what": "model.predict, one observation;"
                                    " evaluation_path: the evaluation's own",
                                    "runs": rows}, indent=1) + "\n")
    for row in rows:
        print(row)


if __name__ == "__main__":
    main()
