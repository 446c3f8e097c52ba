"""What pedestrians cost per env step: the scripted driver on ``arterial`` (the bundled
town with sidewalks and crossings) with a route, at each NoCrash-style level's vehicles,
with and without its pedestrians (config.PEDESTRIAN_LEVELS), for the kinematics and the
camera observations. Median step time (the driver's own time left out), same seeds, and
the share of the step spent in SUMO (moving the ego, SUMO's step, reading back), in the
checks and in the observation (``LaneFollowEnv.time_parts``).

    python benchmarks/pedestrian_cost.py [--steps 1500] [--out results/bench/pedestrian_cost.json]

The machine's load average before and after is recorded beside the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from urbandrive.config import traffic_level
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text


def measure(level: str, pedestrians: bool, observation: str, steps: int) -> dict:
    env = LaneFollowEnv(net="arterial", observation=observation, route={"enabled": True},
                        traffic=traffic_level(level, pedestrians))
    times = []
    parts = env.time_parts()  # seconds in SUMO (move, step, read back), checks, observe
    try:
        env.reset(seed=0)
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        for _ in range(steps):
            action = driver.act()
            began = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            times.append(time.perf_counter() - began)
            if terminated or truncated:
                env.reset()
                driver.reset()
        counts = {"vehicles": env.traffic.count, "pedestrians": env.pedestrians.count}
    finally:
        env.close()
    return {"net": "arterial", "level": level, "with_pedestrians": pedestrians,
            "observation": observation, "steps": steps, **counts,
            "median_step_ms": round(1e3 * float(np.median(times)), 3),
            "mean_step_ms": round(1e3 * float(np.mean(times)), 3),
            **{f"{part}_share": round(seconds / sum(times), 3)
               for part, seconds in parts.items()}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--out", default="results/bench/pedestrian_cost.json")
    args = parser.parse_args()
    load_before = os.getloadavg()
    rows = [measure(level, walkers, observation, args.steps)
            for observation in ("kinematics", "camera")
            for level in ("regular", "dense") for walkers in (False, True)]
    report = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "load_before": load_before, "load_after": os.getloadavg(), "rows": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(Path(args.out), json.dumps(report, indent=2))
    for row in rows:
        print(row)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
