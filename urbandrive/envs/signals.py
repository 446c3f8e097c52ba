"""The traffic lights as the ego meets them: the stop lines near it with their state this
step (for the views), a move's signal (for the drivers), waiting at a red light, and
entering a junction on red (the ``red_light`` infraction)."""

from __future__ import annotations

import math

import numpy as np

from urbandrive.render.signals import (
    NO_SIGNALS,
    SIGNAL_GREEN,
    SIGNAL_OFF,
    SIGNAL_RED,
    SIGNAL_YELLOW,
    Signals,
)
from urbandrive.sim.ego import EgoState
from urbandrive.sim.network import Connection, Lane, Network
from urbandrive.sim.sumo import SumoSim

RED = ("r", "u")  # SUMO signal states that mean stop: red, and red-yellow
STOP_STATES = ("r", "u", "y", "Y")  # SUMO signal states a driver stops for
RED_WAIT_RANGE = 40.0  # [m] crawling this close before a red stop line is waiting
SIGNAL_MARGIN = 20.0  # [m] signals_near's candidates are remade when the ego moves this far


class TrafficLights:
    """The lights of ``network``, read from ``sim`` at most once per light and step."""

    def __init__(self, network: Network, sim: SumoSim) -> None:
        self.network, self.sim = network, sim
        self._cache: dict[str, str] | None = None  # light -> state, this step
        self._cache_step = -1  # the step the cache holds
        self._lane_codes: dict[tuple[int, str], int] = {}  # (stop, light's state) -> SIGNAL_*
        self._candidates: dict[float, tuple[float, float, list]] = {}  # near()'s, per reach
        self._entry_red: dict[str, bool] | None = None  # to lane -> red, while undecided

    def clear_episode(self) -> None:
        self._cache_step = -1  # the signal states are read again
        self._entry_red = None

    def near(self, ego: EgoState, step: int, reach: float, behind: float) -> Signals:
        """The signal-controlled stop lines within ``reach`` [m] of the ego and at most
        ``behind`` [m] behind it, with their state (SIGNAL_*) at ``step``."""
        stops = self.network.signal_stops
        if not stops.lanes:
            return NO_SIGNALS
        cos, sin, reach2 = math.cos(ego.yaw), math.sin(ego.yaw), reach * reach
        near = []
        for index, x, y in self._signal_candidates(ego, reach):
            dx, dy = x - ego.x, y - ego.y
            if dx * dx + dy * dy < reach2 and dx * cos + dy * sin > -behind:
                near.append(index)
        if not near:
            return NO_SIGNALS
        codes = self._lane_codes
        states = []
        for index in near:
            key = (index, self.states(stops.tls[index], step))
            code = codes.get(key)
            if code is None:
                code = codes[key] = self._lane_signal(index, key[1])
            states.append(code)
        return Signals(stops.poles[near], stops.lines[near], np.array(states, np.int8))

    def _signal_candidates(self, ego: EgoState, reach: float) -> list[tuple[int, float, float]]:
        """(stop index, post x, y [m]) of the stop lines within ``reach`` + SIGNAL_MARGIN
        of where the ego was when this list was made: every one within ``reach`` of the
        ego while it stays within SIGNAL_MARGIN of there. Remade when it leaves."""
        made = self._candidates.get(reach)
        if made is not None and math.hypot(ego.x - made[0], ego.y - made[1]) < SIGNAL_MARGIN:
            return made[2]
        poles = self.network.signal_stops.poles
        dx, dy = poles[:, 0] - ego.x, poles[:, 1] - ego.y
        inside = np.flatnonzero(np.hypot(dx, dy) < reach + SIGNAL_MARGIN)
        rows = [(int(i), float(poles[i, 0]), float(poles[i, 1])) for i in inside]
        self._candidates[reach] = (ego.x, ego.y, rows)
        return rows

    def move_signal(self, move: Connection, step: int) -> str:
        """SUMO's signal for ``move`` at ``step`` ("" for a move no light controls)."""
        if not move.tls:
            return ""
        return self.states(move.tls, step)[move.tls_index]

    def waiting_at_red(self, lane: Lane | None, lane_s: float, step: int) -> bool:
        """The ego, at ``lane_s`` [m] on ``lane``, is before the stop line of its lane
        within ``RED_WAIT_RANGE`` and the light says stop for any of the lane's moves
        (see :meth:`LaneFollowEnv.waiting_at_red`)."""
        if lane is None:
            return False
        gap = lane.length - lane_s  # [m] to the end of the ego's lane
        if lane.internal:
            lane = self.network.lanes.get(self.network.junction_exits.get(lane.id, ""))
            if lane is None:
                return False
            gap += lane.length
        stops = self.network.signal_stops
        index = stops.by_lane.get(lane.id)
        if index is None or gap > RED_WAIT_RANGE:
            return False
        states = self.states(stops.tls[index], step)
        return any(states[link] in STOP_STATES for link in stops.links[index])

    def states(self, tls: str, step: int) -> str:
        """SUMO's state string of light ``tls`` at ``step`` (read once per step)."""
        if self._cache_step != step or self._cache is None:
            self._cache, self._cache_step = {}, step
        if tls not in self._cache:
            self._cache[tls] = self.sim.signal_states(tls)
        return self._cache[tls]

    def _lane_signal(self, index: int, states: str) -> int:
        """SIGNAL_* of stop line ``index`` when its light shows ``states``."""
        chars = {states[link] for link in self.network.signal_stops.links[index]}
        if chars & {"g", "G"}:
            return SIGNAL_GREEN
        if chars & {"y", "Y"}:
            return SIGNAL_YELLOW
        return SIGNAL_RED if chars & {"r", "u", "s"} else SIGNAL_OFF

    def entered_on_red(self, previous: Lane | None, lane: Lane) -> bool:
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
                red = {m.to_lane: self.sim.signal_state(m.tls, m.tls_index) in RED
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
