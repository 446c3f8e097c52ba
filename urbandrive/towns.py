"""One way to name towns, in every setting, command and study.

A town is written as

- a bundled town's or a shipped real city's name (``grid``, ``wildau``), or the path of
  a ``.net.xml`` / ``.net.xml.gz`` file;
- ``procedural_N``: the procedural town of seed N (:mod:`urbandrive.netgen`, built on
  first use and cached);
- ``procedural_A-B``: the procedural towns of seeds A to B, inclusive: a pool to train
  on, each of its towns to evaluate on.

The env's ``net`` takes one of these, a list of them, or the mapping
``{procedural: {seeds: [A, B], ranges: {...}}}`` (a range of towns drawn with other
generator ranges). :func:`parse_towns` reads every form into :class:`Town` values;
:attr:`Town.label` is the name tables and ``info["town"]`` use.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from urbandrive.errors import ConfigError
from urbandrive.netgen import check_ranges, generate_town, town_label

PROCEDURAL = re.compile(r"^procedural_(\d+)(?:-(\d+))?$")
PROCEDURAL_HINT = ("write procedural_N for one procedural town or procedural_A-B with"
                   " A <= B for a range, e.g. procedural_0-15")


@dataclass(frozen=True)
class Town:
    """One town: a net by name or path, or the procedural town of ``seed``."""

    net: str | None = None  # a bundled or real town's name, or a net file's path
    seed: int | None = None  # a procedural town's seed
    ranges: dict[str, Any] | None = field(default=None, compare=False, hash=False)

    @property
    def label(self) -> str:
        """``procedural_<seed>`` (also for a cached procedural town's file), or the net
        file's stem (``grid``)."""
        return f"procedural_{self.seed}" if self.seed is not None else town_label(str(self.net))

    def path(self) -> Path:
        """The town's net file; a procedural town is built on first use."""
        if self.seed is not None:
            return generate_town(self.seed, self.ranges)
        from urbandrive.sim.network import resolve_net_path

        return resolve_net_path(str(self.net))


def procedural_seeds(text: Any) -> tuple[int, int] | None:
    """``"procedural_0-15"`` -> (0, 15), ``"procedural_7"`` -> (7, 7); None for any other
    name or path. ConfigError for a ``procedural_`` name that is neither."""
    if not isinstance(text, str) or not text.startswith("procedural_"):
        return None
    match = PROCEDURAL.match(text)
    first, last = (int(match[1]), int(match[2] or match[1])) if match else (1, 0)
    if first > last:
        raise ConfigError(f"'{text}' is no procedural town or range; {PROCEDURAL_HINT}")
    return first, last


def names_several(net: Any) -> bool:
    """Whether a ``net`` setting names several towns: a list, a mapping, or a
    ``procedural_A-B`` range of more than one town."""
    if isinstance(net, (list, tuple, dict)):
        return True
    seeds = procedural_seeds(net)
    return seeds is not None and seeds[0] != seeds[1]


def parse_towns(net: Any) -> list[Town]:
    """Every town a ``net`` setting names, in order (see the module docstring).
    ConfigError for an empty list or range, or a malformed mapping."""
    if isinstance(net, dict):
        return _procedural_mapping(net)
    if isinstance(net, (list, tuple)):
        if not net:
            raise ConfigError("net is an empty list of towns; give at least one name or path")
        return [town for item in net for town in parse_towns(item)]
    seeds = procedural_seeds(net)
    if seeds is not None:
        return [Town(seed=seed) for seed in range(seeds[0], seeds[1] + 1)]
    return [Town(net=str(net))]


def town_file(net: Any) -> Path:
    """The net file of the one town ``net`` names. ConfigError when it names several:
    a pool runs behind ``gym.make`` (:func:`urbandrive.envs.town_pool.make_lane_follow`)."""
    towns = parse_towns(net)
    if len(towns) != 1:
        raise ConfigError(f"net {net!r} names {len(towns)} towns; LaneFollowEnv drives one,"
                          " gym.make('urbandrive/LaneFollow-v0', net=...) drives a pool")
    return towns[0].path()


def town_paths(towns: list[Any]) -> list[str]:
    """The net files of every town ``towns`` name (procedural ones built and cached), in
    order, without repeats."""
    return list(dict.fromkeys(str(town.path()) for item in towns
                              for town in parse_towns(item)))


def _procedural_mapping(net: dict[str, Any]) -> list[Town]:
    spec = net.get("procedural")
    if set(net) - {"procedural"} or not isinstance(spec, dict) or \
            set(spec) - {"seeds", "ranges"}:
        raise ConfigError(f"net as a mapping takes {{procedural: {{seeds: [first, last],"
                          f" ranges: {{...}}}}}}, got {net!r}")
    seeds = spec.get("seeds")
    if (not isinstance(seeds, (list, tuple)) or len(seeds) != 2
            or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds)
            or seeds[0] > seeds[1]):
        raise ConfigError(f"net.procedural.seeds is [first, last] with first <= last,"
                          f" got {seeds!r}: the procedural range is empty")
    check_ranges(spec.get("ranges"))
    return [Town(seed=seed, ranges=spec.get("ranges")) for seed in
            range(seeds[0], seeds[1] + 1)]
