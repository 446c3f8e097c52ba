"""Background traffic: how many SUMO vehicles and pedestrians, where they depart and
where they head.

SUMO drives them (car following, right of way, lane changes, traffic lights; walking on
sidewalks, crossings and walking areas). This module only decides the trips, from the
env's ``np_random``, and keeps the count up: a vehicle or person that arrives, or that
the env removes, is replaced at once by a new one on a fresh random trip. Vehicle trips
start and end on the net's largest strongly connected part; walks start at a random
place of a sidewalk and end on another one. A net without sidewalks has no pedestrians.

**Around the ego.** On a net larger than ``traffic.radius`` (2 km), the trips start and
end on the edges whose centre lies within that radius of the ego's spawn, and the
densities count only those edges' length, so a level's traffic has the same density
around the ego in a 400 km town as in a 20 km one, at a cost that does not grow with
the town. An episode's reach (1,000 steps of 0.1 s, at most 50 km/h: 1.4 km) stays
inside. When a reset moves the region, the old region's vehicles and persons are taken
out and the new one is filled. A net whose every edge lies within the radius of every
spawn (every bundled town, the procedural ones, bologna_acosta) has the whole net as its
region, as without the setting; ``radius: 0`` always does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from urbandrive.sim import PERSON_PREFIX
from urbandrive.sim.network import Lane, Network
from urbandrive.sim.sumo import SumoSim

TRIP_TRIES = 10  # random (from, to) pairs tried before a vehicle is skipped this step
SPAWN_CLEARANCE = 12.0  # [m] at reset, traffic this close to the ego's centre is removed,
SPAWN_BRAKING = 4.0  # [m/s^2] and so is traffic that could not stop in time at this rate


def traffic_count(config: dict, network: Network, rng: np.random.Generator | None = None,
                  share: float = 1.0) -> int:
    """The number of background vehicles ``config["traffic"]`` asks for on ``network``:
    with a ``mix``, for a density drawn from ``rng`` (the largest without one); a density
    counts the ``share`` of the drivable length in the traffic's region."""
    mix = config["traffic"]["mix"]
    km = network.drivable_km * share  # [km]
    if mix:
        density = max(mix) if rng is None else mix[int(rng.integers(len(mix)))]
        return int(round(density * km))
    vehicles = config["traffic"]["vehicles"]
    if vehicles == "auto":
        return int(round(config["traffic"]["density"] * km))
    return int(vehicles)


def pedestrian_count(config: dict, network: Network, share: float = 1.0) -> int:
    """The number of pedestrians ``config["traffic"]`` asks for on ``network`` (none
    without sidewalks); a density counts the ``share`` of the sidewalk in the region."""
    if not network.sidewalks:
        return 0
    persons = config["traffic"]["pedestrians"]
    if persons == "auto":
        km = share * sum(lane.length for lane in network.sidewalks) / 1000.0  # [km]
        return int(round(config["traffic"]["pedestrian_density"] * km))
    return int(persons)


class _Region:
    """Edges to start and end trips on, weighted by length, narrowed to those whose
    centre is within a radius of a point (:meth:`focus`)."""

    def __init__(self, edges: list[str], lengths: np.ndarray, centres: np.ndarray) -> None:
        self._all_edges, self._all_lengths, self._centres = edges, lengths, centres
        self._chosen: np.ndarray | None = None  # indices of the region; None: every edge
        self.edges, self.lengths = edges, lengths
        self.weights = lengths / lengths.sum() if len(lengths) else lengths

    def focus(self, x: float, y: float, radius: float) -> tuple[float, bool]:
        """Narrow to the edges within ``radius`` [m] of (x, y) (every edge: radius 0, or
        all within it). Returns the region's share of the length, and whether the region
        changed from the last one."""
        inside = None
        if radius > 0 and len(self._centres):
            near = np.hypot(self._centres[:, 0] - x, self._centres[:, 1] - y) <= radius
            if not near.all() and near.sum() >= 2:
                inside = np.flatnonzero(near)
        changed = not (inside is None and self._chosen is None) and (
            inside is None or self._chosen is None or not np.array_equal(inside, self._chosen))
        if changed:
            self._chosen = inside
            chosen = np.arange(len(self._all_edges)) if inside is None else inside
            self.edges = [self._all_edges[i] for i in chosen]
            self.lengths = self._all_lengths[chosen]
            self.weights = self.lengths / self.lengths.sum()
        total = self._all_lengths.sum()
        return (float(self.lengths.sum() / total) if total else 1.0), changed


class BackgroundTraffic:
    """Keeps ``count`` SUMO vehicles on random trips in the simulation."""

    def __init__(self, sim: SumoSim, network: Network, count: int) -> None:
        self.sim = sim
        self.count = count
        edges = list(network.spawn_edges)
        first = [network.lanes[network.edge_lanes[e][0]] for e in edges]
        self.region = _Region(edges, np.array([lane.length for lane in first]),
                              np.array([lane.shape.mean(axis=0) for lane in first])
                              .reshape(-1, 2))
        self._serial = 0  # vehicle ids are "traffic.<serial>", never reused in one sim

    def clear(self) -> None:
        """Take every background vehicle out of the simulation."""
        for vehicle_id in self.sim.traffic_ids():
            self.sim.remove_vehicle(vehicle_id)

    def restart(self) -> None:
        """Forget the old simulation's vehicles (call after the simulation restarts)."""
        self._serial = 0

    def top_up(self, rng: np.random.Generator, avoid_edge: str) -> int:
        """Add vehicles until ``count`` are in the simulation; return how many were added.
        New vehicles never depart on ``avoid_edge`` (the ego's)."""
        if self.count <= 0:
            return 0
        missing = self.count - self.sim.traffic_count()  # arrived or removed since last time
        return sum(self._add_one(rng, avoid_edge) for _ in range(missing))

    def trim(self) -> int:
        """Remove the vehicles over ``count`` (the latest added first); return how many."""
        extra = self.sim.traffic_ids()[self.count:] if self.count >= 0 else []
        for vehicle_id in extra:
            self.sim.remove_vehicle(vehicle_id)
        return len(extra)

    def _add_one(self, rng: np.random.Generator, avoid_edge: str) -> bool:
        edges = self.region.edges
        if len(edges) < 2:
            return False
        for _ in range(TRIP_TRIES):
            start, end = rng.choice(len(edges), size=2, replace=False, p=self.region.weights)
            if edges[start] == avoid_edge:
                continue
            vehicle_id = f"traffic.{self._serial}"
            self._serial += 1
            if self.sim.add_traffic_vehicle(vehicle_id, edges[start], edges[end]):
                return True
        return False


class Pedestrians:
    """Keeps ``count`` SUMO persons walking between random places of the sidewalks."""

    def __init__(self, sim: SumoSim, network: Network, count: int) -> None:
        self.sim = sim
        self.count = count
        sidewalks: dict[str, Lane] = {}
        for lane in network.sidewalks:  # the longest sidewalk of each edge
            if lane.edge_id not in sidewalks or lane.length > sidewalks[lane.edge_id].length:
                sidewalks[lane.edge_id] = lane
        edges = sorted(sidewalks)
        self.region = _Region(edges, np.array([sidewalks[e].length for e in edges]),
                              np.array([sidewalks[e].shape.mean(axis=0) for e in edges])
                              .reshape(-1, 2))
        self._serial = 0  # person ids are "ped.<serial>", never reused in one sim

    def clear(self) -> None:
        """Take every person out of the simulation."""
        for person_id in self.sim.person_ids():
            self.sim.remove_vehicle(person_id)

    def restart(self) -> None:
        """Forget the old simulation's persons (call after the simulation restarts)."""
        self._serial = 0

    def top_up(self, rng: np.random.Generator) -> int:
        """Add persons until ``count`` walk; return how many were added."""
        if self.count <= 0 or len(self.region.edges) < 2:
            return 0
        missing = self.count - self.sim.person_count()
        return sum(self._add_one(rng) for _ in range(missing))

    def _add_one(self, rng: np.random.Generator) -> bool:
        edges = self.region.edges
        for _ in range(TRIP_TRIES):
            start, end = rng.choice(len(edges), size=2, replace=False, p=self.region.weights)
            person_id = f"{PERSON_PREFIX}{self._serial}"
            self._serial += 1
            pos = float(rng.uniform(0.0, self.region.lengths[start]))  # [m] along it
            if self.sim.add_person(person_id, edges[start], edges[end], pos):
                return True
        return False


def box_corners(x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    """(4, 2) corners [m] of a rectangle centred on (x, y), ``length`` along ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    half_l, half_w = length / 2, width / 2
    local = np.array([[half_l, half_w], [half_l, -half_w], [-half_l, -half_w],
                      [-half_l, half_w]])
    return local @ np.array([[c, s], [-s, c]]) + (x, y)


def _separated(a: np.ndarray, b: np.ndarray) -> bool:
    """True when an edge normal of rectangle ``a`` separates it from ``b`` (SAT)."""
    for i in (0, 1):
        edge = a[i + 1] - a[i]
        normal = np.array([-edge[1], edge[0]])
        pa, pb = a @ normal, b @ normal
        if pa.max() < pb.min() or pb.max() < pa.min():
            return True
    return False


def overlapping(ego: tuple[float, float, float, float, float], ids: Sequence[str],
                nearby: np.ndarray) -> tuple[str, ...]:
    """Ids of the vehicles in ``nearby`` (rows as ``EgoReading.nearby``) whose footprint
    overlaps the ego's, given as (x, y, yaw, length, width) [m, m, rad, m, m]."""
    if len(ids) == 0:
        return ()
    ex, ey, _yaw, ego_length, ego_width = ego
    ego_radius = 0.5 * math.hypot(ego_length, ego_width)
    ego_corners = None
    hits = []
    rows = nearby.tolist()
    for vehicle_id, (x, y, yaw, _speed, length, width, _height) in zip(ids, rows, strict=True):
        if math.hypot(x - ex, y - ey) >= ego_radius + 0.5 * math.hypot(length, width):
            continue  # bounding circles apart: cheap rejection of almost every vehicle
        if ego_corners is None:
            ego_corners = box_corners(*ego)
        other = box_corners(x, y, yaw, length, width)
        if not (_separated(ego_corners, other) or _separated(other, ego_corners)):
            hits.append(vehicle_id)
    return tuple(hits)
