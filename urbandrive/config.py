"""Configuration: defaults plus validated nested overrides.

Every env setting lives in one nested dict, :data:`DEFAULT_CONFIG`. Users pass
overrides as keyword arguments (``gymnasium.make(id, net=..., observation={...})``)
or as a YAML file; :func:`overlay` deep-merges them and rejects unknown keys
with a message that names the key and suggests the closest valid one.
"""

from __future__ import annotations

import copy
import difflib
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

DEFAULT_CONFIG: dict[str, Any] = {
    # A bundled town name (see sumo_nets/README.md) or a path to any .net.xml[.gz].
    "net": "grid",
    "sim": {
        "step_length": 0.1,  # [s]
        "collision_check": True,  # SUMO's own collision detection on lanes (the env also
        #                           tests footprints, which covers junctions)
        "time_to_teleport": 60.0,  # [s] SUMO teleports a vehicle stuck this long (it breaks
        #                            gridlocks of background traffic); -1 disables it
    },
    "traffic": {
        "vehicles": 0,  # background SUMO vehicles on random trips; "auto" = density x km
        "density": 5.0,  # [vehicles / km of drivable lane], used when vehicles is "auto"
    },
    "ego": {
        "vtype": {  # written into a SUMO vType; the env reads the limits back from SUMO
            "vclass": "passenger",
            "length": 4.5,  # [m]
            "width": 1.8,  # [m]
            "height": 1.5,  # [m]
            "accel": 2.6,  # [m/s^2]
            "decel": 4.5,  # [m/s^2]
            "max_speed": 13.89,  # [m/s] 50 km/h
        },
        "wheelbase": 2.7,  # [m]
        "max_steer_deg": 35.0,  # [deg] front wheel angle at |steer| = 1
        "allow_reverse": False,
        "max_reverse_speed": 2.0,  # [m/s], used only with allow_reverse
        "initial_speed": 0.0,  # [m/s] speed at spawn
    },
    "spawn": {
        "junction_margin": 8.0,  # [m] keep spawns this far from both lane ends
    },
    "observation": {
        "type": "camera",  # camera | birdseye | kinematics | latent
        "vae": None,  # latent only: path of a VAE checkpoint from 'train.py vae'
        "latent_extras": [],  # latent only: append any of "speed" [m/s], "speed_fraction"
        #                       (of the top speed), "action" (see LatentObservation)
        "camera": {
            "width": 64,  # [px]
            "height": 64,  # [px]
            "hfov_deg": 90.0,  # [deg] horizontal field of view
            "mount_height": 1.6,  # [m] above the ground
            "pitch_deg": 12.0,  # [deg] downwards
            "offset_x": 0.5,  # [m] forward of the vehicle centre
            "offset_y": 0.0,  # [m] left of the vehicle centre
            "supersample": 2,  # render at this multiple of the size, then average down
            "fade_start": 25.0,  # [m] ground starts fading into haze here
            "fade_end": 70.0,  # [m] ground is fully haze from here on
        },
        "randomize": {  # camera domain randomisation, drawn per episode from np_random
            "enabled": False,
            "tint": 0.08,  # per-channel gain within 1 +- tint
            "brightness": 0.08,  # offset within +- brightness x 255
            "contrast": 0.15,  # contrast within 1 +- contrast
            "noise_std": 3.0,  # [levels of 255] Gaussian sensor noise, every frame
            "pitch_jitter_deg": 1.0,  # [deg]
            "height_jitter": 0.05,  # [m]
        },
        "birdseye": {
            "width": 64,  # [px]
            "height": 64,  # [px]
            "m_per_px": 0.5,  # [m/px]
            "ego_row_frac": 0.75,  # ego centre row as a fraction of the height (heading up)
        },
    },
    "render": {
        "px_per_m": 6.0,  # [px/m] resolution of the town raster
        "cv2_threads": 1,  # OpenCV threads for this process (its thread pool costs more
        #                    than it saves on 64x64 frames); 0 leaves OpenCV's setting
    },
    "reward": {
        "v_target": 8.33,  # [m/s] 30 km/h; no progress reward above it
        "weights": {  # named terms of _rewards(); reward = sum(weight * term)
            "progress": 1.0,  # term: metres driven along the lane this step at <= v_target
            "live": -0.1,  # term: 1 while crawling slower than stuck_speed
            "infraction": 0.0,  # term: 1 on the step an infraction ends the episode; the
            #                     paper's reward is 0 there (the other terms are dropped)
            "red_light": 0.0,  # term: 1 on the step the ego enters a junction on red
        },
    },
    "termination": {
        "max_episode_steps": 1000,  # truncation; 1000 steps = 100 s at 0.1 s
        "stuck_speed": 0.28,  # [m/s] 1 km/h
        "stuck_timeout": 5.0,  # [s] crawling for this long ends the episode
        "wrong_way_grace": 1.0,  # [s] tolerated driving against the lane
        "offroad_margin": 0.25,  # [m] footprint may overhang the drivable area by this much
        "terminate_on": ["off_road", "wrong_way", "collision", "stuck"],  # red_light too
    },
    "success": {  # an episode succeeds when it reaches max_episode_steps with no ending
        #           infraction and the ego has been on this much distinct road
        "min_road_covered": 100.0,  # [m] info["road_covered"]; circling at full lock on a
        #                             wide road covers ~30 m however far it drives
    },
}

LATENT_EXTRAS = ("speed", "speed_fraction", "action")  # what a latent observation can append
INFRACTIONS = ("off_road", "wrong_way", "collision", "stuck", "red_light", "sim_error")
# red_light is counted (info["red_lights"], eval metrics) and ends an episode only when
# listed in termination.terminate_on; sim_error (SUMO lost the ego) always ends it.


class ConfigError(ValueError):
    """A configuration key or value is not valid."""


FREE_MAPPINGS = ("weights",)  # mappings whose keys are checked against the defaults but
#                               whose values are numbers (reward weights)


def overlay(*layers: Mapping[str, Any] | None, strict: bool = True) -> dict[str, Any]:
    """Deep-merge ``layers`` left to right into a new dict (the inputs are not changed).

    Mappings merge key by key; any other value, lists included, replaces the one below.
    With ``strict`` every key of a later layer must exist in the first one (the schema),
    or :class:`ConfigError` names it and suggests the closest valid key. This is the one
    config merger of urbandrive: env config, study agents, hyperparameter profiles.
    """
    merged = copy.deepcopy(dict(layers[0] or {})) if layers else {}
    for layer in layers[1:]:
        merged = _overlay_one(merged, layer or {}, strict, "")
    return merged


def _overlay_one(base: dict[str, Any], over: Mapping[str, Any], strict: bool,
                 path: str) -> dict[str, Any]:
    merged = dict(base)
    for key, value in over.items():
        where = f"{path}{key}"
        if strict and key not in merged:
            raise ConfigError(_unknown_key_message(where, key, merged))
        below = merged.get(key)
        if isinstance(below, dict) and isinstance(value, Mapping):
            free = strict and key in FREE_MAPPINGS
            merged[key] = (_merge_weights(below, value, where) if free
                           else _overlay_one(below, value, strict, where + "."))
        elif isinstance(below, dict) and strict:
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
            raise ValueError(f"{option} takes key=value, got '{item}'")
        parsed[key.strip()] = yaml_load(text)
    return parsed


def load_yaml_config(path: str | Path) -> dict[str, Any]:
    """Read overrides from a YAML file (``yaml.safe_load``; never arbitrary objects)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config file not found: {path}")
    data = yaml_load(path.read_text()) or {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} must hold a mapping at the top level")
    return data


def validate_config(config: Mapping[str, Any]) -> None:
    """Check the values that would otherwise fail deep inside SUMO or the renderer."""
    _positive(config, "sim.step_length")
    for key in ("length", "width", "height", "accel", "decel", "max_speed"):
        _positive(config, f"ego.vtype.{key}")
    _positive(config, "ego.wheelbase")
    _in_range(config, "ego.max_steer_deg", 1.0, 80.0)
    for name in ("camera", "birdseye"):
        _int_in_range(config, f"observation.{name}.width", 8, 2048)
        _int_in_range(config, f"observation.{name}.height", 8, 2048)
    _in_range(config, "observation.camera.hfov_deg", 10.0, 170.0)
    _in_range(config, "observation.camera.pitch_deg", -30.0, 80.0)
    _positive(config, "observation.camera.mount_height")
    _int_in_range(config, "observation.camera.supersample", 1, 8)
    _positive(config, "observation.birdseye.m_per_px")
    _in_range(config, "render.px_per_m", 0.5, 50.0)
    _int_in_range(config, "render.cv2_threads", 0, 256)
    _positive(config, "reward.v_target")
    _int_in_range(config, "termination.max_episode_steps", 1, 10**9)
    _in_range(config, "success.min_road_covered", 0.0, 1e7)
    vehicles = config["traffic"]["vehicles"]
    if vehicles != "auto" and (isinstance(vehicles, bool) or not isinstance(vehicles, int)
                               or not 0 <= vehicles <= 100_000):
        raise ConfigError(f"config key 'traffic.vehicles' must be a whole number in"
                          f" [0, 100000] or 'auto', got {vehicles!r}")
    _in_range(config, "traffic.density", 0.0, 1000.0)
    extras = set(config["observation"]["latent_extras"]) - set(LATENT_EXTRAS)
    if extras:
        raise ConfigError(f"observation.latent_extras has unknown entries {sorted(extras)};"
                          f" valid: {', '.join(map(repr, LATENT_EXTRAS))}")
    unknown = set(config["termination"]["terminate_on"]) - set(INFRACTIONS)
    if unknown:
        raise ConfigError(f"termination.terminate_on has unknown infractions {sorted(unknown)};"
                          f" valid: {list(INFRACTIONS)}")


def get_path(config: Mapping[str, Any], dotted: str) -> Any:
    """``get_path(cfg, "a.b")`` is ``cfg["a"]["b"]``."""
    value: Any = config
    for part in dotted.split("."):
        value = value[part]
    return value


def _number(config: Mapping[str, Any], dotted: str) -> float:
    value = get_path(config, dotted)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"config key '{dotted}' must be a number, got {value!r}")
    if value != value or value in (float("inf"), float("-inf")):
        raise ConfigError(f"config key '{dotted}' must be finite, got {value!r}")
    return float(value)


def _positive(config: Mapping[str, Any], dotted: str) -> None:
    if _number(config, dotted) <= 0:
        raise ConfigError(f"config key '{dotted}' must be > 0, got {get_path(config, dotted)!r}")


def _in_range(config: Mapping[str, Any], dotted: str, low: float, high: float) -> None:
    value = _number(config, dotted)
    if not low <= value <= high:
        raise ConfigError(f"config key '{dotted}' must be in [{low}, {high}], got {value!r}")


def _int_in_range(config: Mapping[str, Any], dotted: str, low: int, high: int) -> None:
    value = get_path(config, dotted)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"config key '{dotted}' must be an integer, got {value!r}")
    _in_range(config, dotted, low, high)
