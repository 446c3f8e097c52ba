"""Observation types, chosen by ``config["observation"]["type"]`` through a registry.

Each type knows its Gymnasium space and turns the env's current state into an
observation. The env stays unaware of what the agent sees.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces

from urbandrive.affordances import (
    AFFORDANCES,
    NEAR_AFFORDANCES,
    PATH_OBSTACLE,
    affordance_vector,
    affordances,
    near_vector,
    path_obstacle_vector,
)
from urbandrive.config import DEFAULT_CONFIG, LATENT_EXTRAS, ConfigError
from urbandrive.render.birdseye import BirdseyeView
from urbandrive.render.camera import CameraSpec, FrontCamera
from urbandrive.render.randomize import CameraRandomizer
from urbandrive.route import (
    COMMANDS,
    NEAR_PATH_DISTANCES,
    PATH_DISTANCES,
    command_one_hot,
    pursuit_lookahead,
)

if TYPE_CHECKING:
    from urbandrive.envs.lane_follow import LaneFollowEnv

CURVATURE_LOOKAHEAD = 10.0  # [m] window for the kinematics curvature estimate
SENSE_MARGIN = 10.0  # [m] vehicles this far beyond a view's reach are reported too
LATENT_BOUND = 1000.0  # latent means are O(1); the box is finite so checkers accept it
ROUTE_POINTS = DEFAULT_CONFIG["route"]["points"]  # junction exits in route_points
# values each latent extra appends, in the order appended; route_points: 2 per point
LATENT_EXTRA_SIZES = dict(zip(LATENT_EXTRAS, (1, 1, 2, len(COMMANDS), 2,
                                             2 * len(PATH_DISTANCES),
                                             2 * len(NEAR_PATH_DISTANCES), 2,
                                             len(AFFORDANCES), len(NEAR_AFFORDANCES),
                                             len(PATH_OBSTACLE)),
                              strict=True))


class ObservationType:
    """Base class: a space and an ``observe()`` reading the env's state."""

    def __init__(self, env: LaneFollowEnv, config: dict[str, Any]) -> None:
        # a weak reference: no env <-> observation cycle, so a closed env (and the town
        # raster it maps) is freed at once instead of at the next cyclic collection
        self.env = weakref.proxy(env)
        self.config = config

    def space(self) -> spaces.Space:
        raise NotImplementedError

    def observe(self) -> np.ndarray:
        raise NotImplementedError

    last_frame: np.ndarray | None = None  # the camera frame behind the last observation

    def reset(self) -> None:
        """Called at every env reset, before the first ``observe``."""

    def sense_range(self) -> float:
        """[m] How far away other vehicles must be reported for this observation to show
        them (0: it shows none)."""
        return 0.0


class CameraObservation(ObservationType):
    """The ego's front view: RGB uint8, H x W x 3."""

    def __init__(self, env: LaneFollowEnv, config: dict[str, Any]) -> None:
        super().__init__(env, config)
        self.spec = CameraSpec.from_config(config["camera"])
        self.camera = FrontCamera(env.town_raster(), self.spec)
        self.randomizer = CameraRandomizer(config["randomize"])
        self._plain_frame: np.ndarray | None = None  # the last frame, before randomisation
        self._semantic = None  # the semantic pass's camera, made on first use

    def reset(self) -> None:
        if self.randomizer.enabled:
            spec = self.randomizer.new_episode(self.env.np_random, self.spec)
            self.camera = FrontCamera(self.camera.raster, spec)

    def space(self) -> spaces.Box:
        spec = self.camera.spec
        return spaces.Box(0, 255, (spec.height, spec.width, 3), np.uint8)

    def sense_range(self) -> float:
        return self.spec.fade_end + SENSE_MARGIN  # nothing is drawn beyond the haze

    def observe(self) -> np.ndarray:
        env = self.env
        ego = env.ego
        signals = env.signals_near(self.spec.fade_end, behind=2.0)
        frame = self.camera.render(ego.x, ego.y, ego.yaw, (env.nearby_ids, env.nearby), signals)
        self._plain_frame = frame
        if self.randomizer.enabled:
            frame = self.randomizer.apply(frame, env.np_random)
        self.last_frame = frame
        return frame

    def semantic(self) -> tuple[np.ndarray, np.ndarray]:
        """The semantic pass of the last frame (:mod:`urbandrive.render.semantic`): (H, W)
        uint8 class ids and (H, W) float32 depth [m], aligned with it pixel for pixel.
        Rendered on demand (for datasets), never on the step path."""
        from urbandrive.render.semantic import SemanticCamera

        if self._semantic is None or self._semantic.camera is not self.camera:
            self._semantic = SemanticCamera(self.camera, self.env.network)
        env = self.env
        ego = env.ego
        signals = env.signals_near(self.spec.fade_end, behind=2.0)  # as observe() drew them
        return self._semantic.render(ego.x, ego.y, ego.yaw, (env.nearby_ids, env.nearby),
                                     signals)

    def traffic_mask(self) -> np.ndarray:
        """(H, W) bool: the pixels of the last frame that other vehicles and traffic signals
        drew (the frame against the same view rendered without them). Costs one more
        render when anything was drawn; for datasets, never called on the step path."""
        env = self.env
        height, width = self._plain_frame.shape[:2]
        signals = env.signals_near(self.spec.fade_end, behind=2.0)  # as observe() drew them
        if not len(env.nearby_ids) and not len(signals):
            return np.zeros((height, width), bool)
        ego = env.ego
        road_only = self.camera.render(ego.x, ego.y, ego.yaw)
        return (road_only != self._plain_frame).any(axis=2)


class CameraWithExtrasObservation(CameraObservation):
    """The front view with ``latent_extras`` (``type: camera`` with extras named): a
    Dict of ``image`` (RGB uint8, H x W x 3) and ``extras`` (float32, as the latent's),
    for an agent that learns its own image features beside the speed and the route
    (SB3's MultiInputPolicy)."""

    def __init__(self, env: LaneFollowEnv, config: dict[str, Any]) -> None:
        super().__init__(env, config)
        self.extras = list(config["latent_extras"])

    def space(self) -> spaces.Dict:
        size = latent_extras_size(self.extras, self.env.config["route"]["points"])
        return spaces.Dict({"image": super().space(),
                            "extras": spaces.Box(-LATENT_BOUND, LATENT_BOUND, (size,),
                                                 np.float32)})

    def observe(self) -> dict[str, np.ndarray]:
        extras = np.clip(latent_extras(self.env, self.extras), -LATENT_BOUND, LATENT_BOUND)
        return {"image": super().observe(), "extras": extras.astype(np.float32)}


class SemanticObservation(CameraObservation):
    """The front camera's semantic pass (:mod:`urbandrive.render.semantic`), as CARLA's
    segmentation and depth cameras give it: uint8, H x W x 2, channel 0 the class id
    (:data:`urbandrive.render.semantic.CLASSES`), channel 1 the depth in DEPTH_UNIT
    steps (at most 255). Privileged: the renderer's ground truth, not a camera image."""

    DEPTH_UNIT = 0.5  # [m]

    def space(self) -> spaces.Box:
        spec = self.camera.spec
        return spaces.Box(0, 255, (spec.height, spec.width, 2), np.uint8)

    def observe(self) -> np.ndarray:
        classes, depth = self.semantic()
        steps = np.minimum(np.rint(depth / self.DEPTH_UNIT), 255).astype(np.uint8)
        self.last_frame = np.stack([classes, steps], axis=2)
        return self.last_frame


class BirdseyeObservation(ObservationType):
    """A top-down raster centred on the ego, heading up: RGB uint8, H x W x 3."""

    def __init__(self, env: LaneFollowEnv, config: dict[str, Any]) -> None:
        super().__init__(env, config)
        view = config["birdseye"]
        limits = env.limits
        self.view = BirdseyeView(env.town_raster(), view["width"], view["height"],
                                 view["m_per_px"], view["ego_row_frac"],
                                 limits.length, limits.width)

    def space(self) -> spaces.Box:
        width, height = self.view.size
        return spaces.Box(0, 255, (height, width, 3), np.uint8)

    def sense_range(self) -> float:
        view = self.config["birdseye"]
        return math.hypot(view["width"], view["height"]) * view["m_per_px"] + SENSE_MARGIN

    def observe(self) -> np.ndarray:
        env = self.env
        ego = env.ego
        return self.view.render(ego.x, ego.y, ego.yaw, (env.nearby_ids, env.nearby),
                                env.signals_near(self.sense_range()))


class KinematicsObservation(ObservationType):
    """[speed [m/s], lateral offset [m, left +], heading error [rad], curvature ahead [1/m]],
    then the ``latent_extras`` named (as the latent's; e.g. the route): privileged, for
    scripted baselines and the diagnostic students of distillation.

    Curvature is the heading change over the next 10 m of the current lane (shorter
    near the lane's end).
    """

    LOW = np.array([-50.0, -20.0, -math.pi, -1.0], np.float32)
    HIGH = np.array([50.0, 20.0, math.pi, 1.0], np.float32)

    def __init__(self, env: LaneFollowEnv, config: dict[str, Any]) -> None:
        super().__init__(env, config)
        self.extras = list(config["latent_extras"])

    def space(self) -> spaces.Box:
        size = latent_extras_size(self.extras, self.env.config["route"]["points"])
        low = np.concatenate([self.LOW, np.full(size, -LATENT_BOUND, np.float32)])
        return spaces.Box(low, -low, dtype=np.float32)

    def observe(self) -> np.ndarray:
        env = self.env
        values = [env.ego.speed, env.lateral_offset, env.heading_error, self._curvature()]
        kinematics = np.clip(np.array(values, np.float32), self.LOW, self.HIGH)
        if not self.extras:
            return kinematics
        extras = np.clip(latent_extras(env, self.extras), -LATENT_BOUND, LATENT_BOUND)
        return np.concatenate([kinematics, extras])

    def _curvature(self) -> float:
        lane, s = self.env.lane, self.env.lane_s
        if lane is None:
            return 0.0
        ahead = min(s + CURVATURE_LOOKAHEAD, lane.length)
        if ahead - s < 1.0:
            return 0.0
        turn = math.remainder(lane.heading_at(ahead) - lane.heading_at(s), math.tau)
        return turn / (ahead - s)


class LatentObservation(CameraObservation):
    """The camera frame encoded by a frozen VAE encoder: the latent mean mu (float32),
    optionally followed by ``latent_extras`` in this order: the speed [m/s], the speed as
    a fraction of the vType's top speed ("speed_fraction", on the scale of the latent
    and the action), and the last action."""

    def __init__(self, env: LaneFollowEnv, config: dict[str, Any]) -> None:
        super().__init__(env, config)
        if not config["vae"]:
            raise ConfigError("observation type 'latent' needs observation.vae, the path of"
                              " a checkpoint from 'python train.py vae'.")
        from urbandrive.vae.model import FrozenEncoder, check_camera, load_vae_cached

        model, meta = load_vae_cached(config["vae"])
        check_camera(meta, config["camera"], config["vae"])
        self.encoder = FrozenEncoder(model)
        self.extras = list(config["latent_extras"])

    def set_encoder(self, encoder) -> None:
        """Swap the encoder (the online-VAE ablation retrains it between episodes)."""
        if encoder.latent_dim != self.encoder.latent_dim:
            raise ValueError("a new encoder must keep the latent size")
        self.encoder = encoder

    def space(self) -> spaces.Box:
        size = self.encoder.latent_dim + latent_extras_size(
            self.extras, self.env.config["route"]["points"])
        return spaces.Box(-LATENT_BOUND, LATENT_BOUND, (size,), np.float32)

    def observe(self) -> np.ndarray:
        latent = np.clip(self.encoder(super().observe()), -LATENT_BOUND, LATENT_BOUND)
        if not self.extras:
            return latent
        return np.concatenate([latent, latent_extras(self.env, self.extras)])


def latent_extras_size(extras: Sequence[str], route_points: int = ROUTE_POINTS) -> int:
    """How many values the ``latent_extras`` named append to the latent (``route_points``:
    the config's ``route.points``)."""
    unknown = sorted(set(extras) - set(LATENT_EXTRA_SIZES))
    if unknown:
        raise ConfigError(f"unknown latent_extras {unknown}; choose from"
                          f" {list(LATENT_EXTRA_SIZES)}")
    return sum(size * (route_points if name == "route_points" else 1)
               for name, size in LATENT_EXTRA_SIZES.items() if name in extras)


def latent_extras(env: LaneFollowEnv, extras: Sequence[str]) -> np.ndarray:
    """What the latent observation appends to the latent, from the env's state, float32:
    the speed [m/s], the speed as a fraction of the vType's top speed, the last action,
    the next junction's command (one-hot, :data:`urbandrive.route.COMMANDS`), the
    next junction exits [m] over ``route.point_scale`` (forward, left; in that order,
    those named). The env's observation and the batched latent vec env
    (:mod:`urbandrive.agents.vec.batched_latent`) both take it from here."""
    parts: list[float] = []
    if "speed" in extras:
        parts.append(env.ego.speed)
    if "speed_fraction" in extras:
        parts.append(env.ego.speed / env.limits.max_speed)
    if "action" in extras:
        parts.extend(env.last_action)
    if "command" in extras:
        parts.extend(command_one_hot(env.route.command()))
    if "route_points" in extras:
        parts.extend(env.route_points(scaled=True).ravel().tolist())
    if "route_path" in extras:
        parts.extend(env.route_path(scaled=True).ravel().tolist())
    if "route_path_near" in extras:
        parts.extend(env.route_path(scaled=True, distances=NEAR_PATH_DISTANCES).ravel())
    if "route_pursuit" in extras:  # the route's point where pure pursuit aims
        ahead = pursuit_lookahead(env.ego.speed) - 0.5 * env.vehicle_model.wheelbase
        parts.extend(env.route_path(scaled=True, distances=(max(ahead, 0.5),)).ravel())
    if "affordances" in extras or "affordances_near" in extras:
        found = affordances(env)
        if "affordances" in extras:
            parts.extend(affordance_vector(env, found).tolist())
        if "affordances_near" in extras:
            parts.extend(near_vector(env.ego.speed, found).tolist())
    if "path_obstacle" in extras:
        parts.extend(path_obstacle_vector(env).tolist())
    return np.array(parts, np.float32)

OBSERVATION_TYPES: dict[str, type[ObservationType]] = {
    "camera": CameraObservation,
    "birdseye": BirdseyeObservation,
    "kinematics": KinematicsObservation,
    "semantic": SemanticObservation,
    "latent": LatentObservation,
}


def make_observation(env: LaneFollowEnv, config: dict[str, Any]) -> ObservationType:
    """Build the observation type named by ``config["type"]``."""
    name = config["type"]
    if name not in OBSERVATION_TYPES:
        raise ConfigError(f"unknown observation type '{name}'; choose one of"
                          f" {', '.join(OBSERVATION_TYPES)}.")
    if name == "camera" and config["latent_extras"]:
        return CameraWithExtrasObservation(env, config)
    return OBSERVATION_TYPES[name](env, config)
