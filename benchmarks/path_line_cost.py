"""What the driving line costs per step: the privileged students' observation (route,
its path, the near path, the affordances) with route.path_line centre and driving,
the scripted driver driving, on one core.

    python benchmarks/path_line_cost.py --out results/bench/path_line.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text

EXTRAS = ["command", "route_points", "route_path", "route_path_near", "affordances"]


def step_ms(net: str, path_line: str, steps: int) -> float:
    env = LaneFollowEnv(net=net, route={"enabled": True, "path_line": path_line},
                        observation={"type": "kinematics", "latent_extras": EXTRAS})
    env.reset(seed=0)
    driver = ScriptedDriver(env, np.random.default_rng(0))
    driver.reset()
    actions = []
    for _ in range(steps):  # the driver's actions, replayed below without its cost
        actions.append(driver.act())
        *_, terminated, truncated, _ = env.step(actions[-1])
        if terminated or truncated:
            break
    env.reset(seed=0)
    start = time.perf_counter()
    for action in actions:
        env.step(action)
    elapsed = time.perf_counter() - start
    env.close()
    return 1000.0 * elapsed / len(actions)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--steps", type=int, default=600)
    args = parser.parse_args()
    rows = [{"net": net, "path_line": line, "step_ms": step_ms(net, line, args.steps)}
            for net in ("grid", "bologna_pasubio") for line in ("centre", "driving")]
    atomic_write_text(args.out, json.dumps(rows, indent=2) + "\n")
    print(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
