"""The scripted driver: 1 km on every town with noise off, and noisy data driving."""

import numpy as np
import pytest

from tests.conftest import TINY_NET
from urbandrive.drivers import DriverOptions, ScriptedDriver
from urbandrive.sim.network import bundled_towns


@pytest.mark.parametrize("net", [*bundled_towns(), str(TINY_NET)])
def test_clean_driver_drives_one_km_without_infraction(make_env, net):
    env = make_env(net=net, observation="kinematics",
                   termination={"max_episode_steps": 3000})
    env.reset(seed=11)
    driver = ScriptedDriver(env, np.random.default_rng(11))
    driver.reset()
    info = {"distance": 0.0}
    while info["distance"] < 1000.0:
        _, _, terminated, truncated, info = env.step(driver.act())
        assert not terminated, f"{info['reason']} at {info['pose']} on {info['lane_id']}"
        assert not truncated, f"only {info['distance']:.0f} m in 3000 steps"
    assert info["lateral_offset"] == pytest.approx(0.0, abs=0.6)


def test_noisy_driver_leaves_the_lane_centre(make_env):
    env = make_env(net="grid", observation="kinematics")
    env.reset(seed=5)
    options = DriverOptions(steer_noise=0.03, drift_rate=0.5, drift_offset=(0.8, 1.2))
    driver = ScriptedDriver(env, np.random.default_rng(5), options)
    driver.reset()
    offsets = []
    for _ in range(600):
        _, _, terminated, truncated, info = env.step(driver.act())
        offsets.append(abs(info["lateral_offset"]))
        if terminated or truncated:
            env.reset()
            driver.reset()
    assert max(offsets) > 0.6  # it drifted towards the edge
    assert np.median(offsets) < 0.6  # and recovered most of the time


def test_driver_is_reproducible(make_env):
    env = make_env(observation="kinematics")

    def run(seed):
        env.reset(seed=seed)
        driver = ScriptedDriver(env, np.random.default_rng(seed),
                                DriverOptions(steer_noise=0.05, drift_rate=0.3))
        driver.reset()
        return [env.step(driver.act())[4]["pose"] for _ in range(200)]

    assert run(4) == run(4)


def _window_turn_limit_ok(path, radius):
    from urbandrive.route import SMOOTH_SPACING, SMOOTH_WINDOW, _window_turns

    return _window_turns(path).max() <= SMOOTH_WINDOW * SMOOTH_SPACING / radius + 1e-6


def test_a_bend_tighter_than_the_car_steers_is_smoothed_and_others_are_left_alone():
    from urbandrive.route import steerable

    corner = np.array([[0.0, 0.0], [20.0, 0.0], [20.5, 0.2], [21.0, 1.0], [21.2, 2.0],
                       [21.2, 20.0]])  # a left turn of 90 degrees within about 2.5 m
    smooth = steerable(corner, 4.9)
    assert smooth is not corner and _window_turn_limit_ok(smooth, 4.9)
    assert np.allclose(smooth[0], corner[0]) and np.allclose(smooth[-1], corner[-1])
    from shapely.geometry import LineString, Point
    line = LineString(corner)
    assert max(line.distance(Point(p)) for p in smooth) < 2.0  # cuts the corner, no more
    gentle = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 1.0], [30.0, 3.0]])
    assert steerable(gentle, 4.9) is gentle


@pytest.mark.parametrize("net", bundled_towns())
def test_no_move_of_a_bundled_town_needs_smoothing(net):
    """Their junctions were shaped for a car, so their trajectories do not change."""
    from urbandrive.route import TURN_MARGIN, steerable
    from urbandrive.sim.network import load_network

    network = load_network(net)
    radius = TURN_MARGIN * 2.7 / np.tan(np.radians(35.0))  # the default car's
    for lane_id, moves in network.outgoing.items():
        for move in moves:
            pieces = [network.lanes[lane_id].shape, *(network.lanes[v].shape
                                                       for v in move.via_lanes),
                      network.lanes[move.to_lane].shape]
            path = np.concatenate(pieces)
            keep = np.concatenate([[True], np.hypot(*np.diff(path, axis=0).T) > 1e-6])
            assert steerable(path[keep], radius) is path[keep] or \
                np.array_equal(steerable(path[keep], radius), path[keep]), (net, move)
