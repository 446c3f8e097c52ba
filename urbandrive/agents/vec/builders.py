"""Vec envs from an env config: the one env builder every vectoriser uses (:func:`env_fn`),
and the vectorisers: in this process, SB3's ``SubprocVecEnv``, or the package's
shared-memory vec env, with a latent observation encoded in batches."""

from __future__ import annotations

import functools
import multiprocessing as mp
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from urbandrive.agents.vec.batched_latent import (
    BatchedLatentVecEnv,
    LatentExtrasInfo,
    latent_info_keys,
)
from urbandrive.agents.vec.shm_vec_env import SharedMemoryVecEnv
from urbandrive.agents.vec.worker import worker_process_setup
from urbandrive.config import DEFAULT_CONFIG, ConfigError, overlay
from urbandrive.envs.lane_follow import expand_shorthands
from urbandrive.envs.town_pool import make_lane_follow
from urbandrive.vae.model import FrozenEncoder, check_camera, load_vae_cached

VECTORIZERS = ("shm", "subproc")  # for n_envs > 1: shared memory, or SB3's SubprocVecEnv


def _make_env(config: dict[str, Any], extras: list[str] | None, monitor: bool) -> gym.Env:
    if mp.parent_process() is not None:  # in any worker (SubprocVecEnv's too)
        worker_process_setup()
    env = make_lane_follow(config)  # one town, or a pool of them
    if extras is not None:
        env = LatentExtrasInfo(env, extras)
    if monitor:
        env = Monitor(env)
    return env


def env_fn(config: dict[str, Any], extras: Sequence[str] | None = None,
           monitor: bool = True) -> Callable[[], gym.Env]:
    """A picklable builder of one env from ``config`` (a pool of towns or one), wrapped
    in :class:`LatentExtrasInfo` when ``extras`` is given and in SB3's Monitor. In a
    worker process it first calls ``worker_process_setup`` (one torch thread, no SIGINT)."""
    return functools.partial(_make_env, config, None if extras is None else list(extras),
                             monitor)


def split_latent_config(env_config: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """An env config of observation type ``latent`` -> (the workers' config, of type
    camera, without the VAE; the learner's latent settings: the full observation config,
    ``vae``, ``latent_extras`` and ``camera`` included)."""
    config = expand_shorthands(env_config)
    observation = overlay(DEFAULT_CONFIG["observation"], config.get("observation"))
    if observation["type"] != "latent":
        raise ConfigError(f"a batched latent env needs observation.type latent, got"
                         f" {observation['type']!r}")
    if not observation["vae"]:
        raise ConfigError("observation type 'latent' needs observation.vae, the path of a"
                         " checkpoint from 'python train.py vae'.")
    camera_only = {"type": "camera", "vae": None, "latent_extras": []}
    worker = overlay(config, {"observation": camera_only}, strict=False)
    return worker, observation


def make_batched_latent_vec_env(env_config: dict[str, Any], n_envs: int,
                                seed: int | None = None, start_method: str = "forkserver",
                                monitor: bool = True) -> BatchedLatentVecEnv:
    """``n_envs`` camera workers on shared memory, encoded in this process in batches:
    the observations of ``env_config`` (observation type ``latent``)."""
    worker, observation = split_latent_config(env_config)
    model, meta = load_vae_cached(observation["vae"])  # a bad checkpoint fails here
    check_camera(meta, observation["camera"], observation["vae"])
    extras = list(observation["latent_extras"])
    points = overlay(DEFAULT_CONFIG["route"], worker.get("route"))["points"]
    venv = SharedMemoryVecEnv([env_fn(worker, extras, monitor) for _ in range(n_envs)],
                              start_method, info_keys=latent_info_keys(extras, points))
    try:
        vec = BatchedLatentVecEnv(venv, FrozenEncoder(model), extras, points)
    except BaseException:
        venv.close()
        raise
    if seed is not None:
        vec.seed(seed)
    return vec


def make_shared_memory_vec_env(env_config: dict[str, Any], n_envs: int,
                               seed: int | None = None, start_method: str = "forkserver",
                               monitor: bool = True, batched_latent: bool = True) -> VecEnv:
    """``n_envs`` envs of ``env_config``, one worker process each, on shared memory; a
    ``latent`` observation is encoded in this process in batches unless
    ``batched_latent`` is False (then each worker encodes its own frames)."""
    if n_envs < 1:
        raise ConfigError(f"n_envs must be at least 1, got {n_envs}")
    observation = expand_shorthands(env_config).get("observation") or {}
    if batched_latent and observation.get("type") == "latent":
        return make_batched_latent_vec_env(env_config, n_envs, seed, start_method, monitor)
    vec = SharedMemoryVecEnv([env_fn(env_config, None, monitor) for _ in range(n_envs)],
                             start_method)
    if seed is not None:
        vec.seed(seed)
    return vec


def make_vec_env(env_config: dict[str, Any], n_envs: int, seed: int,
                 vectorizer: str = "shm") -> VecEnv:
    """``n_envs`` envs: in this process for 1; otherwise one worker process each
    (libsumo runs one simulation per process), stepping on shared memory with a latent
    observation encoded here in batches (``shm``, :func:`make_shared_memory_vec_env`), or
    SB3's ``SubprocVecEnv`` (``subproc``)."""
    if n_envs < 1:
        raise ConfigError(f"--n-envs must be at least 1, got {n_envs}")
    if vectorizer not in VECTORIZERS:
        raise ConfigError(f"unknown vectorizer '{vectorizer}'; choose one of"
                         f" {', '.join(VECTORIZERS)}")
    if n_envs > 1 and vectorizer == "shm":
        return make_shared_memory_vec_env(env_config, n_envs, seed)
    factories = [env_fn(env_config) for _ in range(n_envs)]
    vec = DummyVecEnv(factories) if n_envs == 1 else SubprocVecEnv(factories,
                                                                  start_method="forkserver")
    vec.seed(seed)
    return vec
