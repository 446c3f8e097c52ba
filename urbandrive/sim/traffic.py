"""Background traffic: how many SUMO vehicles and pedestrians, where they depart and
where they head.

SUMO drives them (car following, right of way, lane changes, traffic lights; walking on
sidewalks, crossings and walking areas). This module only decides the trips, from the
env's ``np_random``, and keeps the count up: a vehicle or person that arrives, or that
the env removes, is replaced at once by a new one on a fresh random trip. Vehicle trips
start and end on the net's largest strongly connected part; walks start at a random
place of a sidewalk and end on another one. A net without sidewalks has no pedestrians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from urbandrive.sim import PERSON_PREFIX
from urbandrive.sim.network import Network
from urbandrive.sim.sumo import SumoSim

TRIP_TRIES = 10  # random (from, to) pairs tried before a vehicle is skipped this step
SPAWN_CLEARANCE = 12.0  # [m] at reset, traffic this close to the ego's centre is removed,
SPAWN_BRAKING = 4.0  # [m/s^2] and so is traffic that could not stop in time at this rate


def traffic_count(config: dict, network: Network, rng: np.random.Generator | None = None
                  ) -> int:
    """The number of background vehicles ``config["traffic"]`` asks for on ``network``:
    with a ``mix``, for a density drawn from ``rng`` (the largest without one)."""
    mix = config["traffic"]["mix"]
    if mix:
        density = max(mix) if rng is None else mix[int(rng.integers(len(mix)))]
        return int(round(density * network.drivable_km))
    vehicles = config["traffic"]["vehicles"]
    if vehicles == "auto":
        return int(round(config["traffic"]["density"] * network.drivable_km))
    return int(vehicles)


def pedestrian_count(config: dict, network: Network) -> int:
    """The number of pedestrians ``config["traffic"]`` asks for on ``network`` (none
    without sidewalks)."""
    if not network.sidewalks:
        return 0
    persons = config["traffic"]["pedestrians"]
    if persons == "auto":
        km = sum(lane.length for lane in network.sidewalks) / 1000.0  # [km] of sidewalk
        return int(round(config["traffic"]["pedestrian_density"] * km))
    return int(persons)


class BackgroundTraffic:
    """Keeps ``count`` SUMO vehicles on random trips in the simulation."""

    def __init__(self, sim: SumoSim, network: Network, count: int) -> None:
        self.sim = sim
        self.count = count
        self._edges = network.spawn_edges
        lengths = np.array([network.lanes[network.edge_lanes[e][0]].length for e in self._edges])
        self._weights = lengths / lengths.sum()
        self._serial = 0  # vehicle ids are "traffic.<serial>", never reused in one sim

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
        if len(self._edges) < 2:
            return False
        for _ in range(TRIP_TRIES):
            start, end = rng.choice(len(self._edges), size=2, replace=False, p=self._weights)
            if self._edges[start] == avoid_edge:
                continue
            vehicle_id = f"traffic.{self._serial}"
            self._serial += 1
            if self.sim.add_traffic_vehicle(vehicle_id, self._edges[start], self._edges[end]):
                return True
        return False


class Pedestrians:
    """Keeps ``count`` SUMO persons walking between random places of the sidewalks."""

    def __init__(self, sim: SumoSim, network: Network, count: int) -> None:
        self.sim = sim
        self.count = count
        sidewalks: dict[str, float] = {}
        for lane in network.sidewalks:  # [m] of sidewalk per edge
            sidewalks[lane.edge_id] = max(sidewalks.get(lane.edge_id, 0.0), lane.length)
        self._edges = sorted(sidewalks)
        lengths = np.array([sidewalks[e] for e in self._edges])
        self._lengths = lengths
        self._weights = lengths / lengths.sum() if len(lengths) else lengths
        self._serial = 0  # person ids are "ped.<serial>", never reused in one sim

    def restart(self) -> None:
        """Forget the old simulation's persons (call after the simulation restarts)."""
        self._serial = 0

    def top_up(self, rng: np.random.Generator) -> int:
        """Add persons until ``count`` walk; return how many were added."""
        if self.count <= 0 or len(self._edges) < 2:
            return 0
        missing = self.count - self.sim.person_count()
        return sum(self._add_one(rng) for _ in range(missing))

    def _add_one(self, rng: np.random.Generator) -> bool:
        for _ in range(TRIP_TRIES):
            start, end = rng.choice(len(self._edges), size=2, replace=False, p=self._weights)
            person_id = f"{PERSON_PREFIX}{self._serial}"
            self._serial += 1
            pos = float(rng.uniform(0.0, self._lengths[start]))  # [m] along its sidewalk
            if self.sim.add_person(person_id, self._edges[start], self._edges[end], pos):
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
