"""What the semantic pass and the affordances cost per camera step: the front camera's
frame, its semantic pass (urbandrive/render/semantic.py) and the affordances
(urbandrive/affordances.py), each timed alone at the same poses, beside the env step, with
the scripted driver on ``lights`` (signals everywhere) with and without traffic, 64 x 64
and 128 x 128 frames.

    python benchmarks/semantic_cost.py [--steps 1000] [--out results/semantic/cost.json]

The figures are wall times of one process; the machine's load average before and after
is recorded beside them (the parts are timed at the same poses, so their ratios hold
on a busy machine too).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from urbandrive.affordances import affordances
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text


def measure(vehicles: int, size: int, steps: int) -> dict:
    env = LaneFollowEnv(net="lights", traffic={"vehicles": vehicles}, route={"enabled": True},
                        observation={"camera": {"width": size, "height": size}})
    camera = env.observation_type
    times = {"step": 0.0, "frame": 0.0, "semantic": 0.0, "affordances": 0.0}
    try:
        env.reset(seed=0)
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        camera.semantic()  # the class raster is painted once per net: not a step's cost
        for _ in range(steps):
            action = driver.act()
            began = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            times["step"] += time.perf_counter() - began
            for name, call in (("frame", camera.observe), ("semantic", camera.semantic),
                               ("affordances", lambda: affordances(env))):
                began = time.perf_counter()
                call()
                times[name] += time.perf_counter() - began
            if terminated or truncated:
                env.reset()
                driver.reset()
    finally:
        env.close()
    return {"net": "lights", "vehicles": vehicles, "camera_px": size, "steps": steps,
            **{f"{name}_ms": round(1e3 * value / steps, 3) for name, value in times.items()}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=Path("results/semantic/cost.json"))
    args = parser.parse_args()
    before = os.getloadavg()[0]
    rows = [measure(vehicles, size, args.steps) for size in (64, 128) for vehicles in (0, 30)]
    result = {"machine": {"cpu": platform.processor() or platform.machine(),
                          "cores": os.cpu_count(),
                          "load_average_1min": [round(before, 2),
                                                round(os.getloadavg()[0], 2)]},
              "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    for row in rows:
        print(row)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
