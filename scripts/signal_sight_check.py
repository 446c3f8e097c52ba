"""Whether the affordances show what the scripted driver brakes for: the driver drives
each net with a route among ``VEHICLES`` vehicles (seeds 1000+). At each step where it
slows for a light that says stop (``hazard_limits["signal"]`` finite), the check reads
whether the ``signal_red`` / ``signal_amber`` affordance says stop too; where it slows
for a vehicle ahead (``hazard_limits["follow"]`` below its speed), whether the
``lead_gap`` affordance shows one. A student that learns its braking from these labels
cannot brake for what its inputs do not show.

    python scripts/signal_sight_check.py --out results/traffic_ship_rb/signal_sight.json
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from urbandrive.affordances import RANGE, affordances
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text

NETS = ("lights", "bologna_acosta")  # light-controlled, none held out
VEHICLES = 30


def check(net: str, episodes: int, steps: int) -> dict:
    env = LaneFollowEnv(net=net, observation="kinematics", route={"enabled": True},
                        traffic={"vehicles": VEHICLES})
    braking = shown = following = lead_shown = 0
    unseen_on_junction_lane = lead_unseen_on_junction_lane = 0
    try:
        for episode in range(episodes):
            env.reset(seed=1000 + episode)
            driver = ScriptedDriver(env, np.random.default_rng(episode))
            driver.reset()
            for _ in range(steps):
                action = driver.act()
                if driver.hazard_limits["signal"] < math.inf:
                    braking += 1
                    found = affordances(env)
                    if found["signal_red"] or found["signal_amber"]:
                        shown += 1
                    elif env.lane.internal:
                        unseen_on_junction_lane += 1
                if driver.hazard_limits["follow"] < env.ego.speed:
                    following += 1
                    if affordances(env)["lead_gap"] < RANGE:
                        lead_shown += 1
                    elif env.lane.internal:
                        lead_unseen_on_junction_lane += 1
                *_, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    break
    finally:
        env.close()
    return {"net": net, "braking_steps": braking, "shown": shown,
            "share_shown": shown / braking if braking else math.nan,
            "unseen_on_a_junction_lane": unseen_on_junction_lane,
            "following_steps": following, "lead_shown": lead_shown,
            "share_lead_shown": lead_shown / following if following else math.nan,
            "lead_unseen_on_a_junction_lane": lead_unseen_on_junction_lane}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--steps", type=int, default=1000)
    args = parser.parse_args()
    rows = []
    for net in NETS:
        rows.append(check(net, args.episodes, args.steps))
        print(json.dumps(rows[-1]), flush=True)
    atomic_write_text(args.out, json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
