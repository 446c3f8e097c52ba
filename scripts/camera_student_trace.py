"""Why a perceiving camera student (urbandrive.agents.perception) fails: its perception or
its policy. The student drives (deterministic, as the evaluation) episodes seeded from
1000 on a net; at every step the clean scripted teacher labels the step beside it
(planning again when the student leaves its path, as DAgger does), and the kept policy
also acts on the simulator's true inputs in place of the perceived ones. Over all steps
and over the last ``WINDOW`` steps before each failure:

- the steering error [scaled action] of the student against the teacher, and of the
  kept policy on the true inputs against the teacher (if the second is small where the
  first is large, the perception is what fails; if both are large, the policy);
- the perception's lateral offset [m] and heading error [rad] errors.

    python scripts/camera_student_trace.py RUN --net grid --episodes 10 \
        --out results/generalist_v2/trace/RUN_grid.json    # and .txt beside it

The text file has, for each failed episode, its last ``WINDOW`` steps: lateral offset
and heading error (true / perceived), whether the ego is in a junction, the route's
command, and the steering of the student, of the policy on the true inputs and of the
teacher.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.preprocessing import preprocess_obs

from urbandrive.agents.evaluation import load_agent
from urbandrive.agents.perception import action_from_features, privileged_vector
from urbandrive.agents.run import RunDir
from urbandrive.drivers import DriverOptions, ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write_text

WINDOW = 20  # [steps] before a failure
REPLAN = 2.0  # [m] the teacher plans again when the ego is this far off its path


def _actions(model, obs: dict, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The student's scaled action, the kept policy's on the true inputs, and the
    perceived privileged values (standardised)."""
    actor, extractor = model.actor, model.actor.features_extractor
    batch = {"image": torch.as_tensor(obs["image"])[None].permute(0, 3, 1, 2),
             "extras": torch.as_tensor(obs["extras"])[None]}
    with torch.no_grad():
        inputs = preprocess_obs(batch, actor.observation_space)
        perceived = extractor.perceive(inputs)
        true_inputs = extractor.targets(torch.as_tensor(truth)[None])
        acted = []
        for predicted in (perceived, true_inputs):
            features = extractor.assemble(inputs["extras"], predicted)
            acted.append(action_from_features(actor, features)[0].numpy())
    return acted[0], acted[1], perceived[0].numpy()


def _pose_indices(extractor) -> tuple[int, int]:
    """Where the lateral offset and heading error are among the predicted inputs (the
    kinematics observation's pose: slots 1 and 2 of the privileged vector)."""
    predicted = extractor.predicted.tolist()
    return predicted.index(1), predicted.index(2)


def drive(model, config: dict, net: str, episodes: int) -> list[dict]:
    """Each episode's steps (per step: true and perceived pose, junction, command,
    steering of student, policy-on-truth and teacher) and its ending."""
    extractor = model.actor.features_extractor
    lateral, heading = _pose_indices(extractor)
    std = extractor.standardise.std[extractor.predicted].numpy()
    mean = extractor.standardise.mean[extractor.predicted].numpy()
    env = LaneFollowEnv({**config, "net": net})
    out = []
    try:
        for episode in range(episodes):
            obs, info = env.reset(seed=1000 + episode)
            driver = ScriptedDriver(env, np.random.default_rng(episode),
                                    DriverOptions(target_speed=7.5))
            driver.reset()
            steps = []
            while True:
                truth = privileged_vector(env, extractor.privileged_names)
                student, on_truth, perceived = _actions(model, obs, truth)
                lane = env.lane
                if driver.distance_from_path() > REPLAN and lane is not None \
                        and not lane.internal:
                    driver.reset()
                teacher = model.policy.scale_action(driver.act())
                raw = perceived * std + mean
                steps.append({
                    "lateral": float(truth[1]), "lateral_seen": float(raw[lateral]),
                    "heading": float(truth[2]), "heading_seen": float(raw[heading]),
                    "junction": bool(lane is not None and lane.internal),
                    "command": (info.get("route") or {}).get("command"),
                    "steer": float(student[0]), "steer_on_truth": float(on_truth[0]),
                    "steer_teacher": float(teacher[0])})
                obs, _, terminated, truncated, info = env.step(
                    model.policy.unscale_action(student))
                if terminated or truncated:
                    break
            out.append({"seed": 1000 + episode, "steps": steps,
                        "reason": info.get("reason"),
                        "success": bool(info.get("success"))})
    finally:
        env.close()
    return out


def _errors(steps: list[dict]) -> dict[str, float]:
    def rmse(a: str, b: str) -> float:
        return float(np.sqrt(np.mean([(s[a] - s[b]) ** 2 for s in steps])))

    return {"steps": len(steps),
            "steer_student_vs_teacher": round(rmse("steer", "steer_teacher"), 3),
            "steer_policy_on_truth_vs_teacher": round(rmse("steer_on_truth", "steer_teacher"), 3),
            "lateral_error_m": round(rmse("lateral", "lateral_seen"), 3),
            "heading_error_rad": round(rmse("heading", "heading_seen"), 3),
            "in_junction": round(float(np.mean([s["junction"] for s in steps])), 2)}


def summary(episodes: list[dict]) -> dict:
    every = [s for e in episodes for s in e["steps"]]
    windows = [s for e in episodes if not e["success"] for s in e["steps"][-WINDOW:]]
    return {"episodes": len(episodes), "successes": sum(e["success"] for e in episodes),
            "endings": [e["reason"] for e in episodes],
            "all_steps": _errors(every),
            "before_failures": _errors(windows) if windows else None}


def text(episodes: list[dict]) -> str:
    lines = []
    for e in episodes:
        if e["success"]:
            continue
        lines.append(f"episode seed {e['seed']}: {e['reason']} after {len(e['steps'])} steps")
        lines.append("  lateral true/seen [m] | heading true/seen [rad] | junction | command"
                     " | steer student / policy on truth / teacher")
        for s in e["steps"][-WINDOW:]:
            lines.append(f"  {s['lateral']:+.2f} / {s['lateral_seen']:+.2f} |"
                         f" {s['heading']:+.3f} / {s['heading_seen']:+.3f} |"
                         f" {'J' if s['junction'] else '-'} | {s['command']} |"
                         f" {s['steer']:+.2f} / {s['steer_on_truth']:+.2f} /"
                         f" {s['steer_teacher']:+.2f}")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--net", required=True)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    run = RunDir(args.run)
    model, _ = load_agent(run)
    if not hasattr(model.actor.features_extractor, "perceive"):
        raise SystemExit(f"{args.run}: not a perceiving camera student (--imitate-policy)")
    episodes = drive(model, run.load_config().env, args.net, args.episodes)
    result = {"run": str(args.run), "net": args.net, "window": WINDOW, **summary(episodes)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, json.dumps(result, indent=1) + "\n")
    atomic_write_text(args.out.with_suffix(".txt"), text(episodes))
    print(json.dumps({k: v for k, v in result.items() if k != "endings"}, indent=1))


if __name__ == "__main__":
    main()
