"""The only module that talks to SUMO (through libsumo, in-process).

libsumo runs one simulation per process. A :class:`SumoSim` that starts while
another one in the same process is live takes the simulation over (``libsumo.load``
with its own net: how a town pool switches towns); the old one then refuses to step
with a message that points to ``SubprocVecEnv``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import libsumo
import numpy as np
from libsumo import constants as tc

from urbandrive.errors import SimError
from urbandrive.sim import is_person
from urbandrive.sim.ego import EgoState, VehicleLimits, sumo_angle_to_yaw, yaw_to_sumo_angle

EGO_ID = "ego"
EGO_TYPE = "urbandrive_ego"
EGO_ROUTE = "urbandrive_ego_route"
TRAFFIC_TYPE = "urbandrive_traffic"
PERSON_TYPE = "urbandrive_pedestrian"
PERSON_SIZE = {"length": 0.5, "width": 0.6, "height": 1.75}  # [m] a walker's box (SUMO's
#   default person is 0.215 x 0.478: the body alone, without the stride and the arms)
NEARBY_COLUMNS = ("x", "y", "yaw", "speed", "length", "width", "height")  # EgoReading.nearby
_NEARBY_VARS = (tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED, tc.VAR_LENGTH, tc.VAR_WIDTH,
                tc.VAR_HEIGHT, tc.VAR_LANE_ID, tc.VAR_LANEPOSITION)
_PERSON_VARS = (tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED, tc.VAR_LANE_ID,
                tc.VAR_LANEPOSITION)  # a person's box is PERSON_SIZE
NO_NEARBY = np.zeros((0, len(NEARBY_COLUMNS)))
INVALID = -(2**30) + 1  # values at or below this are SUMO's "no value" markers
MATCH_RADIUS = 5.0  # [m] moveToXY maps the ego to lanes this close (SUMO's default 100 m
#                     costs ~8x more); farther off the ego is off every lane

_live_owner: SumoSim | None = None  # the SumoSim that holds this process's simulation


@dataclass(frozen=True)
class EgoReading:
    """The ego as SUMO reports it after a step. SUMO is the source of truth."""

    state: EgoState  # vehicle centre pose and speed
    lane_id: str  # "" when SUMO maps the ego onto no lane
    lane_pos: float  # [m] SUMO lane position of the front bumper; nan without a lane
    lateral: float  # [m] SUMO lateral offset from the lane centre; nan without a lane
    colliders: tuple[str, ...]  # ids of vehicles SUMO saw colliding with the ego this step
    nearby_ids: tuple[str, ...] = ()  # other vehicles within the sense range
    # (N, 7) rows of NEARBY_COLUMNS: centre x, y [m], yaw [rad], speed [m/s],
    # length, width, height [m]
    nearby: np.ndarray = field(default_factory=lambda: NO_NEARBY)
    # per nearby vehicle: its SUMO lane and lane position [m] of its front bumper
    nearby_lanes: tuple[tuple[str, float], ...] = ()


class SumoSim:
    """A headless SUMO simulation of one net with one externally driven ego vehicle."""

    def __init__(self, net_path: Path, step_length: float, collision_check: bool = True,
                 time_to_teleport: float = -1.0, sense_range: float = 80.0) -> None:
        self.net_path = Path(net_path)
        self.step_length = step_length  # [s]
        self.collision_check = collision_check
        self.time_to_teleport = time_to_teleport  # [s]
        self.sense_range = sense_range  # [m] other vehicles this close are reported
        self._others = False  # any vehicle besides the ego was added (then sense them)
        self._persons = False  # any person was added (then sense them too)
        self._running = False
        self._ego_length = 0.0  # [m]

    # -- lifecycle -------------------------------------------------------------------
    def start(self, seed: int) -> None:
        """(Re)start the simulation with SUMO's RNG seeded by ``seed``."""
        global _live_owner
        args = self._sumo_args(seed)
        taking_over = _live_owner is not None and _live_owner is not self
        if taking_over:
            _live_owner._running = False  # taken over; see module docstring
        try:
            if self._running or taking_over:  # load: one call, the other net's too
                libsumo.load(args[1:])
            else:
                if _live_owner is None and _libsumo_is_loaded():
                    libsumo.close()
                libsumo.start(args)
        except libsumo.TraCIException as exc:
            raise SimError(f"SUMO failed to start on {self.net_path}: {exc}") from None
        _live_owner = self
        self._running = True

    def close(self) -> None:
        """Stop the simulation. Safe to call more than once."""
        global _live_owner
        if self._running and _live_owner is self:
            libsumo.close()
            _live_owner = None
        self._running = False

    def _sumo_args(self, seed: int) -> list[str]:
        args = ["sumo", "-n", str(self.net_path), "--step-length", f"{self.step_length}",
                "--seed", str(int(seed)), "--no-step-log", "true", "--no-warnings", "true",
                "--xml-validation", "never", "--duration-log.disable", "true",
                "--time-to-teleport", f"{self.time_to_teleport}"]
        if self.collision_check:
            # on lanes (in junctions the env's own footprint test covers the ego); only real
            # overlaps count, not gaps below a vehicle's minGap (SUMO's default factor 1)
            args += ["--collision.action", "warn", "--collision.mingap-factor", "0"]
        else:
            args += ["--collision.action", "none"]
        return args

    def _require_running(self) -> None:
        if not self._running:
            raise RuntimeError(
                "this env's SUMO simulation is closed or was taken over by another env in the"
                " same process. libsumo runs one simulation per process: close the other env,"
                " or run several envs with SubprocVecEnv / AsyncVectorEnv.")

    # -- the ego ---------------------------------------------------------------------
    def add_ego(self, vtype: dict[str, Any], edge_id: str) -> VehicleLimits:
        """Create the ego's vType and the ego vehicle; return the limits SUMO holds."""
        self._require_running()
        libsumo.vehicletype.copy("DEFAULT_VEHTYPE", EGO_TYPE)
        libsumo.vehicletype.setVehicleClass(EGO_TYPE, vtype["vclass"])
        libsumo.vehicletype.setLength(EGO_TYPE, vtype["length"])
        libsumo.vehicletype.setWidth(EGO_TYPE, vtype["width"])
        libsumo.vehicletype.setHeight(EGO_TYPE, vtype["height"])
        libsumo.vehicletype.setAccel(EGO_TYPE, vtype["accel"])
        libsumo.vehicletype.setDecel(EGO_TYPE, vtype["decel"])
        libsumo.vehicletype.setMaxSpeed(EGO_TYPE, vtype["max_speed"])
        libsumo.vehicletype.setColor(EGO_TYPE, (220, 40, 40, 255))
        libsumo.route.add(EGO_ROUTE, [edge_id])
        libsumo.vehicle.add(EGO_ID, EGO_ROUTE, typeID=EGO_TYPE, departSpeed="0")
        libsumo.vehicle.setSpeedMode(EGO_ID, 0)  # no SUMO safety checks on the ego's speed
        libsumo.vehicle.setLaneChangeMode(EGO_ID, 0)
        self._others = self._persons = False
        libsumo.vehicletype.copy("DEFAULT_VEHTYPE", TRAFFIC_TYPE)
        libsumo.vehicletype.copy("DEFAULT_PEDTYPE", PERSON_TYPE)
        libsumo.vehicletype.setLength(PERSON_TYPE, PERSON_SIZE["length"])
        libsumo.vehicletype.setWidth(PERSON_TYPE, PERSON_SIZE["width"])
        libsumo.vehicletype.setHeight(PERSON_TYPE, PERSON_SIZE["height"])
        self._ego_length = libsumo.vehicletype.getLength(EGO_TYPE)
        return VehicleLimits(
            length=self._ego_length,
            width=libsumo.vehicletype.getWidth(EGO_TYPE),
            height=libsumo.vehicletype.getHeight(EGO_TYPE),
            accel=libsumo.vehicletype.getAccel(EGO_TYPE),
            decel=libsumo.vehicletype.getDecel(EGO_TYPE),
            max_speed=libsumo.vehicletype.getMaxSpeed(EGO_TYPE),
        )

    def move_ego(self, state: EgoState, hint: tuple[str, int] | None = None) -> EgoReading:
        """Put the ego at ``state`` (centre pose), advance SUMO one step, read it back.
        ``hint`` (an edge and lane index): where lanes overlap, SUMO maps the ego onto
        that one. Where the ego holds a route and SUMO maps it onto an overlapping
        junction lane of another move, SUMO replaces the route, and its next step may
        crash (libsumo 1.28.0, seen in a procedural town's junction)."""
        self._require_running()
        half = 0.5 * self._ego_length
        front_x = state.x + half * math.cos(state.yaw)  # SUMO positions the front bumper
        front_y = state.y + half * math.sin(state.yaw)
        edge, index = hint if hint is not None else ("", -1)
        try:
            libsumo.vehicle.moveToXY(EGO_ID, edge, index, front_x, front_y,
                                     yaw_to_sumo_angle(state.yaw), keepRoute=2,
                                     matchThreshold=MATCH_RADIUS)
            libsumo.vehicle.setSpeed(EGO_ID, max(state.speed, 0.0))
            libsumo.simulationStep()
            return self._read_ego(state.speed)
        except libsumo.TraCIException as exc:
            raise SimError(f"SUMO lost the ego vehicle: {exc}") from None

    def set_ego_route(self, edges: list[str]) -> bool:
        """Give SUMO the ego's route ahead, from the edge it is on: its approach to the next
        junction then registers there, so SUMO's vehicles give way where the ego has
        priority. SUMO keeps it while ``moveToXY`` finds the ego on its edges (and replaces
        it by the ego's edge alone otherwise). False when SUMO refused it (the ego is not on
        ``edges[0]``)."""
        self._require_running()
        try:
            libsumo.vehicle.setRoute(EGO_ID, edges)
        except libsumo.TraCIException:
            return False
        return True

    def ego_route(self) -> tuple[str, ...]:
        """The ego's route ahead as SUMO holds it now: its edges from the ego's on."""
        self._require_running()
        index = max(libsumo.vehicle.getRouteIndex(EGO_ID), 0)
        return tuple(libsumo.vehicle.getRoute(EGO_ID))[index:]

    def _read_ego(self, commanded_speed: float) -> EgoReading:
        front_x, front_y = libsumo.vehicle.getPosition(EGO_ID)
        yaw = sumo_angle_to_yaw(libsumo.vehicle.getAngle(EGO_ID))
        half = 0.5 * self._ego_length
        speed = libsumo.vehicle.getSpeed(EGO_ID)
        if commanded_speed < 0.0:  # SUMO has no negative speeds; reversing is ours
            speed = commanded_speed
        lane_id = libsumo.vehicle.getLaneID(EGO_ID)
        lane_pos = libsumo.vehicle.getLanePosition(EGO_ID) if lane_id else math.nan
        lateral = libsumo.vehicle.getLateralLanePosition(EGO_ID) if lane_id else math.nan
        if lateral <= INVALID:
            lane_id, lane_pos, lateral = "", math.nan, math.nan
        ids, nearby, lanes = self._nearby()
        return EgoReading(
            state=EgoState(front_x - half * math.cos(yaw), front_y - half * math.sin(yaw),
                           yaw, speed),
            lane_id=lane_id, lane_pos=lane_pos, lateral=lateral,
            colliders=self._ego_colliders() if self.collision_check else (),
            nearby_ids=ids, nearby=nearby, nearby_lanes=lanes,
        )

    def _sense_others(self) -> None:
        """Subscribe to the vehicles around the ego, once the first other one is added (an
        empty town skips the subscription's cost)."""
        if not self._others:
            libsumo.vehicle.subscribeContext(EGO_ID, tc.CMD_GET_VEHICLE_VARIABLE,
                                             self.sense_range, _NEARBY_VARS)
            self._others = True

    def _sense_persons(self) -> None:
        """Subscribe to the persons around the ego too, once the first one is added: they
        come with the vehicles (one result per id), as rows of the same columns."""
        self._sense_others()
        if not self._persons:
            libsumo.vehicle.subscribeContext(EGO_ID, tc.CMD_GET_PERSON_VARIABLE,
                                             self.sense_range, _PERSON_VARS)
            self._persons = True

    def _nearby(self) -> tuple[tuple[str, ...], np.ndarray, tuple[tuple[str, float], ...]]:
        """Other vehicles within the sense range, from the ego's context subscription:
        ids, boxes, and (lane, lane position) of each."""
        if not self._others:
            return (), NO_NEARBY, ()
        found = libsumo.vehicle.getContextSubscriptionResults(EGO_ID)
        if len(found) <= 1:
            return (), NO_NEARBY, ()
        ids, rows, lanes = [], [], []
        for vehicle_id, values in found.items():
            if vehicle_id == EGO_ID:
                continue
            (front_x, front_y), angle = values[tc.VAR_POSITION], values[tc.VAR_ANGLE]
            yaw = sumo_angle_to_yaw(angle)
            if tc.VAR_LENGTH in values:
                length, width, height = (values[tc.VAR_LENGTH], values[tc.VAR_WIDTH],
                                         values[tc.VAR_HEIGHT])
            else:  # a person
                length, width, height = (PERSON_SIZE[k] for k in ("length", "width", "height"))
            ids.append(vehicle_id)
            lanes.append((values[tc.VAR_LANE_ID], values[tc.VAR_LANEPOSITION]))
            rows.append((front_x - 0.5 * length * math.cos(yaw),
                         front_y - 0.5 * length * math.sin(yaw), yaw, values[tc.VAR_SPEED],
                         length, width, height))
        return tuple(ids), np.array(rows, dtype=np.float64), tuple(lanes)

    def _ego_colliders(self) -> tuple[str, ...]:
        others = []
        for collision in libsumo.simulation.getCollisions():
            if collision.collider == EGO_ID:
                others.append(collision.victim)
            elif collision.victim == EGO_ID:
                others.append(collision.collider)
        return tuple(others)


    # -- other vehicles --------------------------------------------------------------
    def add_traffic_vehicle(self, vehicle_id: str, from_edge: str, to_edge: str) -> bool:
        """Add a background vehicle on SUMO's fastest route between two edges, inserted at
        a random free spot of ``from_edge``. False when no route connects them."""
        self._require_running()
        try:
            route = libsumo.simulation.findRoute(from_edge, to_edge, vType=TRAFFIC_TYPE)
            if len(route.edges) < 1:
                return False
            self._sense_others()
            libsumo.route.add(f"{vehicle_id}_route", list(route.edges))
            libsumo.vehicle.add(vehicle_id, f"{vehicle_id}_route", typeID=TRAFFIC_TYPE,
                                departLane="best", departPos="random_free",
                                departSpeed="max")
        except libsumo.TraCIException:  # e.g. an edge SUMO will not route this type on
            return False
        return True

    def add_vehicle_at(self, vehicle_id: str, lane_id: str, pos: float, speed: float,
                       hold_speed: bool = False, onward: tuple[str, ...] = ()) -> None:
        """Add a vehicle at SUMO lane position ``pos`` [m] of ``lane_id``, driving at
        ``speed`` [m/s] (and kept at it when ``hold_speed``), then on along the edges
        ``onward`` (else it arrives at the lane's end); for scenarios and tests."""
        self._require_running()
        edge_id, _, index = lane_id.rpartition("_")
        self._sense_others()
        libsumo.route.add(f"{vehicle_id}_route", [edge_id, *onward])
        libsumo.vehicle.add(vehicle_id, f"{vehicle_id}_route", typeID=TRAFFIC_TYPE,
                            departLane=index, departPos=f"{pos}", departSpeed=f"{speed}")
        if hold_speed:
            libsumo.vehicle.setSpeed(vehicle_id, speed)

    def remove_vehicle(self, vehicle_id: str) -> None:
        """Take a vehicle, or a person (an id of PERSON_PREFIX), out of the simulation (it
        counts as gone at once)."""
        if is_person(vehicle_id):
            libsumo.person.remove(vehicle_id)
        else:
            libsumo.vehicle.remove(vehicle_id)

    def traffic_ids(self) -> list[str]:
        """Ids of the other vehicles in the simulation, oldest first (the ego left out)."""
        self._require_running()
        ids = [v for v in (*libsumo.vehicle.getIDList(), *libsumo.simulation.getPendingVehicles())
               if v != EGO_ID]
        return sorted(ids, key=lambda v: int(v.rsplit(".", 1)[1]) if v.startswith(
            "traffic.") and v.rsplit(".", 1)[1].isdigit() else -1)

    def traffic_count(self) -> int:
        """Other vehicles in the simulation, those waiting to be inserted included."""
        self._require_running()
        persons = libsumo.person.getIDCount() if self._persons else 0  # SUMO counts them too
        return libsumo.simulation.getMinExpectedNumber() - 1 - persons  # all but the ego

    # -- pedestrians -----------------------------------------------------------------
    def add_person(self, person_id: str, from_edge: str, to_edge: str, pos: float) -> bool:
        """Add a SUMO person at ``pos`` [m] along ``from_edge`` who walks SUMO's
        pedestrian route to ``to_edge`` (over sidewalks, crossings and walking areas).
        False when no walk connects them."""
        self._require_running()
        try:
            stages = libsumo.simulation.findIntermodalRoute(from_edge, to_edge,
                                                            pType=PERSON_TYPE)
            if not stages or not any(len(stage.edges) for stage in stages):
                return False
            self._sense_persons()
            libsumo.person.add(person_id, from_edge, pos, typeID=PERSON_TYPE)
            for stage in stages:
                libsumo.person.appendStage(person_id, stage)
        except libsumo.TraCIException:  # e.g. an edge without a sidewalk
            return False
        return True

    def person_ids(self) -> list[str]:
        """Ids of the persons in the simulation."""
        self._require_running()
        return list(libsumo.person.getIDList())

    def person_count(self) -> int:
        """Persons in the simulation (one added is counted at once)."""
        self._require_running()
        return libsumo.person.getIDCount()

    def vehicle_speed(self, vehicle_id: str) -> float:
        """Current speed of any vehicle [m/s]."""
        return float(libsumo.vehicle.getSpeed(vehicle_id))

    def signal_states(self, tls_id: str) -> str:
        """SUMO's whole state string of one traffic light now ('r' red, 'y' yellow,
        'g'/'G' green, ... per controlled link)."""
        return libsumo.trafficlight.getRedYellowGreenState(tls_id)

    def set_signal_states(self, tls_id: str, states: str) -> None:
        """Hold a traffic light at ``states`` (a state string) until it is set again."""
        libsumo.trafficlight.setRedYellowGreenState(tls_id, states)

    def signal_state(self, tls_id: str, link_index: int) -> str:
        """The signal of one traffic-light link now: a character of SUMO's state string
        ('r' red, 'y' yellow, 'g'/'G' green, ...)."""
        return libsumo.trafficlight.getRedYellowGreenState(tls_id)[link_index]


def _libsumo_is_loaded() -> bool:
    try:
        libsumo.simulation.getTime()
        return True
    except Exception:  # noqa: BLE001 - libsumo raises a plain error when nothing is loaded
        return False


def sumo_version() -> str:
    """The SUMO version string of the linked libsumo."""
    return str(libsumo.getVersion()[1])
