"""The lean net reader reads what sumolib's readNet reads: lanes, connections, junctions
with their right-of-way rows, and the boundary, in sumolib's order. Nets: a bundled town,
the lights town (traffic lights), a published real city (sidewalks, crossings, bus
lanes) and procedural towns (roundabouts, left-hand traffic)."""

from pathlib import Path

import numpy as np
import pytest
import sumolib

from urbandrive.netgen import generate_town
from urbandrive.sim.netfile import read_net_file
from urbandrive.sim.network import resolve_net_path


# procedural seed 1: left-hand, sidewalks, a radial layout; seed 2: sidewalks and crossings
@pytest.fixture(scope="module", params=["grid", "lights", "bologna_pasubio", 1, 2])
def both(request):
    """(our reading, sumolib's) of one net."""
    if isinstance(request.param, int):
        path = Path(generate_town(request.param))
    else:
        path = resolve_net_path(request.param)
    return read_net_file(path), sumolib.net.readNet(str(path), withInternal=True)


def test_lanes_are_sumolibs_in_its_order(both):
    ours, theirs = both
    their_lanes = [lane for edge in theirs.getEdges(withInternal=True) for lane in edge.getLanes()]
    assert [lane.id for lane in ours.lanes.values()] == [lane.getID() for lane in their_lanes]
    for lane, theirs_lane in zip(ours.lanes.values(), their_lanes, strict=True):
        edge = ours.lane_edge[lane.id]
        assert (lane.index, lane.width, lane.length) == (
            theirs_lane.getIndex(), theirs_lane.getWidth(), theirs_lane.getLength())
        assert edge.function == theirs_lane.getEdge().getFunction()
        for vclass in ("passenger", "pedestrian", "bus", "bicycle"):
            assert (vclass in lane.allowed) == theirs_lane.allows(vclass)
        assert np.array_equal(np.asarray(lane.shape).reshape(-1, 2),
                              np.asarray(theirs_lane.getShape()).reshape(-1, 2))
    assert ours.boundary == tuple(theirs.getBoundary())


def test_connections_are_sumolibs(both):
    ours, theirs = both
    for lane_id in ours.lanes:
        mine = [(c.to_lane, c.via, c.direction, c.tls, c.tls_index)
                for c in ours.outgoing.get(lane_id, ())]
        want = [(c.getToLane().getID(), c.getViaLaneID() or "", c.getDirection(),
                 c.getTLSID() or "", int(c.getTLLinkIndex()))
                for c in theirs.getLane(lane_id).getOutgoing()]
        assert mine == want, lane_id
    assert sum(len(moves) for moves in ours.outgoing.values()) > 0


def test_junctions_are_sumolibs_in_its_order(both):
    ours, theirs = both
    nodes = [node for node in theirs.getNodes() if node.getShape() or node._prohibits]
    mine = [j for j in ours.junctions if j.shape or j.responses]
    assert [j.id for j in mine] == [node.getID() for node in nodes]
    for junction, node in zip(mine, nodes, strict=True):
        assert np.array_equal(np.asarray(junction.shape).reshape(-1, 2),
                              np.asarray(node.getShape()).reshape(-1, 2))
        assert junction.responses == node._prohibits and junction.foes == node._foes
        assert junction.inc_lanes == node._incLanes
