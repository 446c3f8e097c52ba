"""The lane-following Gymnasium env: reset/step loop, rewards, ``info``.

One step: the action drives a kinematic bicycle model; the new pose goes to SUMO
(``moveToXY`` + speed, then ``simulationStep``); the ego is read back from SUMO;
infractions are checked against our own drivable-area geometry and SUMO's
collisions; the named reward terms are weighted by config; the observation type
renders what the agent sees. Beside it: ``infractions.py`` (the checks), ``signals.py``
(the traffic lights as the ego meets them), ``viewer.py`` (``render()``) and
``timing.py`` (the optional timer of the step's parts).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import cv2
import gymnasium as gym
import numpy as np

from urbandrive.affordances import affordances
from urbandrive.config import make_config, overlay
from urbandrive.envs.infractions import Infractions, arrived, colliders, waiting_for_traffic
from urbandrive.envs.signals import TrafficLights
from urbandrive.envs.timing import NO_TIMER, NoTimer, StepTimer
from urbandrive.envs.viewer import VIEWER_REACH, Viewer, hud_text
from urbandrive.errors import ActionError, ConfigError
from urbandrive.observations import ObservationType, make_observation
from urbandrive.render.birdseye import TownRaster
from urbandrive.render.cache import town_raster
from urbandrive.render.signals import Signals
from urbandrive.route import (
    PATH_DISTANCES,
    TURN_MARGIN,
    DrivingCar,
    DrivingLine,
    Route,
    blend_position,
    signed_position,
)
from urbandrive.sim.ego import BicycleModel, EgoState, VehicleLimits, wrap_angle
from urbandrive.sim.network import Connection, Lane, Network, load_network, offset_and_heading
from urbandrive.sim.sumo import NO_NEARBY, EgoReading, SimError, SumoSim
from urbandrive.sim.traffic import (
    SPAWN_BRAKING,
    SPAWN_CLEARANCE,
    BackgroundTraffic,
    Pedestrians,
    pedestrian_count,
    traffic_count,
)
from urbandrive.towns import town_file

ACTION_NAMES = ("steer", "throttle")  # steer > 0 turns right; throttle < 0 brakes
MIN_SENSE_RANGE = 60.0  # [m] the env's own use of nearby vehicles: spawn clearance (up to
#                          ~36 m at top speed), collisions, the scripted driver's 40 m
COVER_PIECE = 10.0  # [m] road is counted as covered in pieces this long, per edge

class LaneFollowEnv(gym.Env):
    """Follow lanes through a SUMO town from a front camera (or another observation).

    Keyword arguments override :data:`urbandrive.config.DEFAULT_CONFIG`, e.g.
    ``LaneFollowEnv(net="curvy", observation={"type": "birdseye"})``;
    ``observation="kinematics"`` (any type's name) is short for
    ``observation={"type": "kinematics"}``.
    ``config`` and the keyword arguments merge deeply, keywords last.

    :param config: a nested dict of overrides (see :data:`~urbandrive.config.DEFAULT_CONFIG`)
    :param render_mode: ``"rgb_array"`` for :meth:`render`, or None
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, config: dict[str, Any] | None = None, render_mode: str | None = None,
                 **overrides: Any) -> None:
        self.config = make_config(overlay(expand_shorthands(config), expand_shorthands(overrides),
                                          strict=False))
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"unknown render_mode '{render_mode}'; use one of"
                              f" {self.metadata['render_modes']} or None")
        self.render_mode = render_mode
        if self.config["render"]["cv2_threads"] > 0:
            cv2.setNumThreads(self.config["render"]["cv2_threads"])
        self.network: Network = load_network(town_file(self.config["net"]),
                                             self.config["ego"]["vtype"]["vclass"])
        self.dt: float = self.config["sim"]["step_length"]  # [s]
        self.limits = self._limits_from_config()
        self._observation = make_observation(self, self.config["observation"])
        self.observation_space = self._observation.space()
        self._sim = SumoSim(self.network.path, self.dt, self.config["sim"]["collision_check"],
                            self.config["sim"]["time_to_teleport"], self._sense_range())
        self.traffic = BackgroundTraffic(self._sim, self.network,
                                         traffic_count(self.config, self.network))
        self.pedestrians = Pedestrians(self._sim, self.network,
                                       pedestrian_count(self.config, self.network))
        self._check_red_lights = self.network.has_traffic_lights
        self._with_affordances = bool(self.config["affordances"]["enabled"])
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        area = self.network.prepared_area(self.config["termination"]["offroad_margin"])
        self._infractions = Infractions(self, area, self._check_red_lights)
        self._lights = TrafficLights(self.network, self._sim)
        self._needs_start = True
        self._viewer: Viewer | None = None
        self._timer: NoTimer = NO_TIMER  # time_parts() sets a StepTimer
        self._max_steer_change = self.config["ego"]["max_steer_change"]  # [per step]
        self.route: Route | None = None  # this episode's, with route.enabled
        self._check_route_extras()
        self._clear_episode()

    # -- public state, read by observations, drivers and metrics ---------------------
    ego: EgoState
    lane: Lane | None  # lane the ego is on (SUMO's, else our nearest)
    lane_s: float  # [m] arc length of the ego centre along ``lane``
    lane_heading: float  # [rad] direction of ``lane`` at ``lane_s``
    lateral_offset: float  # [m] from the lane centre, left +
    heading_error: float  # [rad] ego yaw minus lane heading
    nearby_ids: tuple[str, ...]  # other vehicles within the sense range
    nearby: np.ndarray  # (N, 7) their boxes, columns as sim.sumo.NEARBY_COLUMNS
    nearby_lanes: tuple[tuple[str, float], ...]  # their SUMO lane and lane position [m]
    red_lights: int  # red lights the ego drove through this episode

    @property
    def last_action(self) -> tuple[float, float]:
        """The last clipped action applied, (steer, throttle)."""
        return self._last_action

    @property
    def vehicle_model(self) -> BicycleModel:
        """The ego's kinematic model, with the vType limits SUMO reported (after a reset)."""
        return self._model

    @property
    def observation_type(self) -> ObservationType:
        """What the agent sees: its space, ``observe()``, ``last_frame`` (the camera frame
        behind the last observation, None for views without one) and ``sense_range()``."""
        return self._observation

    @property
    def sim(self) -> SumoSim:
        """The SUMO backend (for tools that time its parts; agents never need it)."""
        return self._sim

    def signals_near(self, reach: float, behind: float = math.inf) -> Signals:
        """The signal-controlled stop lines within ``reach`` [m] of the ego and at most
        ``behind`` [m] behind it, with their state from SUMO this step: red
        (``SIGNAL_RED``), yellow, green or off per lane (a lane shows its most permissive
        move). Costs nothing on a net without lights."""
        return self._lights.near(self.ego, self.steps, reach, behind)

    def move_signal(self, move: Connection) -> str:
        """SUMO's signal for ``move`` this step ('r' red, 'y' yellow, 'g'/'G' green, ...;
        "" for a move no traffic light controls)."""
        return self._lights.move_signal(move, self.steps)

    def waiting_at_red(self) -> bool:
        """The ego is before the stop line of its lane, within ``RED_WAIT_RANGE``, and the
        light says stop for any of the lane's moves (the env does not know which one the
        driver means): crawling there is waiting, not being stuck. Inside a junction the
        stop line is that of the lane the junction lane leads to (published nets have
        lights just past a junction)."""
        return self._lights.waiting_at_red(self.lane, self.lane_s, self.steps)

    def waiting_for_traffic(self) -> bool:
        """A vehicle is stopped close ahead of the ego (a queue), or the ego is before
        the end of its lane, within ``JUNCTION_WAIT_RANGE``, and another vehicle is on a
        lane entering or crossing the junction there: crawling then is waiting, not being
        stuck (bounded by ``termination.wait_timeout``)."""
        return waiting_for_traffic(self)

    def time_parts(self) -> dict[str, float]:
        """Start timing the parts of every later step; returns the dict of accumulated
        seconds it fills: "sumo" (move the ego, step SUMO, read back), "checks"
        (infractions) and "observe". Without this call the step times nothing."""
        timer = StepTimer()
        self._timer = timer
        return timer.seconds

    def town_raster(self) -> TownRaster:
        """The rasterised town (built on first use, shared within the process)."""
        render = self.config["render"]
        return town_raster(self.network, render["px_per_m"], render["tiles"])

    # -- gymnasium API ---------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None or self._needs_start:
            self._start_sim()
        spawn = self._spawn_state((options or {}).get("spawn"))
        self._clear_episode()
        spawn_edge = self.network.nearest_lane(spawn.x, spawn.y)[0].edge_id
        self._focus_traffic(spawn.x, spawn.y)
        self.traffic.top_up(self.np_random, avoid_edge=spawn_edge)
        self.pedestrians.top_up(self.np_random)
        with self._timer.part("sumo"):
            reading = self._sim.move_ego(spawn)
        if self._clear_spawn(reading):
            with self._timer.part("sumo"):
                reading = self._sim.move_ego(spawn)
        self._apply_reading(reading, moved_from=None)
        self._start_route()
        self._observation.reset()
        return self._observe(), self._info({}, None)

    def _focus_traffic(self, x: float, y: float) -> None:
        """The traffic's region around the spawn (x, y) [m] and this episode's counts
        (:mod:`urbandrive.sim.traffic`): a region that moved is emptied and filled anew."""
        settings = self.config["traffic"]
        share, moved = self.traffic.region.focus(x, y, settings["radius"])
        walk_share, walk_moved = self.pedestrians.region.focus(x, y, settings["radius"])
        if moved:
            self.traffic.clear()
        if walk_moved:
            self.pedestrians.clear()
            self.pedestrians.count = pedestrian_count(self.config, self.network, walk_share)
        if settings["mix"]:  # this episode's density
            self.traffic.count = traffic_count(self.config, self.network, self.np_random,
                                               share)
            self.traffic.trim()
        elif moved:
            self.traffic.count = traffic_count(self.config, self.network, share=share)

    def step(self, action):
        steer, throttle = self._checked_action(action)
        previous, timer = self.ego, self._timer
        try:
            with timer.part("sumo"):
                reading = self._sim.move_ego(self._model.step(previous, steer, throttle,
                                                              self.dt), self._lane_hint())
            self._apply_reading(reading, moved_from=previous)
            with timer.part("checks"):
                infraction = self._infractions.check(bool(self._collision_with),
                                                     self._red_light_now)
            at_end = arrived(self.network, self.lane, self.lane_s, self.limits)
            if at_end and infraction == "off_road":
                infraction = None  # it drove off the end of the net: arrived, as SUMO's own
            if infraction is None and self.route is not None:
                infraction = self._follow_route()
            if self.traffic.count:
                self.traffic.top_up(self.np_random, avoid_edge=self.lane.edge_id)
            if self.pedestrians.count:
                self.pedestrians.top_up(self.np_random)
        except SimError as exc:  # the episode ends; the next reset restarts SUMO
            warnings.warn(f"episode ended with sim_error: {exc}", RuntimeWarning, stacklevel=2)
            infraction, at_end = "sim_error", False
            self._needs_start = True
        self.steps += 1
        self._last_action = (steer, throttle)
        terminated = infraction is not None and (
            infraction in self.config["termination"]["terminate_on"] or infraction == "sim_error")
        terms = self._rewards(previous, terminated)
        reward = self._weighted(terms)
        timed_out = self.steps >= self.config["termination"]["max_episode_steps"]
        truncated = not terminated and (timed_out or at_end)
        self.episode_return += reward
        self._last_reward = reward
        info = self._info(terms, infraction)
        if terminated or truncated:
            info["reason"] = infraction if terminated else (
                "time_limit" if timed_out else "arrived")
            info["success"] = truncated and (at_end or (
                self.road_covered >= self.config["success"]["min_road_covered"]))
        return self._observe(), reward, terminated, truncated, info

    def _observe(self):
        with self._timer.part("observe"):
            return self._observation.observe()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self._render_frame()

    def close(self) -> None:
        self._sim.close()
        self._needs_start = True

    # -- the route -------------------------------------------------------------------
    def _check_route_extras(self) -> None:
        extras = set(self.config["observation"]["latent_extras"]) & {
            "command", "route_points", "route_path", "route_path_near", "route_pursuit",
            "path_obstacle"}
        if extras and not self.config["route"]["enabled"]:
            raise ConfigError(f"latent_extras {sorted(extras)} tell the agent its route; set"
                              " route.enabled (e.g. route={'enabled': True}) to plan one")

    def _start_route(self) -> None:
        """Plan this episode's route from the ego's edge (with route.enabled)."""
        settings = self.config["route"]
        if not settings["enabled"]:
            return
        model = self._model
        smallest = model.wheelbase / math.tan(model.max_steer)  # [m] turning radius
        self.route = Route(self.network, self.np_random, TURN_MARGIN * smallest,
                           settings["point_noise"])
        self.route.start(self.lane.edge_id)
        self._route_origin = self.lane_s  # [m] where on its first edge the ego started
        self._route_to_sumo()

    def _route_to_sumo(self) -> None:
        """With route.in_sumo, SUMO's route of the ego is this one from its edge on."""
        if self.config["route"]["in_sumo"]:
            self._sim.set_ego_route(self.route.edges_ahead())

    def _follow_route(self) -> str | None:
        """``off_route`` when the ego took a legal move off the route; when that does not
        end the episode, the route is planned again from the ego's edge."""
        passed = self.route.passed
        if self.route.advance(self.lane):
            if self.route.passed != passed:  # onto the route's next edge: plan extended
                self._route_to_sumo()
            return None
        if "off_route" not in self.config["termination"]["terminate_on"]:
            driven = self.route.driven
            self.route.start(self.lane.edge_id)
            self.route.driven, self._route_origin = driven, 0.0
            self._route_to_sumo()
        return "off_route"

    def route_completion(self) -> float:
        """Distance driven along the route over ``route.length``, at most 1 (nan without
        a route)."""
        if self.route is None:
            return math.nan
        along = self.route.completion_distance(self.lane, self.lane_s) - self._route_origin
        self._route_along = max(self._route_along, along)  # [m] the farthest yet
        return min(self._route_along / self.config["route"]["length"], 1.0)

    def route_points(self, scaled: bool = False) -> np.ndarray:
        """(route.points, 2) [m] the next junction exits, forward and left of the ego;
        ``scaled``: over ``route.point_scale``, as the ``route_points`` extra."""
        settings = self.config["route"]
        points = self.route.points(self.ego.x, self.ego.y, self.ego.yaw, settings["points"])
        return points / settings["point_scale"] if scaled else points

    def route_path(self, scaled: bool = False,
                   distances: tuple[float, ...] = PATH_DISTANCES) -> np.ndarray:
        """(len(distances), 2) [m] the route's path ``distances`` ahead of the ego's
        centre, forward and left (privileged); ``scaled``: over ``route.path_scale``.

        ``route.path_line`` says which path. ``driving`` (the default) is the line the
        scripted driver steers along. It starts from the ego's centre even before the
        centre reaches the lane that SUMO has put the front on. Through a lane change it
        stays on the easing path from the lane the ego entered the edge on. In a junction
        it follows the driver's move, not the overlapping lane SUMO may report. It lies
        inside bends tighter than 10 m. ``centre``: the route's lane centre lines from
        the lane SUMO reports and the clamped lane position (agents trained before
        2026-12-24)."""
        if not self._uses_driving_line:
            points = self.route.path_points(self.lane, self.lane_s, self.ego.x, self.ego.y,
                                            self.ego.yaw, distances)
        else:
            points = self._current_driving_line(max(distances)).points(
                distances, self._driving_car())
        return points / self.config["route"]["path_scale"] if scaled else points

    def _current_driving_line(self, reach: float) -> DrivingLine:
        """The driving line at the ego's pose, computed once per pose (the observation
        reads it for several extras)."""
        key = (id(self.route), self.ego.x, self.ego.y, self.ego.yaw)
        cached = self._line_cache
        if cached is not None and cached[0] == key and cached[1].reach >= reach:
            return cached[1]
        lane, s = self._path_start()
        behind = self._last_normal_lane if lane.internal else self._lane_before
        line = self.route.driving_line(lane, s, self.ego.x, self.ego.y, self.ego.yaw,
                                       self._driving_car(), behind,
                                       max(reach, max(PATH_DISTANCES)))
        self._line_cache = (key, line)
        return line

    def _lane_hint(self) -> tuple[str, int] | None:
        """The ego's lane, for SUMO to map it onto where lanes overlap, while SUMO holds
        the ego's route (route.in_sumo): mapped onto another move's junction lane, the
        ego would get that move's route, and SUMO may crash on its next step."""
        if self.route is None or self.lane is None or not self.config["route"]["in_sumo"]:
            return None
        return self.lane.edge_id, self.lane.index

    def inside_reach(self) -> tuple[float, float]:
        """[m] half the ego's width, and the reach from its rear axle to its front
        (what :func:`urbandrive.route.inside_shift` needs)."""
        return (0.5 * self.limits.width,
                0.5 * (self.vehicle_model.wheelbase + self.limits.length))

    def _driving_car(self) -> DrivingCar:
        return DrivingCar(*self.inside_reach(), self.route.min_radius)  # the route's own

    def _path_start(self) -> tuple[Lane, float]:
        """The lane and signed arc length [m] of the ego's centre that the driving line
        starts from: the lane the ego entered this edge on while the route eases from it
        onto the lane the ego is on now (a lane change under way)."""
        lane, entry = self.lane, self._edge_entry
        if entry is not None and entry is not lane and not lane.internal \
                and entry.edge_id == lane.edge_id \
                and self.route.lane_change(entry, self.route.passed) is lane:
            guess = entry.project(self.ego.x, self.ego.y)[0]
            return entry, blend_position(entry, lane, self.ego.x, self.ego.y, guess)
        return lane, self._lane_s_signed

    def _route_info(self) -> dict[str, Any]:
        return {"command": self.route.command(), "points": self.route_points().tolist(),
                "completion": self.route_completion()}

    # -- internals -------------------------------------------------------------------
    def _limits_from_config(self) -> VehicleLimits:
        """Limits until SUMO reports the vType's own (at the first reset)."""
        vtype = self.config["ego"]["vtype"]
        return VehicleLimits(vtype["length"], vtype["width"], vtype["height"], vtype["accel"],
                             vtype["decel"], vtype["max_speed"])

    def _sense_range(self) -> float:
        """[m] Other vehicles this close are reported: what the env itself needs (spawn
        clearance, collisions, the scripted driver's following), what the observation
        type asks for, and what the render viewer shows when rendering is on."""
        needed = max(MIN_SENSE_RANGE, self._observation.sense_range())
        if self.render_mode is not None:
            camera_fade = self.config["observation"]["camera"]["fade_end"]
            needed = max(needed, camera_fade + 10.0, VIEWER_REACH + 10.0)
        return needed

    def _start_sim(self) -> None:
        ego = self.config["ego"]
        self._sim.start(int(self.np_random.integers(0, 2**31 - 1)))
        self.traffic.restart()
        self.pedestrians.restart()
        first_lane = self.network.lanes[self.network.spawn_lanes[0]]
        self.limits = self._sim.add_ego(ego["vtype"], first_lane.edge_id)
        self._model = BicycleModel(self.limits, ego["wheelbase"],
                                   math.radians(ego["max_steer_deg"]), ego["allow_reverse"],
                                   ego["max_reverse_speed"])
        self._needs_start = False

    def _spawn_state(self, fixed: dict | None) -> EgoState:
        """A random spawn, or ``options["spawn"] = {"lane": id, "s": [m],
        "heading_offset": [rad]}`` for a fixed one (evaluation, tests)."""
        speed = min(self.config["ego"]["initial_speed"], self.limits.max_speed)
        if fixed is None:
            lane, s = self.network.sample_spawn(self.np_random,
                                                self.config["spawn"]["junction_margin"])
            offset = 0.0
        else:
            unknown = set(fixed) - {"lane", "s", "heading_offset"}
            if unknown or fixed.get("lane") not in self.network.lanes:
                raise ConfigError(f"options['spawn'] needs a drivable 'lane' id of this net and"
                                 f" takes 's' [m] and 'heading_offset' [rad]; got {fixed!r}")
            lane = self.network.lanes[fixed["lane"]]
            s = float(fixed.get("s", lane.length / 2))
            offset = float(fixed.get("heading_offset", 0.0))
        x, y = lane.point_at(s)
        return EgoState(float(x), float(y), wrap_angle(lane.heading_at(s) + offset), speed)

    def _clear_spawn(self, reading: EgoReading) -> bool:
        """Remove traffic parked on or next to the ego's spawn; True if any was."""
        if not reading.nearby_ids:
            return False
        ego = reading.state
        distance = np.hypot(reading.nearby[:, 0] - ego.x, reading.nearby[:, 1] - ego.y)
        speed = np.abs(reading.nearby[:, 3])
        reach = SPAWN_CLEARANCE + speed ** 2 / (2.0 * SPAWN_BRAKING)  # too close to stop
        close = [reading.nearby_ids[i] for i in np.flatnonzero(distance < reach)]
        for vehicle_id in close:
            self._sim.remove_vehicle(vehicle_id)
        return bool(close)

    def _clear_episode(self) -> None:
        self.steps = 0
        self._lights.clear_episode()
        self._infractions.clear_episode()
        self.red_lights = 0
        self._red_light_now = False
        self.nearby_ids, self.nearby, self.nearby_lanes = (), NO_NEARBY, ()
        self.distance = 0.0  # [m] driven this episode
        self._covered: set[tuple[str, int]] = set()  # (edge, piece) the ego has been on
        self.episode_return = 0.0
        self._last_action = (0.0, 0.0)
        self._last_reward = 0.0
        self._collision_with: tuple[str, ...] = ()
        self.ego = getattr(self, "ego", EgoState(0.0, 0.0, 0.0, 0.0))
        self.lane, self.lane_s, self.lateral_offset, self.heading_error = None, 0.0, 0.0, 0.0
        self._lane_s_signed = 0.0  # [m] lane_s before clamping at the lane's start
        self._edge_entry: Lane | None = None  # the lane the ego entered its edge on
        self._last_normal_lane: Lane | None = None  # the last normal lane it was on
        self._lane_before: Lane | None = None  # the lane before the one it is on
        self._line_cache: tuple[tuple, DrivingLine] | None = None
        self._uses_driving_line = self.config["route"]["path_line"] == "driving"
        self.lane_heading = 0.0
        self.route = None  # planned again once the ego stands on its lane
        self._route_origin = 0.0  # [m] where on its first route edge the ego started
        self._route_along = 0.0  # [m] the farthest it has driven along the route

    def _checked_action(self, action) -> tuple[float, float]:
        try:
            steer, throttle = (float(value) for value in np.ravel(action))
        except (TypeError, ValueError):
            raise ActionError(f"action must have 2 values [steer, throttle], got shape"
                              f" {np.shape(action)}") from None
        if not (math.isfinite(steer) and math.isfinite(throttle)):
            raise ActionError(f"action contains NaN or inf: {[steer, throttle]}. The policy has"
                              " diverged; check its inputs and learning rate.")
        steer = min(max(steer, -1.0), 1.0)
        limit = self._max_steer_change
        if limit is not None:
            last = self._last_action[0]
            steer = min(max(steer, last - limit), last + limit)
        return steer, min(max(throttle, -1.0), 1.0)

    def _apply_reading(self, reading: EgoReading, moved_from: EgoState | None) -> None:
        """Adopt SUMO's view of the ego and locate it on a lane."""
        self.ego = reading.state
        if moved_from is not None:
            self.distance += math.hypot(self.ego.x - moved_from.x, self.ego.y - moved_from.y)
        previous_lane = self.lane
        lane = self.network.lanes.get(reading.lane_id)
        if lane is not None:  # SUMO's lane and position are of the front bumper
            front_s = lane.geometric_pos(reading.lane_pos)
            self._lane_s_signed = front_s - 0.5 * self.limits.length  # [m] < 0: the
            self.lane_s = max(self._lane_s_signed, 0.0)  # centre is not on it yet
        else:  # off every lane: our own geometry
            lane, self.lane_s, _ = self.network.nearest_lane(self.ego.x, self.ego.y)
            self._lane_s_signed = self.lane_s
        if self.route is not None and lane.internal:  # SUMO's pick of overlapping lanes
            came_from = self._last_normal_lane if self._uses_driving_line else None
            on_route = self.route.junction_lane(lane, self.ego.x, self.ego.y, came_from)
            if on_route is not None:
                lane, self.lane_s = on_route
                self._lane_s_signed = signed_position(lane, self.ego.x, self.ego.y)
        if self.lane is not None and lane.id != self.lane.id:
            self._lane_before = self.lane  # the lane the ego was on before this one
        if not lane.internal:
            self._last_normal_lane = lane  # the normal lane it was on last
            if previous_lane is None or previous_lane.edge_id != lane.edge_id:
                self._edge_entry = lane  # the lane the ego entered this edge on
        self.lane = lane
        self.lateral_offset, self.lane_heading = offset_and_heading(lane, self.lane_s,
                                                                    self.ego.x, self.ego.y)
        self.heading_error = wrap_angle(self.ego.yaw - self.lane_heading)
        if not lane.internal:
            self._covered.add((lane.edge_id, int(self.lane_s // COVER_PIECE)))
        self.nearby_ids, self.nearby = reading.nearby_ids, reading.nearby
        self.nearby_lanes = reading.nearby_lanes
        self._collision_with = colliders(self.ego, self.limits, reading)
        self._red_light_now = (self._check_red_lights and moved_from is not None
                               and self._lights.entered_on_red(previous_lane, lane))
        self.red_lights += self._red_light_now

    @property
    def road_covered(self) -> float:
        """[m] Distinct road the ego has been on this episode: the ``COVER_PIECE`` pieces
        of normal edges (both directions and every lane of an edge count once per piece;
        junction lanes not at all). Unlike the odometer it cannot grow by circling: a car
        turning at full lock covers a few pieces however far it drives."""
        return COVER_PIECE * len(self._covered)

    def _rewards(self, previous: EgoState, terminated: bool) -> dict[str, float]:
        """Named reward terms; the config's ``reward.weights`` has a weight per name.
        On the step an infraction ends the episode only the ``infraction`` term counts."""
        collided = float(bool(self._collision_with))
        if terminated:
            return {"progress": 0.0, "live": 0.0, "infraction": 1.0, "red_light": 0.0,
                    "steer": 0.0, "collision": collided}
        along = ((self.ego.x - previous.x) * math.cos(self.lane_heading)
                 + (self.ego.y - previous.y) * math.sin(self.lane_heading))
        fast = abs(self.ego.speed) > self.config["reward"]["v_target"]
        crawling = abs(self.ego.speed) < self.config["termination"]["stuck_speed"]
        return {"progress": 0.0 if fast else max(along, 0.0), "live": float(crawling),
                "infraction": 0.0, "red_light": float(self._red_light_now),
                "steer": self._last_action[0] ** 2, "collision": collided}

    def _weighted(self, terms: dict[str, float]) -> float:
        weights = self.config["reward"]["weights"]
        return float(sum(weights[name] * value for name, value in terms.items()))

    def _info(self, terms: dict[str, float], infraction: str | None) -> dict[str, Any]:
        info = {
            "rewards": terms,
            "infraction": infraction,
            "collision_with": self._collision_with[0] if self._collision_with else None,
            "red_light": self._red_light_now,  # entered a junction on red this step
            "red_lights": self.red_lights,  # this episode so far
            "distance": self.distance,  # [m]
            "road_covered": self.road_covered,  # [m] distinct road this episode
            "speed": self.ego.speed,  # [m/s]
            "lateral_offset": self.lateral_offset,  # [m]
            "heading_error": self.heading_error,  # [rad]
            "lane_id": self.lane.id if self.lane is not None else "",
            "pose": (self.ego.x, self.ego.y, self.ego.yaw),  # [m, m, rad]
            "episode_step": self.steps,
        }
        if self.route is not None:
            info["route"] = self._route_info()  # command, points [m], completion
        if self._with_affordances and self.lane is not None:
            info["affordances"] = affordances(self)  # by name, in their units
        return info

    def _render_frame(self) -> np.ndarray:
        """Front view and bird's-eye view side by side, 256 px high, with a HUD line."""
        if self._viewer is None:
            self._viewer = Viewer(self.town_raster(), self.config["observation"]["camera"],
                                  self.limits)
        hud = hud_text(self.ego.speed, self._last_action, self._last_reward,
                       self.episode_return, self.distance)
        return self._viewer.render(self.ego, (self.nearby_ids, self.nearby),
                                   self.signals_near(VIEWER_REACH + 10.0), hud)


def expand_shorthands(layer: dict[str, Any] | None) -> dict[str, Any]:
    """A config layer with ``observation="kinematics"`` written out as
    ``observation={"type": "kinematics"}``."""
    layer = dict(layer or {})
    if isinstance(layer.get("observation"), str):
        layer["observation"] = {"type": layer["observation"]}
    return layer

