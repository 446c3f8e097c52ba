"""A pool of towns behind one env: it passes the checkers, the same seed gives the same
towns and trajectory, towns switch at reset, memory stays bounded, bad pools are named."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from tests.conftest import TINY_NET
from urbandrive.config import ConfigError
from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.town_pool import TownPoolEnv

POOL = [str(TINY_NET), "grid", "curvy"]


def _rollout(env, seed: int, steps: int = 30) -> tuple[list[str], np.ndarray]:
    towns, poses = [], []
    for episode in range(3):
        _, info = env.reset(seed=seed + episode)
        towns.append(info["town"])
        for _ in range(steps):
            _, _, terminated, truncated, info = env.step(np.array([0.1, 0.6], np.float32))
            poses.append(info["pose"])
            if terminated or truncated:
                break
    return towns, np.array(poses)


def test_a_pool_passes_check_env_and_is_made_by_the_registered_id():
    env = gym.make("urbandrive/LaneFollow-v0", net=POOL, observation="kinematics")
    try:
        assert isinstance(env.unwrapped, TownPoolEnv)
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


def test_same_seed_same_towns_and_trajectory():
    first = TownPoolEnv(net=POOL, observation="kinematics")
    second = TownPoolEnv(net=POOL, observation="kinematics")
    try:
        towns_a, poses_a = _rollout(first, 5)
        towns_b, poses_b = _rollout(second, 5)
    finally:
        first.close()
        second.close()
    assert towns_a == towns_b and np.array_equal(poses_a, poses_b)
    seen = set()
    env = TownPoolEnv(net=POOL, observation="kinematics")
    try:
        for seed in range(12):
            seen.add(env.reset(seed=seed)[1]["town"])
    finally:
        env.close()
    assert len(seen) == 3  # every town gets drawn


def test_the_scripted_driver_takes_a_pool_and_memory_stays_bounded():
    env = TownPoolEnv(net=POOL, observation="kinematics", pool_size=2)
    driver = ScriptedDriver(env)
    try:
        for seed in range(8):
            env.reset(seed=seed)
            driver.reset()
            for _ in range(20):
                env.step(driver.act())
            assert len(env._loaded) <= 2  # noqa: SLF001 - the bound under test
    finally:
        env.close()


def test_procedural_pool(tmp_path):
    env = TownPoolEnv(net={"procedural": {"seeds": [0, 2]}}, observation="kinematics")
    try:
        towns = {env.reset(seed=seed)[1]["town"] for seed in range(6)}
    finally:
        env.close()
    assert towns and all(t.endswith("town.net.xml") for t in towns)


@pytest.mark.parametrize(("net", "message"), [
    ([], "empty list"),
    ({"procedural": {"seeds": [5, 2]}}, "range is empty"),
    ({"procedural": {"seeds": [0, 2], "ranges": {"lanes": [0, 1]}}}, "lanes"),
    ({"towns": [1]}, "procedural"),
])
def test_bad_pools_are_named(net, message):
    with pytest.raises(ConfigError, match=message):
        TownPoolEnv(net=net)


def test_a_missing_net_in_a_pool_is_named_before_anything_runs():
    with pytest.raises(FileNotFoundError, match="nowhere.net.xml"):
        TownPoolEnv(net=["grid", "nowhere.net.xml"], observation="kinematics")


def test_collect_and_train_on_a_procedural_pool_from_the_cli(tmp_path):
    import json

    from urbandrive.agents.run import RunDir
    from urbandrive.cli.train import main as train_main

    frames = tmp_path / "frames.npz"
    assert train_main(["collect", "--procedural", "0", "1", "--frames", "120", "--out",
                       str(frames)]) == 0
    meta = json.loads(str(__import__("numpy").load(frames)["meta"]))
    assert len(meta["nets"]) == 2 and all("town.net.xml" in n["path"] for n in meta["nets"])
    out = tmp_path / "run"
    assert train_main(["agent", "--algo", "sac", "--obs", "camera", "--procedural", "0", "2",
                       "--steps", "40", "--out", str(out), "--hyperparams",
                       "gradient_steps=2", "learning_starts=10", "buffer_size=200",
                       "batch_size=8"]) == 0
    config = RunDir(out).load_config()
    assert config["env"]["net"] == {"procedural": {"seeds": [0, 2]}}
    assert RunDir(out).state()["finished"]
