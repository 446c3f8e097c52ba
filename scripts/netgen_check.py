"""Procedural towns on a sample of seeds: each is built (timed), checked as ``nets check``
does, and driven by the scripted driver until it has covered 1 km; every episode that
ends early is an infraction of the town or of the driver.

    python scripts/netgen_check.py --seeds 0 29 --out results/netgen/check.json
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from urbandrive.cli import Parser, any_int, positive_float, run_cli
from urbandrive.io import atomic_write_text
from urbandrive.netgen import RING_PREFIX

EPISODE_LIMIT = 20  # episodes per town at most, to reach the distance


def drive(net: str, metres: float) -> dict:
    """The scripted driver in ``net`` over seeded episodes until it covered ``metres``."""
    from urbandrive.drivers import ScriptedDriver
    from urbandrive.envs.lane_follow import LaneFollowEnv

    env = LaneFollowEnv(net=net, observation="kinematics")
    driver = ScriptedDriver(env)
    distance, endings, episodes = 0.0, [], 0
    ring_lanes: set[str] = set()  # lanes of generated roundabouts driven on
    try:
        while distance < metres and episodes < EPISODE_LIMIT:
            env.reset(seed=episodes)
            driver.reset()
            info, done = {}, False
            while not done:
                _, _, terminated, truncated, info = env.step(driver.act())
                done = terminated or truncated
                if info["lane_id"].startswith(RING_PREFIX):
                    ring_lanes.add(info["lane_id"])
            distance += info["distance"]
            episodes += 1
            if terminated:
                endings.append(info["reason"])
    finally:
        env.close()
    return {"distance_m": round(distance, 1), "episodes": episodes, "endings": endings,
            "ring_lanes_driven": len(ring_lanes)}


def check_seed(seed: int, metres: float) -> dict:
    from urbandrive.netgen import draw_spec, generate_town
    from urbandrive.nets import net_report
    from urbandrive.sim.network import load_network

    start = time.perf_counter()
    net = generate_town(seed)
    built = time.perf_counter() - start
    report = net_report(load_network(net))
    row = {"seed": seed, **asdict(draw_spec(seed)), "build_s": round(built, 2),
           "drivable_km": report.get("drivable_km"),
           "roundabouts": net.read_text().count("<roundabout "),
           "warnings": report.get("warnings", [])}
    row.update(drive(str(net), metres))
    row["ok"] = row["distance_m"] >= metres and not row["endings"]
    return row


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python scripts/netgen_check.py", description=__doc__)
    parser.add_argument("--seeds", nargs=2, type=any_int, default=[0, 29], metavar=("FIRST",
                        "LAST"))
    parser.add_argument("--metres", type=positive_float, default=1000.0)
    parser.add_argument("--out", help="JSON file for the rows")
    args = parser.parse_args(argv)
    rows = []
    for seed in range(args.seeds[0], args.seeds[1] + 1):
        row = check_seed(seed, args.metres)
        rows.append(row)
        print(f"seed {seed:3d} {row['layout']:7s} lanes {row['lanes']} built"
              f" {row['build_s']:5.1f} s  roundabouts {row['roundabouts']}"
              f"  drove {row['distance_m']:6.0f} m"
              f" {'ok' if row['ok'] else 'ENDED ' + ','.join(row['endings'])}", flush=True)
    summary = {"towns": len(rows), "ok": sum(r["ok"] for r in rows),
               "metres": args.metres,
               "build_s_median": float(np.median([r["build_s"] for r in rows])),
               "with_roundabouts": sum(r["roundabouts"] > 0 for r in rows),
               "driven_round_a_ring": sum(r["ring_lanes_driven"] > 0 for r in rows),
               "rows": rows}
    print(f"{summary['ok']} of {summary['towns']} towns driven {args.metres:.0f} m without"
          " an infraction")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.out, json.dumps(summary, indent=2) + "\n")
    return 0 if summary["ok"] == summary["towns"] else 1


if __name__ == "__main__":
    sys.exit(run_cli(main))
