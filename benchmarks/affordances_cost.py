"""What the per-frame affordances cost (urbandrive/affordances.py): the time of one
:func:`urbandrive.affordances.affordances` call beside the env step's, with the scripted
driver on ``lights`` with and without traffic.

    python benchmarks/affordances_cost.py [--steps 2000] [--out results/affordances/cost.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from urbandrive.affordances import affordances
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text


def measure(net: str, vehicles: int, steps: int, route: bool) -> dict:
    env = LaneFollowEnv(net=net, observation="kinematics", route={"enabled": route},
                        traffic={"vehicles": vehicles})
    try:
        env.reset(seed=0)
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        step_s = call_s = 0.0
        for _ in range(steps):
            action = driver.act()
            began = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            step_s += time.perf_counter() - began
            began = time.perf_counter()
            affordances(env)
            call_s += time.perf_counter() - began
            if terminated or truncated:
                env.reset()
                driver.reset()
    finally:
        env.close()
    return {"net": net, "vehicles": vehicles, "route": route, "steps": steps,
            "step_us": round(1e6 * step_s / steps, 1),
            "affordances_us": round(1e6 * call_s / steps, 1)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--out", type=Path, default=Path("results/affordances/cost.json"))
    args = parser.parse_args()
    rows = [measure("lights", vehicles, args.steps, route)
            for vehicles in (0, 30) for route in (False, True)]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, json.dumps(rows, indent=2) + "\n")
    for row in rows:
        print(row)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
