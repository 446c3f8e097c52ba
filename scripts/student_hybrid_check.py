"""Where a distilled student fails: its steering or its speed. The student drives
held-out towns three ways, with the scripted driver (its teacher) riding along:

- ``student``: the student's action, as ``evaluate.py`` drives it;
- ``student_steer``: the student steers, the teacher sets the throttle;
- ``student_throttle``: the teacher steers, the student sets the throttle.

Each step also records the teacher's label there, so the report gives, per mode, the
success rate, the failures by reason, and the student's steering and throttle errors
against the labels (RMSE over all steps, and over the last 3 s before each failure).

    python scripts/student_hybrid_check.py RUN_DIR --net procedural_1006 ... \\
        --episodes 10 --out results/privileged_student/ARM/hybrid.json
"""

from __future__ import annotations

import argparse
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np

from urbandrive.agents.evaluation import deterministic_policy, load_agent
from urbandrive.agents.imitation import EXPERT
from urbandrive.agents.run import RunDir
from urbandrive.config import overlay
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.town_pool import make_lane_follow
from urbandrive.io import atomic_write_text

MODES = ("student", "student_steer", "student_throttle")
LAST_STEPS = 30  # steps before a failure whose errors are reported apart [0.1 s each]
REPLAN_DISTANCE = 2.0  # [m] as ImitationSettings.replan_distance


def drive(run: Path, net: str, episodes: int, seed: int, mode: str) -> dict:
    config = RunDir(run).load_config()
    env = make_lane_follow(overlay(config["env"], {"net": net}, strict=False))
    model, _ = load_agent(RunDir(run), env)
    policy = deterministic_policy(model)
    driver = ScriptedDriver(env.unwrapped, np.random.default_rng(seed), EXPERT)
    reasons: Counter = Counter()
    errors, last_errors, speeds_at_failure = [], [], []
    successes = 0
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=seed + episode)
            driver.reset()
            episode_errors = []
            while True:
                label = driver.act()
                lane = env.unwrapped.lane
                if driver.distance_from_path() > REPLAN_DISTANCE and lane is not None \
                        and not lane.internal:
                    driver.reset()
                    label = driver.act()
                student = policy(obs)
                episode_errors.append(student - label)
                action = {"student": student,
                          "student_steer": np.array([student[0], label[1]], np.float32),
                          "student_throttle": np.array([label[0], student[1]], np.float32)
                          }[mode]
                obs, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
            errors.extend(episode_errors)
            if info.get("success"):
                successes += 1
            else:
                reasons[info.get("reason") or "time_limit"] += 1
                last_errors.extend(episode_errors[-LAST_STEPS:])
                speeds_at_failure.append(float(info["speed"]))
    finally:
        env.close()
    return {"net": net, "mode": mode, "episodes": episodes, "successes": successes,
            "reasons": dict(reasons), "errors": np.asarray(errors),
            "last_errors": np.asarray(last_errors).reshape(-1, 2),
            "speeds_at_failure": speeds_at_failure}


def _rmse(errors: np.ndarray) -> list[float]:
    return [round(float(math.sqrt(v)), 4) for v in (errors ** 2).mean(0)] if len(errors) \
        else [math.nan, math.nan]


def report(cells: list[dict]) -> dict:
    by_mode = {}
    for mode in MODES:
        mine = [c for c in cells if c["mode"] == mode]
        if not mine:
            continue
        reasons: Counter = Counter()
        for cell in mine:
            reasons.update(cell["reasons"])
        errors = np.concatenate([c["errors"] for c in mine])
        last = np.concatenate([c["last_errors"] for c in mine])
        by_mode[mode] = {
            "successes": sum(c["successes"] for c in mine),
            "episodes": sum(c["episodes"] for c in mine),
            "reasons": dict(reasons),
            "rmse_steer_throttle": _rmse(errors),
            "rmse_before_failure": _rmse(last),
            "per_net": {c["net"]: c["successes"] for c in mine},
            "speeds_at_failure": [round(v, 2) for c in mine for v in c["speeds_at_failure"]]}
    return by_mode


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--net", action="append", required=True)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--mode", action="append", choices=MODES)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    cells = []
    for mode in args.mode or MODES:
        for net in args.net:
            cells.append(drive(args.run, net, args.episodes, args.seed, mode))
            print(mode, net, cells[-1]["successes"], "/", args.episodes,
                  cells[-1]["reasons"], flush=True)
    result = {"run": str(args.run), "nets": args.net, "seed": args.seed,
              "modes": report(cells)}
    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    print(json.dumps(result["modes"], indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
