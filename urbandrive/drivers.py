"""A scripted pure-pursuit driver: follows lane centrelines, takes random legal turns
(or the env's route, when it plans one), and slows down to stop behind a vehicle on
its path.

It stands in for the paper's human driver when collecting frames, serves as a
baseline, and drives the tests. It reads the env's privileged state (pose, lane,
network), never the observation. Steering noise, deliberate drifts towards the
lane edge with recoveries, and varied target speeds are options, so that
off-centre views end up in recorded data. All randomness comes from ``rng``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from urbandrive.affordances import PATH_HALF_WIDTH, PERSON_AHEAD  # shared with path_obstacle
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.errors import ConfigError
from urbandrive.right_of_way import (
    blocked_crossings,
    junction_clear,
    nearby_persons,
    people_at,
)
from urbandrive.route import (
    LANE_CHANGE_LENGTH,
    TURN_MARGIN,
    inside_shift,
    lane_change_points,
    move_radius,
    pursuit_lookahead,
    steerable,
)
from urbandrive.sim import is_person
from urbandrive.sim.network import Connection, Lane

PLAN_AHEAD = 60.0  # [m] keep at least this much path ahead of the ego
MAX_LATERAL_ACCEL = 1.25  # [m/s^2] slows down for curves
LOOK_AHEAD_MOVES = 2  # a move is avoided when it leads only to moves the car cannot steer
TURN_PREFERENCE = {"s": 0, "r": 1, "R": 2, "l": 3, "L": 4}  # SUMO's link directions
HAZARDS = ("signal", "yield", "crossing", "follow")  # what the ego may have to stop for
FOLLOW_DECEL = 3.0  # [m/s^2] comfortable braking for a vehicle on the path ahead
FOLLOW_GAP = 3.0  # [m] bumper gap kept to it when stopped
FOLLOW_RANGE = 40.0  # [m] vehicles farther along the path are ignored
STOP_LINE_GAP = 1.0  # [m] the front bumper stops this far before a red stop line
SIGNAL_RANGE = 60.0  # [m] stop lines this far ahead are watched (a stop from 14 m/s at
#                      FOLLOW_DECEL takes 33 m)
YIELD_RANGE = 30.0  # [m] this far before its stop line the ego looks at the junction
CAUTIOUS_SPEED = 2.0  # [m/s] over a crossing with people at its ends (who may step on),
CAUTIOUS_GAP = 3.0  # [m] from this far before it
CROSSING_GAP = 1.0  # [m] the front bumper stops this far before a crossing not clear
LANE_CHANGE_GAP = 3.0  # [m] bumper gap a lane change needs on the target lane
LANE_CHANGE_TIME = 3.0  # [s] and none coming up behind that would close it this soon
LANE_CHANGE_BEGUN = 0.5  # [m] off the lane centre: a lane change has begun (it goes on)
BLEND_SPACING = 0.5  # [m] a lane change's path has a point this often (coarser, its
#                      corners read as bends tight enough to drive on their inside)


@dataclass
class DriverOptions:
    """Behaviour knobs. The defaults drive cleanly (no noise, no drift)."""

    target_speed: float = 7.0  # [m/s]
    speed_range: tuple[float, float] | None = None  # [m/s] resample the target speed in it
    speed_change_every: float = 8.0  # [s] mean time between target-speed changes
    steer_noise: float = 0.0  # std of the (smoothed) steering noise, in action units
    drift_rate: float = 0.0  # [1/s] rate of starting a deliberate drift
    drift_offset: tuple[float, float] = (0.6, 1.4)  # [m] drift size range, either side
    drift_duration: tuple[float, float] = (1.0, 3.0)  # [s] time held at the offset
    follow_route: bool = True  # take the env's route where it plans one (off: its own
    #   turns, as without a route, e.g. to record off_route endings)
    turns: str = "random"  # which legal move at a junction: random, or prefer_straight
    #   (straight, else right, else left: one a learner can tell from the road ahead)
    inside_of_bends: bool = True  # drive tight bends (radius < route.SHIFT_RADIUS) on their
    #   inside, by half the front corner's outward sweep, so the car's nose stays on the
    #   road in tight junctions (docs/networks.md)
    gives_way_to_pedestrians: bool = True  # wait at crossings (off: drives on, e.g. to
    #   record what a driver blind to pedestrians runs into)
    stop_margin: float = 0.0  # [m] stop this much farther before a stop line whose light
    #   says stop, beyond STOP_LINE_GAP (a teacher's margin for a student's misjudgement)
    stop_approach: float = 0.0  # [1/s] before such a line, drive at most this times the
    #   distance left to the stop point (0: off): a slow last approach, so the speed a
    #   student is taught falls smoothly to 0 rather than from the sqrt profile's steep end

    def __post_init__(self) -> None:
        if self.stop_margin < 0 or self.stop_approach < 0:
            raise ConfigError("driver options: stop_margin [m] and stop_approach [1/s] are at"
                              f" least 0, got {self.stop_margin} and {self.stop_approach}")


class ScriptedDriver:
    """Pure pursuit on a randomly extended path of lanes. Call :meth:`reset` after
    each ``env.reset`` and :meth:`act` before each ``env.step``."""

    def __init__(self, env: LaneFollowEnv, rng: np.random.Generator | None = None,
                 options: DriverOptions | None = None) -> None:
        self.env = env
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.options = options or DriverOptions()

    # -- path ------------------------------------------------------------------------
    def reset(self) -> None:
        """Plan from the lane the ego stands on."""
        env = self.env
        lane = env.lane if env.lane is not None and not env.lane.internal else \
            env.network.lanes[env.network.spawn_lanes[0]]
        self._chunks: list[np.ndarray] = [lane.shape.copy()]
        self._path_ends = False  # the planned path reached a lane where the net ends
        # the planned moves in driving order, each with the edge it leaves (by edge: the
        # ego may still be on a sibling lane while it changes lanes)
        self._moves: list[tuple[str, Connection]] = []
        # planned lane changes: (source lane, target lane, lane position [m] on the source
        # where the path starts to ease onto the target)
        self._lane_changes: list[tuple[str, str, float]] = []
        route = getattr(env, "route", None)  # planned mid-episode: from the ego's route edge
        self._junctions = route.passed if route is not None else 0  # the route step next
        self._tail_lane = lane
        self._rebuild(keep_place=False)
        self._index, self._s = 0, 0.0  # segment index and arc length [m] of the ego
        self._index, self._s = self._project(np.array([env.ego.x, env.ego.y]), everywhere=True)
        self._drift, self._drift_target, self._drift_left = 0.0, 0.0, 0.0
        self._noise = 0.0
        self._speed_target = self.options.target_speed
        # as of the last act, the speed limit [m/s] each hazard sets (inf: none): a light
        # that says stop, a junction or a crossing not clear, a vehicle or walker on the
        # path (HAZARDS)
        self.hazard_limits: dict[str, float] = dict.fromkeys(HAZARDS, math.inf)
        self._extend()

    def _rebuild(self, keep_place: bool = True) -> None:
        """The path from its chunks (smoothed where needed); ``keep_place``: find the
        ego's segment on it again (a smoothed path is resampled)."""
        points = np.concatenate(self._chunks)
        keep = np.concatenate([[True], np.hypot(*np.diff(points, axis=0).T) > 1e-6])
        model = self.env.vehicle_model
        smallest = model.wheelbase / math.tan(model.max_steer)  # [m] turning radius
        self._points = steerable(points[keep], TURN_MARGIN * smallest)
        steps = np.hypot(*np.diff(self._points, axis=0).T)
        self._cum = np.concatenate([[0.0], np.cumsum(steps)])
        if keep_place:
            self._index = min(max(int(np.searchsorted(self._cum, self._s, side="right")) - 1,
                                  0), len(self._cum) - 2)

    def _extend(self) -> None:
        """Append random legal moves until the path reaches PLAN_AHEAD past the ego."""
        for _ in range(100):
            if self._cum[-1] - self._s >= PLAN_AHEAD or self._path_ends:
                return
            self._append_next_lane()
            self._drop_driven_chunks()

    def _append_next_lane(self) -> None:
        network = self.env.network
        lane = self._tail_lane
        wanted = self._route_edge()
        moves = self._moves_toward(lane, wanted)
        if not moves:
            lane, moves = self._change_to_lane_with_moves(lane, wanted)
        if not moves:  # the net ends here (or only turns back): drive to the end and
            self._path_ends = True  # arrive (the env ends the episode as "arrived")
            return
        move = self._pick(moves, along_route=wanted is not None)
        self._moves.append((lane.edge_id, move))  # its light decides at the stop line
        self._junctions += 1
        self._chunks.extend(network.lanes[via].shape for via in move.via_lanes)
        self._tail_lane = network.lanes[move.to_lane]
        self._chunks.append(self._tail_lane.shape)
        self._rebuild()

    def _route_edge(self) -> str | None:
        """The edge the env's route takes at the next junction to plan (None without a
        route; "" past the route's dead end)."""
        route = getattr(self.env, "route", None)
        if route is None or not self.options.follow_route:
            return None
        step = route.step(self._junctions)
        return step.to_edge if step is not None else ""

    def _moves_toward(self, lane: Lane, edge: str | None) -> list[Connection]:
        """The moves from ``lane``; with a route, those onto its next ``edge``."""
        moves = self._moves_from(lane)
        if edge is None:
            return moves
        return [m for m in moves if self.env.network.lanes[m.to_lane].edge_id == edge]

    def _moves_from(self, lane: Lane) -> list[Connection]:
        """The moves this driver considers at the end of ``lane``: never a turnaround
        (a car does not fit one in a street; where only turnarounds lead on, the net
        ends for it)."""
        return self.env.network.onward(lane.id)

    def _drop_driven_chunks(self) -> None:
        """Forget path pieces that lie more than 20 m behind the ego."""
        dropped = 0.0
        while len(self._chunks) > 2:
            first = float(np.hypot(*np.diff(self._chunks[0], axis=0).T).sum())
            if self._s - dropped - first < 20.0:
                break
            dropped += first
            self._chunks.pop(0)
        if dropped:
            self._rebuild()
            self._s = max(self._s - dropped, 0.0)
            self._index = min(int(np.searchsorted(self._cum, self._s, side="right")) - 1,
                              len(self._cum) - 2)

    def _pick(self, moves: list[Connection], along_route: bool = False) -> Connection:
        """A random move (never a turnaround: ``moves`` has none), never a turn tighter than
        the car can steer where another move exists; ``along_route``: the first of them
        (the lane the route's path takes, :meth:`urbandrive.route.Route.move_after`)."""
        drivable = [m for m in moves if self._drivable(m, LOOK_AHEAD_MOVES)]
        moves = drivable or moves
        if along_route:
            return moves[0]
        if self.options.turns == "prefer_straight":
            return min(moves, key=lambda m: TURN_PREFERENCE.get(m.direction, 9))
        return moves[int(self.rng.integers(len(moves)))]

    def _drivable(self, move: Connection, depth: int) -> bool:
        """Whether the car can steer ``move`` and, ``depth - 1`` moves on, some move from
        the lane it leads to (or a sibling lane of it); the end of the net counts."""
        model = self.env.vehicle_model
        smallest = model.wheelbase / math.tan(model.max_steer)  # [m] turning radius
        if self._mean_radius(move) < TURN_MARGIN * smallest:
            return False
        if depth <= 1:
            return True
        network = self.env.network
        lane = network.lanes[move.to_lane]
        siblings = network.edge_lanes.get(lane.edge_id, [lane.id])
        onward = [m for sibling in siblings for m in network.onward(sibling)]
        return not onward or any(self._drivable(m, depth - 1) for m in onward)

    def _mean_radius(self, move: Connection) -> float:
        return move_radius(self.env.network, move)

    def _change_to_lane_with_moves(self, lane: Lane, edge: str | None = None
                                   ) -> tuple[Lane, list[Connection]]:
        """Blend the tail of the path from ``lane`` onto the nearest sibling lane that has
        a way on (onto the route's ``edge``, with a route: a lane change), and return that
        lane and its moves."""
        network = self.env.network
        siblings = [network.lanes[i] for i in network.edge_lanes.get(lane.edge_id, [])]
        siblings = [s for s in siblings if self._moves_toward(s, edge)]
        if not siblings:
            return lane, []
        target = min(siblings, key=lambda s: abs(s.index - lane.index))
        ego_s = self._s if len(self._chunks) == 1 else 0.0  # the ego is on this chunk
        self._chunks[-1] = _blend(lane, target, ego_s)
        self._lane_changes.append((lane.id, target.id, blend_start(lane, ego_s)))
        return target, self._moves_toward(target, edge)

    def _project(self, point: np.ndarray, everywhere: bool = False) -> tuple[int, float]:
        """Segment index and arc length [m] of ``point``'s projection on the path, searched
        a little behind and ahead of the last one (``everywhere``: on all of it, as at
        reset, where the ego may stand far along a lane of many points)."""
        start = 0 if everywhere else max(self._index - 2, 0)
        stop = len(self._points) - 1 if everywhere else \
            min(self._index + 40, len(self._points) - 1)
        a, b = self._points[start:stop], self._points[start + 1:stop + 1]
        ab = b - a
        length2 = np.maximum((ab * ab).sum(axis=1), 1e-12)
        t = np.clip(((point - a) * ab).sum(axis=1) / length2, 0.0, 1.0)
        distance = np.hypot(*(a + t[:, None] * ab - point).T)
        best = int(np.argmin(distance))
        i = start + best
        return i, float(self._cum[i] + t[best] * math.sqrt(length2[best]))

    # -- control ---------------------------------------------------------------------
    def act(self) -> np.ndarray:
        """The action [steer, throttle] for the env's current state."""
        env = self.env
        ego, model = env.ego, env.vehicle_model
        half_base = 0.5 * model.wheelbase  # pure pursuit steers about the rear axle
        position = np.array([ego.x - half_base * math.cos(ego.yaw),
                             ego.y - half_base * math.sin(ego.yaw)])
        self._index, self._s = self._project(position)
        self._extend()
        self._update_randomness(env.dt)
        lookahead = pursuit_lookahead(ego.speed)  # [m]
        shift = self._inside_shift(self._s + lookahead) if self.options.inside_of_bends \
            else 0.0
        target = self._point_at(self._s + lookahead, self._drift + shift)
        alpha = math.atan2(target[1] - position[1], target[0] - position[0]) - ego.yaw
        alpha = math.atan2(math.sin(alpha), math.cos(alpha))
        wheel = math.atan2(2.0 * model.wheelbase * math.sin(alpha), lookahead)
        steer = -wheel / model.max_steer + self._noise
        self.hazard_limits = {"signal": self._signal_speed(), "yield": self._yield_speed(),
                              "crossing": self._crossing_speed(),
                              "follow": self._follow_speed()}
        speed_goal = min(self._speed_target, self._curve_speed(), self._lane_change_speed(),
                         *self.hazard_limits.values())
        throttle = float(np.clip(1.0 * (speed_goal - ego.speed), -1.0, 1.0))
        return np.array([np.clip(steer, -1.0, 1.0), throttle], dtype=np.float32)

    def distance_from_path(self) -> float:
        """[m] from the ego's rear axle to the planned path, as of the last :meth:`act` (a
        learner this driver labels may leave the path, e.g. by another turn)."""
        ego, half_base = self.env.ego, 0.5 * self.env.vehicle_model.wheelbase
        position = np.array([ego.x - half_base * math.cos(ego.yaw),
                             ego.y - half_base * math.sin(ego.yaw)])
        return float(np.hypot(*(self._point_at(self._s, 0.0) - position)))

    def _inside_shift(self, s: float) -> float:
        """[m, left +] towards the inside of a tight bend at ``s``: half of how far the
        front outer corner sweeps beyond the path there, at most MAX_INSIDE_SHIFT."""
        a, b, c = (self._point_at(v, 0.0) for v in (s - 1.0, s, s + 1.0))
        return inside_shift(a, b, c, *self.env.inside_reach())

    def _point_at(self, s: float, lateral: float) -> np.ndarray:
        """Path point at arc length ``s`` [m], shifted ``lateral`` [m] to the left."""
        s = min(s, self._cum[-1])
        i = min(int(np.searchsorted(self._cum, s, side="right")) - 1, len(self._cum) - 2)
        seg = self._cum[i + 1] - self._cum[i]
        t = (s - self._cum[i]) / seg if seg > 0 else 0.0
        a, b = self._points[i], self._points[i + 1]
        direction = (b - a) / max(seg, 1e-9)
        return a + t * (b - a) + lateral * np.array([-direction[1], direction[0]])

    def _curve_speed(self) -> float:
        """Highest speed [m/s] that keeps lateral acceleration bounded over the next 20 m."""
        s0 = self._s
        headings = []
        for s in (s0, s0 + 5.0, s0 + 10.0, s0 + 15.0, s0 + 20.0):
            a, b = self._point_at(s, 0.0), self._point_at(s + 1.0, 0.0)
            headings.append(math.atan2(b[1] - a[1], b[0] - a[0]))
        turns = [abs(math.remainder(b - a, math.tau))
                 for a, b in zip(headings, headings[1:], strict=False)]
        curvature = max(turns) / 5.0  # [1/m]
        return math.sqrt(MAX_LATERAL_ACCEL / curvature) if curvature > 1e-4 else math.inf

    def moves_ahead(self, horizon: float) -> list[tuple[float, Connection]]:
        """The planned moves whose stop line (the end of the lane they leave) lies within
        ``horizon`` [m] ahead of the ego's front bumper, nearest first, each with that
        gap [m]. Empty when the ego is off its plan (a learner this driver labels may
        be). Published nets have edges of 1-3 m before a light, so the stop line that
        matters is often not the one of the lane the ego is on."""
        env = self.env
        lane = env.lane
        if lane is None:
            return []
        start = self._plan_index(lane)
        if start is None:
            return []
        lanes = env.network.lanes
        _edge, move = self._moves[start]
        if lane.internal:  # inside the junction of moves[start]: its stop line is behind
            vias = move.via_lanes
            rest = sum(lanes[v].length for v in vias[vias.index(lane.id) + 1:])
            gap = lane.length - env.lane_s + rest + lanes[move.to_lane].length
            start += 1
        else:
            gap = lane.length - env.lane_s
        gap -= 0.5 * env.limits.length
        found = []
        for _edge, move in self._moves[start:]:
            if gap > horizon:
                break
            found.append((gap, move))
            gap += sum(lanes[v].length for v in move.via_lanes) + lanes[move.to_lane].length
        return found

    def _plan_index(self, lane: Lane) -> int | None:
        """Index in the plan of the move the ego on ``lane`` is before or inside; the moves
        already driven are forgotten."""
        for i, (edge, move) in enumerate(self._moves):
            if (lane.internal and lane.id in move.via_lanes) or \
                    (not lane.internal and edge == lane.edge_id):
                del self._moves[:i]
                return 0
        return None

    def _signal_speed(self) -> float:
        """Highest speed [m/s] from which the ego still stops STOP_LINE_GAP before the
        stop line of a planned move whose light says stop: red, red-yellow, or yellow
        while it can still stop at FOLLOW_DECEL (inf when none does); the options'
        ``stop_margin`` and ``stop_approach`` shape the stop."""
        env = self.env
        best = math.inf
        for gap, move in self.moves_ahead(SIGNAL_RANGE):
            if not move.tls:
                continue
            state = env.move_signal(move)
            gap -= STOP_LINE_GAP
            if state in ("r", "u") or (state in ("y", "Y") and
                                       gap > env.ego.speed ** 2 / (2.0 * FOLLOW_DECEL)):
                best = min(best, self._stop_speed(gap - self.options.stop_margin))
        return best

    def _stop_speed(self, left: float) -> float:
        """Highest speed [m/s] from which the ego stops within ``left`` [m] at FOLLOW_DECEL,
        or by the options' slow last approach."""
        left = max(left, 0.0)
        speed = math.sqrt(2.0 * FOLLOW_DECEL * left)
        rate = self.options.stop_approach
        return min(speed, rate * left) if rate > 0 else speed

    def _yield_speed(self) -> float:
        """Highest speed [m/s] from which the ego still stops before the stop line of a
        planned move while its junction is not clear (inf when every one within
        YIELD_RANGE is; :mod:`urbandrive.right_of_way`; pedestrians:
        :meth:`_crossing_speed`)."""
        env = self.env
        if not env.nearby_lanes or env.lane is None or env.lane.internal:
            return math.inf
        best = math.inf
        for gap, move in self.moves_ahead(YIELD_RANGE):
            if not junction_clear(env, move):
                best = min(best, math.sqrt(2.0 * FOLLOW_DECEL
                                           * max(gap - STOP_LINE_GAP, 0.0)))
        return best

    def _crossing_speed(self) -> float:
        """Highest speed [m/s] from which the ego still stops CROSSING_GAP before a
        pedestrian crossing on its path that is not clear (:mod:`urbandrive.right_of_way`;
        inf when none within YIELD_RANGE is; one the ego is already on is driven
        over), and passes one with people at its ends at CAUTIOUS_SPEED at most."""
        env = self.env
        if not self.options.gives_way_to_pedestrians or env.lane is None:
            return math.inf
        persons = nearby_persons(env)
        if not persons:
            return math.inf
        best = math.inf
        for move in self._moves_on_path(YIELD_RANGE):
            blocked = blocked_crossings(env, move, persons)
            for crossing_id in env.network.move_crossings(move):
                if crossing_id not in blocked and not people_at(env, crossing_id, persons):
                    continue
                gap = self._gap_to(env.network.crossing_lanes[crossing_id])
                if gap is None:
                    continue
                if crossing_id in blocked:
                    speed = math.sqrt(2.0 * FOLLOW_DECEL * max(gap - CROSSING_GAP, 0.0))
                else:  # at CAUTIOUS_SPEED from CAUTIOUS_GAP before it: it can still stop
                    speed = math.sqrt(CAUTIOUS_SPEED ** 2 + 2.0 * FOLLOW_DECEL
                                      * max(gap - CAUTIOUS_GAP, 0.0))
                best = min(best, speed)
        return best

    def _moves_on_path(self, horizon: float) -> list[Connection]:
        """The move the ego is inside (in a junction), then those within ``horizon``."""
        env = self.env
        inside = [move for _edge, move in self._moves[:1]
                  if env.lane.internal and env.lane.id in move.via_lanes]
        return inside + [move for _gap, move in self.moves_ahead(horizon)]

    def _gap_to(self, crossing: Lane) -> float | None:
        """[m] from the ego's front bumper along its path to where the path enters the
        crossing's strip; None when the path does not cross it within YIELD_RANGE ahead or
        the front is already on it."""
        start = max(int(np.searchsorted(self._cum, self._s, side="right")) - 1, 0)
        stop = min(int(np.searchsorted(self._cum, self._s + YIELD_RANGE, side="right")) + 1,
                   len(self._points))
        points = self._points[start:stop]
        if len(points) < 2:
            return None
        a, b = crossing.shape[0], crossing.shape[-1]
        ab = b - a
        t = np.clip(((points - a) @ ab) / max(float(ab @ ab), 1e-9), 0.0, 1.0)
        inside = np.hypot(*(a + t[:, None] * ab - points).T) < 0.5 * crossing.width
        if not inside.any():
            return None
        first = int(np.argmax(inside))
        front = 0.5 * self.env.limits.length - 0.5 * self.env.vehicle_model.wheelbase
        gap = self._cum[start + first] - self._s - front  # the path runs at the rear axle
        return gap if gap > 0.0 else None

    def _lane_change_speed(self) -> float:
        """Highest speed [m/s] from which the ego still stops before a planned lane change
        starts while the target lane is not clear beside and behind it (inf otherwise;
        once the change has started it goes on)."""
        env = self.env
        lane = env.lane
        if lane is None or lane.internal or not self._lane_changes or not env.nearby_ids:
            return math.inf
        for source, target, start in self._lane_changes:
            ahead = start - env.lane_s - 0.5 * env.limits.length  # [m] front to the start
            started = ahead < 0.0 and abs(env.lateral_offset) > LANE_CHANGE_BEGUN
            if source != lane.id or started or self._lanes_clear(lane, target):
                continue
            return math.sqrt(2.0 * FOLLOW_DECEL * max(ahead - STOP_LINE_GAP, 0.0))
        return math.inf

    def _lanes_clear(self, source: Lane, target: str) -> bool:
        """No vehicle beside the ego or coming up behind it within LANE_CHANGE_TIME on
        ``target`` or a lane between it and ``source``, or on a junction lane onto one
        (lanes of the ego's edge: lane positions compare)."""
        env = self.env
        network, half = env.network, 0.5 * env.limits.length
        low, high = sorted((source.index, network.lanes[target].index))
        crossed = {i for i in network.edge_lanes[source.edge_id]
                   if low <= network.lanes[i].index <= high} - {source.id}
        for (lane_id, pos), (_x, _y, _yaw, speed, length, *_rest) in zip(
                env.nearby_lanes, env.nearby.tolist(), strict=True):
            if lane_id in crossed:
                front = network.lanes[lane_id].geometric_pos(pos)  # [m] along that lane
            else:
                move = network.move_by_via.get(lane_id)
                if move is None or move.to_lane not in crossed:
                    continue
                rest = move.via_lanes[move.via_lanes.index(lane_id):]
                front = pos - sum(network.lanes[v].sumo_length for v in rest)  # before it
            offset = front - 0.5 * length - env.lane_s  # [m] its centre ahead of the ego's
            if -(half + 0.5 * length + LANE_CHANGE_GAP + speed * LANE_CHANGE_TIME) < offset \
                    < half + 0.5 * length + LANE_CHANGE_GAP:
                return False
        return True

    def _follow_speed(self) -> float:
        """Highest speed [m/s] from which the ego can still stop FOLLOW_GAP behind the
        nearest vehicle on its planned path, or a pedestrian on it now or PERSON_AHEAD
        from now at their pace (inf when the path is clear)."""
        env = self.env
        if not env.nearby_ids:
            return math.inf
        start = max(int(np.searchsorted(self._cum, self._s, side="right")) - 1, 0)
        stop = min(int(np.searchsorted(self._cum, self._s + FOLLOW_RANGE, side="right")) + 1,
                   len(self._points))
        a, b = self._points[start:stop - 1], self._points[start + 1:stop]
        if len(a) == 0:
            return math.inf
        seg = b - a
        seg_len2 = np.maximum((seg ** 2).sum(axis=1), 1e-9)
        best = math.inf
        blind = not self.options.gives_way_to_pedestrians
        for object_id, (x, y, yaw, speed, length, _width, _height) in zip(
                env.nearby_ids, env.nearby.tolist(), strict=True):
            places = [(x, y)]
            if is_person(object_id):  # where a walker is now and will soon be
                if blind:
                    continue
                places.append((x + speed * PERSON_AHEAD * math.cos(yaw),
                               y + speed * PERSON_AHEAD * math.sin(yaw)))
            for px, py in places:
                t = np.clip(((px - a[:, 0]) * seg[:, 0] + (py - a[:, 1]) * seg[:, 1])
                            / seg_len2, 0.0, 1.0)
                distance = np.hypot(a[:, 0] + t * seg[:, 0] - px, a[:, 1] + t * seg[:, 1] - py)
                i = int(np.argmin(distance))
                along = (self._cum[start + i] + t[i] * math.sqrt(seg_len2[i]) - self._s
                         - 0.5 * env.vehicle_model.wheelbase)  # from the centre, not rear axle
                if distance[i] < PATH_HALF_WIDTH and along > 0:
                    best = min(best, along - 0.5 * (env.limits.length + length))
        if best == math.inf:
            return math.inf
        return math.sqrt(2.0 * FOLLOW_DECEL * max(best - FOLLOW_GAP, 0.0))

    def _update_randomness(self, dt: float) -> None:
        opts, rng = self.options, self.rng
        if opts.steer_noise > 0:
            self._noise = 0.8 * self._noise + rng.normal(0.0, opts.steer_noise)
        if self._drift_left > 0:
            self._drift_left -= dt
            if self._drift_left <= 0:
                self._drift_target = 0.0  # recover to the centre
        elif opts.drift_rate > 0 and rng.random() < opts.drift_rate * dt:
            self._drift_target = rng.uniform(*opts.drift_offset) * rng.choice([-1.0, 1.0])
            self._drift_left = rng.uniform(*opts.drift_duration)
        self._drift += (self._drift_target - self._drift) * min(dt / 0.8, 1.0)
        if opts.speed_range is not None and rng.random() < dt / opts.speed_change_every:
            self._speed_target = rng.uniform(*opts.speed_range)


def _blend(source: Lane, target: Lane, ego_s: float = 0.0) -> np.ndarray:
    """``source``'s centreline easing onto ``target``'s over its last LANE_CHANGE_LENGTH,
    which starts no earlier than ``ego_s`` [m] (an ego placed late on a lane with no way
    on changes lanes from where it stands, not from behind it)."""
    count = max(len(source.shape) * 4, int(source.length / BLEND_SPACING) + 1, 20)
    s = np.linspace(0.0, source.length, count)
    return lane_change_points(source, target, s, blend_start(source, ego_s))


def blend_start(source: Lane, ego_s: float = 0.0) -> float:
    """[m] where on ``source`` a lane change off it starts to ease over (see _blend)."""
    return max(source.length - LANE_CHANGE_LENGTH, ego_s, 0.0)
