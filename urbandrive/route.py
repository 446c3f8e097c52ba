"""A route the agent can see: planned at reset over the net's edges, told as a command
for the next junction and the next few junction exits in the ego's frame.

The route is a sequence of edges from the one the ego starts on. At each junction it
takes one of the edges the net leads on to from any lane of the current edge, drawn from
the env's ``np_random``: never a turnaround, and never a move tighter than the car can
steer where another exists (as the scripted driver). It is planned a few junctions ahead
and extended as the ego passes them, so it never runs out; at a dead end (no way on, or
only a turnaround) it ends, and the ego arrives there.

**Commands.** Each junction on the route has a command, from SUMO's direction of the
move (the most common over the lanes' moves between the two edges): ``straight`` (s),
``left`` (l, L), ``right`` (r, R); ``follow`` where the edge has only one way on, so
there is nothing to choose. In a roundabout every junction is its own command:
``straight`` stays on the ring, ``right`` leaves it (SUMO's directions on a right-hand
ring). A junction of more than four ways has the same three commands; two exits that
both read ``left`` (or ``right``) are told apart only by the route points.

**Route points.** The start of each of the next route edges after a junction (the
middle of its lanes, where the junction ends), in the ego frame: metres forward and to
the left. Each point carries a Gaussian offset of ``route.point_noise`` [m], drawn once
when the point is planned, so that lane keeping still needs the camera. Past a dead end
the last point repeats.

**Junction lanes.** Where a junction's lanes overlap, SUMO puts the ego on any of
them; with a route, the env puts it on the route's own junction lane when that lane
holds the ego (:meth:`Route.junction_lane`), so that its lane pose, its path ahead and
the wrong-way judgement follow the route and not a neighbouring move.

**Off route.** The ego leaves the route when it enters an edge that a legal move leads
to from the route's current edge, other than the route's next one (CARLA's route
deviation). The env counts that as the infraction ``off_route``; it ends the episode
when listed in ``termination.terminate_on`` (the default), else the route is planned
again from where the ego is.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from urbandrive.sim.network import Connection, Lane, Network, signed_offset

COMMANDS = ("follow", "left", "straight", "right")  # the one-hot order of the command
DIRECTION_COMMANDS = {"s": "straight", "l": "left", "L": "left", "r": "right", "R": "right"}
PLAN_JUNCTIONS = 8  # junctions planned ahead of the ego
TURN_MARGIN = 1.25  # a move is drivable when its mean radius is this many times the car's
#                     smallest turning radius (the scripted driver's rule too)
PATH_DISTANCES = (4.0, 8.0, 12.0, 18.0, 26.0)  # [m] ahead, of the privileged route_path
NEAR_PATH_DISTANCES = (1.0, 2.0, 3.0, 4.0, 6.0, 9.0, 13.0, 20.0)  # [m] of route_path_near
SKIPPABLE_LENGTH = 5.0  # [m] an edge this short may pass under the ego between two steps
SKIP_AHEAD = 4  # route junctions ahead the ego's edge is matched against: SUMO reports a
#                 lane a few metres long (in a roundabout) for no step, or none
LANE_CHANGE_LENGTH = 25.0  # [m] a lane change the route needs eases over this much of
#                             the lane before the junction (the scripted driver's too)
SMOOTH_SPACING = 0.5  # [m] a path with a bend tighter than the car steers is resampled at
#                       this spacing and smoothed there (published nets have junction
#                       lanes that turn 90 degrees within 2-3 m)
SMOOTH_WINDOW = 4  # [segments] bends are measured over 2 m of path
SMOOTH_ROUNDS = 200  # most smoothing passes
LOOK_AHEAD = 2  # a next edge is avoided when it leads only to moves the car cannot steer
MAX_INSIDE_SHIFT = 0.6  # [m] most a driving line lies inside a tight bend's centre line
SHIFT_RADIUS = 10.0  # [m] only bends tighter than this are driven on their inside,
SHIFT_FULL_RADIUS = 6.0  # [m] and those tighter than this by the whole shift
LINE_BEHIND = 10.0  # [m] the driving line is smoothed from this far behind the ego
LINE_AHEAD = 10.0  # [m] and to this far past the farthest point asked for
JOINED = 1.5  # [m] a lane that ends this near another's start leads onto it


@dataclass(frozen=True)
class DrivingCar:
    """What the driving line depends on, of the car [m]."""

    half_width: float
    reach: float  # from the rear axle to the front bumper
    min_radius: float  # the tightest bend it steers (TURN_MARGIN times its smallest)


@dataclass(frozen=True)
class DrivingLine:
    """A stretch of the line the scripted driver drives (:meth:`Route.driving_line`)."""

    line: np.ndarray  # (N, 2) [m] ego frame
    cum: np.ndarray  # (N,) [m] arc length at each point
    here: float  # [m] the ego's place along it
    reach: float  # [m] how far ahead of the ego it may be read

    def points(self, distances: tuple[float, ...], car: DrivingCar) -> np.ndarray:
        """(len(distances), 2) [m] its points ``distances`` ahead of the ego, each moved
        towards the inside of a bend tighter than SHIFT_RADIUS (:func:`inside_shift`,
        from the points 1 m before and after it)."""
        d = self.here + np.asarray(distances, np.float64)
        a, b, c = (np.stack([np.interp(v, self.cum, self.line[:, 0]),
                             np.interp(v, self.cum, self.line[:, 1])], axis=1)
                   for v in (d - 1.0, d, d + 1.0))
        shift = inside_shifts(a, b, c, car.half_width, car.reach)
        direction = c - a
        norm = np.maximum(np.hypot(*direction.T), 1e-9)
        left = np.stack([-direction[:, 1], direction[:, 0]], axis=1) / norm[:, None]
        return b + shift[:, None] * left


@dataclass(frozen=True)
class RouteStep:
    """One junction of the route: from ``edge`` onto ``to_edge``."""

    edge: str
    to_edge: str
    command: str  # one of COMMANDS
    exit_point: tuple[float, float]  # [m] world x, y where ``to_edge`` starts, with noise


class Route:
    """The route of one episode (see the module docstring). ``min_radius`` [m]: the
    tightest mean radius of a move the car is asked to steer where another exists."""

    def __init__(self, network: Network, rng: np.random.Generator, min_radius: float,
                 point_noise: float) -> None:
        self.network, self.rng = network, rng
        self.min_radius, self.point_noise = min_radius, point_noise
        self.steps: list[RouteStep] = []  # every junction planned this episode, in order
        self.passed = 0  # steps the ego has driven through
        self.ends_at: str | None = None  # the dead-end edge where the route ends, if planned
        self.start_edge = ""
        self.driven = 0.0  # [m] along the route's edges already left behind

    # -- planning ------------------------------------------------------------------
    def start(self, edge: str) -> None:
        """Plan a new route from ``edge`` (the episode's start, or where the ego left the
        route)."""
        self.steps, self.passed, self.ends_at, self.start_edge = [], 0, None, edge
        self._plan()

    def step(self, index: int) -> RouteStep | None:
        """Junction ``index`` of the route (0: the first after its start), planned on
        demand; None past a dead end."""
        while len(self.steps) <= index and self.ends_at is None:
            self._append()
        return self.steps[index] if index < len(self.steps) else None

    def _plan(self) -> None:
        while len(self.steps) - self.passed < PLAN_JUNCTIONS and self.ends_at is None:
            self._append()

    def _append(self) -> None:
        edge = self.steps[-1].to_edge if self.steps else self.start_edge
        choices = self._next_edges(edge)
        if not choices:
            self.ends_at = edge
            return
        drivable = [e for e in choices if self._drivable(edge, e, LOOK_AHEAD)]
        options = sorted(drivable or choices)
        to_edge = options[int(self.rng.integers(len(options)))]
        noise = self.rng.normal(0.0, self.point_noise, 2) if self.point_noise > 0 else (0, 0)
        x, y = self._edge_start(to_edge)
        command = "follow" if len(choices) == 1 else self._command(edge, to_edge)
        self.steps.append(RouteStep(edge, to_edge, command,
                                    (x + float(noise[0]), y + float(noise[1]))))

    def _next_edges(self, edge: str) -> dict[str, list[Connection]]:
        """Edge -> the lane moves from ``edge`` onto it (never turnarounds)."""
        found: dict[str, list[Connection]] = {}
        for lane_id in self.network.edge_lanes.get(edge, []):
            for move in self.network.onward(lane_id):
                found.setdefault(self.network.lanes[move.to_lane].edge_id, []).append(move)
        return found

    def _drivable(self, edge: str, to_edge: str, depth: int) -> bool:
        moves = self._next_edges(edge)[to_edge]
        if not any(move_radius(self.network, m) >= self.min_radius for m in moves):
            return False
        if depth <= 1:
            return True
        onward = self._next_edges(to_edge)
        return not onward or any(self._drivable(to_edge, e, depth - 1) for e in onward)

    def _command(self, edge: str, to_edge: str) -> str:
        directions = Counter(m.direction for m in self._next_edges(edge)[to_edge])
        return DIRECTION_COMMANDS.get(directions.most_common(1)[0][0], "straight")

    def _edge_start(self, edge: str) -> tuple[float, float]:
        lanes = [self.network.lanes[i] for i in self.network.edge_lanes[edge]]
        start = np.mean([lane.shape[0] for lane in lanes], axis=0)
        return float(start[0]), float(start[1])

    # -- following -----------------------------------------------------------------
    @property
    def edge(self) -> str:
        """The route edge the ego is on, or last was on (inside a junction)."""
        return self.steps[self.passed - 1].to_edge if self.passed else self.start_edge

    def advance(self, lane: Lane | None) -> bool:
        """Follow the ego onto ``lane``; False when it took a legal move off the route
        (the caller counts ``off_route``), True otherwise."""
        if lane is not None and lane.internal:
            self._catch_up_in_junction(lane)
            return True
        if lane is None or lane.edge_id == self.edge:
            return True
        for index in range(self.passed, self.passed + SKIP_AHEAD):
            ahead = self.step(index)
            if ahead is None:
                break
            if lane.edge_id == ahead.to_edge:  # passed (a short edge may be skipped)
                self.driven += sum(self._step_length(s)
                                   for s in self.steps[self.passed:index + 1])
                self.passed = index + 1
                self._plan()
                return True
        # an edge no legal move leads to from the route's edge, nor from one the ego may
        # have crossed unreported (e.g. the opposite lane): not a route choice; the other
        # infractions judge it
        return not any(lane.edge_id in self._next_edges(edge)
                       for edge in self._edges_maybe_crossed())

    def _edges_maybe_crossed(self) -> list[str]:
        """The route's edge and those after it short enough (SKIPPABLE_LENGTH) that SUMO
        may never report the ego on them, as a roundabout's ring pieces between the
        junctions of its entries."""
        edges = [self.edge]
        for index in range(self.passed, self.passed + SKIP_AHEAD):
            ahead = self.step(index)
            if ahead is None or self._edge_length(ahead.to_edge) >= SKIPPABLE_LENGTH:
                break
            edges.append(ahead.to_edge)
        return edges

    def _catch_up_in_junction(self, lane: Lane) -> None:
        """In the junction after a route edge the ego never was reported on (shorter than
        a step's travel, as between a roundabout's entries), count that edge as passed:
        else the path ahead would be looked up from the edge before it."""
        move = self.network.move_by_via.get(lane.id)
        next_step = self.step(self.passed)
        if move is None or next_step is None:
            return
        target = self.network.lanes[move.to_lane].edge_id
        if target == next_step.to_edge:
            return  # the route's next move (a route round a ring meets its edges again)
        for index in range(self.passed + 1, self.passed + SKIP_AHEAD):
            ahead = self.step(index)
            if ahead is None:
                return
            if ahead.to_edge == target and any(
                    move in self.network.outgoing.get(i, ())
                    for i in self.network.edge_lanes.get(ahead.edge, [])):
                self.driven += sum(self._step_length(s)
                                   for s in self.steps[self.passed:index])
                self.passed = index
                self._plan()
                return

    def edges_ahead(self) -> list[str]:
        """The route's edges from the ego's (:attr:`edge`) through those planned ahead."""
        return [self.edge, *(step.to_edge for step in self.steps[self.passed:])]

    def _step_length(self, step: RouteStep) -> float:
        """[m] an edge of the route and the junction after it (its moves' mean path)."""
        moves = self._next_edges(step.edge)[step.to_edge]
        junction = np.mean([sum(self.network.lanes[v].length for v in m.via_lanes)
                            for m in moves])
        return self._edge_length(step.edge) + float(junction)

    def _edge_length(self, edge: str) -> float:
        return float(np.mean([self.network.lanes[i].length
                              for i in self.network.edge_lanes[edge]]))

    def junction_lane(self, lane: Lane, x: float, y: float, came_from: Lane | None = None
                      ) -> tuple[Lane, float] | None:
        """Inside a junction, the route's own junction lane under (x, y) [m] and the arc
        length [m] there, where SUMO put the ego on another one (a junction's lanes
        overlap where they start, and SUMO picks one of them); None where ``lane`` is the
        route's or no route lane holds the point (within half its width). With
        ``came_from`` (the normal lane the ego entered the junction from), the lanes of
        the one move the scripted driver takes from it come first (:meth:`move_after`);
        else any move onto the route's next edge will do."""
        ahead = self.step(self.passed)
        if ahead is None or not lane.internal:
            return None
        lanes = self.network.lanes
        move = self.move_after(came_from, self.passed) if came_from is not None else None
        if move is not None:
            if lane.id in move.via_lanes:
                return None
            found = _lane_under(x, y, [lanes[via] for via in move.via_lanes])
            if found is not None:
                return found
        vias = {via for move in self._next_edges(self.edge).get(ahead.to_edge, [])
                for via in move.via_lanes}
        if lane.id in vias:
            return None
        found = _lane_under(x, y, [lanes[via] for via in sorted(vias)])
        if found is not None:
            return found
        later = set(self._vias_past_short_edges())  # a roundabout's next junction
        if lane.id in later:
            return None
        return _lane_under(x, y, [lanes[via] for via in sorted(later)])

    def _vias_past_short_edges(self) -> list[str]:
        """The junction lanes of the route's moves after its next edge, while the edges
        before them are short enough to pass unreported (:meth:`_edges_maybe_crossed`)."""
        crossed = self._edges_maybe_crossed()
        vias = []
        for index, edge in enumerate(crossed[1:], start=self.passed + 1):
            ahead = self.step(index)
            if ahead is None:
                break
            vias.extend(via for move in self._next_edges(edge).get(ahead.to_edge, [])
                        for via in move.via_lanes)
        return vias

    def command(self) -> str:
        """The command of the next junction; ``follow`` before a dead end."""
        ahead = self.step(self.passed)
        return ahead.command if ahead is not None else "follow"

    def points(self, x: float, y: float, yaw: float, count: int) -> np.ndarray:
        """(count, 2) [m] the next ``count`` junction exits, forward and to the left of the
        ego at (x, y) heading ``yaw``; past a dead end the last point repeats."""
        exits = [s.exit_point for s in (self.step(self.passed + i) for i in range(count))
                 if s is not None]
        if not exits:
            exits = [self._edge_end(self.edge)]
        exits += [exits[-1]] * (count - len(exits))
        d = np.asarray(exits, np.float64) - (x, y)
        cos, sin = math.cos(yaw), math.sin(yaw)
        return np.stack([d[:, 0] * cos + d[:, 1] * sin, -d[:, 0] * sin + d[:, 1] * cos], 1)

    def path_points(self, lane: Lane, s: float, x: float, y: float, yaw: float,
                    distances: tuple[float, ...] = PATH_DISTANCES,
                    behind: Lane | None = None) -> np.ndarray:
        """(len(distances), 2) [m] points on the centre line of the route's lanes at
        ``distances`` ahead of arc length ``s`` on ``lane``, forward and to the left of
        the ego at (x, y) heading ``yaw``: the privileged path a diagnostic student sees.
        It is the scripted driver's path before smoothing: where the route needs another
        lane of the edge, it eases onto it over the lane's last LANE_CHANGE_LENGTH, as
        the driver does. Past a dead end the lane's end repeats. A negative ``s`` (the
        ego's centre not yet on the lane its front is on) runs back along the lane
        ``behind`` it, else along its first segment. The line the scripted driver
        drives: :meth:`driving_line`."""
        targets = np.asarray(distances, np.float64)  # ascending
        points = np.empty((len(targets), 2))
        done, travelled, index, first = 0, 0.0, self.passed, lane
        for _ in range(64):
            change = self.lane_change(lane, index)
            left = lane.length - s
            end = done + int(np.searchsorted(targets[done:] - travelled, left, side="right"))
            at = s + targets[done:end] - travelled
            points[done:end] = lane_change_points(lane, change, np.maximum(at, 0.0))
            if lane is first and (at < 0.0).any():
                back = at < 0.0
                points[done:end][back] = [_before_start(lane, v, behind) for v in at[back]]
            done = end
            if done == len(targets):
                break
            travelled += left
            lane, index = self._lane_after(change or lane, index)
            s = 0.0
            if lane is None:
                break
        points[done:] = points[done - 1] if done else (x, y)
        d = points - (x, y)
        cos, sin = math.cos(yaw), math.sin(yaw)
        return np.stack([d[:, 0] * cos + d[:, 1] * sin, -d[:, 0] * sin + d[:, 1] * cos], 1)

    def driving_line(self, lane: Lane, s: float, x: float, y: float, yaw: float,
                     car: DrivingCar, behind: Lane | None, reach: float) -> DrivingLine:
        """The line the scripted driver drives, in the ego frame, from LINE_BEHIND behind
        the ego to LINE_AHEAD past ``reach`` [m]: the route's path sampled every
        SMOOTH_SPACING and smoothed where the car cannot steer it (:func:`steerable`)."""
        count = math.ceil((reach + LINE_AHEAD + LINE_BEHIND) / SMOOTH_SPACING) + 1
        grid = tuple(-LINE_BEHIND + SMOOTH_SPACING * np.arange(count))
        raw = self.path_points(lane, s, x, y, yaw, grid, behind=behind)
        line = steerable(raw, car.min_radius)
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(line, axis=0).T))])
        if line is raw:  # nothing to smooth: the ego's place is on the grid
            here = float(cum[int(round(LINE_BEHIND / SMOOTH_SPACING))])
        else:  # [m] the ego's projection on the smoothed line
            here = _projection(line[: 4 * int(LINE_BEHIND / SMOOTH_SPACING) + 2], cum)
        return DrivingLine(line, cum, here, reach)

    def lane_change(self, lane: Lane, index: int) -> Lane | None:
        """The sibling lane the route's path eases onto over the end of the normal
        ``lane`` (the nearest one with a move onto the edge of route step ``index``),
        where ``lane`` itself has none; None where no lane change is needed."""
        ahead = self.step(index)
        if lane.internal or ahead is None:
            return None
        lanes = self.network.lanes

        def reaches(lane_id: str) -> bool:
            return any(lanes[m.to_lane].edge_id == ahead.to_edge
                       for m in self.network.onward(lane_id))

        if reaches(lane.id):
            return None
        siblings = [lanes[i] for i in self.network.edge_lanes.get(lane.edge_id, [])
                    if i != lane.id and reaches(i)]
        return min(siblings, key=lambda o: abs(o.index - lane.index)) if siblings else None

    def _lane_after(self, lane: Lane, index: int) -> tuple[Lane | None, int]:
        """The lane the route's path takes after ``lane`` and the route step after it."""
        if lane.internal:
            after = self.network.after_junction_lane(lane.id)
            if after is None:
                return None, index
            onto = self.network.lanes[after]
            return onto, self.step_after_junction(onto, index)
        move = self.move_after(lane, index)
        if move is None:
            return None, index
        return self.network.lanes[move.first_lane], index + 1

    def step_after_junction(self, onto: Lane, index: int) -> int:
        """The route step after the lane ``onto`` that a junction lane leads to, for a path
        looked up from inside the junction of step ``index``: the next one when ``onto``
        is that step's edge (the route counts it passed only once the ego is on it)."""
        ahead = self.step(index)
        if not onto.internal and ahead is not None and ahead.to_edge == onto.edge_id:
            return index + 1
        return index

    def move_after(self, lane: Lane, index: int) -> Connection | None:
        """The move the route takes at the end of the normal ``lane`` onto the edge of its
        step ``index``: this lane's own, else a sibling lane's (a lane change; None past a
        dead end or where no lane of the edge leads there)."""
        ahead = self.step(index)
        if ahead is None:
            return None
        lanes = self.network.lanes
        siblings = [lane.id] + [i for i in self.network.edge_lanes.get(lane.edge_id, [])
                                if i != lane.id]
        for lane_id in siblings:
            moves = [m for m in self.network.onward(lane_id)
                     if lanes[m.to_lane].edge_id == ahead.to_edge]
            if moves:  # the first the car can steer, as the scripted driver takes
                return next((m for m in moves
                             if move_radius(self.network, m) >= self.min_radius), moves[0])
        return None

    def _edge_end(self, edge: str) -> tuple[float, float]:
        lanes = [self.network.lanes[i] for i in self.network.edge_lanes[edge]]
        end = np.mean([lane.shape[-1] for lane in lanes], axis=0)
        return float(end[0]), float(end[1])

    def completion_distance(self, lane: Lane | None, lane_s: float) -> float:
        """[m] driven along the route: the route edges left behind, and the arc length on
        the current one (all of it inside the junction after it; the start edge counts
        from its beginning)."""
        if lane is not None and lane.internal:
            return self.driven + self._edge_length(self.edge)
        on_route = lane is not None and lane.edge_id == self.edge
        return self.driven + (lane_s if on_route else 0.0)


def _lane_under(x: float, y: float, candidates: list[Lane]) -> tuple[Lane, float] | None:
    """The lane of ``candidates`` whose centre line lies nearest (x, y) [m], within half
    its width (measured across it: the ego's centre may be short of it, but not past its
    end), and the arc length there; None when none holds the point."""
    best: tuple[Lane, float] | None = None
    nearest = math.inf
    for lane in candidates:
        s, beside = lane.project(x, y)
        if s >= lane.length - 1e-6 and beside > 0.5 * lane.width:
            continue  # past its end (the next junction's lanes may lie there)
        distance = abs(signed_offset(lane, s, x, y))
        if distance <= 0.5 * lane.width and distance < nearest:
            best, nearest = (lane, s), distance
    return best


def _projection(line: np.ndarray, cum: np.ndarray) -> float:
    """Arc length [m] along ``line`` (its ``cum``) of the point nearest the origin."""
    a, ab = line[:-1], np.diff(line, axis=0)
    length2 = np.maximum((ab * ab).sum(axis=1), 1e-12)
    t = np.clip(-(a * ab).sum(axis=1) / length2, 0.0, 1.0)
    i = int(np.argmin(np.hypot(*(a + t[:, None] * ab).T)))
    return float(cum[i] + t[i] * math.sqrt(length2[i]))


def _before_start(lane: Lane, s: float, behind: Lane | None = None) -> np.ndarray:
    """The point ``-s`` [m] before ``lane``'s start: on the lane ``behind`` it where that
    one ends there, else along ``lane``'s first segment."""
    x, y, heading = lane.pose_at(0.0)
    if behind is not None and math.dist(behind.shape[-1], (x, y)) < JOINED:
        return behind.point_at(behind.length + s)
    return np.array([x + s * math.cos(heading), y + s * math.sin(heading)])


def signed_position(lane: Lane, x: float, y: float) -> float:
    """[m] the arc length of (x, y) along ``lane``; negative (along its first segment)
    for a point before its start."""
    s, _ = lane.project(x, y)
    if s > 0.0:
        return s
    x0, y0, heading = lane.pose_at(0.0)
    return min((x - x0) * math.cos(heading) + (y - y0) * math.sin(heading), 0.0)


def inside_shift(a: np.ndarray, b: np.ndarray, c: np.ndarray, half_width: float,
                 reach: float) -> float:
    """[m, left +] how far a car aims inside the bend through the path points a, b, c
    (1 m apart): half of how far its front outer corner (``reach`` [m] ahead of the rear
    axle, ``half_width`` [m] out) sweeps beyond the path there, at most
    MAX_INSIDE_SHIFT. All of it in bends tighter than SHIFT_FULL_RADIUS, none in bends
    wider than SHIFT_RADIUS, and a linear taper between: a shift that set in at once
    would jerk the steering."""
    return float(inside_shifts(np.asarray(a)[None], np.asarray(b)[None],
                               np.asarray(c)[None], half_width, reach)[0])


def inside_shifts(a: np.ndarray, b: np.ndarray, c: np.ndarray, half_width: float,
                  reach: float) -> np.ndarray:
    """:func:`inside_shift` for (N, 2) arrays of points at once."""
    turn = np.remainder(np.arctan2(c[:, 1] - b[:, 1], c[:, 0] - b[:, 0])
                        - np.arctan2(b[:, 1] - a[:, 1], b[:, 0] - a[:, 0]) + math.pi,
                        math.tau) - math.pi
    radius = 1.0 / np.maximum(np.abs(turn), 1e-3)  # [m] over 1 m of path
    sweep = np.hypot(radius + half_width, reach) - radius - half_width
    taper = np.clip((SHIFT_RADIUS - radius) / (SHIFT_RADIUS - SHIFT_FULL_RADIUS), 0.0, 1.0)
    return np.copysign(np.minimum(0.5 * sweep, MAX_INSIDE_SHIFT), turn) * taper


def steerable(points: np.ndarray, radius: float) -> np.ndarray:
    """``points`` (a path) unchanged when no bend of it is tighter than ``radius`` [m]
    (the heading change over any SMOOTH_WINDOW of its length); else resampled every
    SMOOTH_SPACING and smoothed around its tight bends until none is (or SMOOTH_ROUNDS
    passes), which cuts their corners the way a driver would."""
    path = _resample(points, SMOOTH_SPACING)
    limit = SMOOTH_WINDOW * SMOOTH_SPACING / radius  # [rad] most turn within a window
    if len(path) < SMOOTH_WINDOW + 2 or _window_turns(path).max() <= limit:
        return points
    for _ in range(SMOOTH_ROUNDS):
        tight = np.flatnonzero(_window_turns(path) > limit) + 1  # window starts
        if len(tight) == 0:
            break
        near = np.unique(np.clip(tight[:, None] + np.arange(-2, SMOOTH_WINDOW + 2), 1,
                                 len(path) - 2))
        path[near] += 0.5 * (0.5 * (path[near - 1] + path[near + 1]) - path[near])
    return path


def _window_turns(path: np.ndarray) -> np.ndarray:
    """Heading change [rad] over each SMOOTH_WINDOW consecutive segments of a path."""
    steps = np.diff(path, axis=0)
    headings = np.arctan2(steps[:, 1], steps[:, 0])
    turns = np.abs((np.diff(headings) + math.pi) % (2 * math.pi) - math.pi)
    return np.convolve(turns, np.ones(SMOOTH_WINDOW - 1), mode="valid")


def _resample(points: np.ndarray, spacing: float) -> np.ndarray:
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    s = np.linspace(0.0, cum[-1], max(int(cum[-1] / spacing) + 1, 2))
    return np.stack([np.interp(s, cum, points[:, 0]), np.interp(s, cum, points[:, 1])], axis=1)


def pursuit_lookahead(speed: float) -> float:
    """[m] how far ahead of its rear axle the scripted driver's pure pursuit aims at
    ``speed`` [m/s] (the ``route_pursuit`` extra shows the route's point there)."""
    return min(max(1.0 + 0.4 * abs(speed), 2.0), 10.0)


def lane_change_points(source: Lane, target: Lane | None, s: np.ndarray,
                       start: float | None = None) -> np.ndarray:
    """(len(s), 2) points at arc lengths ``s`` [m] of ``source`` on a path that eases
    onto the sibling lane ``target`` over ``source``'s last LANE_CHANGE_LENGTH (a
    smoothstep in the lateral blend; ``target`` None: ``source``'s centre line);
    ``start`` [m]: where on ``source`` the change begins (default: LANE_CHANGE_LENGTH
    before its end)."""
    a = lane_points(source, s)
    if target is None:
        return a
    if start is None:
        start = max(source.length - LANE_CHANGE_LENGTH, 0.0)
    start = min(max(start, 0.0), source.length)
    t = np.clip((s - start) / max(source.length - start, 1e-6), 0.0, 1.0)
    w = t * t * (3 - 2 * t)  # smoothstep
    scale = target.length / max(source.length, 1e-6)
    b = lane_points(target, s * scale)
    return (1 - w)[:, None] * a + w[:, None] * b


def lane_points(lane: Lane, s: np.ndarray) -> np.ndarray:
    """(len(s), 2) centre line points [m] of ``lane`` at arc lengths ``s`` (clamped to
    the lane): :meth:`Lane.point_at` for many at once."""
    s = np.clip(s, 0.0, lane.cum[-1])
    return np.stack([np.interp(s, lane.cum, lane.shape[:, 0]),
                     np.interp(s, lane.cum, lane.shape[:, 1])], axis=1)


def blend_position(source: Lane, target: Lane, x: float, y: float, guess: float) -> float:
    """[m] the arc length on ``source`` whose point of the lane change onto ``target``
    (:func:`lane_change_points`) lies nearest (x, y), searched within 10 m of ``guess``
    (a lane change across several lanes moves its points along as well as across)."""
    s = np.clip(guess + np.arange(-10.0, 10.01, 0.25), 0.0, source.length)
    points = lane_change_points(source, target, s)
    return float(s[int(np.argmin(np.hypot(points[:, 0] - x, points[:, 1] - y)))])


def move_radius(network: Network, move: Connection) -> float:
    """The mean turning radius [m] of a move's path through its junction lanes (a net
    without internal links has the network's bridging lanes): its length over its
    heading change (inf when straight). Published nets have right turns of 1-3 m radius
    that no car steers."""
    if not move.via_lanes:
        return math.inf
    points = np.concatenate([network.lanes[via].shape for via in move.via_lanes])
    steps = np.diff(points, axis=0)
    steps = steps[np.hypot(*steps.T) > 1e-6]
    if len(steps) < 2:
        return math.inf
    start, end = (math.atan2(v[1], v[0]) for v in (steps[0], steps[-1]))
    turn = abs((end - start + math.pi) % (2 * math.pi) - math.pi)  # [rad]
    length = float(np.hypot(*steps.T).sum())
    return length / turn if turn > 1e-3 else math.inf


def command_one_hot(command: str) -> list[float]:
    """The command as four values in :data:`COMMANDS` order."""
    return [float(command == name) for name in COMMANDS]
