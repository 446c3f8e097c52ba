"""Soak test: many steps and resets over every bundled town, with traffic, watching for
drift and leaks (``urbandrive soak``, :mod:`urbandrive.cli.soak`).

The env cycles through the towns (a new env per town, the old one closed), with
background traffic at the town's default density and the camera observation. Each
episode is driven by the scripted driver or by random actions (alternating), and
random episodes hold each action for a random number of steps, full lock included.
Every ``--every`` steps it records steps/s, resident memory (RSS), open file
descriptors and child processes. After warm-up (the first pass over all towns) the
targets are: the heap (anonymous RSS) grows by at most 10 %, descriptors and children
stay flat, and no SUMO error escapes (episodes ending in ``sim_error`` are counted, not
raised). Total RSS also holds the memory-mapped town rasters, which grow as more of a
town is seen, up to the rasters' size.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv

RSS_GROWTH_LIMIT = 0.10  # after warm-up


def child_pids(pid: int) -> list[int]:
    """Live processes whose parent is ``pid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:  # the field after the state
                found.append(int(entry.name))
    return found


def process_stats() -> dict[str, float]:
    """RSS, its anonymous part (heap: what a leak grows) and its file-backed part (the
    memory-mapped town rasters, which grow as the ego sees more of a town, up to the
    raster's size), peak RSS [MB], open descriptors and live child processes."""
    status = Path("/proc/self/status").read_text().splitlines()
    fields = {line.split(":")[0]: line.split(":")[1].split()[0] for line in status
              if line.startswith(("VmRSS", "VmHWM", "RssAnon", "RssFile"))}
    children = len(child_pids(os.getpid()))
    return {"rss_mb": int(fields["VmRSS"]) / 1024, "peak_rss_mb": int(fields["VmHWM"]) / 1024,
            "anon_rss_mb": int(fields["RssAnon"]) / 1024,
            "file_rss_mb": int(fields["RssFile"]) / 1024,
            "fds": len(os.listdir("/proc/self/fd")), "children": children}


def soak(steps: int, every: int, towns: list[str], steps_per_town: int, seed: int,
         observation: str = "camera") -> dict[str, Any]:
    """Run the soak; return the samples, counts and the verdict."""
    rng = np.random.default_rng(seed)
    samples, reasons = [], {}
    done, town_index, start = 0, 0, time.perf_counter()
    warm_until = min(steps, steps_per_town * len(towns))
    window_start, window_steps = time.perf_counter(), 0
    while done < steps:
        town = towns[town_index % len(towns)]
        env = LaneFollowEnv(net=town, observation=observation, traffic={"vehicles": "auto"})
        try:
            obs, _ = env.reset(seed=int(rng.integers(2**31)))
            driver = ScriptedDriver(env, rng)
            mode = _new_episode(driver, rng)
            for _ in range(min(steps_per_town, steps - done)):
                action = driver.act() if mode is None else mode.next()
                obs, reward, terminated, truncated, info = env.step(action)
                if not (np.isfinite(reward) and env.observation_space.contains(obs)):
                    raise AssertionError(f"bad step on {town}: reward {reward}")
                done += 1
                window_steps += 1
                if terminated or truncated:
                    reasons[info["reason"]] = reasons.get(info["reason"], 0) + 1
                    env.reset()
                    mode = _new_episode(driver, rng)
                if done % every == 0:
                    now = time.perf_counter()
                    samples.append({"step": done, "town": town, "elapsed_s": now - start,
                                    "steps_per_s": window_steps / (now - window_start),
                                    **process_stats()})
                    window_start, window_steps = now, 0
                    print(json.dumps(samples[-1]), flush=True)
        finally:
            env.close()
        town_index += 1
    return {"steps": done, "towns": towns, "episodes_by_reason": reasons,
            "samples": samples, "verdict": verdict(samples, warm_until)}


class _RandomDriving:
    """Random actions, each held for 1-20 steps: uniform, full lock, or steering that
    swings from lock to lock every step."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng, self.left, self.action, self.swing = rng, 0, np.zeros(2), False

    def next(self) -> np.ndarray:
        if self.left <= 0:
            self.left = int(self.rng.integers(1, 21))
            kind = int(self.rng.integers(3))
            self.swing = kind == 2
            if kind == 0:
                self.action = self.rng.uniform(-1.0, 1.0, 2)
            else:  # full lock, at full throttle
                self.action = np.array([self.rng.choice([-1.0, 1.0]), 1.0])
        self.left -= 1
        if self.swing:
            self.action[0] = -self.action[0]
        return self.action.astype(np.float32)


def _new_episode(driver: ScriptedDriver, rng: np.random.Generator) -> _RandomDriving | None:
    """None: the scripted driver drives this episode; else random driving."""
    driver.reset()
    return None if rng.random() < 0.5 else _RandomDriving(rng)


def verdict(samples: list[dict[str, Any]], warm_until: int) -> dict[str, Any]:
    """The soak's targets, checked on the samples taken after warm-up."""
    after = [s for s in samples if s["step"] >= warm_until] or samples[-1:]
    if not after:
        return {"ok": False, "why": "no samples"}
    rss = [s["anon_rss_mb"] for s in after]  # heap; mapped rasters are bounded by size
    growth = (rss[-1] - rss[0]) / rss[0]
    fds = {s["fds"] for s in after}
    children = {s["children"] for s in after}
    return {"anon_rss_start_mb": rss[0], "anon_rss_end_mb": rss[-1], "rss_growth": growth,
            "rss_end_mb": after[-1]["rss_mb"],
            "peak_rss_mb": max(s["peak_rss_mb"] for s in samples),
            "fds": sorted(fds), "children": sorted(children),
            "ok": growth <= RSS_GROWTH_LIMIT and len(fds) == 1 and len(children) == 1}
