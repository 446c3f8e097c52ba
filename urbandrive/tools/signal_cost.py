"""What drawing traffic lights costs a camera step: the same env, the same steps, with
the signals drawn and with them left out (``signals_near`` answering none).

    python -m urbandrive.tools.signal_cost NET.net.xml --traffic 50 --out FILE.json
"""

from __future__ import annotations

import json
import sys

import numpy as np

from urbandrive.cli import Parser, non_negative_int, positive_int, run_cli
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text
from urbandrive.render.signals import NO_SIGNALS
from urbandrive.tools.bench import timed_steps


def step_us(net: str, traffic: int, steps: int, draw: bool) -> float:
    """[us] mean env.step of the scripted driver, camera observation."""
    env = LaneFollowEnv(net=net, traffic={"vehicles": traffic})
    if not draw:
        env.signals_near = lambda reach, behind=0.0: NO_SIGNALS  # this measurement's switch
    try:
        env.reset(seed=0)
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        elapsed, _ = timed_steps(env, driver, steps)
    finally:
        env.close()
    return elapsed / steps * 1e6


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python -m urbandrive.tools.signal_cost", description=__doc__)
    parser.add_argument("net")
    parser.add_argument("--traffic", type=non_negative_int, default=50)
    parser.add_argument("--steps", type=positive_int, default=3000)
    parser.add_argument("--rounds", type=positive_int, default=3)
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    rows = {"with": [], "without": []}
    for _ in range(args.rounds):  # alternated, so that both see the same machine
        rows["without"].append(step_us(args.net, args.traffic, args.steps, False))
        rows["with"].append(step_us(args.net, args.traffic, args.steps, True))
    result = {"net": args.net, "traffic": args.traffic, "steps": args.steps, **rows,
              "overhead": float(np.median(rows["with"]) / np.median(rows["without"]) - 1)}
    print(json.dumps(result, indent=2))
    if args.out:
        atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
