"""Frame datasets: collect front-camera frames with the noisy scripted driver.

This is the paper's "drive around the town and record ~10,000 frames": random
spawns over the whole town, random turns, steering noise, drifts towards the lane
edge with recoveries, and varied speeds. Frames are stored exactly as the camera
observation produces them (uint8, H x W x 3) in an ``.npz`` with a JSON ``meta``
entry: nets and their hashes, camera config, seed and frame count.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

import urbandrive
from urbandrive.drivers import DriverOptions, ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.io import atomic_write

COLLECT_DRIVER = DriverOptions(target_speed=6.0, speed_range=(2.0, 8.3), steer_noise=0.03,
                               drift_rate=0.15, drift_offset=(0.5, 1.3))
EPISODE_STEPS = 400  # [steps] short episodes spread the spawns over the town


def collect_frames(nets: Sequence[str], frames: int, seed: int = 0,
                   env_overrides: dict[str, Any] | None = None,
                   progress: bool = True) -> tuple[np.ndarray, dict[str, Any]]:
    """Drive each net in turn and record ``frames`` camera frames in total."""
    if frames < 1:
        raise ValueError(f"--frames must be at least 1, got {frames}")
    rng = np.random.default_rng(seed)
    shares = np.diff(np.linspace(0, frames, len(nets) + 1).round().astype(int))
    chunks, net_meta, camera = [], [], None
    envs = [LaneFollowEnv(**_collect_overrides(net, env_overrides)) for net in nets[:1]]
    bar = tqdm(total=frames, desc="collect", unit="frame", disable=not progress)
    for index, (net, share) in enumerate(zip(nets, shares, strict=True)):
        env = envs[0] if index == 0 else LaneFollowEnv(**_collect_overrides(net, env_overrides))
        try:
            chunks.append(_drive_and_record(env, int(share), rng, bar))
            net_meta.append({"path": str(env.network.path), "sha256": env.network.sha256})
            camera = env.config["observation"]["camera"]
        finally:
            env.close()
    bar.close()
    meta = {"nets": net_meta, "camera": camera, "seed": seed, "frames": frames,
            "driver": COLLECT_DRIVER.__dict__, "urbandrive": urbandrive.__version__}
    return np.concatenate(chunks), meta


def _collect_overrides(net: str, extra: dict[str, Any] | None) -> dict[str, Any]:
    overrides = {"net": net, "observation": {"type": "camera"},
                 "termination": {"max_episode_steps": EPISODE_STEPS}}
    for key, value in (extra or {}).items():
        if isinstance(value, dict) and isinstance(overrides.get(key), dict):
            overrides[key] = {**overrides[key], **value}
        else:
            overrides[key] = value
    return overrides


def _drive_and_record(env: LaneFollowEnv, count: int, rng: np.random.Generator,
                      bar: tqdm) -> np.ndarray:
    frames = np.empty((count, *env.observation_space.shape), np.uint8)
    driver = ScriptedDriver(env, rng, COLLECT_DRIVER)
    obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))  # later resets only re-place
    driver.reset()
    done = False
    for i in range(count):
        if done:
            obs, _ = env.reset()
            driver.reset()
        frames[i] = obs
        obs, _, terminated, truncated, _ = env.step(driver.act())
        done = terminated or truncated
        bar.update(1)
    return frames


def save_frames(path: str | Path, frames: np.ndarray, meta: dict[str, Any]) -> Path:
    """Write frames and metadata to ``path`` (.npz) atomically."""
    path = Path(path)
    with atomic_write(path) as handle:
        np.savez(handle, frames=frames, meta=np.array(json.dumps(meta)))
    return path


def load_frames(path: str | Path) -> tuple[np.ndarray, dict[str, Any]]:
    """Read a dataset written by :func:`save_frames` (no pickles are loaded)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"frame dataset not found: {path}. Make one with"
                                " 'python train.py collect --out PATH'.")
    try:
        with np.load(path, allow_pickle=False) as data:
            return data["frames"], json.loads(str(data["meta"]))
    except (KeyError, ValueError, OSError) as exc:
        raise ValueError(f"{path} is not a frame dataset made by 'train.py collect': {exc}")\
            from None
