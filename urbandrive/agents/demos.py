"""Demonstrations: the scripted driver's transitions in an off-policy agent's replay
buffer before it learns (SAC, DDPG; the pipeline's lever against slow seeds).

The driver drives the training env itself, so its observations are exactly the agent's
(the camera latent and its extras), and every transition is stored as SB3 stores its
own: the action scaled to the policy's range, ``done`` at any episode end, and a
time-limit end marked ``TimeLimit.truncated`` so that it is bootstrapped. The driver is
noisy (:data:`DEMO_DRIVER`), so the buffer also holds drifts off the centre line and
their recoveries. Its episodes are not training episodes: they are not in
``episodes.csv`` and do not count towards the budget.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from urbandrive.drivers import DriverOptions, ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv

# Near the env's 30 km/h target, with steering noise and drifts of up to 0.9 m
DEMO_DRIVER = DriverOptions(target_speed=7.5, speed_range=(5.0, 8.3), steer_noise=0.03,
                            drift_rate=0.1, drift_offset=(0.3, 0.9))
DEMO_SEED_OFFSET = 104_729  # demonstration episodes draw other spawns than training's


def fill_with_demonstrations(model, env: LaneFollowEnv, steps: int, seed: int
                             ) -> dict[str, Any]:
    """Drive ``steps`` steps of the scripted driver in ``env`` (the training env, before
    ``learn`` resets it) into ``model.replay_buffer``. Returns what was stored."""
    if not isinstance(env, LaneFollowEnv):
        raise ValueError("demonstrations need a single-town env (not a town pool)")
    buffer = model.replay_buffer
    rng = np.random.default_rng(seed + DEMO_SEED_OFFSET)
    driver = ScriptedDriver(env, rng, DEMO_DRIVER)
    obs, _ = env.reset(seed=seed + DEMO_SEED_OFFSET)
    driver.reset()
    episodes, successes, reasons = 0, 0, {}
    for _ in range(steps):
        action = np.asarray(driver.act(), np.float32)
        next_obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        buffer.add(obs[None], next_obs[None], model.policy.scale_action(action)[None],
                   np.array([reward], np.float32), np.array([done]),
                   [{"TimeLimit.truncated": truncated and not terminated}])
        obs = next_obs
        if done:
            episodes += 1
            successes += bool(info.get("success"))
            reasons[info["reason"]] = reasons.get(info["reason"], 0) + 1
            obs, _ = env.reset()
            driver.reset()
    return {"steps": steps, "episodes_ended": episodes, "successes": successes,
            "reasons": reasons, "driver": dataclasses.asdict(DEMO_DRIVER)}
