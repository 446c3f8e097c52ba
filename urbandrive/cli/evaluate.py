"""``python evaluate.py``: run deterministic episodes headless and report metrics.

Until trained agents exist this evaluates the scripted driver (``--driver scripted``),
which is also the reference every agent is compared with.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from urbandrive.cli import run_cli
from urbandrive.config import load_yaml_config
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text
from urbandrive.metrics import EpisodeRecord, EpisodeTracker, format_summary, summarize


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="evaluate.py", description=__doc__)
    parser.add_argument("--driver", choices=["scripted"], default="scripted")
    parser.add_argument("--net", action="append", help="town name or net path; repeatable")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--config", help="YAML file of env overrides")
    parser.add_argument("--out", help="write eval.json here (a file path)")
    return parser


def evaluate_scripted(net: str, episodes: int, seed: int,
                      overrides: dict | None = None) -> list[EpisodeRecord]:
    """Episodes of the noise-free scripted driver; episode i uses seed ``seed + i``."""
    overrides = dict(overrides or {})
    overrides["observation"] = {**overrides.get("observation", {}), "type": "kinematics"}
    env = LaneFollowEnv(**{**overrides, "net": net})
    records, tracker = [], EpisodeTracker()
    try:
        for episode in range(episodes):
            env.reset(seed=seed + episode)
            driver = ScriptedDriver(env, np.random.default_rng(seed + episode))
            driver.reset()
            tracker.reset()
            record = None
            while record is None:
                _, reward, terminated, truncated, info = env.step(driver.act())
                record = tracker.update(reward, terminated, truncated, info)
            records.append(record)
    finally:
        env.close()
    return records


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {args.episodes}")
    overrides = load_yaml_config(args.config) if args.config else None
    results = {}
    for net in args.net or ["grid"]:
        records = evaluate_scripted(net, args.episodes, args.seed, overrides)
        summary = summarize(records)
        results[net] = {"summary": summary, "episodes": [r.as_row() for r in records]}
        print(f"== {args.driver} driver on {net}\n{format_summary(summary)}\n")
    if args.out:
        atomic_write_text(Path(args.out), json.dumps(results, indent=2))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
