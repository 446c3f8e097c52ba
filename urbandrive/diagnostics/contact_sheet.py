"""A contact sheet of what the renderer draws: front view and bird's-eye view at several
spots of a town, with traffic (``urbandrive render-demo``, :mod:`urbandrive.cli.render_demo`).

Each tile is the env's own 64x64 camera frame (scaled up, pixels kept square), the
same frame rendered at 256x256, and the bird's-eye view, after the scripted driver
has driven a few seconds from a random spawn among SUMO traffic.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from urbandrive.config import traffic_section
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv

TILE = 256  # [px]


def contact_sheet(net: str, spots: int, traffic: int | str, seed: int) -> np.ndarray:
    """(rows * (TILE + 28), 3 * TILE, 3) RGB: one row per spot."""
    env = LaneFollowEnv(net=net, observation="camera", traffic=traffic_section(traffic),
                        render_mode="rgb_array")
    rng = np.random.default_rng(seed)
    rows = []
    try:
        env.reset(seed=seed)
        driver = ScriptedDriver(env, rng)
        for _ in range(spots):
            obs, _ = env.reset()
            driver.reset()
            for _ in range(int(rng.integers(30, 80))):
                obs, _, terminated, truncated, _ = env.step(driver.act())
                if terminated or truncated:
                    obs, _ = env.reset()
                    driver.reset()
            small = cv2.resize(obs, (TILE, TILE), interpolation=cv2.INTER_NEAREST)
            full = env.render()  # 256 px camera | bird's-eye | HUD
            rows.append(np.concatenate([small, full[:TILE]], axis=1))
            label = np.full((28, rows[-1].shape[1], 3), 20, np.uint8)
            text = (f"{Path(net).name}  64x64 camera (scaled)  |  256x256 camera  |  bird's"
                    f" eye   vehicles in view range: {len(env.nearby_ids)}")
            cv2.putText(label, text, (6, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                        (235, 235, 235), 1, cv2.LINE_AA)
            rows.append(label)
    finally:
        env.close()
    return np.concatenate(rows, axis=0)
