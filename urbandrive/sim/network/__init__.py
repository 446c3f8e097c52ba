"""Load a SUMO network once: lanes, drivable area, spatial index, spawn points.

- :mod:`~urbandrive.sim.network.model`: :class:`Lane`, :class:`Connection`,
  :class:`Network` and the lane geometry helpers;
- :mod:`~urbandrive.sim.network.area`: the drivable area, whole or unioned locally;
- :mod:`~urbandrive.sim.network.signals`: the traffic lights' stop lines and posts;
- :mod:`~urbandrive.sim.network.loading`: finding a net (a bundled town, a real city, a
  path), reading it and checking that a car can drive a loop in it;
- :mod:`~urbandrive.sim.network.records`: lanes, moves and right of way from the net
  file's records.

It reads ``.net.xml`` / ``.net.xml.gz`` files with :mod:`urbandrive.sim.netfile`; it never
talks to a running simulation. Only ``sim/sumo.py`` does that.
"""

from urbandrive.errors import NetworkError
from urbandrive.sim.network.area import LOCAL_AREA_LANES, LocalArea, RoadPieces, overhang
from urbandrive.sim.network.loading import (
    BUNDLED_NETS_DIR,
    REAL_NETS_DIR,
    bundled_towns,
    load_network,
    real_cities,
    resolve_net_path,
    strongly_connected_lanes,
)
from urbandrive.sim.network.model import (
    Connection,
    JunctionLink,
    Lane,
    Network,
    offset_and_heading,
    signed_offset,
)
from urbandrive.sim.network.records import junction_curve
from urbandrive.sim.network.signals import POLE_OFFSET, SignalStops, signal_stops

__all__ = [
    "BUNDLED_NETS_DIR", "LOCAL_AREA_LANES", "POLE_OFFSET", "REAL_NETS_DIR", "Connection",
    "JunctionLink", "Lane", "LocalArea", "Network", "NetworkError", "RoadPieces",
    "SignalStops", "bundled_towns", "junction_curve", "load_network", "offset_and_heading",
    "overhang", "real_cities", "resolve_net_path", "signal_stops", "signed_offset",
    "strongly_connected_lanes",
]
