"""The env's infractions, checked every step against our own geometry (the drivable
area, the ego's footprint) and SUMO's collisions: off road, collision, wrong way,
stuck, red light; and the arrival at the end of a dead-end lane."""

from __future__ import annotations

import math
import weakref
from typing import TYPE_CHECKING

from shapely.geometry import Point, Polygon
from shapely.prepared import PreparedGeometry

from urbandrive.sim import is_person
from urbandrive.sim.ego import EgoState, VehicleLimits
from urbandrive.sim.network import Lane, LocalArea, Network, overhang
from urbandrive.sim.sumo import EgoReading
from urbandrive.sim.traffic import overlapping

if TYPE_CHECKING:
    from urbandrive.envs.lane_follow import LaneFollowEnv

SEAM_WIDTH = 0.1  # [m] what of a footprint is off the road, narrower than this, is a seam
QUEUE_GAP = 6.0  # [m] crawling with a vehicle this close ahead (bumper to bumper) is queueing
QUEUE_HALF_WIDTH = 2.0  # [m] ... and within this of the ego's centre line
JUNCTION_WAIT_RANGE = 20.0  # [m] crawling this close before a junction that traffic is
#                             entering or crossing is waiting for it
ARRIVAL_MARGIN = 3.0  # [m] the ego arrives this close to the end of a dead-end lane

Area = PreparedGeometry | LocalArea  # a Network.prepared_area


class Infractions:
    """The infraction checks of one env, with the counters that last over steps (wrong
    way, stuck, waiting), cleared at every episode."""

    def __init__(self, env: LaneFollowEnv, area: Area, check_red_lights: bool) -> None:
        self.env = weakref.proxy(env)  # no env <-> checks cycle
        self.area, self.check_red_lights = area, check_red_lights
        self.clear_episode()

    def clear_episode(self) -> None:
        self.stuck_steps = 0  # consecutive steps crawling
        self.waiting_steps = 0  # consecutive steps crawling while waiting
        self.wrong_way_steps = 0  # consecutive steps against the lane

    def check(self, collided: bool, red_light: bool) -> str | None:
        """The first infraction this step, or None; ``collided``: a vehicle touches the
        ego; ``red_light``: it entered a junction on red this step."""
        env = self.env
        term = env.config["termination"]
        if not on_road(self.area, env.ego, env.limits, env.lane, env.lane_s):
            return "off_road"
        if collided:
            return "collision"
        lane = env.lane  # junction lanes overlap, and so do the lanes around a junction
        if lane is not None and not lane.internal and not lane.beyond_ends(env.ego.x,
                                                                            env.ego.y):
            against = abs(env.heading_error) > math.pi / 2
            self.wrong_way_steps = self.wrong_way_steps + 1 if against else 0
        if self.wrong_way_steps > self._steps_for(term["wrong_way_grace"]):
            return "wrong_way"
        crawling = abs(env.ego.speed) < term["stuck_speed"]
        # waiting at a red light is never stuck: the light turns green (netconvert's
        # programs for a rebuilt net can hold a move red for over a minute)
        at_red = crawling and self.check_red_lights and env.waiting_at_red()
        waiting = crawling and not at_red and env.waiting_for_traffic()
        self.stuck_steps = self.stuck_steps + 1 if crawling and not (at_red or waiting) \
            else 0
        self.waiting_steps = self.waiting_steps + 1 if waiting else 0
        if (self.stuck_steps >= self._steps_for(term["stuck_timeout"])
                or self.waiting_steps >= self._steps_for(term["wait_timeout"])):
            return "stuck"
        return "red_light" if red_light else None

    def _steps_for(self, seconds: float) -> int:
        """Whole steps in ``seconds`` [s] (rounded, so 5 s at 0.1 s is exactly 50)."""
        return round(seconds / self.env.dt)


def waiting_for_traffic(env: LaneFollowEnv) -> bool:
    """A vehicle is stopped close ahead of the ego (a queue), or the ego is before the end
    of its lane, within ``JUNCTION_WAIT_RANGE``, and another vehicle is on a lane entering
    or crossing the junction there, or a pedestrian on one of its crossings or walking
    areas (see :meth:`LaneFollowEnv.waiting_for_traffic`)."""
    if not env.nearby_ids:
        return False
    ego, half = env.ego, 0.5 * env.limits.length
    c, s = math.cos(ego.yaw), math.sin(ego.yaw)
    for x, y, _yaw, _speed, length, _width, _height in env.nearby.tolist():
        forward = (x - ego.x) * c + (y - ego.y) * s  # [m] centre to centre
        if 0.0 < forward < QUEUE_GAP + half + 0.5 * length and \
                abs((y - ego.y) * c - (x - ego.x) * s) < QUEUE_HALF_WIDTH:
            return True
    lane = env.lane
    if lane is None or lane.internal or lane.length - env.lane_s > JUNCTION_WAIT_RANGE:
        return False
    busy = env.network.junction_lanes(lane.id)
    junctions = {move.junction for move in env.network.outgoing.get(lane.id, ())}
    return any((other != lane.id and other in busy) or
               (is_person(object_id) and walkway_junction(other) in junctions)
               for object_id, (other, _pos) in zip(env.nearby_ids, env.nearby_lanes,
                                                   strict=True))


def walkway_junction(lane_id: str) -> str:
    """The junction of a crossing or walking area lane (":J_c0_0", ":J_w1_0": "J"); ""
    for any other lane."""
    if not lane_id.startswith(":"):
        return ""
    edge, _, _index = lane_id.rpartition("_")
    junction, _, kind = edge.rpartition("_")
    return junction[1:] if kind[:1] in ("c", "w") and kind[1:].isdigit() else ""


def arrived(network: Network, lane: Lane | None, lane_s: float, limits: VehicleLimits) -> bool:
    """The ego's front is within ``ARRIVAL_MARGIN`` of the end of a lane where the net
    ends for a car (no lane of its edge has a way on but a turnaround, as at the fringe
    of a city cut out of a bigger map): it arrives there, as SUMO's own vehicles do.
    An arrival is a success whatever road it covered (the road ended, not the driver)."""
    if lane is None or lane.id not in network.dead_end_lanes:
        return False
    return lane_s + 0.5 * limits.length >= lane.length - ARRIVAL_MARGIN


def colliders(ego: EgoState, limits: VehicleLimits, reading: EgoReading) -> tuple[str, ...]:
    """Vehicles touching the ego: SUMO's collisions and our own footprint test (SUMO can
    miss a vehicle that moveToXY places into another)."""
    if not reading.nearby_ids:
        return reading.colliders
    touching = overlapping((ego.x, ego.y, ego.yaw, limits.length, limits.width),
                           reading.nearby_ids, reading.nearby)
    return tuple(dict.fromkeys(reading.colliders + touching))


def on_road(area: Area, ego: EgoState, limits: VehicleLimits, lane: Lane | None,
            lane_s: float) -> bool:
    """The ego's footprint is inside the drivable area (grown by the off-road margin).
    Most steps it is plainly inside a straight piece of its lane, which needs no polygon
    (the drivable area holds every lane's surface)."""
    box = (ego.x, ego.y, ego.yaw, limits.length, limits.width)
    if lane is not None and lane.surely_holds(box, lane_s):
        return True
    shape = footprint(ego, limits)
    return area.contains(shape) or on_a_seam(area, shape)


def on_a_seam(area: Area, shape: Polygon) -> bool:
    """The footprint ``shape``'s four corners are on the road and what of it is off is
    nowhere ``SEAM_WIDTH`` wide: a seam where a junction's polygon and a lane's surface do
    not quite meet (published and rebuilt nets have them), not the car leaving the road
    (a kerb's corner inside the footprint is a wedge, wider than that). Rare: only a
    footprint the drivable area does not contain gets here."""
    if not all(area.contains(Point(corner)) for corner in shape.exterior.coords[:4]):
        return False
    return overhang(area, shape).buffer(-0.5 * SEAM_WIDTH).is_empty


def footprint(ego: EgoState, limits: VehicleLimits) -> Polygon:
    """The ego's rectangle in world coordinates (plain floats: this runs every step)."""
    half_l, half_w = limits.length / 2, limits.width / 2
    c, s = math.cos(ego.yaw), math.sin(ego.yaw)
    return Polygon([(ego.x + dx * c - dy * s, ego.y + dx * s + dy * c)
                    for dx, dy in ((half_l, half_w), (half_l, -half_w), (-half_l, -half_w),
                                   (-half_l, half_w))])
