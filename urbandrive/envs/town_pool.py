"""A pool of towns behind one env: each reset draws a town from ``np_random``.

``gym.make("urbandrive/LaneFollow-v0", net=["grid", "curvy", "my.net.xml"])``,
``net="procedural_0-499"`` or ``net={"procedural": {"seeds": [0, 499], "ranges": {...}}}``
(seeds inclusive; the towns of :mod:`urbandrive.netgen`, built on first use and cached;
every way to write towns is in :mod:`urbandrive.towns`). Every town runs the
same config, so the spaces are the same; ``info["town"]`` names the town of the episode.

The pool keeps one :class:`LaneFollowEnv` per town it has used, up to ``pool_size``
(least recently used first out; its network, raster memory map and observation go with
it), so a process's memory stays bounded however many towns it visits. libsumo runs one
simulation per process: the chosen town's env takes the simulation over with
``libsumo.load`` of its net. In a ``SubprocVecEnv`` each worker is seeded differently
and so draws its own towns.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import gymnasium as gym

from urbandrive.config import ConfigError, overlay
from urbandrive.envs.lane_follow import LaneFollowEnv, expand_shorthands
from urbandrive.towns import Town, names_several, parse_towns

POOL_SIZE = 8  # towns kept loaded per process


def is_pool(net: Any) -> bool:
    """Whether a ``net`` setting names several towns (a list, a mapping, or a
    ``procedural_A-B`` range; :mod:`urbandrive.towns`)."""
    return names_several(net)


def pool_towns(net: Any) -> list[Town]:
    """The towns a ``net`` setting names; procedural ones are built only when first drawn,
    a named net is looked up now (a missing file, by name). ConfigError for an empty
    pool."""
    towns = parse_towns(net)
    for town in towns:
        if town.seed is None:
            town.path()
    return towns


class TownPoolEnv(gym.Env):
    """:class:`LaneFollowEnv` over a pool of towns (see the module docstring).

    :param config: as LaneFollowEnv's; its ``net`` is a list or a procedural range
    :param pool_size: towns kept loaded in this process
    """

    metadata = LaneFollowEnv.metadata

    def __init__(self, config: dict[str, Any] | None = None, render_mode: str | None = None,
                 pool_size: int = POOL_SIZE, **overrides: Any) -> None:
        self.config = overlay(expand_shorthands(config), expand_shorthands(overrides),
                              strict=False)
        self.towns = pool_towns(self.config["net"])
        if pool_size < 1:
            raise ConfigError(f"pool_size must be at least 1, got {pool_size}")
        self.pool_size = pool_size
        self.render_mode = render_mode
        self._loaded: OrderedDict[int, LaneFollowEnv] = OrderedDict()
        self._active = self._env_for(0)  # the first town gives the spaces
        self.observation_space = self._active.observation_space
        self.action_space = self._active.action_space
        self.town_index = 0

    def town_net(self, index: int) -> str:
        """The net of town ``index`` (a procedural town is built on first use)."""
        return str(self.towns[index].path())

    def _env_for(self, index: int) -> LaneFollowEnv:
        if index in self._loaded:
            self._loaded.move_to_end(index)
            return self._loaded[index]
        env = LaneFollowEnv(overlay(self.config, {"net": self.town_net(index)}, strict=False),
                            render_mode=self.render_mode)
        if self._loaded and env.observation_space != self.observation_space:
            env.close()
            raise ConfigError(f"town {self.towns[index]!r} gives observations"
                              f" {env.observation_space}, the pool's first town"
                              f" {self.observation_space}")
        self._loaded[index] = env
        while len(self._loaded) > self.pool_size:
            _, oldest = self._loaded.popitem(last=False)
            oldest.close()
        return env

    def __getattr__(self, name: str) -> Any:
        """The current town's public state (``ego``, ``lane``, ``network``,
        ``observation_type``, ...), so that drivers and tools take a pool like one env."""
        active = self.__dict__.get("_active")
        if name.startswith("_") or active is None:
            raise AttributeError(name)
        return getattr(active, name)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.town_index = int(self.np_random.integers(len(self.towns)))
        self._active = self._env_for(self.town_index)
        inner_seed = int(self.np_random.integers(2**31 - 1))
        obs, info = self._active.reset(seed=inner_seed, options=options)
        return obs, self._with_town(info)

    def step(self, action):
        obs, reward, terminated, truncated, info = self._active.step(action)
        return obs, reward, terminated, truncated, self._with_town(info)

    def render(self):
        return self._active.render()

    def close(self) -> None:
        for env in self._loaded.values():
            env.close()
        self._loaded.clear()

    def _with_town(self, info: dict[str, Any]) -> dict[str, Any]:
        info["town"] = str(self._active.network.path)
        return info


def make_lane_follow(config: dict[str, Any] | None = None, render_mode: str | None = None,
                     **overrides: Any) -> gym.Env:
    """The entry point of ``urbandrive/LaneFollow-v0``: one town, or a pool of them."""
    net = overlay(expand_shorthands(config), expand_shorthands(overrides), strict=False).get(
        "net")
    cls = TownPoolEnv if is_pool(net) else LaneFollowEnv
    return cls(config, render_mode=render_mode, **overrides)
