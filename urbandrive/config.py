"""Configuration: defaults plus validated nested overrides.

Every env setting is declared once in :data:`SCHEMA`: its default, its unit (in the
comment) and its check, on one line; :data:`DEFAULT_CONFIG` is the nested dict of the
defaults. Adding a key is one edit. Users pass
overrides as keyword arguments (``gymnasium.make(id, net=..., observation={...})``)
or as a YAML file; :func:`overlay` deep-merges them and rejects unknown keys
with a message that names the key and suggests the closest valid one.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import re
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import yaml

from urbandrive.errors import ConfigError, InputNotFoundError


class Setting:
    """One config key: its default and the check its value must pass (None: any value).
    The unit goes in the comment on the key's line."""

    __slots__ = ("default", "check")

    def __init__(self, default: Any, check: Callable[[str, Any], None] | None = None) -> None:
        self.default, self.check = default, check


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"config key '{where}' must be a number, got {value!r}")
    if value != value or value in (float("inf"), float("-inf")):
        raise ConfigError(f"config key '{where}' must be finite, got {value!r}")
    return float(value)


def positive(where: str, value: Any) -> None:
    if _number(where, value) <= 0:
        raise ConfigError(f"config key '{where}' must be > 0, got {value!r}")


def in_range(low: float, high: float) -> Callable[[str, Any], None]:
    def check(where: str, value: Any) -> None:
        if not low <= _number(where, value) <= high:
            raise ConfigError(f"config key '{where}' must be in [{low}, {high}], got {value!r}")
    return check


def whole(low: int, high: int) -> Callable[[str, Any], None]:
    def check(where: str, value: Any) -> None:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"config key '{where}' must be an integer, got {value!r}")
        in_range(low, high)(where, value)
    return check


def optional(check: Callable[[str, Any], None]) -> Callable[[str, Any], None]:
    """``check``, or None."""
    def check_optional(where: str, value: Any) -> None:
        if value is not None:
            check(where, value)
    return check_optional


def subset_of(valid: tuple[str, ...], what: str) -> Callable[[str, Any], None]:
    def check(where: str, value: Any) -> None:
        unknown = set(value) - set(valid)
        if unknown:
            raise ConfigError(f"{where} has unknown {what} {sorted(unknown)}; valid:"
                              f" {', '.join(map(repr, valid))}")
    return check


def one_of(valid: tuple[str, ...]) -> Callable[[str, Any], None]:
    def check(where: str, value: Any) -> None:
        if value not in valid:
            raise ConfigError(f"{where} must be one of {', '.join(map(repr, valid))}, got"
                              f" {value!r}")
    return check


def vehicle_count(where: str, value: Any) -> None:
    if value != "auto" and (isinstance(value, bool) or not isinstance(value, int)
                            or not 0 <= value <= 100_000):
        raise ConfigError(f"config key '{where}' must be a whole number in [0, 100000] or"
                          f" 'auto', got {value!r}")


def densities(where: str, value: Any) -> None:
    if not isinstance(value, list | tuple) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and 0 <= v <= 1000
            for v in value):
        raise ConfigError(f"config key '{where}' must be a list of densities in [0, 1000]"
                          f" vehicles per km, e.g. [0, 5, 15], got {value!r}")


# what a latent observation can append; command, route_points, route_path(_near),
# route_pursuit (privileged: the route's path ahead) and path_obstacle (privileged: the
# nearest vehicle or walker on the route's driving line) need route.enabled; affordances
# and affordances_near (privileged: urbandrive/affordances.py) work with and without a
# route
LATENT_EXTRAS = ("speed", "speed_fraction", "action", "command", "route_points",
                 "route_path", "route_path_near", "route_pursuit", "affordances",
                 "affordances_near", "path_obstacle")
INFRACTIONS = ("off_road", "wrong_way", "collision", "stuck", "red_light", "sim_error",
               "off_route")
# red_light is counted (info["red_lights"], eval metrics) and ends an episode only when
# listed in termination.terminate_on; sim_error (SUMO lost the ego) always ends it;
# off_route (a legal move off the planned route) happens only with route.enabled.
PIXELS = whole(8, 2048)  # [px] a view's width or height

SCHEMA: dict[str, Any] = {
    # A bundled town name (see urbandrive/sumo_nets/README.md) or a path to any .net.xml[.gz].
    "net": Setting("grid"),
    "sim": {
        "step_length": Setting(0.1, positive),  # [s]
        "collision_check": Setting(True),  # SUMO's own collision detection on lanes (the env
        #                                    also tests footprints, which covers junctions)
        "time_to_teleport": Setting(60.0),  # [s] SUMO teleports a vehicle stuck this long (it
        #                                     breaks gridlocks of background traffic); -1: never
    },
    "traffic": {
        "vehicles": Setting(0, vehicle_count),  # background SUMO vehicles on random trips;
        #                                         "auto" = density x km
        "density": Setting(5.0, in_range(0.0, 1000.0)),  # [vehicles / km of drivable lane],
        #                                                  used when vehicles is "auto"
        "mix": Setting([], densities),  # [vehicles / km] a traffic mix: each reset draws
        #   one of these densities from np_random (e.g. [0, 5, 15]); overrides vehicles
        "pedestrians": Setting(0, vehicle_count),  # SUMO persons walking between random
        #   places of the sidewalks (none on a net without); "auto" = density x km
        "pedestrian_density": Setting(10.0, in_range(0.0, 1000.0)),  # [persons / km of
        #   sidewalk], used when pedestrians is "auto"
        "radius": Setting(2000.0, in_range(0.0, 1e6)),  # [m] trips start and end within
        #   this of the ego's spawn, densities count that region (0: the whole net;
        #   urbandrive/sim/traffic.py)
    },
    "ego": {
        "vtype": {  # written into a SUMO vType; the env reads the limits back from SUMO
            "vclass": Setting("passenger"),
            "length": Setting(4.5, positive),  # [m]
            "width": Setting(1.8, positive),  # [m]
            "height": Setting(1.5, positive),  # [m]
            "accel": Setting(2.6, positive),  # [m/s^2]
            "decel": Setting(4.5, positive),  # [m/s^2]
            "max_speed": Setting(13.89, positive),  # [m/s] 50 km/h
        },
        "wheelbase": Setting(2.7, positive),  # [m]
        "max_steer_deg": Setting(35.0, in_range(1.0, 80.0)),  # [deg] front wheel at |steer| 1
        "max_steer_change": Setting(None, optional(in_range(0.01, 2.0))),  # [per step] the
        #   steering command moves at most this far from the last one (learning-to-drive-
        #   in-5-minutes' MAX_STEERING_DIFF 0.15); None: no limit
        "allow_reverse": Setting(False),
        "max_reverse_speed": Setting(2.0),  # [m/s], used only with allow_reverse
        "initial_speed": Setting(0.0),  # [m/s] speed at spawn
    },
    "spawn": {
        "junction_margin": Setting(8.0),  # [m] keep spawns this far from both lane ends
    },
    "observation": {
        "type": Setting("camera"),  # camera | birdseye | kinematics | latent | semantic
        "vae": Setting(None),  # latent only: a VAE checkpoint's path (or a shipped one's name)
        "latent_extras": Setting([], subset_of(LATENT_EXTRAS, "entries")),  # latent and
        #   kinematics: append any of "speed" [m/s], "speed_fraction" (of the top speed),
        #   "action", the route's, "affordances"; camera: a Dict of the frame and these
        "camera": {
            "width": Setting(64, PIXELS),  # [px]
            "height": Setting(64, PIXELS),  # [px]
            "hfov_deg": Setting(90.0, in_range(10.0, 170.0)),  # [deg] horizontal field of view
            "mount_height": Setting(1.6, positive),  # [m] above the ground
            "pitch_deg": Setting(12.0, in_range(-30.0, 80.0)),  # [deg] downwards
            "offset_x": Setting(0.5),  # [m] forward of the vehicle centre
            "offset_y": Setting(0.0),  # [m] left of the vehicle centre
            "supersample": Setting(2, whole(1, 8)),  # render at this multiple, average down
            "fade_start": Setting(25.0),  # [m] ground starts fading into haze here
            "fade_end": Setting(70.0),  # [m] ground is fully haze from here on
        },
        "randomize": {  # camera domain randomisation, drawn per episode from np_random
            "enabled": Setting(False),
            "tint": Setting(0.08),  # per-channel gain within 1 +- tint
            "brightness": Setting(0.08),  # offset within +- brightness x 255
            "contrast": Setting(0.15),  # contrast within 1 +- contrast
            "noise_std": Setting(3.0),  # [levels of 255] Gaussian sensor noise, every frame
            "pitch_jitter_deg": Setting(1.0),  # [deg]
            "height_jitter": Setting(0.05),  # [m]
        },
        "birdseye": {
            "width": Setting(64, PIXELS),  # [px]
            "height": Setting(64, PIXELS),  # [px]
            "m_per_px": Setting(0.5, positive),  # [m/px]
            "ego_row_frac": Setting(0.75),  # ego centre row as a fraction of the height
        },
    },
    "render": {
        "px_per_m": Setting(6.0, in_range(0.5, 50.0)),  # [px/m] resolution of the town raster
        "tiles": Setting("auto", one_of(("auto", "always", "never"))),  # paint the town in
        #   tiles around the ego (render/tiles.py): auto = when one raster would pass 1.5 GB
        "cv2_threads": Setting(1, whole(0, 256)),  # OpenCV threads for this process (its
        #   thread pool costs more than it saves on 64x64 frames); 0 leaves OpenCV's setting
    },
    "reward": {
        "v_target": Setting(8.33, positive),  # [m/s] 30 km/h; no progress reward above it
        "weights": {  # named terms of _rewards(); reward = sum(weight * term)
            "progress": Setting(1.0),  # term: metres along the lane this step at <= v_target
            "live": Setting(-0.1),  # term: 1 while crawling slower than stuck_speed
            "infraction": Setting(0.0),  # term: 1 on the step an infraction ends the
            #                              episode; the paper's reward is 0 there
            "red_light": Setting(0.0),  # term: 1 on the step the ego enters a junction on red
            "collision": Setting(0.0),  # term: 1 on the step the ego collides (whether or
            #                             not the collision ends the episode)
            "steer": Setting(0.0),  # term: the squared steering command applied this step
        },
    },
    "termination": {
        "max_episode_steps": Setting(1000, whole(1, 10**9)),  # 1000 steps = 100 s at 0.1 s
        "stuck_speed": Setting(0.28),  # [m/s] 1 km/h
        "stuck_timeout": Setting(5.0),  # [s] crawling for this long ends the episode
        "wait_timeout": Setting(60.0, positive),  # [s] crawling while waiting (in a
        #   queue, for traffic at the junction ahead) ends it after this long; waiting at
        #   a red light never does
        "wrong_way_grace": Setting(1.0),  # [s] tolerated driving against the lane
        "offroad_margin": Setting(0.25),  # [m] footprint may overhang the drivable area
        "terminate_on": Setting(["off_road", "wrong_way", "collision", "stuck", "off_route"],
                                subset_of(INFRACTIONS, "infractions")),  # red_light too
    },
    "route": {  # a route planned at reset and told to the agent (urbandrive/route.py)
        "enabled": Setting(False),  # off: the paper's task, no route (LaneFollow-v0)
        "points": Setting(3, whole(1, 8)),  # junction exits ahead in info and route_points
        "point_noise": Setting(0.0, in_range(0.0, 100.0)),  # [m] std of each point's offset
        "point_scale": Setting(50.0, positive),  # [m] route_points are metres over this
        "path_scale": Setting(5.0, positive),  # [m] route_path(_near) are metres over this
        #   (points 1-26 m ahead: values of order 1, as the lane pose's)
        "path_line": Setting("driving", one_of(("driving", "centre"))),  # route_path(_near,
        #   _pursuit): the scripted driver's driving line, or the lane centre lines
        #   (LaneFollowEnv.route_path)
        "length": Setting(250.0, positive),  # [m] driven along the route = completion 1
        "in_sumo": Setting(True),  # SUMO drives the ego's route too: its approach to the
        #   next junction registers, and SUMO's vehicles give way where it has priority
    },
    "affordances": {  # per-frame affordances (urbandrive/affordances.py)
        "enabled": Setting(False),  # info["affordances"] each step, by name
    },
    "success": {  # an episode succeeds when it reaches max_episode_steps with no ending
        #           infraction and the ego has been on this much distinct road
        "min_road_covered": Setting(100.0, in_range(0.0, 1e7)),  # [m] info["road_covered"];
        #   circling at full lock on a wide road covers ~30 m however far it drives
    },
}

# The NoCrash-style traffic levels, by name, wherever a traffic density is asked for
# (``--traffic regular``, the benchmark's cells)
TRAFFIC_LEVELS = {"empty": 0.0, "regular": 5.0, "dense": 15.0}  # [vehicles / km of lane]
# [persons / km of sidewalk] at each level. NoCrash puts 50 (regular) and 250 (dense)
# pedestrians in CARLA's Town01, about 8.6 km of sidewalk (4.3 km of two-way road):
# about 6 and 29 per km; Town02's 50 and 150 on about 3.6 km are 14 and 42 per km.
PEDESTRIAN_LEVELS = {"empty": 0.0, "regular": 10.0, "dense": 30.0}


def traffic_level(name: str, pedestrians: bool = True) -> dict[str, Any]:
    """The ``traffic`` config section of a level: its vehicles and, unless
    ``pedestrians`` is False, its pedestrians (as NoCrash's levels have); ConfigError
    listing the levels."""
    if name not in TRAFFIC_LEVELS:
        raise ConfigError(f"unknown traffic level '{name}'; the levels are"
                          f" {', '.join(TRAFFIC_LEVELS)}")
    density = TRAFFIC_LEVELS[name]
    walkers = PEDESTRIAN_LEVELS[name] if pedestrians else 0.0
    return {"vehicles": "auto" if density else 0, "density": density,
            "pedestrians": "auto" if walkers else 0, "pedestrian_density": walkers}


def traffic_section(traffic: int | str | Mapping[str, Any]) -> dict[str, Any]:
    """A ``traffic`` config section from what ``--traffic`` takes: a number of vehicles,
    "auto" (the town's default density), a level's name, or a section already."""
    if isinstance(traffic, Mapping):
        return dict(traffic)
    if isinstance(traffic, str) and traffic in TRAFFIC_LEVELS:
        return traffic_level(traffic)
    return {"vehicles": traffic}


def _defaults(schema: dict[str, Any]) -> dict[str, Any]:
    return {key: _defaults(value) if isinstance(value, dict) else value.default
            for key, value in schema.items()}


def _checks(schema: dict[str, Any], path: str = "") -> list[tuple[str, Callable]]:
    found = []
    for key, value in schema.items():
        if isinstance(value, dict):
            found += _checks(value, f"{path}{key}.")
        elif value.check is not None:
            found.append((f"{path}{key}", value.check))
    return found


DEFAULT_CONFIG: dict[str, Any] = _defaults(SCHEMA)  # every env setting, with its default
CHECKS = _checks(SCHEMA)  # (dotted key, check) for validate_config



FREE_MAPPINGS = ("weights",)  # mappings whose keys are checked against the defaults but
#                               whose values are numbers (reward weights)


def overlay(*layers: Mapping[str, Any] | None, strict: bool = True,
            tagged: tuple[str, ...] = ()) -> dict[str, Any]:
    """Deep-merge ``layers`` left to right into a new dict (the inputs are not changed).

    Mappings merge key by key; any other value, lists included, replaces the one below.
    With ``strict`` every key of a later layer must exist in the first one (the schema),
    or :class:`ConfigError` names it and suggests the closest valid key. ``tagged`` names
    keys whose mapping is chosen by its ``type`` (an action noise): one of another
    ``type`` replaces the one below whole, one of the same type merges key by key. This
    is the one config merger of urbandrive: env config, run configs, hyperparameters,
    studies and sweeps.
    """
    merged = copy.deepcopy(dict(layers[0] or {})) if layers else {}
    for layer in layers[1:]:
        merged = _overlay_one(merged, layer or {}, strict, "", tagged)
    return merged


def _overlay_one(base: dict[str, Any], over: Mapping[str, Any], strict: bool,
                 path: str, tagged: tuple[str, ...] = ()) -> dict[str, Any]:
    merged = dict(base)
    for key, value in over.items():
        where = f"{path}{key}"
        if strict and key not in merged:
            raise ConfigError(_unknown_key_message(where, key, merged))
        below = merged.get(key)
        if key in tagged and isinstance(below, Mapping) and isinstance(value, Mapping) \
                and value.get("type", below.get("type")) != below.get("type"):
            merged[key] = copy.deepcopy(dict(value))
        elif isinstance(below, Mapping) and isinstance(value, Mapping):
            free = strict and key in FREE_MAPPINGS
            merged[key] = (_merge_weights(dict(below), value, where) if free
                           else _overlay_one(dict(below), value, strict, where + ".", tagged))
        elif isinstance(below, Mapping) and strict:
            raise ConfigError(f"config key '{where}' must be a mapping, got {value!r}")
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def _merge_weights(base: dict, value: Any, where: str) -> dict:
    if not isinstance(value, Mapping):
        raise ConfigError(f"config key '{where}' must be a mapping, got {value!r}")
    merged = dict(base)
    for name, weight in value.items():
        if name not in base:
            raise ConfigError(_unknown_key_message(f"{where}.{name}", name, base))
        merged[name] = float(weight)
    return merged


def _unknown_key_message(where: str, key: str, valid: Mapping[str, Any]) -> str:
    close = difflib.get_close_matches(str(key), [str(k) for k in valid], n=1)
    hint = f" Did you mean '{close[0]}'?" if close else ""
    return (f"unknown config key '{where}'.{hint} Valid keys here: "
            f"{', '.join(sorted(map(str, valid)))}.")


def make_config(overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Defaults merged with ``overrides``, then value-checked."""
    config = overlay(DEFAULT_CONFIG, overrides)
    validate_config(config)
    return config


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that reads ``1e-3`` as a number, as YAML 1.2 and every user
    do (PyYAML's YAML 1.1 resolver wants ``1.0e-3`` and reads ``1e-3`` as a string)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def yaml_load(text: str) -> Any:
    """Parse YAML literally (safe: never arbitrary objects), numbers as a user means them."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)


def parse_key_values(items: list[str] | tuple[str, ...], option: str) -> dict[str, Any]:
    """``["key=value", ...]`` -> dict, each value parsed literally by :func:`yaml_load`
    (never evaluated); ValueError naming ``option`` for an item without ``=``."""
    parsed = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{option} takes key=value, got '{item}'")
        parsed[key.strip()] = yaml_load(text)
    return parsed


def load_yaml_config(path: str | Path) -> dict[str, Any]:
    """Read overrides from a YAML file (``yaml.safe_load``; never arbitrary objects)."""
    path = Path(path)
    if not path.is_file():
        raise InputNotFoundError(f"config file not found: {path}")
    data = yaml_load(path.read_text()) or {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} must hold a mapping at the top level")
    return data


def validate_config(config: Mapping[str, Any]) -> None:
    """Check every value that has a check in :data:`SCHEMA` (those that would otherwise
    fail deep inside SUMO or the renderer)."""
    for dotted, check in CHECKS:
        check(dotted, get_path(config, dotted))


def get_path(config: Mapping[str, Any], dotted: str) -> Any:
    """``get_path(cfg, "a.b")`` is ``cfg["a"]["b"]``."""
    value: Any = config
    for part in dotted.split("."):
        value = value[part]
    return value



# -- typed configs ------------------------------------------------------------------------
Typed = TypeVar("Typed", bound="TypedConfig")


class TypedConfig(Mapping):
    """Base of urbandrive's typed configs: a dataclass read strictly from a mapping (a
    YAML file), written back as the same mapping, and read like one (``config["algo"]``,
    ``config.get("profile")``) as well as by attribute.

    - :attr:`OPTIONAL` fields are left out of the mapping while at their default, so that
      a key an older file lacks stays absent;
    - :attr:`REQUIRED` fields must be in a mapping read with :meth:`from_dict`;
    - :attr:`NESTED` maps a field to the typed config its mapping is read as.

    Unknown keys are refused with :class:`ConfigError`, naming the key and the known ones
    (MetaDrive's strict config); :meth:`update` merges with :func:`overlay`.
    """

    OPTIONAL: ClassVar[tuple[str, ...]] = ()
    REQUIRED: ClassVar[tuple[str, ...]] = ()
    NESTED: ClassVar[dict[str, type[TypedConfig]]] = {}

    @classmethod
    def keys_known(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def default(cls, name: str) -> Any:
        """The default of field ``name`` (what a parser's flag defaults to)."""
        found = {f.name: f for f in dataclasses.fields(cls)}[name]
        if found.default_factory is not dataclasses.MISSING:
            return found.default_factory()
        return found.default

    @classmethod
    def from_dict(cls: type[Typed], data: Mapping[str, Any] | None, where: str = "config",
                  complete: bool = True) -> Typed:
        """The config ``data`` holds; ConfigError for an unknown key, and with
        ``complete`` for a missing :attr:`REQUIRED` one (else it takes its default)."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where} must be a mapping, got {data!r}")
        cls._check_keys(data, where)
        missing = [name for name in cls.REQUIRED if name not in data and complete]
        if missing:
            raise ConfigError(f"{where} lacks {', '.join(missing)}")
        return cls(**{key: cls._read(key, value, where) for key, value in data.items()})

    @classmethod
    def _check_keys(cls, data: Mapping[str, Any], where: str) -> None:
        known = cls.keys_known()
        for key in data:
            if key not in known:
                raise ConfigError(f"{where}: " + _unknown_key_message(str(key), key,
                                                                      dict.fromkeys(known)))

    @classmethod
    def _read(cls, key: str, value: Any, where: str) -> Any:
        nested = cls.NESTED.get(key)
        if nested is None or isinstance(value, nested):
            return value
        return nested.from_dict(value, f"{where}: {key}")

    def to_dict(self) -> dict[str, Any]:
        """The plain mapping (what the YAML file holds), nested configs as dicts."""
        return {key: value.to_dict() if isinstance(value, TypedConfig) else copy.deepcopy(value)
                for key, value in self.items()}

    def update(self: Typed, changes: Mapping[str, Any], where: str | None = None) -> Typed:
        """Merge ``changes`` in place (mappings key by key, by :func:`overlay`; other
        values replace); ConfigError naming an unknown key and ``where`` the changes come
        from. Returns this config."""
        where = where or type(self).__name__
        self._check_keys(changes, where)
        for key, value in changes.items():
            below = getattr(self, key)
            if isinstance(below, Mapping) and isinstance(value, Mapping):
                value = overlay(dict(below), value, strict=False)
            setattr(self, key, self._read(key, value, where))
        return self

    def _present(self) -> list[str]:
        return [f.name for f in dataclasses.fields(self) if f.name not in self.OPTIONAL
                or getattr(self, f.name) != self.default(f.name)]

    def __getitem__(self, key: str) -> Any:
        if key not in self._present():
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(self._present())

    def __len__(self) -> int:
        return len(self._present())

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Mapping):
            return NotImplemented
        return self.to_dict() == (other.to_dict() if isinstance(other, TypedConfig)
                                  else dict(other))

    __hash__ = None  # type: ignore[assignment]  (mutable)
