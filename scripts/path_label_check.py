"""How well the privileged route path explains the scripted driver's steering: the
driver drives each net with a route (clean, seeds 1000+), and at each step the pure
pursuit steering computed from the ``route_path`` point where its pursuit aims is
compared with the driver's own label. A large error says the labels follow a path the
student does not see (docs/generalist.md). Both ``route.path_line`` settings.

    python scripts/path_label_check.py --out results/path_line/label_check.json
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text
from urbandrive.route import pursuit_lookahead

NETS = ("grid", "organic", "procedural_1000", "procedural_2000", "bologna_pasubio",
        "hamburg_tavf", "berlin_doerpfeldstr")  # procedural_2000: a roundabout


def pursuit_from_path(env: LaneFollowEnv) -> float:
    """The scripted driver's steering, were it aiming at the route path's point."""
    model = env.vehicle_model
    half_base = 0.5 * model.wheelbase
    lookahead = pursuit_lookahead(env.ego.speed)  # [m] from the rear axle
    forward, left = env.route_path(distances=(max(lookahead - half_base, 0.5),))[0]
    alpha = math.atan2(left, forward + half_base)
    wheel = math.atan2(2.0 * model.wheelbase * math.sin(alpha), lookahead)
    return float(np.clip(-wheel / model.max_steer, -1.0, 1.0))


def check(net: str, path_line: str, episodes: int, steps: int) -> dict:
    env = LaneFollowEnv(net=net, observation="kinematics",
                        route={"enabled": True, "path_line": path_line})
    errors = []
    for episode in range(episodes):
        env.reset(seed=1000 + episode)
        driver = ScriptedDriver(env, np.random.default_rng(episode))
        driver.reset()
        for _ in range(steps):
            action = driver.act()
            errors.append(float(action[0]) - pursuit_from_path(env))
            *_, terminated, truncated, _info = env.step(action)
            if terminated or truncated:
                break
    env.close()
    e = np.abs(np.array(errors))
    return {"net": net, "path_line": path_line, "steps": len(e),
            "steer_rmse": float(np.sqrt((e ** 2).mean())),
            "share_off_by_0.1": float((e > 0.1).mean()),
            "share_off_by_0.3": float((e > 0.3).mean())}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--steps", type=int, default=600)
    args = parser.parse_args()
    rows = []
    for net in NETS:
        for line in ("centre", "driving"):
            rows.append(check(net, line, args.episodes, args.steps))
            print(json.dumps(rows[-1]), flush=True)
    atomic_write_text(args.out, json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
