"""Per-frame affordances (urbandrive.affordances) from real SUMO runs, and the route's
own junction lanes where SUMO's overlap."""

from __future__ import annotations

import math

import numpy as np
import pytest

from urbandrive.affordances import (
    AFFORDANCES,
    DECEL_SCALE,
    NEAR_AFFORDANCES,
    RANGE,
    SCALE,
    affordances,
    lanes_ahead,
)
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.errors import ConfigError


def _steps(env: LaneFollowEnv, steps: int, seed: int = 3):
    """(info, observation) after each step of the scripted driver, the env's state
    current at each."""
    env.reset(seed=seed)
    driver = ScriptedDriver(env, np.random.default_rng(0))
    driver.reset()
    for _ in range(steps):
        observation, _, terminated, truncated, info = env.step(driver.act())
        yield info, observation
        if terminated or truncated:
            break


def _drive(env: LaneFollowEnv, steps: int, seed: int = 3):
    """Every (info, observation) of :func:`_steps`."""
    return list(_steps(env, steps, seed))


def test_the_light_ahead_and_its_stop_line_come_with_the_junction_distance():
    env = LaneFollowEnv(net="lights", observation="kinematics", affordances={"enabled": True},
                        route={"enabled": True})
    try:
        seen = [info["affordances"] for info, _ in _drive(env, 400)]
    finally:
        env.close()
    lit = [a for a in seen if a["stop_distance"] < RANGE]
    assert lit, "the ego never had a light ahead on 'lights'"
    for a in seen:
        lamps = a["signal_red"] + a["signal_amber"] + a["signal_green"]
        assert lamps == (1.0 if a["stop_distance"] < RANGE else 0.0)
        assert 0.0 <= a["junction_distance"] <= RANGE
    # every junction of 'lights' has a light: on its approach the stop line is the lane's end
    approach = [a for a in lit if 0.0 < a["junction_distance"] < RANGE]
    assert approach and all(abs(a["stop_distance"] - a["junction_distance"]) < 1e-6
                            for a in approach)
    falling = [b["stop_distance"] - a["stop_distance"] for a, b in zip(lit, lit[1:], strict=False)
               if b["stop_distance"] > 0.5 and a["stop_distance"] > 0.5]
    assert np.median(falling) < 0  # it comes closer as the ego drives


def test_the_lead_gap_is_the_bumper_gap_to_a_vehicle_on_the_path():
    env = LaneFollowEnv(net="grid", observation="kinematics", affordances={"enabled": True},
                        traffic={"vehicles": 60})
    checked = 0
    try:
        for info, _ in _steps(env, 300, seed=0):
            a = info["affordances"]
            if a["lead_gap"] < RANGE:
                ahead = [row for (lane, _pos), row in zip(env.nearby_lanes, env.nearby.tolist(),
                                                          strict=True) if lane == env.lane.id]
                reach = 0.5 * env.limits.length
                gaps = [math.hypot(row[0] - env.ego.x, row[1] - env.ego.y) - reach
                        - 0.5 * row[4] for row in ahead]
                if gaps:  # on the ego's own (straight) lane: the straight-line gap
                    assert min(abs(g - a["lead_gap"]) for g in gaps) < 1.0
                    checked += 1
    finally:
        env.close()
    assert checked > 0


def test_the_affordances_extra_is_the_info_values_scaled():
    env = LaneFollowEnv(net="lights", affordances={"enabled": True},
                        observation={"type": "kinematics", "latent_extras": ["affordances"]})
    try:
        assert env.observation_space.shape == (4 + len(AFFORDANCES),)
        for info, observation in _drive(env, 60):
            expected = np.array([info["affordances"][n] for n in AFFORDANCES]) * SCALE
            np.testing.assert_allclose(observation[4:], expected, rtol=1e-5, atol=1e-6)
    finally:
        env.close()


def test_the_near_extra_brings_the_stop_line_close_and_the_braking_it_needs():
    """affordances_near: exp(-d / 10 m) of the stop line, and the deceleration that stops
    the ego there while its light says stop; the scripted driver brakes at about 3 m/s^2,
    so the deceleration it would need stays near that on its approach to a red light."""
    env = LaneFollowEnv(net="lights", affordances={"enabled": True},
                        observation={"type": "kinematics",
                                     "latent_extras": ["affordances", "affordances_near"]})
    try:
        assert env.observation_space.shape == (4 + len(AFFORDANCES) + len(NEAR_AFFORDANCES),)
        needed = []
        for info, observation in _drive(env, 120, seed=2):  # a red light at once
            found, near = info["affordances"], observation[4 + len(AFFORDANCES):]
            assert np.all((near[:3] >= 0) & (near[:3] <= 1))
            np.testing.assert_allclose(near[2], math.exp(-found["stop_distance"] / 10.0),
                                       rtol=1e-5)
            if found["signal_red"] and 2.0 < found["stop_distance"] < 10.0:
                needed.append(near[4] * DECEL_SCALE)  # [m/s^2]
            if not (found["signal_red"] or found["signal_amber"]):
                assert near[4] == 0.0
        assert needed, "the ego never came up to a red light on 'lights'"
        assert 1.0 < np.median(needed) < 4.0
    finally:
        env.close()


def test_affordances_are_left_out_of_info_unless_enabled():
    env = LaneFollowEnv(net="grid", observation="kinematics")
    try:
        _, info = env.reset(seed=0)
        assert "affordances" not in info
        assert set(affordances(env)) == set(AFFORDANCES)
    finally:
        env.close()
    with pytest.raises(ConfigError, match="enabled"):
        LaneFollowEnv(net="grid", observation="kinematics", affordances={"enable": True})


@pytest.mark.parametrize("net", ["grid", "organic"])
def test_inside_a_junction_the_ego_is_on_the_routes_own_lane(net):
    env = LaneFollowEnv(net=net, observation="kinematics", route={"enabled": True})
    inside, before = 0, 0  # the route step ahead before each step (planned steps stay)
    try:
        for _ in _steps(env, 600, seed=5):
            ahead, lane = env.route.step(before), env.lane
            if lane.internal and env.route.passed == before and ahead is not None:
                moves = [m for lane_id in env.network.edge_lanes[ahead.edge]
                         for m in env.network.onward(lane_id)
                         if env.network.lanes[m.to_lane].edge_id == ahead.to_edge]
                assert lane.id in {v for m in moves for v in m.via_lanes}
                inside += 1
            before = env.route.passed
    finally:
        env.close()
    assert inside > 10


def test_from_a_junction_lane_the_path_ahead_goes_on_past_a_short_next_edge():
    """In a procedural roundabout the ring edges between junctions are 0.2 m long: from
    a ring's junction lane, the lanes ahead (lead vehicle, light, curvature) still run
    along the route past the next junction, as the route path does."""
    env = LaneFollowEnv(net="procedural_2000", observation="kinematics",
                        route={"enabled": True})
    reach = []
    try:
        for seed in (1001, 1005):  # episodes through the town's roundabout
            env.reset(seed=seed)
            driver = ScriptedDriver(env)
            driver.reset()
            for _ in range(600):
                if env.lane.id.startswith(":rb"):
                    ahead = lanes_ahead(env)
                    reach.append(ahead[-1][1] + ahead[-1][0].length)  # [m] to its end
                *_, terminated, truncated, _ = env.step(driver.act())
                if terminated or truncated:
                    break
    finally:
        env.close()
    assert len(reach) > 50 and min(reach) >= 30.0, min(reach)


def test_the_path_obstacle_is_what_the_scripted_driver_follows():
    """path_obstacle: the nearest vehicle on the route's driving line, found by geometry as
    the scripted driver finds what it follows; wherever the driver has a vehicle to follow
    (on a real city in dense traffic), the extra sees one too."""
    from urbandrive.affordances import PATH_OBSTACLE, PATH_SCALE
    from urbandrive.config import traffic_level

    env = LaneFollowEnv(net="bologna_acosta", route={"enabled": True},
                        observation={"type": "kinematics", "latent_extras": ["path_obstacle"]},
                        traffic={**traffic_level("dense", pedestrians=False), "mix": []})
    env.reset(seed=0)
    driver = ScriptedDriver(env, np.random.default_rng(0))
    driver.reset()
    following = seen = 0
    try:
        for _ in range(500):
            action = driver.act()
            observation = env.observation_type.observe()
            if math.isfinite(driver.hazard_limits["follow"]):  # a vehicle on its path
                following += 1
                seen += observation[4] / PATH_SCALE[0] < RANGE - 1e-3
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset(seed=1)
                driver.reset()
    finally:
        env.close()
    assert len(observation) == 4 + len(PATH_OBSTACLE)
    assert following > 10 and seen >= 0.9 * following, (seen, following)
    with pytest.raises(ConfigError, match="route.enabled"):
        LaneFollowEnv(net="grid", observation={"type": "kinematics",
                                               "latent_extras": ["path_obstacle"]})
