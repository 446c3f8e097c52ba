"""How often the seam rule (urbandrive.envs.lane_follow: a footprint with its four corners on
the road, whose part off it is nowhere SEAM_WIDTH wide, is on the road) changes an
off-road verdict.

    python scripts/seam_check.py [--episodes 10] [--out results/conformance/seams.json]

Drives the bundled towns with a noisy, drifting scripted driver (stronger noise and
drift than frame collection's, so that it leaves the road often) and counts, per town,
the steps whose footprint the drivable area does not contain and the seam rule keeps
on the road (each would have ended its episode off_road under metrics versions 3 and 4).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from urbandrive.agents.evaluation import episodes_with_policy
from urbandrive.drivers import DriverOptions, ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text
from urbandrive.sim.network import bundled_towns

NOISY = DriverOptions(steer_noise=0.08, drift_rate=0.15, speed_range=(4.0, 9.0))


class SeamCounter:
    """Wraps an env's seam test and counts the verdicts it turns."""

    def __init__(self, env: LaneFollowEnv) -> None:
        self.turned, self.steps = 0, 0
        original = env._on_a_seam

        def counted(footprint):
            on_seam = original(footprint)
            self.turned += on_seam
            return on_seam

        env._on_a_seam = counted


def noisy_driver(town: str, episodes: int) -> dict:
    env = LaneFollowEnv(net=town, observation="kinematics")
    counter = SeamCounter(env)
    driver = ScriptedDriver(env, np.random.default_rng(0), NOISY)
    records = episodes_with_policy(env, lambda _obs: driver.act(), episodes, 1000,
                                   driver=driver)
    return {"steps": int(sum(r.length for r in records)), "seam_verdicts": counter.turned,
            "off_road": sum(r.reason == "off_road" for r in records)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--out", default="results/conformance/seams.json")
    args = parser.parse_args()
    rows = {town: noisy_driver(town, args.episodes) for town in bundled_towns()}
    for town, row in rows.items():
        print(town, row, flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    driver = "noisy scripted (steer_noise 0.08, drift_rate 0.15, speed 4-9 m/s)"
    atomic_write_text(args.out, json.dumps({"driver": driver, "episodes": args.episodes,
                                            "towns": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
