"""Evaluate trained runs (and the scripted driver): deterministic episodes, headless."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from tqdm import tqdm

from urbandrive.agents.factory import check_algo, sb3_kwargs
from urbandrive.agents.run import RunDir
from urbandrive.config import overlay
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.envs.town_pool import make_lane_follow
from urbandrive.errors import CheckpointError
from urbandrive.io import default_file_mode
from urbandrive.metrics import EpisodeRecord, EpisodeTracker

_LAST_LOADED: dict[tuple, tuple] = {}  # the last agent this process loaded, by its file


def load_agent(run: RunDir, env: LaneFollowEnv | None = None, trust: bool = False):
    """The run's model and its config. The last one loaded is kept, so evaluating one run
    on many nets in a process loads it once (the same file, size and time, and the same
    observation space).

    SB3 model zips hold some fields as pickles. Unless ``trust``, every pickled field is
    replaced by an object rebuilt from the run's config and ``env`` (SB3's
    ``custom_objects``), so loading executes no code from the file; the weights are
    read by torch with ``weights_only``."""
    config = run.load_config()
    backend = config.get("backend", "sb3")
    cls = check_algo(config["algo"], backend)
    path = run.model_path()
    if backend != "sb3" and not trust:
        raise CheckpointError(f"{run.path} was trained with the {backend} backend, whose model"
                              " files hold the policy as a pickle, which urbandrive cannot rebuild"
                              " safely; if you trust this run, evaluate it with --trust-pickles")
    stat = path.stat()
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns, trust,
           None if env is None else str(env.observation_space))
    if key in _LAST_LOADED:
        return _LAST_LOADED[key]
    try:
        custom = None if trust or env is None else safe_objects(cls, config, env, path)
        model = cls.load(path, device="cpu", custom_objects=custom)
    except ValueError:
        raise
    except Exception as exc:  # noqa: BLE001 - zip, pickle and shape errors alike
        raise CheckpointError(f"could not load the agent {path}: {exc}") from None
    _LAST_LOADED.clear()
    _LAST_LOADED[key] = (model, config)
    return model, config


def safe_objects(cls, config: dict[str, Any], env: LaneFollowEnv, path: Path
                 ) -> dict[str, Any]:
    """Replacements for every pickled field of the model zip at ``path``."""
    from stable_baselines3.common.buffers import (
        DictReplayBuffer,
        DictRolloutBuffer,
        ReplayBuffer,
        RolloutBuffer,
    )
    from stable_baselines3.common.utils import ConstantSchedule

    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    pickled = {key for key, value in data.items()
               if isinstance(value, dict) and ":serialized:" in value}
    dict_obs = isinstance(env.observation_space, gym.spaces.Dict)
    params = sb3_kwargs(config["hyperparams"], env.action_space.shape[0], dict_obs)
    space = env.observation_space
    space = gym.spaces.Dict({key: _as_stored(sub) for key, sub in space.spaces.items()}) \
        if dict_obs else _as_stored(space)
    policy_kwargs = dict(params.get("policy_kwargs", {}))
    if config["algo"] == "ddpg":
        policy_kwargs.setdefault("n_critics", 1)  # as SB3's DDPG sets it
    policy = params.get("policy", "MlpPolicy")  # a class for urbandrive's own policies
    known = {
        "policy_class": policy if isinstance(policy, type) else cls.policy_aliases[policy],
        "policy_kwargs": policy_kwargs,
        "observation_space": space, "action_space": env.action_space,
        "lr_schedule": ConstantSchedule(0.0), "clip_range": ConstantSchedule(0.2),
        "clip_range_vf": None, "action_noise": None, "train_freq": params.get(
            "train_freq", (1, "step")),
        "replay_buffer_class": DictReplayBuffer if dict_obs else ReplayBuffer,
        "rollout_buffer_class": DictRolloutBuffer if dict_obs else RolloutBuffer,
        "_last_obs": None, "_last_episode_starts": None, "_last_original_obs": None,
        "ep_info_buffer": None, "ep_success_buffer": None,
    }
    saved_shape = data.get("observation_space", {}).get("_shape")
    if saved_shape is not None and tuple(saved_shape) != space.shape:
        raise CheckpointError(f"the agent in {path} was trained on observations of shape"
                              f" {tuple(saved_shape)}, this env gives {space.shape}")
    unknown = sorted(pickled - set(known))
    if unknown:
        raise CheckpointError(f"{path} holds pickled fields urbandrive cannot rebuild"
                              f" ({', '.join(unknown)}); if you trust this run, evaluate it with"
                              " --trust-pickles")
    return {key: known[key] for key in pickled}


def _as_stored(space: gym.spaces.Space) -> gym.spaces.Space:
    """An observation (sub)space as SB3 stores it in a model: images channels first."""
    from stable_baselines3.common.preprocessing import is_image_space

    if is_image_space(space) and space.shape[-1] in (1, 3):
        return gym.spaces.Box(0, 255, (space.shape[-1], *space.shape[:-1]), space.dtype)
    return space


def evaluate_run(run_path: str | Path, net: str | None, episodes: int, seed: int,
                 video: str | Path | None = None, traffic: int | str | dict | None = None,
                 trust: bool = False, on_episode=None,
                 overrides: dict | None = None, shield: bool | str = False
                 ) -> list[EpisodeRecord]:
    """Episodes of a trained agent with deterministic actions; episode i uses seed+i.
    ``net``, ``traffic`` (vehicles, or "auto") and ``overrides`` (env settings) replace
    the run's own settings. ``on_episode(record)`` is called after each episode.
    ``shield``: the emergency-brake shield on its throttle (:mod:`urbandrive.agents.shield`;
    True or a rule set's name), as a run whose config names one (``shield: true`` or
    ``shield: brake_yield``) always has it."""
    from urbandrive.agents.shield import BrakeShield, shielded

    run = RunDir(run_path)
    config = run.load_config()
    env_config = overlay(config["env"], overrides or {}, {"net": net} if net else {},
                         traffic_layer(traffic), strict=False)
    rules = shield or config.get("shield")  # True: the default rules
    brake = BrakeShield.for_env_config(env_config, *([rules] if isinstance(rules, str) else [])
                                       ) if rules else None
    env = make_lane_follow(env_config, render_mode="rgb_array" if video else None)
    try:
        model, config = load_agent(run, env, trust)
    except BaseException:
        env.close()
        raise
    shape = env.observation_space.shape
    channels_first = shape[-1:] + shape[:-1] if shape and len(shape) == 3 else shape
    if isinstance(env.observation_space, gym.spaces.Dict):  # a camera with extras
        expected = {key: _as_stored(sub).shape for key, sub in env.observation_space.items()}
        given = {key: sub.shape for key, sub in model.observation_space.items()} \
            if isinstance(model.observation_space, gym.spaces.Dict) else None
        if given != expected:
            env.close()
            raise CheckpointError(f"the agent in {run_path} expects observations {given},"
                                  f" the env gives {expected}")
    elif model.observation_space.shape not in (shape, channels_first):
        env.close()
        raise CheckpointError(f"the agent in {run_path} expects observations of shape"
                              f" {model.observation_space.shape}, the env gives"
                              f" {env.observation_space.shape}")
    policy = deterministic_policy(model)
    return episodes_with_policy(env, policy if brake is None else shielded(policy, brake),
                                episodes, seed, video, on_episode=on_episode)


def deterministic_policy(model):
    """observation -> action, as ``model.predict(obs, deterministic=True)[0]`` gives it,
    without setting every module's training mode again on each call (SB3's ``predict``
    does; that was about 0.6 ms of a 4 ms evaluation step). The mode is set once here."""
    import torch

    policy = model.policy
    policy.set_training_mode(False)
    box = isinstance(policy.action_space, gym.spaces.Box)

    def act(observation):
        obs_tensor, vectorised = policy.obs_to_tensor(observation)
        with torch.no_grad():
            actions = policy._predict(obs_tensor, deterministic=True)
        actions = actions.cpu().numpy().reshape((-1, *policy.action_space.shape))
        if box:
            actions = (policy.unscale_action(actions) if policy.squash_output else
                       np.clip(actions, policy.action_space.low, policy.action_space.high))
        return actions if vectorised else actions.squeeze(axis=0)

    return act


def traffic_layer(traffic: int | str | dict | None) -> dict:
    """A config layer for ``traffic``: a number of vehicles, "auto", or a whole ``traffic``
    section (e.g. a benchmark level's density); none for None. It replaces a run's own
    traffic mix (``traffic.mix``, which would otherwise draw the density per reset)
    unless it gives a mix itself."""
    if traffic is None:
        return {}
    section = dict(traffic) if isinstance(traffic, dict) else {"vehicles": traffic}
    section.setdefault("mix", [])
    return {"traffic": section}


def evaluate_scripted(net: str, episodes: int, seed: int, overrides: dict | None = None,
                      video: str | Path | None = None,
                      traffic: int | str | dict | None = None) -> list[EpisodeRecord]:
    """Episodes of the noise-free scripted driver."""
    config = overlay(overrides or {}, {"net": net, "observation": {"type": "kinematics"}},
                     traffic_layer(traffic), strict=False)
    env = LaneFollowEnv(config, render_mode="rgb_array" if video else None)
    driver = ScriptedDriver(env)

    def policy(_obs):
        return driver.act()

    return episodes_with_policy(env, policy, episodes, seed, video, driver=driver)


def episodes_with_policy(env: LaneFollowEnv, policy, episodes: int, seed: int,
                         video: str | Path | None = None,
                         driver: ScriptedDriver | None = None, close: bool = True,
                         on_episode=None) -> list[EpisodeRecord]:
    """``episodes`` episodes of ``policy`` (observation -> action); episode i is reset with
    seed ``seed + i``. The env is closed afterwards unless ``close`` is False;
    ``on_episode(record)`` is called after each episode."""
    records, tracker = [], EpisodeTracker()
    writer = _VideoWriter(video, env.metadata["render_fps"]) if video else None
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=seed + episode)
            if driver is not None:
                driver.rng = np.random.default_rng(seed + episode)
                driver.reset()
            tracker.reset()
            record = None
            while record is None:
                obs, reward, terminated, truncated, info = env.step(policy(obs))
                if writer is not None:
                    writer.add(env.render())
                record = tracker.update(reward, terminated, truncated, info)
            records.append(record)
            if on_episode is not None:
                on_episode(record)
        if writer is not None:
            writer.finish()
    finally:
        if writer is not None:
            writer.abort()
        if close:
            env.close()
    return records


class _VideoWriter:
    """MP4 (or GIF) written to a temporary file and renamed when complete."""

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path, self.fps = Path(path), fps
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.gif = self.path.suffix.lower() == ".gif"
        handle, name = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.",
                                        suffix=".mp4")
        os.close(handle)
        self.tmp = Path(name)
        self.frames: list[np.ndarray] = []
        self.writer: cv2.VideoWriter | None = None

    def add(self, frame: np.ndarray) -> None:
        if self.gif:
            self.frames.append(frame[::2, ::2].copy())
            return
        if self.writer is None:
            height, width = frame.shape[:2]
            self.writer = cv2.VideoWriter(str(self.tmp), cv2.VideoWriter_fourcc(*"mp4v"),
                                          self.fps, (width, height))
        self.writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))

    def finish(self) -> None:
        if self.gif:
            _write_gif(self.frames, self.tmp, self.fps)
        elif self.writer is not None:
            self.writer.release()
        os.chmod(self.tmp, default_file_mode())
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.release()
        with contextlib.suppress(FileNotFoundError):
            self.tmp.unlink()


def _write_gif(frames: list[np.ndarray], path: Path, fps: float) -> None:
    from PIL import Image  # matplotlib depends on pillow

    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:],
                   duration=int(1000 / fps), loop=0)


def summary_row(run: str, net: str, summary: dict[str, Any]) -> dict[str, Any]:
    """One line of the batch matrix."""
    return {"run": run, "net": net, "episodes": summary["episodes"],
            "success_rate": summary["success_rate"], "return_mean": summary["return_mean"],
            "return_std": summary["return_std"], "distance_mean": summary["distance_mean"],
            "lateral_rmse": summary["lateral_rmse"], "mean_speed": summary["mean_speed"],
            **{f"per_km_{k}": v for k, v in summary["infractions_per_km"].items()}}


def evaluate_in_parallel(run: str | Path, episodes: int, seed: int = 1000) -> list:
    """Evaluation episodes seed..seed+episodes-1 of a run whose files are trusted (one
    this process wrote), split over two processes (one simulation each) when the machine
    has two cores; the records in episode order."""
    import queue
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import Manager, get_context

    jobs = min(2, os.cpu_count() or 1, episodes)
    with tqdm(total=episodes, desc="evaluate", unit="ep", dynamic_ncols=True) as bar:
        if jobs == 1:
            return evaluate_run(run, None, episodes, seed, trust=True,
                                on_episode=lambda _record: bar.update(1))
        first = (episodes + 1) // 2
        context = get_context("forkserver")
        with Manager() as manager, ProcessPoolExecutor(jobs, mp_context=context) as pool:
            done = manager.Queue()
            halves = [pool.submit(_evaluate_part, run, count, start, done) for count, start
                      in ((first, seed), (episodes - first, seed + first))]
            received = 0
            while received < episodes:
                try:
                    received += done.get(timeout=0.5)
                    bar.update(1)
                except queue.Empty:
                    if all(half.done() for half in halves):
                        break  # a part failed: its error is raised below
            return [record for half in halves for record in half.result()]


def _evaluate_part(run: str | Path, episodes: int, seed: int, done) -> list:
    """One process's share of :func:`evaluate_in_parallel`; puts 1 on ``done`` per
    episode."""
    from urbandrive.agents.vec import worker_process_setup

    worker_process_setup()
    return evaluate_run(run, None, episodes, seed, trust=True,
                        on_episode=lambda _record: done.put(1))
