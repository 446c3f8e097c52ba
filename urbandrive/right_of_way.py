"""Is a junction or a pedestrian crossing clear for the ego's move? SUMO's right of way,
read from the env's sensed vehicles and pedestrians; the scripted driver waits on it and
the affordances report it.

**Junctions.** For each junction the net's ``<request>`` rows give, per link, the links
it must give way to and the links that cross or merge with it (``Connection.yields_to``,
``Connection.foes``). A move's junction is not clear while a vehicle moves on a foe
link inside the junction (or waits there on one the move gives way to), or is about to
reach a link the move gives way to (within YIELD_TIME, or YIELD_CLOSE). At a light, a
protected green ("G") gives way to none.

**Crossings.** A move crosses the crossings among its foes (``Network.move_crossings``).
One is not clear while a pedestrian walks on it, or stands on one the move gives way
to, or walks within STEPPING_ON of one of its ends (about to step on; one who gives way
to the ego stops there, and is then no reason to wait).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from urbandrive.sim import is_person
from urbandrive.sim.network import Connection

if TYPE_CHECKING:
    from urbandrive.envs.lane_follow import LaneFollowEnv

YIELD_TIME = 4.0  # [s] the ego waits for a vehicle that would reach a link it gives way
#                   to sooner than this,
YIELD_CLOSE = 5.0  # [m] or that moves this close before that link's stop line
MOVING = 0.5  # [m/s] a vehicle slower than this inside the junction is waiting itself
STEPPING_ON = 2.0  # [m] a walking pedestrian this close to an end of a crossing the ego
#                    gives way to is about to step on it

Persons = list[tuple[str, list[float]]]  # (lane, row of sim.sumo.NEARBY_COLUMNS) each


def gives_way_to(env: LaneFollowEnv, move: Connection) -> set[int]:
    """The links ``move`` gives way to now (none on a protected green)."""
    protected = bool(move.tls) and env.move_signal(move) == "G"
    return set() if protected else set(move.yields_to)


def junction_clear(env: LaneFollowEnv, move: Connection) -> bool:
    """No vehicle in the way of ``move`` at its junction (module docstring)."""
    if not move.foes:
        return True
    network = env.network
    links = network.junction_links.get(move.junction, {})
    gives_way = gives_way_to(env, move)
    inside = {via: i for i in move.foes if i in links for via in links[i].via_lanes}
    approach = {links[i].from_lane for i in gives_way if i in links}
    for (lane_id, pos), row in zip(env.nearby_lanes, env.nearby.tolist(), strict=True):
        speed = abs(row[3])  # [m/s]
        if lane_id in inside:
            if speed > MOVING or inside[lane_id] in gives_way:
                return False
        elif lane_id in approach and speed > MOVING:
            remaining = network.lanes[lane_id].sumo_length - pos  # [m] to its stop line
            if remaining < YIELD_CLOSE or remaining < speed * YIELD_TIME:
                return False
    return True


def nearby_persons(env: LaneFollowEnv) -> Persons:
    """The sensed pedestrians: (lane, row) each."""
    return [(lane_id, row) for object_id, (lane_id, _pos), row in
            zip(env.nearby_ids, env.nearby_lanes, env.nearby.tolist(), strict=True)
            if is_person(object_id)]


def blocked_crossings(env: LaneFollowEnv, move: Connection, persons: Persons) -> list[str]:
    """The crossings of ``move`` that are not clear (module docstring)."""
    gives_way = gives_way_to(env, move)
    return [crossing_id for crossing_id, index in env.network.move_crossings(move).items()
            if not crossing_clear(env, crossing_id, index in gives_way, persons)]


def people_at(env: LaneFollowEnv, crossing_id: str, persons: Persons) -> bool:
    """A pedestrian is on the crossing or within STEPPING_ON of one of its ends, walking
    or waiting (who may step on: a careful driver passes slowly)."""
    ends = _ends(env, crossing_id)
    return any(lane_id == crossing_id or _at_an_end(ends, x, y)
               for lane_id, (x, y, *_rest) in persons)


def _ends(env: LaneFollowEnv, crossing_id: str) -> np.ndarray:
    return env.network.crossing_lanes[crossing_id].shape[[0, -1]]


def _at_an_end(ends: np.ndarray, x: float, y: float) -> bool:
    """(x, y) is within STEPPING_ON of one of a crossing's two ``ends``."""
    return float(np.hypot(ends[:, 0] - x, ends[:, 1] - y).min()) < STEPPING_ON


def crossing_clear(env: LaneFollowEnv, crossing_id: str, gives_way: bool,
                   persons: Persons) -> bool:
    ends = _ends(env, crossing_id)
    for lane_id, (x, y, _yaw, speed, *_size) in persons:
        walking = abs(speed) > MOVING
        if lane_id == crossing_id:
            if walking or gives_way:
                return False
        elif walking and _at_an_end(ends, x, y):
            return False
    return True
