"""The lane-following Gymnasium env: reset/step loop, rewards and infractions.

One step: the action drives a kinematic bicycle model; the new pose goes to SUMO
(``moveToXY`` + speed, then ``simulationStep``); the ego is read back from SUMO;
infractions are checked against our own drivable-area geometry and SUMO's
collisions; the named reward terms are weighted by config; the observation type
renders what the agent sees.
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from shapely.geometry import Point, Polygon

from urbandrive.config import make_config, overlay
from urbandrive.errors import ActionError
from urbandrive.observations import ObservationType, make_observation
from urbandrive.render.birdseye import BirdseyeView, TownRaster
from urbandrive.render.cache import town_raster
from urbandrive.render.camera import CameraSpec, FrontCamera
from urbandrive.render.signals import (
    NO_SIGNALS,
    SIGNAL_GREEN,
    SIGNAL_OFF,
    SIGNAL_RED,
    SIGNAL_YELLOW,
    Signals,
)
from urbandrive.sim.ego import BicycleModel, EgoState, VehicleLimits, wrap_angle
from urbandrive.sim.network import (
    Connection,
    Lane,
    Network,
    load_network,
    offset_and_heading,
    overhang,
)
from urbandrive.sim.sumo import NO_NEARBY, EgoReading, SimError, SumoSim
from urbandrive.sim.traffic import (
    SPAWN_BRAKING,
    SPAWN_CLEARANCE,
    BackgroundTraffic,
    overlapping,
    traffic_count,
)

ACTION_NAMES = ("steer", "throttle")  # steer > 0 turns right; throttle < 0 brakes
RED = ("r", "u")  # SUMO signal states that mean stop: red, and red-yellow
MIN_SENSE_RANGE = 60.0  # [m] the env's own use of nearby vehicles: spawn clearance (up to
#                          ~36 m at top speed), collisions, the scripted driver's 40 m
VIEWER_M_PER_PX = 0.2  # [m/px] the render viewer's 256 x 256 bird's-eye view
VIEWER_REACH = math.hypot(256, 256) * VIEWER_M_PER_PX  # [m] its corner
STEP_PARTS = ("sumo", "checks", "observe")  # what time_parts() measures
STOP_STATES = ("r", "u", "y", "Y")  # SUMO signal states a driver stops for
SEAM_WIDTH = 0.1  # [m] what of a footprint is off the road, narrower than this, is a seam
RED_WAIT_RANGE = 40.0  # [m] crawling this close before a red stop line is waiting
QUEUE_GAP = 6.0  # [m] crawling with a vehicle this close ahead (bumper to bumper) is queueing
QUEUE_HALF_WIDTH = 2.0  # [m] ... and within this of the ego's centre line
JUNCTION_WAIT_RANGE = 20.0  # [m] crawling this close before a junction that traffic is
#                             entering or crossing is waiting for it
ARRIVAL_MARGIN = 3.0  # [m] the ego arrives this close to the end of a dead-end lane
SIGNAL_MARGIN = 20.0  # [m] signals_near's candidates are remade when the ego moves this far
COVER_PIECE = 10.0  # [m] road is counted as covered in pieces this long, per edge


class LaneFollowEnv(gym.Env):
    """Follow lanes through a SUMO town from a front camera (or another observation).

    Keyword arguments override :data:`urbandrive.config.DEFAULT_CONFIG`, e.g.
    ``LaneFollowEnv(net="curvy", observation={"type": "birdseye"})``;
    ``observation="kinematics"`` is short for ``observation={"type": "kinematics"}``.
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
            raise ValueError(f"unknown render_mode '{render_mode}'; use one of"
                             f" {self.metadata['render_modes']} or None")
        self.render_mode = render_mode
        if self.config["render"]["cv2_threads"] > 0:
            cv2.setNumThreads(self.config["render"]["cv2_threads"])
        self.network: Network = load_network(self.config["net"],
                                             self.config["ego"]["vtype"]["vclass"])
        self.dt: float = self.config["sim"]["step_length"]  # [s]
        self.limits = self._limits_from_config()
        self._observation = make_observation(self, self.config["observation"])
        self.observation_space = self._observation.space()
        self._sim = SumoSim(self.network.path, self.dt, self.config["sim"]["collision_check"],
                            self.config["sim"]["time_to_teleport"], self._sense_range())
        self.traffic = BackgroundTraffic(self._sim, self.network,
                                         traffic_count(self.config, self.network))
        self._check_red_lights = self.network.has_traffic_lights
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._area = self.network.prepared_area(self.config["termination"]["offroad_margin"])
        self._needs_start = True
        self._viewer: tuple[FrontCamera, BirdseyeView] | None = None
        self._signal_cache: dict[str, str] | None = None  # light -> state, this step
        self._lane_codes: dict[tuple[int, str], int] = {}  # (stop, light's state) -> SIGNAL_*
        self._candidates: dict[float, tuple[float, float, list]] = {}  # signals_near's reach
        self._max_steer_change = self.config["ego"]["max_steer_change"]  # [per step]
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
        stops = self.network.signal_stops
        if not stops.lanes:
            return NO_SIGNALS
        ego = self.ego
        cos, sin, reach2 = math.cos(ego.yaw), math.sin(ego.yaw), reach * reach
        near = []
        for index, x, y in self._signal_candidates(reach):
            dx, dy = x - ego.x, y - ego.y
            if dx * dx + dy * dy < reach2 and dx * cos + dy * sin > -behind:
                near.append(index)
        if not near:
            return NO_SIGNALS
        codes, light = self._lane_codes, self._light_states
        states = []
        for index in near:
            key = (index, light(stops.tls[index]))
            code = codes.get(key)
            if code is None:
                code = codes[key] = self._lane_signal(index, key[1])
            states.append(code)
        return Signals(stops.poles[near], stops.lines[near], np.array(states, np.int8))

    def _signal_candidates(self, reach: float) -> list[tuple[int, float, float]]:
        """(stop index, post x, y [m]) of the stop lines within ``reach`` + SIGNAL_MARGIN
        of where the ego was when this list was made: every one within ``reach`` of the
        ego while it stays within SIGNAL_MARGIN of there. Remade when it leaves."""
        ego = self.ego
        made = self._candidates.get(reach)
        if made is not None and math.hypot(ego.x - made[0], ego.y - made[1]) < SIGNAL_MARGIN:
            return made[2]
        poles = self.network.signal_stops.poles
        dx, dy = poles[:, 0] - ego.x, poles[:, 1] - ego.y
        inside = np.flatnonzero(np.hypot(dx, dy) < reach + SIGNAL_MARGIN)
        rows = [(int(i), float(poles[i, 0]), float(poles[i, 1])) for i in inside]
        self._candidates[reach] = (ego.x, ego.y, rows)
        return rows

    def move_signal(self, move: Connection) -> str:
        """SUMO's signal for ``move`` this step ('r' red, 'y' yellow, 'g'/'G' green, ...;
        "" for a move no traffic light controls)."""
        if not move.tls:
            return ""
        return self._light_states(move.tls)[move.tls_index]

    def waiting_at_red(self) -> bool:
        """The ego is before the stop line of its lane, within ``RED_WAIT_RANGE``, and the
        light says stop for any of the lane's moves (the env does not know which one the
        driver means): crawling there is waiting, not being stuck. Inside a junction the
        stop line is that of the lane the junction lane leads to (published nets have
        lights just past a junction)."""
        lane = self.lane
        if lane is None:
            return False
        gap = lane.length - self.lane_s  # [m] to the end of the ego's lane
        if lane.internal:
            lane = self.network.lanes.get(self.network.junction_exits.get(lane.id, ""))
            if lane is None:
                return False
            gap += lane.length
        stops = self.network.signal_stops
        index = stops.by_lane.get(lane.id)
        if index is None or gap > RED_WAIT_RANGE:
            return False
        states = self._light_states(stops.tls[index])
        return any(states[link] in STOP_STATES for link in stops.links[index])

    def waiting_for_traffic(self) -> bool:
        """A vehicle is stopped close ahead of the ego (a queue), or the ego is before
        the end of its lane, within ``JUNCTION_WAIT_RANGE``, and another vehicle is on a
        lane entering or crossing the junction there: crawling then is waiting, not being
        stuck (bounded by ``termination.wait_timeout``)."""
        if not self.nearby_ids:
            return False
        ego, half = self.ego, 0.5 * self.limits.length
        c, s = math.cos(ego.yaw), math.sin(ego.yaw)
        for x, y, _yaw, _speed, length, _width, _height in self.nearby.tolist():
            forward = (x - ego.x) * c + (y - ego.y) * s  # [m] centre to centre
            if 0.0 < forward < QUEUE_GAP + half + 0.5 * length and \
                    abs((y - ego.y) * c - (x - ego.x) * s) < QUEUE_HALF_WIDTH:
                return True
        lane = self.lane
        if lane is None or lane.internal or lane.length - self.lane_s > JUNCTION_WAIT_RANGE:
            return False
        busy = self.network.junction_lanes(lane.id)
        return any(other != lane.id and other in busy for other, _pos in self.nearby_lanes)

    def _light_states(self, tls: str) -> str:
        if self._signal_step != self.steps or self._signal_cache is None:
            self._signal_cache, self._signal_step = {}, self.steps
        if tls not in self._signal_cache:
            self._signal_cache[tls] = self._sim.signal_states(tls)
        return self._signal_cache[tls]

    def _lane_signal(self, index: int, states: str) -> int:
        """SIGNAL_* of stop line ``index`` when its light shows ``states``."""
        chars = {states[link] for link in self.network.signal_stops.links[index]}
        if chars & {"g", "G"}:
            return SIGNAL_GREEN
        if chars & {"y", "Y"}:
            return SIGNAL_YELLOW
        return SIGNAL_RED if chars & {"r", "u", "s"} else SIGNAL_OFF

    def time_parts(self) -> dict[str, float]:
        """Start timing the parts of every later step; returns the dict of accumulated
        seconds it fills: "sumo" (move the ego, step SUMO, read back), "checks"
        (infractions) and "observe". Without this call the step times nothing."""
        seconds = {part: 0.0 for part in STEP_PARTS}
        self._sim.move_ego = _timed(self._sim.move_ego, seconds, "sumo")
        self._infraction = _timed(self._infraction, seconds, "checks")
        self._observation.observe = _timed(self._observation.observe, seconds, "observe")
        return seconds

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
        if self.config["traffic"]["mix"]:  # this episode's density
            self.traffic.count = traffic_count(self.config, self.network, self.np_random)
            self.traffic.trim()
        self.traffic.top_up(self.np_random, avoid_edge=spawn_edge)
        reading = self._sim.move_ego(spawn)
        if self._clear_spawn(reading):
            reading = self._sim.move_ego(spawn)
        self._apply_reading(reading, moved_from=None)
        self._observation.reset()
        return self._observation.observe(), self._info({}, None)

    def step(self, action):
        steer, throttle = self._checked_action(action)
        previous = self.ego
        try:
            reading = self._sim.move_ego(self._model.step(previous, steer, throttle, self.dt))
            self._apply_reading(reading, moved_from=previous)
            infraction = self._infraction()
            arrived = self._arrived()
            if arrived and infraction == "off_road":
                infraction = None  # it drove off the end of the net: arrived, as SUMO's own
            if self.traffic.count:
                self.traffic.top_up(self.np_random, avoid_edge=self.lane.edge_id)
        except SimError as exc:  # the episode ends; the next reset restarts SUMO
            warnings.warn(f"episode ended with sim_error: {exc}", RuntimeWarning, stacklevel=2)
            infraction, arrived = "sim_error", False
            self._needs_start = True
        self.steps += 1
        self._last_action = (steer, throttle)
        terminated = infraction is not None and (
            infraction in self.config["termination"]["terminate_on"] or infraction == "sim_error")
        terms = self._rewards(previous, terminated)
        reward = self._weighted(terms)
        timed_out = self.steps >= self.config["termination"]["max_episode_steps"]
        truncated = not terminated and (timed_out or arrived)
        self.episode_return += reward
        self._last_reward = reward
        info = self._info(terms, infraction)
        if terminated or truncated:
            info["reason"] = infraction if terminated else (
                "time_limit" if timed_out else "arrived")
            info["success"] = truncated and (arrived or (
                self.road_covered >= self.config["success"]["min_road_covered"]))
        return self._observation.observe(), reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self._render_frame()

    def close(self) -> None:
        self._sim.close()
        self._needs_start = True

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
                raise ValueError(f"options['spawn'] needs a drivable 'lane' id of this net and"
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
        self._signal_step = -1  # the signal states are read again
        self.red_lights = 0
        self._red_light_now = False
        self._entry_red: dict[str, bool] | None = None  # to lane -> red, while undecided
        self.nearby_ids, self.nearby, self.nearby_lanes = (), NO_NEARBY, ()
        self.distance = 0.0  # [m] driven this episode
        self._covered: set[tuple[str, int]] = set()  # (edge, piece) the ego has been on
        self.episode_return = 0.0
        self._stuck_steps = 0  # consecutive steps crawling
        self._waiting_steps = 0  # consecutive steps crawling while waiting
        self._wrong_way_steps = 0  # consecutive steps against the lane
        self._last_action = (0.0, 0.0)
        self._last_reward = 0.0
        self._collision_with: tuple[str, ...] = ()
        self.ego = getattr(self, "ego", EgoState(0.0, 0.0, 0.0, 0.0))
        self.lane, self.lane_s, self.lateral_offset, self.heading_error = None, 0.0, 0.0, 0.0
        self.lane_heading = 0.0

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
            self.lane_s = max(front_s - 0.5 * self.limits.length, 0.0)
        else:  # off every lane: our own geometry
            lane, self.lane_s, _ = self.network.nearest_lane(self.ego.x, self.ego.y)
        self.lane = lane
        self.lateral_offset, self.lane_heading = offset_and_heading(lane, self.lane_s,
                                                                    self.ego.x, self.ego.y)
        self.heading_error = wrap_angle(self.ego.yaw - self.lane_heading)
        if not lane.internal:
            self._covered.add((lane.edge_id, int(self.lane_s // COVER_PIECE)))
        self.nearby_ids, self.nearby = reading.nearby_ids, reading.nearby
        self.nearby_lanes = reading.nearby_lanes
        self._collision_with = self._colliders(reading)
        self._red_light_now = (self._check_red_lights and moved_from is not None
                               and self._entered_on_red(previous_lane, lane))
        self.red_lights += self._red_light_now

    def _colliders(self, reading: EgoReading) -> tuple[str, ...]:
        """Vehicles touching the ego: SUMO's collisions and our own footprint test (SUMO
        can miss a vehicle that moveToXY places into another)."""
        if not reading.nearby_ids:
            return reading.colliders
        ego = self.ego
        touching = overlapping((ego.x, ego.y, ego.yaw, self.limits.length, self.limits.width),
                               reading.nearby_ids, reading.nearby)
        return tuple(dict.fromkeys(reading.colliders + touching))

    def _entered_on_red(self, previous: Lane | None, lane: Lane) -> bool:
        """True on the step it becomes clear that the ego entered a junction from a stop
        line on red: at once when every move from that stop line was red, else when it
        leaves the junction onto the lane of a move that was red as it entered. (SUMO maps
        a turning ego onto whichever of the overlapping junction lanes fits first, so the
        lane it enters on does not tell the move.)"""
        if previous is not None and not previous.internal and lane is not previous:
            self._entry_red = None
            moves = [m for m in self.network.outgoing.get(previous.id, ()) if m.tls]
            taken = [m for m in moves if lane.id == m.to_lane or lane.id in m.via_lanes]
            if moves and (taken or lane.internal):  # not a lane change: a junction entered
                red = {m.to_lane: self._sim.signal_state(m.tls, m.tls_index) in RED
                       for m in moves}
                if all(red.values()):
                    return True
                if any(red.values()):
                    self._entry_red = red  # decided by the lane it leaves the junction on
                    return self._exit_on_red(lane)
            return False
        return self._exit_on_red(lane)

    def _exit_on_red(self, lane: Lane) -> bool:
        if self._entry_red is None or lane.internal:
            return False
        red, self._entry_red = self._entry_red.get(lane.id, False), None
        return red

    def _infraction(self) -> str | None:
        """The first infraction this step, or None."""
        term = self.config["termination"]
        if not self._on_road():
            return "off_road"
        if self._collision_with:
            return "collision"
        lane = self.lane  # junction lanes overlap, and so do the lanes around a junction
        if lane is not None and not lane.internal and not lane.beyond_ends(self.ego.x,
                                                                            self.ego.y):
            against = abs(self.heading_error) > math.pi / 2
            self._wrong_way_steps = self._wrong_way_steps + 1 if against else 0
        if self._wrong_way_steps > self._steps_for(term["wrong_way_grace"]):
            return "wrong_way"
        crawling = abs(self.ego.speed) < term["stuck_speed"]
        # waiting at a red light is never stuck: the light turns green (netconvert's
        # programs for a rebuilt net can hold a move red for over a minute)
        at_red = crawling and self._check_red_lights and self.waiting_at_red()
        waiting = crawling and not at_red and self.waiting_for_traffic()
        self._stuck_steps = self._stuck_steps + 1 if crawling and not (at_red or waiting) \
            else 0
        self._waiting_steps = self._waiting_steps + 1 if waiting else 0
        if (self._stuck_steps >= self._steps_for(term["stuck_timeout"])
                or self._waiting_steps >= self._steps_for(term["wait_timeout"])):
            return "stuck"
        return "red_light" if self._red_light_now else None

    def _arrived(self) -> bool:
        """The ego's front is within ``ARRIVAL_MARGIN`` of the end of a lane where the net
        ends for a car (no lane of its edge has a way on but a turnaround, as at the fringe
        of a city cut out of a bigger map): it arrives there, as SUMO's own vehicles do.
        An arrival is a success whatever road it covered (the road ended, not the
        driver)."""
        lane = self.lane
        if lane is None or lane.id not in self.network.dead_end_lanes:
            return False
        return self.lane_s + 0.5 * self.limits.length >= lane.length - ARRIVAL_MARGIN

    def _on_road(self) -> bool:
        """The ego's footprint is inside the drivable area (grown by the off-road margin).
        Most steps it is plainly inside a straight piece of its lane, which needs no
        polygon (the drivable area holds every lane's surface)."""
        ego, limits = self.ego, self.limits
        box = (ego.x, ego.y, ego.yaw, limits.length, limits.width)
        if self.lane is not None and self.lane.surely_holds(box, self.lane_s):
            return True
        footprint = self._footprint()
        return self._area.contains(footprint) or self._on_a_seam(footprint)

    def _on_a_seam(self, footprint: Polygon) -> bool:
        """The footprint's four corners are on the road and what of it is off is nowhere
        ``SEAM_WIDTH`` wide: a seam where a junction's polygon and a lane's surface do
        not quite meet (published and rebuilt nets have them), not the car leaving the
        road (a kerb's corner inside the footprint is a wedge, wider than that). Rare:
        only a footprint the drivable area does not contain gets here."""
        area = self._area
        if not all(area.contains(Point(corner)) for corner in footprint.exterior.coords[:4]):
            return False
        return overhang(area, footprint).buffer(-0.5 * SEAM_WIDTH).is_empty

    @property
    def road_covered(self) -> float:
        """[m] Distinct road the ego has been on this episode: the ``COVER_PIECE`` pieces
        of normal edges (both directions and every lane of an edge count once per piece;
        junction lanes not at all). Unlike the odometer it cannot grow by circling: a car
        turning at full lock covers a few pieces however far it drives."""
        return COVER_PIECE * len(self._covered)

    def _steps_for(self, seconds: float) -> int:
        """Whole steps in ``seconds`` [s] (rounded, so 5 s at 0.1 s is exactly 50)."""
        return round(seconds / self.dt)

    def _footprint(self) -> Polygon:
        """The ego's rectangle in world coordinates (plain floats: this runs every step)."""
        ego, half_l, half_w = self.ego, self.limits.length / 2, self.limits.width / 2
        c, s = math.cos(ego.yaw), math.sin(ego.yaw)
        return Polygon([(ego.x + dx * c - dy * s, ego.y + dx * s + dy * c)
                        for dx, dy in ((half_l, half_w), (half_l, -half_w), (-half_l, -half_w),
                                       (-half_l, half_w))])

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
        return {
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

    def _render_frame(self) -> np.ndarray:
        """Front view and bird's-eye view side by side, 256 px high, with a HUD line."""
        if self._viewer is None:
            spec = CameraSpec.from_config({**self.config["observation"]["camera"],
                                           "width": 256, "height": 256})
            self._viewer = (FrontCamera(self.town_raster(), spec),
                            BirdseyeView(self.town_raster(), 256, 256, VIEWER_M_PER_PX, 0.7,
                                         self.limits.length, self.limits.width))
        camera, birdseye = self._viewer
        ego = self.ego
        vehicles = (self.nearby_ids, self.nearby)
        signals = self.signals_near(VIEWER_REACH + 10.0)
        frame = np.concatenate([camera.render(ego.x, ego.y, ego.yaw, vehicles, signals),
                                birdseye.render(ego.x, ego.y, ego.yaw, vehicles, signals)],
                               axis=1)
        hud = np.full((28, frame.shape[1], 3), 20, np.uint8)
        text = (f"v {ego.speed * 3.6:5.1f} km/h  steer {self._last_action[0]:+.2f}  "
                f"thr {self._last_action[1]:+.2f}  r {self._last_reward:+.2f}  "
                f"R {self.episode_return:7.1f}  {self.distance:6.0f} m")
        cv2.putText(hud, text, (6, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (235, 235, 235), 1,
                    cv2.LINE_AA)
        return np.concatenate([frame, hud], axis=0)


def expand_shorthands(layer: dict[str, Any] | None) -> dict[str, Any]:
    """A config layer with ``observation="kinematics"`` written out as
    ``observation={"type": "kinematics"}``."""
    layer = dict(layer or {})
    if isinstance(layer.get("observation"), str):
        layer["observation"] = {"type": layer["observation"]}
    return layer


def _timed(method, seconds: dict[str, float], part: str):
    """``method``, adding the wall time of each call to ``seconds[part]``."""
    def timed(*args, **kwargs):
        start = time.perf_counter()
        try:
            return method(*args, **kwargs)
        finally:
            seconds[part] += time.perf_counter() - start
    return timed
