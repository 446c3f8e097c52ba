"""Dead ends whose only way on is a turnaround, and turnarounds at ordinary junctions.

netconvert builds turnarounds unless told not to; ``--no-turnarounds.except-deadend``
keeps them only where a road ends. A car does not fit a turnaround in a street, so the env
treats an edge whose only ways on turn back as the end of the net (``arrived``), and the
scripted driver never plans one. An agent that turns back anyway is judged by the
ordinary rules: where the turn fits the road it is not punished, where it does not it
leaves the road or drives against the lane.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.netgen import plain_net
from urbandrive.agents.evaluation import evaluate_scripted
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.metrics import summarize
from urbandrive.netbuild.binaries import sumo_tool
from urbandrive.sim.network import Lane, load_network

SQUARE = ('<node id="a" x="0" y="0"/><node id="b" x="150" y="0"/>'
          '<node id="c" x="150" y="150"/><node id="d" x="0" y="150"/>')
# two squares side by side: b and e are three-way junctions (netconvert builds no
# turnaround at a corner where only one street goes on)
LADDER = ('<node id="a" x="0" y="0"/><node id="b" x="150" y="0"/><node id="c" x="300" y="0"/>'
          '<node id="d" x="0" y="150"/><node id="e" x="150" y="150"/>'
          '<node id="f" x="300" y="150"/>')


def _two_way(pairs: str, lanes: int = 1) -> str:
    return "".join(f'<edge id="{u}{v}" from="{u}" to="{v}" numLanes="{lanes}"/>'
                   f'<edge id="{v}{u}" from="{v}" to="{u}" numLanes="{lanes}"/>'
                   for u, v in pairs.split())


def _except_deadend(directory: Path, name: str, nodes: str, edges: str) -> Path:
    """A net from plain XML with turnarounds only at dead ends, as OSM imports have."""
    nod, edg = directory / f"{name}.nod.xml", directory / f"{name}.edg.xml"
    nod.write_text(f"<nodes>{nodes}</nodes>")
    edg.write_text(f"<edges>{edges}</edges>")
    out = directory / f"{name}.net.xml"
    subprocess.run([sumo_tool("netconvert"), "-n", str(nod), "-e", str(edg),
                    "--no-turnarounds.except-deadend", "true",
                    "--default.junctions.radius", "8", "-o", str(out)],
                   check=True, capture_output=True)
    return out


@pytest.fixture(scope="module")
def spur_net(tmp_path_factory) -> Path:
    """A square of two-way streets with a two-way spur from b to the dead end e, whose
    only way on is the turnaround there."""
    nodes = SQUARE + '<node id="e" x="260" y="0"/>'
    return _except_deadend(tmp_path_factory.mktemp("spur"), "spur", nodes,
                           _two_way("ab bc cd da be"))


def test_an_edge_whose_only_way_on_turns_back_is_a_dead_end(spur_net):
    network = load_network(spur_net)
    turnaround = [m for m in network.outgoing["be_0"]]
    assert turnaround and all(m.turns_back for m in turnaround)  # the U-turn at e
    assert network.dead_end_lanes == {"be_0"}
    assert "be_0" not in network.spawn_lanes and "eb_0" in network.spawn_lanes
    assert network.onward("be_0") == []


def test_driving_into_the_dead_end_is_an_arrival_not_an_infraction(spur_net):
    env = LaneFollowEnv(net=str(spur_net), observation="kinematics")
    try:
        env.reset(seed=0, options={"spawn": {"lane": "be_0", "s": 30.0}})
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        for _ in range(400):
            _, _, terminated, truncated, info = env.step(driver.act())
            if terminated or truncated:
                break
        assert truncated and not terminated and info["reason"] == "arrived", info["reason"]
        assert info["success"] is True
        assert env.lane.id == "be_0"  # it stopped before the turnaround
    finally:
        env.close()


def test_the_scripted_driver_never_takes_a_turnaround_and_arrives_cleanly(spur_net):
    records = evaluate_scripted(str(spur_net), 20, 0)
    summary = summarize(records)
    assert summary["success_rate"] == 1.0, [r.reason for r in records]
    assert summary["arrivals"] >= 1  # some random turns go down the spur


@pytest.fixture(scope="module")
def turnaround_grid(tmp_path_factory) -> Path:
    """Two squares of two-way streets with netconvert's default turnarounds at their
    three-way junctions (none of them a dead end)."""
    return plain_net(tmp_path_factory.mktemp("uturns"), "uturns", LADDER,
                     _two_way("ab bc de ef ad be cf"))


def test_turnarounds_at_ordinary_junctions_are_not_dead_ends(turnaround_grid):
    network = load_network(turnaround_grid)
    assert any(m.turns_back for moves in network.outgoing.values() for m in moves)
    assert network.dead_end_lanes == frozenset()


def test_the_scripted_driver_never_takes_a_turnaround_at_a_junction(turnaround_grid):
    network = load_network(turnaround_grid)
    u_turn_lanes = {via for moves in network.outgoing.values() for m in moves
                    if m.turns_back for via in m.via_lanes}
    env = LaneFollowEnv(net=str(turnaround_grid), observation="kinematics",
                        termination={"max_episode_steps": 600})
    try:
        for seed in range(3):
            env.reset(seed=seed)
            driver = ScriptedDriver(env, np.random.default_rng(seed))
            driver.reset()
            for _ in range(601):
                _, _, terminated, truncated, info = env.step(driver.act())
                assert env.lane is None or env.lane.id not in u_turn_lanes
                if terminated or truncated:
                    break
            assert info["reason"] == "time_limit" and info["success"], info["reason"]
    finally:
        env.close()


class TurnaroundDriver(ScriptedDriver):
    """The scripted driver, but it takes a turnaround wherever there is one (what an
    agent may do); the env's judgment of it is under test, not this driver."""

    def _moves_from(self, lane: Lane):
        moves = self.env.network.outgoing.get(lane.id, [])
        return [m for m in moves if m.turns_back] or self.env.network.onward(lane.id)


def _drive_a_turnaround(net: Path, lane_id: str, steps: int = 300) -> tuple[list[str], str]:
    """Spawn 40 m before the end of ``lane_id``, take its turnaround; the lanes driven
    and how the drive ended (None: it went on)."""
    env = LaneFollowEnv(net=str(net), observation="kinematics",
                        termination={"max_episode_steps": steps})
    try:
        lane = env.network.lanes[lane_id]
        env.reset(seed=0, options={"spawn": {"lane": lane_id, "s": lane.length - 40.0}})
        driver = TurnaroundDriver(env, np.random.default_rng(0))
        driver.options.target_speed = 3.0  # [m/s] slowly, as a careful U-turn
        driver.reset()
        lanes = []
        for _ in range(steps):
            _, _, terminated, truncated, info = env.step(driver.act())
            if env.lane is not None and (not lanes or lanes[-1] != env.lane.id):
                lanes.append(env.lane.id)
            if terminated or truncated:
                break
        return lanes, info["reason"]
    finally:
        env.close()


def test_a_turnaround_that_fits_the_road_is_not_punished(tmp_path):
    """A boulevard whose carriageways lie 16 m apart: the U-turn at b has room."""
    boulevard = ('<edge id="ab" from="a" to="b" numLanes="1" shape="0,-8 150,-8"/>'
                 '<edge id="ba" from="b" to="a" numLanes="1" shape="150,8 0,8"/>')
    net = plain_net(tmp_path, "boulevard", LADDER, boulevard + _two_way("bc de ef ad be cf"))
    network = load_network(net)
    u_turn = next(m for m in network.outgoing["ab_0"] if m.turns_back)
    lanes, reason = _drive_a_turnaround(net, "ab_0")
    assert u_turn.to_lane in lanes  # it turned back
    assert reason == "time_limit", reason  # and drove on with no infraction


def test_a_turnaround_that_does_not_fit_is_judged_by_the_ordinary_rules(turnaround_grid):
    network = load_network(turnaround_grid)
    assert any(m.turns_back for m in network.outgoing["ab_0"])
    _lanes, reason = _drive_a_turnaround(turnaround_grid, "ab_0")
    assert reason in {"off_road", "wrong_way"}, reason


def test_older_summaries_are_current_only_where_no_dead_end_changes_them(spur_net):
    """Versions 3 and 4 differ from today's metrics only at dead ends."""
    from urbandrive.metrics import METRICS_VERSION
    from urbandrive.study.archive import summary_is_current

    assert summary_is_current(METRICS_VERSION, str(spur_net))
    assert summary_is_current(4, "grid") and summary_is_current(3, "curvy")
    assert not summary_is_current(4, str(spur_net))  # it has a dead end
    assert not summary_is_current(2, "grid")  # success rule of version 2
    assert not summary_is_current(4, "no/such/town.net.xml")  # unknown: not current
