"""How well a perceiving camera student (urbandrive.agents.perception) predicts the
privileged inputs it lacks, town by town: the scripted driver drives (steering noise
0.1, as DAgger's collection) with the student's env config on each net, and at every step
the student's prediction is compared with the simulator's value. Per town and input:
R² (1 - residual / variance, over that town's steps) and the RMSE in the policy's
standardised units; the lateral offset [m] and heading error [rad] also in their own.

    python scripts/perception_check.py RUN --out results/privileged_student/NAME/perception.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.preprocessing import preprocess_obs

from urbandrive.affordances import AFFORDANCES
from urbandrive.agents.evaluation import load_agent
from urbandrive.agents.perception import observation_slots, privileged_vector
from urbandrive.agents.run import RunDir
from urbandrive.drivers import DriverOptions, ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text
from urbandrive.route import NEAR_PATH_DISTANCES, PATH_DISTANCES

TRAINING = ("procedural_0", "procedural_1")
HELD_OUT = ("grid", "lights", "curvy", "arterial", "organic", "procedural_1000",
            "procedural_1001", "procedural_1002", "procedural_1003", "procedural_1004",
            "wildau", "bad_hersfeld", "berlin_doerpfeldstr", "bologna_acosta",
            "bologna_pasubio", "hamburg_tavf")
NOISE = 0.1


def input_names(privileged: list[str], route_points: int) -> list[str]:
    """A name for each value of the privileged vector."""
    names = []
    per_block = {"pose": ["lateral_offset", "heading_error", "curvature"],
                 "route_path": [f"path_{d:g}m_{axis}" for d in PATH_DISTANCES
                                for axis in "xy"],
                 "route_path_near": [f"near_{d:g}m_{axis}" for d in NEAR_PATH_DISTANCES
                                     for axis in "xy"],
                 "affordances": list(AFFORDANCES)}
    for name, size in observation_slots(privileged, route_points, kinematics=True):
        names += per_block.get(name, [f"{name}_{i}" for i in range(size)])
    return names


def drive(model, config: dict, net: str, episodes: int, steps: int) -> tuple[np.ndarray, ...]:
    """The student's predictions and the simulator's values (standardised), and the raw
    privileged vectors, over the scripted driver's steps on ``net``."""
    extractor = model.actor.features_extractor
    env = LaneFollowEnv({**config, "net": net})
    predicted, wanted, raw = [], [], []
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=1000 + episode)
            rng = np.random.default_rng(episode)
            driver = ScriptedDriver(env, rng, DriverOptions(target_speed=7.5))
            driver.reset()
            for _ in range(steps):
                truth = privileged_vector(env, extractor.privileged_names)
                batch = {"image": torch.as_tensor(obs["image"])[None].permute(0, 3, 1, 2),
                         "extras": torch.as_tensor(obs["extras"])[None]}
                with torch.no_grad():
                    inputs = preprocess_obs(batch, model.actor.observation_space)
                    predicted.append(extractor.perceive(inputs)[0].numpy())
                    wanted.append(extractor.targets(torch.as_tensor(truth)[None])[0].numpy())
                raw.append(truth)
                action = driver.act()
                action[0] = np.clip(action[0] + rng.normal(0.0, NOISE), -1, 1)
                obs, _, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    break
    finally:
        env.close()
    return np.array(predicted), np.array(wanted), np.array(raw)


def scores(predicted: np.ndarray, wanted: np.ndarray, names: list[str]) -> dict:
    residual = ((predicted - wanted) ** 2).mean(axis=0)
    variance = wanted.var(axis=0)
    out = {}
    for i, name in enumerate(names):
        r2 = 1.0 - residual[i] / variance[i] if variance[i] > 1e-8 else None
        out[name] = {"r2": None if r2 is None else round(float(r2), 3),
                     "rmse_std": round(float(np.sqrt(residual[i])), 3)}
    return out


TABLE_INPUTS = ("curvature", "junction_distance", "path_12m_y", "path_26m_y")


def table(result: dict) -> str:
    """Per town: the pose's RMSE in its units, and R² of a few inputs (perception.md)."""
    rows = ["| town | held out | lateral offset RMSE [m] | heading error RMSE [rad] | "
            + " | ".join(f"{name} R²" for name in TABLE_INPUTS) + " |",
            "|---|---|---|---|" + "---|" * len(TABLE_INPUTS)]
    for net, town in result["towns"].items():
        inputs = town["inputs"]
        r2 = " | ".join("-" if inputs[n]["r2"] is None else f"{inputs[n]['r2']:.2f}"
                        for n in TABLE_INPUTS)
        rows.append(f"| {net} | {'yes' if town['held_out'] else 'no'} |"
                    f" {inputs['lateral_offset']['rmse']:.2f} |"
                    f" {inputs['heading_error']['rmse']:.3f} | {r2} |")
    return "\n".join(rows) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--training", nargs="+", default=list(TRAINING), metavar="NET",
                        help="towns the run trained on, checked and marked so (default:"
                             " procedural_0 procedural_1); the other towns checked are"
                             " the held-out list less these")
    parser.add_argument("--table-only", action="store_true",
                        help="only write perception.md beside --out from its JSON")
    args = parser.parse_args()
    if args.table_only:
        atomic_write_text(args.out.with_suffix(".md"), table(json.loads(args.out.read_text())))
        return
    run = RunDir(args.run)
    model, _ = load_agent(run)
    extractor = model.actor.features_extractor
    config = run.load_config().env
    names = input_names(extractor.privileged_names, config.get("route", {}).get("points", 3))
    predicted_names = [names[i] for i in extractor.predicted.tolist()]
    std = extractor.standardise.std[extractor.predicted].numpy()
    towns = {}
    held_out = [net for net in HELD_OUT if net not in args.training]
    for net in (*args.training, *held_out):
        predicted, wanted, _ = drive(model, config, net, args.episodes, args.steps)
        town = scores(predicted, wanted, predicted_names)
        for name in ("lateral_offset", "heading_error"):  # also in metres and radians
            i = predicted_names.index(name)
            town[name]["rmse"] = round(float(town[name]["rmse_std"] * std[i]), 4)
        towns[net] = {"steps": len(wanted), "held_out": net in held_out, "inputs": town}
        pose = {n: town[n]["r2"] for n in ("lateral_offset", "heading_error", "curvature")}
        print(net, len(wanted), pose, flush=True)
    atomic_write_text(args.out, json.dumps({
        "run": str(args.run), "episodes": args.episodes, "steps": args.steps,
        "steering_noise": NOISE, "towns": towns}, indent=1) + "\n")
    atomic_write_text(args.out.with_suffix(".md"), table(json.loads(args.out.read_text())))


if __name__ == "__main__":
    main()
