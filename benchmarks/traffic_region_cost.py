"""What the traffic region saves on a large town: the scripted driver on ``bad_hersfeld``
(15 x 11 km) with a route in the regular NoCrash level (vehicles and pedestrians), with
``traffic.radius`` 0 (the whole net) and 2,000 m (the default). Per setting: the vehicles
and persons asked for, the reset's wall time, and the median step time over ``--steps``
steps (the driver's own time left out), kinematics observation, seed 0.

    python benchmarks/traffic_region_cost.py [--steps 300] [--out results/bench/traffic_region.json]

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

TOWN = "bad_hersfeld"


def measure(radius: float, steps: int) -> dict:
    env = LaneFollowEnv(net=TOWN, observation="kinematics", route={"enabled": True},
                        traffic={**traffic_level("regular"), "radius": radius})
    try:
        began = time.perf_counter()
        env.reset(seed=0)
        reset = time.perf_counter() - began
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        times = []
        for _ in range(steps):
            action = driver.act()
            began = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            times.append(time.perf_counter() - began)
            if terminated or truncated:
                break
        return {"radius_m": radius, "vehicles": env.traffic.count,
                "pedestrians": env.pedestrians.count, "reset_s": round(reset, 2),
                "steps": len(times), "step_ms_median": round(1000 * float(np.median(times)), 3)}
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--out", type=Path, default=Path("results/bench/traffic_region.json"))
    args = parser.parse_args()
    load_before = os.getloadavg()
    rows = [measure(radius, args.steps) for radius in (2000.0, 0.0)]
    report = {"town": TOWN, "level": "regular", "rows": rows,
              "load_average_before": load_before, "load_average_after": os.getloadavg(),
              "machine": platform.processor() or platform.machine(),
              "cores": os.cpu_count()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, json.dumps(report, indent=1) + "\n")
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
