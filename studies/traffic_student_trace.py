"""Why a traffic student fails: its fit on its own DAgger data, and traces of its red
lights and collisions beside the teacher's labels (docs/traffic.md).

    python studies/traffic_student_trace.py fit RUN      # -> results/traffic_ship/fit_<run>.json
    python studies/traffic_student_trace.py trace RUN --net lights --traffic empty --episodes 6
        # -> results/traffic_ship/trace_<run>_<net>_<traffic>.txt (--shield [RULES]: with
        #    the emergency-brake shield, trace_<run>_shield_<net>_<traffic>.txt for brake,
        #    trace_<run>_<RULES>_<net>_<traffic>.txt for another rule set)

``fit``: on the run's last saved DAgger iteration (all its labels), the share of steps
with a red light within 12 m and with hard-braking labels (throttle < -0.9), and on the
steps closing on a vehicle at more than 4 m/s within 8 m, the mean label and the mean
action of the student.

``trace``: the student drives (deterministic) episodes seeded from 1000 at a NoCrash
level, the clean scripted teacher labelling each step beside it (planning again when the
student leaves its path, as in DAgger); for each red light run and each collision, the
last 20 steps: speed [m/s], the light (red, amber) and stop-line distance [m], the lead
gap [m] and speed difference [m/s], and the student's and teacher's actions. At a
collision, also the student's throttle on the window's first observation with a lead
vehicle within 15 m, its lead gap replaced by 60 (none), 10, 2 and 0.5 m: how much it
uses the gap.
"""

from __future__ import annotations

import argparse
import json
import math
from collections import deque
from pathlib import Path

import numpy as np

from urbandrive.agents.shield import RULES

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results/traffic_ship"


def affordance_start(observation_size: int, extras: list[str]) -> int:
    """Where the ``affordances`` extra starts in a kinematics observation that ends
    with it (and with ``affordances_near`` after it, when named)."""
    from urbandrive.affordances import AFFORDANCES, NEAR_AFFORDANCES

    near = len(NEAR_AFFORDANCES) if "affordances_near" in extras else 0
    return observation_size - len(AFFORDANCES) - near


def gap_response(model, observation: np.ndarray, start: int) -> str:
    """The actor's throttle with the observation's lead gap set to a few values."""
    import torch

    from urbandrive.affordances import AFFORDANCES, SCALE

    index = start + AFFORDANCES.index("lead_gap")
    parts = []
    for gap in (60.0, 10.0, 2.0, 0.5):  # [m]
        changed = observation.copy()
        changed[index] = gap * SCALE[AFFORDANCES.index("lead_gap")]
        with torch.no_grad():
            throttle = model.actor(torch.as_tensor(changed[None]), deterministic=True)[0, 1]
        parts.append(f"gap {gap:g} m: {float(throttle):+.2f}")
    return "  student's throttle with the lead gap set to " + ", ".join(parts)


def collider_place(pose: tuple[float, float, float], other: list[float]) -> str:
    """Where the other was, in the ego's frame, on the step before a collision."""
    x, y, yaw = pose  # [m], [m], [rad]
    dx, dy = other[0] - x, other[1] - y
    ahead = dx * math.cos(yaw) + dy * math.sin(yaw)
    left = -dx * math.sin(yaw) + dy * math.cos(yaw)
    turn = math.degrees((other[2] - yaw + math.pi) % (2 * math.pi) - math.pi)
    return (f"  the other, a step before: {ahead:+.1f} m ahead, {left:+.1f} m left, heading"
            f" {turn:+.0f} deg, {other[3]:.1f} m/s")


def fit(run: Path) -> dict:
    import torch

    from urbandrive.affordances import AFFORDANCES, RANGE
    from urbandrive.agents.evaluation import load_agent
    from urbandrive.agents.run import RunDir

    saved = sorted((run / "imitation").glob("iteration_*.pt"))[-1]
    state = torch.load(saved, weights_only=True)
    observations, labels = state["observations"].numpy(), state["labels"].numpy()
    model, config = load_agent(RunDir(run))
    with torch.no_grad():
        actions = model.actor(torch.as_tensor(observations), deterministic=True).numpy()
    start = affordance_start(len(observations[0]),
                             config["env"]["observation"]["latent_extras"])
    found = {name: observations[:, start + i] for i, name in enumerate(AFFORDANCES)}
    gap, closing = found["lead_gap"] * RANGE, -found["lead_speed"] * 10.0  # [m], [m/s]
    red_near = (found["signal_red"] > 0.5) & (found["stop_distance"] * RANGE < 12.0)
    close = (gap < 8.0) & (closing > 4.0)
    return {"run": str(run.relative_to(ROOT)), "iteration_file": saved.name,
            "steps": len(labels), "red_light_within_12m_share": float(red_near.mean()),
            "hard_braking_label_share": float((labels[:, 1] < -0.9).mean()),
            "closing_fast_within_8m_steps": int(close.sum()),
            "closing_fast_label_throttle": float(labels[close, 1].mean()),
            "closing_fast_student_throttle": float(actions[close, 1].mean()),
            "throttle_mse": float(((actions[:, 1] - labels[:, 1].clip(-0.99, 0.99)) ** 2)
                                  .mean())}


def trace(run: Path, net: str, level: str, episodes: int, shield: str | None = None) -> str:
    from urbandrive.affordances import path_obstacle
    from urbandrive.agents.evaluation import deterministic_policy, load_agent
    from urbandrive.agents.imitation import EXPERT
    from urbandrive.agents.run import RunDir
    from urbandrive.agents.shield import BrakeShield, shielded
    from urbandrive.config import overlay, traffic_level
    from urbandrive.drivers import ScriptedDriver
    from urbandrive.envs.town_pool import make_lane_follow

    config = RunDir(run).load_config()
    env = make_lane_follow(overlay(config["env"], {"net": net, "affordances": {"enabled": True},
                                                   "traffic": {**traffic_level(level),
                                                               "mix": []}}, strict=False))
    model, _ = load_agent(RunDir(run), env)
    policy = deterministic_policy(model)
    guard = BrakeShield.for_env_config(config["env"], shield) if shield else None
    if guard is not None:
        policy = shielded(policy, guard)
    teacher = ScriptedDriver(env.unwrapped, np.random.default_rng(0), EXPERT)
    start = affordance_start(env.observation_space.shape[0],
                             config["env"]["observation"]["latent_extras"])
    lines = [f"{run.name}{' with the shield' if shield else ''} on {net}, {level}: speed,"
             " red, amber, stop line, lead gap,"
             " lead speed difference, path obstacle gap and speed difference, shield's"
             " needed deceleration and hold, student [steer, throttle], teacher [steer, throttle],"
             " the teacher's hazard that limits its speed below 20 m/s (- none)"]
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=1000 + episode)
            teacher.reset()
            recent: deque = deque(maxlen=20)
            closing: deque = deque(maxlen=20)  # observations with a lead within 15 m
            done = False
            while not done:
                closing.append(obs if obs[start + 4] * 60.0 < 15.0 else None)
                action, label = policy(obs), teacher.act()
                needed, hold = guard.needed(obs) if guard is not None else (0.0, False)
                before = dict(zip(env.unwrapped.nearby_ids, env.unwrapped.nearby.tolist(),
                                  strict=True))
                ego = env.unwrapped.ego
                pose = (ego.x, ego.y, ego.yaw)
                on_path = path_obstacle(env.unwrapped) if env.unwrapped.route else (60.0, 0.0)
                lane = env.unwrapped.lane
                if teacher.distance_from_path() > 2.0 and lane is not None and not lane.internal:
                    teacher.reset()
                    label = teacher.act()
                obs, _, terminated, truncated, info = env.step(action)
                done = terminated or truncated
                a = info["affordances"]
                limits = teacher.hazard_limits
                binding = min(limits, key=limits.get)  # the hazard that slows it most
                recent.append(f"  {env.unwrapped.ego.speed:4.1f} {a['signal_red']:.0f}"
                              f" {a['signal_amber']:.0f} {a['stop_distance']:5.1f}"
                              f" {a['lead_gap']:5.1f} {a['lead_speed']:5.1f}"
                              f" {on_path[0]:5.1f} {on_path[1]:5.1f}"
                              f" {needed:4.1f} {'H' if hold else '.'}"
                              f"  [{action[0]:+.2f} {action[1]:+.2f}]"
                              f"  [{label[0]:+.2f} {label[1]:+.2f}]"
                              f"  {binding if limits[binding] < 20 else '-'}")
                if info["red_light"] or info.get("reason") == "collision":
                    what = "red light" if info["red_light"] else \
                        f"collision with {info.get('collision_with')}"
                    lines += [f"episode {episode}: {what}", *recent]
                    other = before.get(info.get("collision_with"))
                    if other is not None:
                        lines.append(collider_place(pose, other))
                    first = next((o for o in closing if o is not None), None)
                    if what.startswith("collision") and first is not None:
                        lines.append(gap_response(model, first, start))
    finally:
        env.close()
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["fit", "trace"])
    parser.add_argument("run", type=Path)
    parser.add_argument("--net", default="lights")
    parser.add_argument("--traffic", default="empty")
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--shield", nargs="?", const="brake", default=None, metavar="RULES",
                        choices=list(RULES),
                        help="the student with the emergency-brake shield (default rules:"
                             " brake)")
    args = parser.parse_args()
    run = args.run.resolve()
    OUT.mkdir(parents=True, exist_ok=True)
    if args.what == "fit":
        report = fit(run)
        (OUT / f"fit_{run.name}.json").write_text(json.dumps(report, indent=1) + "\n")
        print(json.dumps(report, indent=1))
    else:
        text = trace(run, args.net, args.traffic, args.episodes, args.shield)
        shield = "" if not args.shield else "_shield" if args.shield == "brake" else \
            f"_{args.shield}"
        (OUT / f"trace_{run.name}{shield}_{args.net}_{args.traffic}.txt").write_text(text)
        print(text)


if __name__ == "__main__":
    main()
