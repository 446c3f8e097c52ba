"""What drawing traffic lights costs a camera step: one env and one driven trajectory,
the signals drawn on every other step and left out (``signals_near`` answering none) on
the others, so that both halves see the same machine load and the same places.

    python benchmarks/signal_cost.py [NET.net.xml] --traffic 50 --out FILE.json

Without a net it measures the procedural grid of seed 1 with lights at every junction of
three or more streets (:data:`LIGHTS_TOWN`).
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from urbandrive.cli import Parser, non_negative_int, positive_int, run_cli
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text
from urbandrive.render.signals import NO_SIGNALS

LIGHTS_TOWN = (1, {"traffic_lights": 1.0, "layouts": ["grid"]})  # generate_town's seed, ranges


def paired_step_us(net: str, traffic: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """[us] each env.step of the scripted driver (camera observation): the steps with the
    signals drawn, and the steps between them without."""
    env = LaneFollowEnv(net=net, traffic={"vehicles": traffic})
    drawn = env.signals_near
    skipped = lambda reach, behind=0.0: NO_SIGNALS  # noqa: E731  this measurement's switch
    times: tuple[list[float], list[float]] = ([], [])
    try:
        env.reset(seed=0)
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        for step in range(steps):
            env.signals_near = drawn if step % 2 == 0 else skipped
            action = driver.act()
            start = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            times[step % 2].append(time.perf_counter() - start)
            if terminated or truncated:
                env.reset()
                driver.reset()
    finally:
        env.close()
    return np.array(times[0]) * 1e6, np.array(times[1]) * 1e6


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python benchmarks/signal_cost.py", description=__doc__)
    parser.add_argument("net", nargs="?", help="a .net.xml (default: LIGHTS_TOWN)")
    parser.add_argument("--traffic", type=non_negative_int, default=50)
    parser.add_argument("--steps", type=positive_int, default=6000)
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    net, name = args.net, args.net
    if net is None:
        from urbandrive.netgen import generate_town

        net, name = str(generate_town(*LIGHTS_TOWN)), f"procedural {LIGHTS_TOWN}"
    with_, without = paired_step_us(net, args.traffic, args.steps)
    result = {"net": name, "traffic": args.traffic, "steps": args.steps,
              "with_mean_us": float(with_.mean()), "without_mean_us": float(without.mean()),
              "with_median_us": float(np.median(with_)),
              "without_median_us": float(np.median(without)),
              "overhead_mean": float(with_.mean() / without.mean() - 1),
              "overhead_median": float(np.median(with_) / np.median(without) - 1)}
    print(json.dumps(result, indent=2))
    if args.out:
        atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
