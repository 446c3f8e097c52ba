"""Per-frame affordances: the few quantities a driver needs, read from the env's
privileged state (Sauer et al. 2018, conditional affordance learning; Toromanoff et al.
2020, implicit affordances). They label recorded frames, the ``affordances`` extra gives
them to privileged students, and ``info["affordances"]`` carries them with
``affordances.enabled``.

**The path ahead.** With a route, the route's lanes (the route's own move at each
junction); without one, the ego's lane and at each junction its straightest move
(SUMO's direction ``s``, else the first listed), the road a lane follower keeps to.

**The values** (:data:`AFFORDANCES`, in the ``affordances`` extra's order):

- ``lateral_offset`` [m, left +] and ``heading_error`` [rad] to the lane the ego is on;
- ``curvature`` [1/m]: the heading change of the path over the next ``CURVE_AHEAD`` m,
  over that distance;
- ``junction_distance`` [m]: from the front bumper to the end of the ego's lane (0 in a
  junction), at most ``RANGE``;
- ``lead_gap`` [m]: bumper to bumper, to the nearest vehicle on the path ahead, at most
  ``RANGE`` (``RANGE``: none), and ``lead_speed`` [m/s]: its speed less the ego's (0:
  none);
- ``signal_red``, ``signal_amber``, ``signal_green``: the state of the first light on
  the path ahead within ``RANGE`` (all 0: none; SUMO's red-amber counts as red), and
  ``stop_distance`` [m]: from the front bumper to its stop line (``RANGE``: none);
- ``give_way``: 1 when a junction of the path whose stop line is within
  ``YIELD_RANGE`` ahead is not clear for the path's move by SUMO's right of way (a
  vehicle on a foe link inside it, or about to reach a link the move gives way to;
  :mod:`urbandrive.right_of_way`), else 0;
- ``crossing_busy``: 1 when a pedestrian crossing of the path's moves (the one the ego
  is inside, and those within ``YIELD_RANGE``) is not clear, else 0.

**Near the ego** (:data:`NEAR_AFFORDANCES`, the ``affordances_near`` extra): the same
distances where braking is decided, each of order 1 within a few metres where the
``affordances`` extra's are of order 0.1: ``exp(-d / NEAR_SCALE)`` of the junction, the
lead vehicle and the stop line, and the deceleration [m/s^2, over ``DECEL_SCALE``] that
stops the ego at the lead vehicle (``closing speed^2 / (2 gap)``, 0 when it is not
closing) and at a stop line whose light says stop (``speed^2 / (2 distance)``, 0 when
none does).

**On the driving line** (:data:`PATH_OBSTACLE`, the ``path_obstacle`` extra, with a
route): the nearest vehicle, or walker where they are now or ``PERSON_AHEAD`` s from now,
within ``PATH_HALF_WIDTH`` of the route's driving line over the next ``PATH_RANGE`` m, found
by geometry as the scripted driver finds what it follows, whichever lane SUMO puts it on
(a car crossing the path in a junction, or cutting in from the next lane): the bumper gap
[m] (``RANGE``: none) and its speed along the line less the ego's [m/s] (0: none).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from urbandrive.right_of_way import blocked_crossings, junction_clear, nearby_persons
from urbandrive.sim.network import Connection, Lane

if TYPE_CHECKING:
    from urbandrive.envs.lane_follow import LaneFollowEnv

AFFORDANCES = ("lateral_offset", "heading_error", "curvature", "junction_distance",
               "lead_gap", "lead_speed", "signal_red", "signal_amber", "signal_green",
               "stop_distance", "give_way", "crossing_busy")
RANGE = 60.0  # [m] the farthest junction, lead vehicle and light reported
CURVE_AHEAD = 10.0  # [m] the curvature's window
SCALE = np.array([1.0, 1.0, 10.0, 1 / RANGE, 1 / RANGE, 0.1, 1.0, 1.0, 1.0, 1 / RANGE, 1.0,
                  1.0], np.float32)  # the extra's scale: each value of order 1
NEAR_AFFORDANCES = ("junction_near", "lead_near", "stop_near", "lead_decel", "stop_decel")
PATH_OBSTACLE = ("obstacle_gap", "obstacle_speed")  # the path_obstacle extra
PATH_SCALE = np.array([1 / RANGE, 0.1], np.float32)  # its scale: each value of order 1
PATH_STEP = 2.0  # [m] the driving line is sampled this often
PATH_RANGE = 40.0  # [m] this far along it (the scripted driver's follow range)
PATH_HALF_WIDTH = 1.6  # [m] a vehicle this close to the line is on it (also the driver's)
PERSON_AHEAD = 2.0  # [s] a walker where they will be this soon is on it already
NEAR_SCALE = 10.0  # [m] the near encoding's length
DECEL_SCALE = 4.0  # [m/s^2] the decelerations' scale (hard braking for a car is ~8)
MIN_GAP = 0.5  # [m] the least gap a deceleration is computed over
YIELD_RANGE = 30.0  # [m] junctions and crossings this far ahead are judged (the
#                     scripted driver's range)
SIGNAL_STATES = {"r": "red", "u": "red", "y": "amber", "Y": "amber", "g": "green",
                 "G": "green"}  # SUMO's link states; off and blinking count as none


def lanes_ahead(env: LaneFollowEnv, horizon: float = RANGE
                ) -> list[tuple[Lane, float, Connection | None]]:
    """The lanes of the path ahead (see the module docstring) that start within
    ``horizon`` [m] of the ego's centre: each with the distance [m] from the ego's
    centre to its start (minus the ego's arc length on its own lane), and the move that
    enters it from a normal lane (None otherwise)."""
    lane = env.lane
    if lane is None:
        return []
    found: list[tuple[Lane, float, Connection | None]] = [(lane, -env.lane_s, None)]
    offset, index = lane.length - env.lane_s, None
    route = env.route
    if route is not None:
        index = route.passed
    for _ in range(32):
        if offset > horizon:
            break
        lane, move, index = _next_lane(env, lane, index)
        if lane is None:
            break
        found.append((lane, offset, move))
        offset += lane.length
    return found


def _next_lane(env: LaneFollowEnv, lane: Lane, index: int | None
               ) -> tuple[Lane | None, Connection | None, int | None]:
    """The path's lane after ``lane``, the move entering it (from a normal lane) and the
    route step after it (None without a route)."""
    network = env.network
    if lane.internal:
        after = network.after_junction_lane(lane.id)
        if after is None:
            return None, None, index
        onto = network.lanes[after]
        if index is not None:
            index = env.route.step_after_junction(onto, index)
        return onto, None, index
    if index is not None:
        move = env.route.move_after(lane, index)
        index += 1
    else:
        moves = network.onward(lane.id)
        move = next((m for m in moves if m.direction == "s"), moves[0] if moves else None)
    if move is None:
        return None, None, index
    return network.lanes[move.first_lane], move, index


def affordances(env: LaneFollowEnv) -> dict[str, float]:
    """The affordances of the env's current state (module docstring), by name."""
    half = 0.5 * env.limits.length  # [m] the ego's centre to its bumpers
    ahead = lanes_ahead(env)
    lane = env.lane
    values = dict.fromkeys(AFFORDANCES, 0.0)
    values["lateral_offset"] = float(env.lateral_offset)
    values["heading_error"] = float(env.heading_error)
    values["curvature"] = _curvature(ahead, env.lane_s)
    junction = 0.0 if lane is None or lane.internal else lane.length - env.lane_s - half
    values["junction_distance"] = float(min(max(junction, 0.0), RANGE))
    values["lead_gap"], values["lead_speed"] = _lead(env, ahead, half)
    state, stop = _signal(env, ahead, half)
    if state:
        values[f"signal_{state}"] = 1.0
    values["stop_distance"] = stop
    values["give_way"], values["crossing_busy"] = _right_of_way(env, ahead, half)
    return values


def affordance_vector(env: LaneFollowEnv, found: dict[str, float] | None = None
                      ) -> np.ndarray:
    """:func:`affordances` (or ``found``, as it returns them) in :data:`AFFORDANCES`
    order, times ``SCALE`` (float32)."""
    found = affordances(env) if found is None else found
    return np.array([found[name] for name in AFFORDANCES], np.float32) * SCALE


def near_vector(speed: float, found: dict[str, float]) -> np.ndarray:
    """:data:`NEAR_AFFORDANCES` (module docstring) from the ego's ``speed`` [m/s] and
    its :func:`affordances` ``found`` (float32)."""
    closing = max(-found["lead_speed"], 0.0)  # [m/s]
    lead_gap, stop = found["lead_gap"], found["stop_distance"]  # [m]
    says_stop = found["signal_red"] or found["signal_amber"]
    return np.array([
        math.exp(-found["junction_distance"] / NEAR_SCALE), math.exp(-lead_gap / NEAR_SCALE),
        math.exp(-stop / NEAR_SCALE),
        closing ** 2 / (2.0 * max(lead_gap, MIN_GAP)) / DECEL_SCALE if lead_gap < RANGE
        else 0.0,
        speed ** 2 / (2.0 * max(stop, MIN_GAP)) / DECEL_SCALE if says_stop else 0.0,
    ], np.float32)


def _curvature(ahead: list[tuple[Lane, float, Connection | None]], lane_s: float) -> float:
    """[1/m] the heading change from the ego to CURVE_AHEAD along the path."""
    if not ahead:
        return 0.0
    start = ahead[0][0].heading_at(lane_s)
    end = start
    for lane, offset, _move in ahead:
        s = CURVE_AHEAD - offset
        if s < 0:
            break
        end = lane.heading_at(min(s, lane.length))
        if s <= lane.length:
            break
    return math.remainder(end - start, math.tau) / CURVE_AHEAD


def _lead(env: LaneFollowEnv, ahead: list[tuple[Lane, float, Connection | None]],
          half: float) -> tuple[float, float]:
    """(gap [m], speed difference [m/s]) to the nearest vehicle on the path ahead."""
    if not env.nearby_lanes:
        return RANGE, 0.0
    starts = {lane.id: (lane, offset) for lane, offset, _move in ahead}
    best, speed = RANGE, 0.0
    for (lane_id, pos), row in zip(env.nearby_lanes, env.nearby.tolist(), strict=True):
        if lane_id not in starts:
            continue
        lane, offset = starts[lane_id]
        rear = offset + lane.geometric_pos(pos) - row[4]  # [m] its rear from our centre
        gap = rear - half
        if -row[4] < gap < best:  # ahead of our front bumper (or overlapping it)
            best, speed = max(gap, 0.0), row[3] - env.ego.speed
    return float(best), float(speed)


def _right_of_way(env: LaneFollowEnv, ahead: list[tuple[Lane, float, Connection | None]],
                  half: float) -> tuple[float, float]:
    """(give_way, crossing_busy) of the path's moves ahead (module docstring)."""
    if not env.nearby_ids or env.lane is None:
        return 0.0, 0.0
    moves = [move for _lane, offset, move in ahead
             if move is not None and offset - half < YIELD_RANGE]
    give_way = not env.lane.internal and any(not junction_clear(env, m) for m in moves)
    persons = nearby_persons(env)
    if persons:
        inside = env.network.move_by_via.get(env.lane.id) if env.lane.internal else None
        busy = any(blocked_crossings(env, m, persons)
                   for m in ([inside] if inside else []) + moves)
    else:
        busy = False
    return float(give_way), float(busy)


def _signal(env: LaneFollowEnv, ahead: list[tuple[Lane, float, Connection | None]],
            half: float) -> tuple[str, float]:
    """The first light on the path ahead: its state (red, amber, green; "" none) and the
    distance [m] from the front bumper to its stop line."""
    for _lane, offset, move in ahead:
        if move is None or not move.tls:
            continue
        stop = offset - half
        if stop > RANGE:
            break
        state = SIGNAL_STATES.get(env.move_signal(move), "")
        if state:
            return state, float(max(stop, 0.0))
    return "", RANGE


def path_obstacle(env: LaneFollowEnv) -> tuple[float, float]:
    """(gap [m], speed difference [m/s]) to the nearest vehicle or walker on the route's
    driving line ahead (module docstring)."""
    from urbandrive.sim import is_person

    if not env.nearby_ids:
        return RANGE, 0.0
    distances = tuple(np.arange(PATH_STEP, PATH_RANGE + 1e-6, PATH_STEP))
    line = np.vstack([[0.0, 0.0], env.route_path(distances=distances)])  # ego frame [m]
    a, b = line[:-1], line[1:]
    seg = b - a
    length2 = np.maximum((seg ** 2).sum(axis=1), 1e-9)
    along_start = np.concatenate([[0.0], np.cumsum(np.sqrt(length2))])[:-1]
    ego = env.ego
    cos, sin = math.cos(ego.yaw), math.sin(ego.yaw)
    half = 0.5 * env.limits.length
    best, speed = RANGE, 0.0
    for object_id, (x, y, yaw, its_speed, length, _w, _h) in zip(
            env.nearby_ids, env.nearby.tolist(), strict=True):
        places = [(x, y)]
        if is_person(object_id):
            places.append((x + its_speed * PERSON_AHEAD * math.cos(yaw),
                           y + its_speed * PERSON_AHEAD * math.sin(yaw)))
        for px, py in places:
            dx, dy = px - ego.x, py - ego.y
            point = np.array([dx * cos + dy * sin, -dx * sin + dy * cos])
            t = np.clip(((point - a) * seg).sum(axis=1) / length2, 0.0, 1.0)
            distance = np.hypot(*(a + t[:, None] * seg - point).T)
            i = int(np.argmin(distance))
            along = along_start[i] + t[i] * math.sqrt(length2[i])
            gap = along - half - 0.5 * length
            if distance[i] < PATH_HALF_WIDTH and along > 0 and gap < best:
                heading = math.atan2(seg[i, 1], seg[i, 0]) + ego.yaw
                best = max(gap, 0.0)
                speed = its_speed * math.cos(yaw - heading) - ego.speed
    return float(best), float(speed)


def path_obstacle_vector(env: LaneFollowEnv) -> np.ndarray:
    """:func:`path_obstacle` as the ``path_obstacle`` extra (float32, scaled)."""
    return np.array(path_obstacle(env), np.float32) * PATH_SCALE
