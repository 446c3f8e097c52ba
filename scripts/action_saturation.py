"""How saturated are the trained agents' steering actions?

    python scripts/action_saturation.py [--runs runs/study_paper] [--match TEXT]
        [--out FILE.json]

Loads every trained study run found in ``--runs`` (its ``final.zip``; the
run directories are not committed), drives 3 episodes of at most 60 steps on its
training town with deterministic actions (seeds 1000-1002, as evaluate.py), and
records the steering it commands: the mean, the mean magnitude, and the share of
steps at full lock (|steer| > 0.95), and whether the run is locked one way (|mean
steer| > 0.95: full lock to the same side throughout, unlike bang-bang steering
that alternates sides). Per agent it counts the runs locked one way. For latent runs
it also records the scale of the inputs: the mean magnitude of the latent means, and
of the speed input ([m/s], or as a fraction of the top speed for ``speed_fraction``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from urbandrive.agents.evaluation import load_agent
from urbandrive.agents.run import RunDir
from urbandrive.cli import Parser
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text

RUNS = Path("runs/study_paper")


def steering(run_path: Path, episodes: int = 3, steps: int = 60) -> dict:
    run = RunDir(run_path)
    config = run.load_config()
    env = LaneFollowEnv(config["env"])
    try:
        model, _ = load_agent(run, env)
        actions, reasons, observations = [], [], []
        for episode in range(episodes):
            obs, _ = env.reset(seed=1000 + episode)
            for _ in range(steps):
                action = model.predict(obs, deterministic=True)[0]
                actions.append(action)
                observations.append(np.asarray(obs, np.float64).ravel())
                obs, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
            reasons.append(info.get("reason") or "running")
    finally:
        env.close()
    steer = np.array(actions)[:, 0]
    row = {"run": run_path.name, "steps": len(steer), "steer_mean": float(steer.mean()),
           "steer_abs_mean": float(np.abs(steer).mean()),
           "full_lock_share": float((np.abs(steer) > 0.95).mean()),
           "locked_one_way": bool(abs(steer.mean()) > 0.95),
           "throttle_mean": float(np.array(actions)[:, 1].mean()), "ends": reasons}
    observation = config["env"].get("observation", {})
    if observation.get("type") == "latent":
        inputs = np.array(observations)
        extras = list(observation.get("latent_extras", []))
        speeds = [name for name in ("speed", "speed_fraction") if name in extras]
        latent_size = inputs.shape[1] - len(speeds) - 2 * ("action" in extras)
        row["latent_abs_mean"] = float(np.abs(inputs[:, :latent_size]).mean())
        for index, name in enumerate(speeds):  # [m/s], or a fraction of the top speed
            row[f"{name}_input_mean"] = float(inputs[:, latent_size + index].mean())
    return row


def main() -> None:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=Path, default=RUNS, help="a study's out folder")
    parser.add_argument("--match", default="", help="only runs whose name holds this")
    parser.add_argument("--out", default="results/paper/experiments/action_saturation.json")
    args = parser.parse_args()
    rows = [steering(path) for path in sorted(args.runs.glob("*"))
            if (path / "final.zip").is_file() and args.match in path.name]
    for row in rows:
        print(f"{row['run']:26s} |steer| {row['steer_abs_mean']:.2f}"
              f" full lock {row['full_lock_share'] * 100:3.0f} %  mean {row['steer_mean']:+.2f}"
              f"  ends {row['ends']}")
    agents: dict[str, dict[str, int]] = {}
    for row in rows:
        agent = row["run"].rsplit("_s", 1)[0]  # agent_town
        counts = agents.setdefault(agent, {"runs": 0, "locked_one_way": 0})
        counts["runs"] += 1
        counts["locked_one_way"] += row["locked_one_way"]
    for agent, counts in agents.items():
        print(f"{agent:26s} locked one way in {counts['locked_one_way']} of {counts['runs']}")
    atomic_write_text(args.out, json.dumps({"rows": rows, "agents": agents}, indent=2) + "\n")


if __name__ == "__main__":
    main()
