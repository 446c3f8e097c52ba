"""Pedestrians on real SUMO: SUMO persons walk the sidewalks and crossings, the env senses
them with the vehicles, a touch is a collision, the scripted driver waits for them."""

import numpy as np
import pytest

from urbandrive.affordances import affordances
from urbandrive.config import PEDESTRIAN_LEVELS, traffic_level
from urbandrive.drivers import DriverOptions, ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.sim import is_person
from urbandrive.sim.sumo import PERSON_SIZE

NO_STUCK = {"terminate_on": ["off_road", "wrong_way", "collision"]}
LANE = "-ew_n0_0_n1_0_1"  # arterial: a lane into the corner junction n0_0
CROSSING = ":n0_0_c0_0"  # the crossing at its stop line
SIDEWALK, ACROSS = "-ew_n0_0_n1_0", "-ns_n0_0_n0_1"  # a walk over that crossing


def _walker(env, start_before_end: float) -> None:
    """One person walking from ``start_before_end`` [m] before the end of SIDEWALK over
    CROSSING to the sidewalk across."""
    length = max(lane.length for lane in env.network.sidewalks if lane.edge_id == SIDEWALK)
    assert env._sim.add_person("ped.walker", SIDEWALK, ACROSS, length - start_before_end)


def test_pedestrians_walk_the_sidewalks_and_crossings_and_are_sensed():
    env = LaneFollowEnv(net="arterial", observation="kinematics", termination=NO_STUCK,
                        traffic={"pedestrians": 400})
    try:
        env.reset(seed=0)
        lanes_walked, sizes = set(), set()
        for _ in range(300):
            env.step([0.0, -1.0])
            for object_id, (lane_id, _pos), row in zip(env.nearby_ids, env.nearby_lanes,
                                                        env.nearby.tolist(), strict=True):
                if is_person(object_id):
                    lanes_walked.add(lane_id)
                    sizes.add(tuple(row[4:7]))
        assert env._sim.person_count() == 400  # kept up as they arrive
    finally:
        env.close()
    assert sizes == {tuple(PERSON_SIZE[k] for k in ("length", "width", "height"))}
    sidewalks = {lane.id for lane in env.network.sidewalks}
    assert lanes_walked & sidewalks and any("_c" in lane for lane in lanes_walked)
    assert all(lane in sidewalks or lane.startswith(":") for lane in lanes_walked)


def test_levels_bring_pedestrians_only_where_there_are_sidewalks():
    assert PEDESTRIAN_LEVELS["empty"] == 0 < PEDESTRIAN_LEVELS["regular"] < \
        PEDESTRIAN_LEVELS["dense"]
    for net, expected in (("arterial", True), ("grid", False)):
        env = LaneFollowEnv(net=net, observation="kinematics", traffic=traffic_level("dense"))
        assert (env.pedestrians.count > 0) == expected
        env.close()
    env = LaneFollowEnv(net="arterial", observation="kinematics",
                        traffic=traffic_level("dense", pedestrians=False))
    assert env.pedestrians.count == 0
    env.close()


def _drive_to_the_walker(gives_way: bool, start_before_end: float):
    """The scripted driver from 25 m before CROSSING while a walker crosses it. Returns
    the last info, the steps the walker was on the crossing, those the ego stood still
    meanwhile, and whether the ego went on through the junction."""
    env = LaneFollowEnv(net="arterial", observation="kinematics", termination=NO_STUCK)
    try:
        lane = env.network.lanes[LANE]
        env.reset(seed=0, options={"spawn": {"lane": LANE, "s": lane.length - 25.0}})
        driver = ScriptedDriver(env, np.random.default_rng(0),
                                DriverOptions(gives_way_to_pedestrians=gives_way))
        driver.reset()
        _walker(env, start_before_end)
        onward = env.network.lanes[env.network.outgoing[LANE][0].to_lane].edge_id
        on_crossing, waited, busy, passed = 0, 0, 0, False
        for _ in range(300):
            _, _, terminated, _, info = env.step(driver.act())
            if terminated:
                break
            lanes = dict(zip(env.nearby_ids, env.nearby_lanes, strict=True))
            if lanes.get("ped.walker", ("",))[0] == CROSSING:
                on_crossing += 1
                waited += abs(env.ego.speed) < 0.3
                busy += affordances(env)["crossing_busy"] == 1.0
            passed |= env.lane.edge_id == onward
    finally:
        env.close()
    return info, env._collision_with, on_crossing, waited, passed, busy


@pytest.mark.parametrize("start_before_end", [3.0, 5.0])
def test_the_scripted_driver_waits_for_a_pedestrian_who_a_blind_one_hits(start_before_end):
    """Touching a pedestrian is a collision; the scripted driver stands before the
    crossing while they walk over it, then drives on."""
    info, hit, *_ = _drive_to_the_walker(False, start_before_end)
    assert info.get("reason") == "collision" and hit == ("ped.walker",)
    info, _, on_crossing, waited, passed, busy = _drive_to_the_walker(True, start_before_end)
    assert "reason" not in info or info["reason"] == "time_limit"
    assert on_crossing > 10 and waited > 5 and passed
    assert busy >= waited  # the affordance says so while the ego waits
