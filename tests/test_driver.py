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
