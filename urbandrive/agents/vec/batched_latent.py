""":class:`BatchedLatentVecEnv` wraps a vec env of *camera* workers and encodes all frames
of a step in one batched call of the frozen VAE encoder in the learner process, giving
what the ``latent`` observation type gives (latent mean, then ``latent_extras``, both
computed by :mod:`urbandrive.observations`). The workers' envs are wrapped in
:class:`LatentExtrasInfo`, which reports the extras in their infos."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvObs,
    VecEnvStepReturn,
    VecEnvWrapper,
)

from urbandrive.agents.vec.shm_vec_env import STEP_INFO_KEYS
from urbandrive.observations import (
    LATENT_BOUND,
    ROUTE_POINTS,
    latent_extras,
    latent_extras_size,
)

EXTRAS_KEY = "latent_extras"  # the info key the camera workers put the latent extras in


class LatentExtrasInfo(gym.Wrapper):
    """Puts :func:`urbandrive.observations.latent_extras` in ``info["latent_extras"]`` at
    every reset and step (in the camera workers of a :class:`BatchedLatentVecEnv`)."""

    def __init__(self, env: gym.Env, extras: Sequence[str]) -> None:
        super().__init__(env)
        latent_extras_size(extras)  # an unknown name, by name
        self.extras = list(extras)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        info[EXTRAS_KEY] = latent_extras(self.env.unwrapped, self.extras)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info[EXTRAS_KEY] = latent_extras(self.env.unwrapped, self.extras)
        return obs, reward, terminated, truncated, info


class BatchedLatentVecEnv(VecEnvWrapper):
    """Camera workers, latent observations: each step's frames (and the terminal frames
    of episodes that ended) go through the frozen VAE encoder in one batched call in this
    process. Observations equal the ``latent`` type's to float rounding: the clipped
    latent mean, then the ``extras`` that the workers report in ``info["latent_extras"]``
    (wrap their envs in :class:`LatentExtrasInfo`; with a :class:`SharedMemoryVecEnv`
    give it ``info_keys`` from :func:`latent_info_keys`). The key is removed from the
    infos returned.

    :param venv: a vec env of camera observations, uint8 (H, W, 3)
    :param encoder: a :class:`urbandrive.vae.model.FrozenEncoder`
    :param extras: the ``latent_extras`` names, as in the env config
    """

    def __init__(self, venv: VecEnv, encoder, extras: Sequence[str] = (),
                 route_points: int = ROUTE_POINTS) -> None:
        frames = venv.observation_space
        if not (isinstance(frames, spaces.Box) and frames.dtype == np.uint8
                and len(frames.shape) == 3 and frames.shape[2] == 3):
            raise ValueError(f"BatchedLatentVecEnv needs camera frames, uint8 (H, W, 3), got"
                             f" {frames}")
        self.encoder, self.extras, self.bound = encoder, list(extras), LATENT_BOUND
        size = encoder.latent_dim + latent_extras_size(self.extras, route_points)
        space = spaces.Box(-LATENT_BOUND, LATENT_BOUND, (size,), np.float32)
        super().__init__(venv, observation_space=space)

    def reset(self) -> VecEnvObs:
        frames = self.venv.reset()
        extras = [self._extras(info, i, pop=False) for i, info in
                  enumerate(self.venv.reset_infos)]
        return self._encode(frames, extras)

    def step_wait(self) -> VecEnvStepReturn:
        frames, rewards, dones, infos = self.venv.step_wait()
        ended = np.flatnonzero(dones).tolist()
        terminal = [self._extras(infos[i], i, pop=True) for i in ended]
        extras = [self._extras(self.venv.reset_infos[i], i, pop=False) if dones[i]
                  else self._extras(infos[i], i, pop=True) for i in range(len(infos))]
        if ended:
            last = np.stack([infos[i]["terminal_observation"] for i in ended])
            latents = self._encode(np.concatenate([frames, last]), extras + terminal)
            for row, i in enumerate(ended, start=len(infos)):
                infos[i]["terminal_observation"] = latents[row]
            return latents[:len(infos)], rewards, dones, infos
        return self._encode(frames, extras), rewards, dones, infos

    def _extras(self, info: dict[str, Any], i: int, pop: bool) -> np.ndarray:
        if not self.extras:
            if pop:
                info.pop(EXTRAS_KEY, None)
            return np.zeros(0, np.float32)
        if EXTRAS_KEY not in info:
            raise KeyError(f"env {i}'s info has no {EXTRAS_KEY!r}: wrap the worker envs in"
                           " LatentExtrasInfo (make_batched_latent_vec_env does)")
        value = info.pop(EXTRAS_KEY) if pop else info[EXTRAS_KEY]
        return np.asarray(value, np.float32)

    def _encode(self, frames: np.ndarray, extras: list[np.ndarray]) -> np.ndarray:
        """(N, H, W, 3) uint8 frames and N extras -> (N, size) float32, one encoder call."""
        latents = np.clip(self.encoder(frames), -self.bound, self.bound)
        return np.concatenate([latents, np.stack(extras)], axis=1, dtype=np.float32)


def latent_info_keys(extras: Sequence[str], route_points: int = ROUTE_POINTS
                     ) -> dict[str, int]:
    """``info_keys`` for a :class:`SharedMemoryVecEnv` of :class:`LatentExtrasInfo` envs."""
    keys = dict.fromkeys(STEP_INFO_KEYS, 1)
    size = latent_extras_size(extras, route_points)
    if size:
        keys[EXTRAS_KEY] = size
    return keys
