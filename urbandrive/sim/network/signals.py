"""The stop lines and signal posts of the lanes that traffic lights control."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from urbandrive.sim.network.model import Network


@dataclass(frozen=True)
class SignalStops:
    """Signal-controlled stop lines: row i is the end of ``lanes[i]``, whose moves the
    traffic light ``tls[i]`` controls at the state-string positions ``links[i]``."""

    lanes: tuple[str, ...]
    tls: tuple[str, ...]
    links: tuple[tuple[int, ...], ...]
    lines: np.ndarray  # (N, 4) x1, y1, x2, y2 [m]: the stop line across the lane's end
    by_lane: dict[str, int]  # lane id -> its row
    poles: np.ndarray  # (N, 5) x, y [m], yaw [rad], level, heads: the post at the kerb of


POLE_OFFSET = 0.8  # [m] from the lane's outer edge to the signal post


def signal_stops(network: Network) -> SignalStops:
    """Every normal lane with a traffic-light move, with its stop line and its lamp on
    its edge's post (at the kerb: the right in a right-hand net, the left otherwise)."""
    rows = []
    side = -1.0 if not network.lefthand else 1.0  # the kerb: lane 0's outer edge
    for lane_ids in network.edge_lanes.values():
        signalled = [i for i in lane_ids if any(m.tls for m in network.outgoing.get(i, ()))]
        if not signalled:
            continue
        kerb = network.lanes[lane_ids[0]]
        kerb_yaw = kerb.heading_at(kerb.length)
        kerb_left = np.array([-math.sin(kerb_yaw), math.cos(kerb_yaw)])
        pole = kerb.shape[-1] + kerb_left * side * (kerb.width / 2 + POLE_OFFSET)
        for level, lane_id in enumerate(signalled):
            moves = network.outgoing[lane_id]
            lane = network.lanes[lane_id]
            end, yaw = lane.shape[-1], lane.heading_at(lane.length)
            left = np.array([-math.sin(yaw), math.cos(yaw)]) * lane.width / 2
            rows.append((lane_id, next(m.tls for m in moves if m.tls),
                         tuple(sorted({m.tls_index for m in moves if m.tls})),
                         (*(end + left), *(end - left)),
                         (pole[0], pole[1], kerb_yaw, level, len(signalled))))
    if not rows:
        return SignalStops((), (), (), np.zeros((0, 4)), {}, np.zeros((0, 5)))
    lanes, tls, links, lines, poles = zip(*rows, strict=True)
    return SignalStops(lanes, tls, links, np.array(lines, float),
                       {lane: i for i, lane in enumerate(lanes)}, np.array(poles, float))
