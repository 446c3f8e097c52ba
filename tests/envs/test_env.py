"""The env end to end on real SUMO: API checks, determinism, infractions, frames."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from tests.conftest import TINY_NET
from urbandrive.config import ConfigError

OBSERVATIONS = ["camera", "birdseye", "kinematics"]
ENV_IDS = [spec_id for spec_id in gym.registry if spec_id.startswith("urbandrive/")]


def test_ids_registered():
    assert "urbandrive/LaneFollow-v0" in ENV_IDS


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("observation", OBSERVATIONS)
def test_check_env_passes_without_warnings(env_id, observation):
    env = gym.make(env_id, net=str(TINY_NET), observation=observation)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            gym_check_env(env.unwrapped, skip_render_check=True)
            sb3_check_env(env.unwrapped, warn=True)
    finally:
        env.close()


def _rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    frames, poses = [obs], []
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        frames.append(obs)
        poses.append((*info["pose"], reward))
        if terminated or truncated:
            break
    return frames, poses


def test_same_seed_same_trajectory(make_env):
    env = make_env()
    actions = np.random.default_rng(0).uniform(-0.3, 1.0, (60, 2)).astype(np.float32)
    frames_a, poses_a = _rollout(env, 7, actions)
    _rollout(env, 3, actions)  # something else in between
    frames_b, poses_b = _rollout(env, 7, actions)
    assert poses_a == poses_b
    assert all(np.array_equal(a, b) for a, b in zip(frames_a, frames_b, strict=True))
    frames_c, _ = _rollout(env, 8, actions)
    assert not np.array_equal(frames_a[0], frames_c[0])


def test_close_twice_and_reuse(make_env):
    env = make_env()
    env.reset(seed=0)
    env.close()
    env.close()
    env.reset(seed=0)  # a closed env restarts its simulation
    env.step(np.zeros(2, np.float32))


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf]])
def test_nan_action_is_a_clear_error(make_env, bad):
    env = make_env(observation="kinematics")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array(bad, np.float32))


def test_out_of_range_action_is_clipped(make_env):
    env = make_env(observation="kinematics")
    env.reset(seed=1)
    _, _, _, _, big = env.step(np.array([5.0, 9.0]))
    env.reset(seed=1)
    _, _, _, _, unit = env.step(np.array([1.0, 1.0]))
    assert big["pose"] == unit["pose"]


def test_unknown_observation_type(make_env):
    with pytest.raises(ConfigError, match="unknown observation type 'lidar'"):
        make_env(observation="lidar")


def test_unknown_kwarg_is_rejected():
    with pytest.raises(ConfigError, match="unknown config key 'nett'.*'net'"):
        gym.make("urbandrive/LaneFollow-v0", nett="grid")


def _straight_lane(env):
    """The longest normal lane of the net."""
    lanes = [env.network.lanes[i] for i in env.network.spawn_lanes]
    return max(lanes, key=lambda lane: lane.length)


def _drive(env, action, steps, options=None, seed=0):
    env.reset(seed=seed, options=options)
    for _ in range(steps):
        _, reward, terminated, truncated, info = env.step(np.array(action, np.float32))
        if terminated or truncated:
            return reward, terminated, info
    return reward, False, info


def test_hard_steer_goes_off_road(make_env):
    env = make_env(observation="kinematics")
    lane = _straight_lane(env)
    spawn = {"lane": lane.id, "s": 10.0}
    reward, terminated, info = _drive(env, [1.0, 1.0], 200, {"spawn": spawn})
    assert terminated and info["reason"] == "off_road" and reward == 0.0


def test_turned_around_is_wrong_way(make_env):
    env = make_env(observation="kinematics")
    lane = _straight_lane(env)
    spawn = {"lane": lane.id, "s": lane.length - 10.0, "heading_offset": math.pi}
    _, terminated, info = _drive(env, [0.0, 0.3], 100, {"spawn": spawn})
    assert terminated and info["reason"] == "wrong_way"
    grace = env.config["termination"]["wrong_way_grace"]
    assert info["episode_step"] * env.dt > grace


def test_zero_throttle_is_stuck_with_live_penalty(make_env):
    env = make_env(observation="kinematics")
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(np.zeros(2, np.float32))
    assert info["rewards"]["live"] == 1.0 and reward == pytest.approx(-0.1)
    _, terminated, info = _drive(env, [0.0, 0.0], 200)
    assert terminated and info["reason"] == "stuck"
    assert info["episode_step"] == round(env.config["termination"]["stuck_timeout"] / env.dt)


def test_progress_reward_is_metres_along_the_lane(make_env):
    env = make_env(observation="kinematics")
    lane = _straight_lane(env)
    env.reset(seed=0, options={"spawn": {"lane": lane.id, "s": 5.0}})
    total = 0.0
    for _ in range(30):
        _, reward, terminated, _, info = env.step(np.array([0.0, 0.5], np.float32))
        assert not terminated
        total += info["rewards"]["progress"]
    assert total == pytest.approx(info["distance"], rel=1e-3)
    assert info["distance"] == pytest.approx(0.5 * (0.5 * 2.6) * 3.0 ** 2, rel=0.05)  # at^2/2


def test_circling_at_full_lock_is_not_a_success(make_env):
    """The saturated DDPG agents' evaluation episodes on arterial, replayed: full lock at
    full throttle circles across the centre line for the whole episode without an
    infraction (SUMO maps the ego to whichever direction's lane fits its heading, so it
    is never wrong-way) and runs up the odometer, but covers almost no road."""
    env = make_env(net="arterial", observation="kinematics")
    _, terminated, info = _drive(env, [-1.0, 1.0], 1000, seed=1000)
    assert not terminated and info["reason"] == "time_limit"
    assert info["distance"] > 1000.0 and info["road_covered"] <= 50.0
    assert info["success"] is False


def test_success_needs_distinct_road_covered(make_env):
    env = make_env(observation="kinematics", success={"min_road_covered": 30.0},
                   termination={"max_episode_steps": 40})
    lane = _straight_lane(env)
    _, _, info = _drive(env, [0.0, 1.0], 40, {"spawn": {"lane": lane.id, "s": 5.0}})
    assert info["reason"] == "time_limit" and info["success"] is True
    assert info["distance"] - 10.0 <= info["road_covered"] <= info["distance"] + 10.0
    strict = make_env(observation="kinematics", success={"min_road_covered": 1000.0},
                      termination={"max_episode_steps": 40})
    _, _, info = _drive(strict, [0.0, 1.0], 40, {"spawn": {"lane": lane.id, "s": 5.0}})
    assert info["reason"] == "time_limit" and info["success"] is False


def test_no_progress_reward_above_target_speed(make_env):
    env = make_env(observation="kinematics", reward={"v_target": 1.0})
    lane = _straight_lane(env)
    env.reset(seed=0, options={"spawn": {"lane": lane.id, "s": 5.0}})
    for _ in range(20):
        _, reward, _, _, info = env.step(np.array([0.0, 1.0], np.float32))
    assert info["speed"] > 1.0 and reward == 0.0


def test_truncation_at_max_episode_steps(make_env):
    env = make_env(observation="kinematics", termination={"max_episode_steps": 5})
    env.reset(seed=0)
    for _ in range(5):
        _, _, terminated, truncated, info = env.step(np.array([0.0, 0.2], np.float32))
    assert truncated and not terminated and info["reason"] == "time_limit"


def test_info_fields(make_env):
    env = make_env(observation="kinematics")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.0, 0.5], np.float32))
    for key in ("rewards", "infraction", "distance", "speed", "lateral_offset",
                "heading_error", "lane_id"):
        assert key in info
    assert set(info["rewards"]) == set(env.config["reward"]["weights"])


def test_ego_limits_come_from_the_vtype(make_env):
    env = make_env(observation="kinematics", ego={"vtype": {"length": 3.9, "max_speed": 5.0}})
    env.reset(seed=0)
    assert env.limits.length == pytest.approx(3.9)
    for _ in range(60):
        _, _, terminated, _, info = env.step(np.array([0.0, 1.0], np.float32))
        if terminated:
            break
    assert info["speed"] <= 5.0 + 1e-6


def test_camera_frame_shows_road_below_and_sky_above(make_env):
    env = make_env()
    lane = _straight_lane(env)
    frame, _ = env.reset(seed=0, options={"spawn": {"lane": lane.id, "s": 5.0}})
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8
    top = frame[:8].reshape(-1, 3).astype(int)
    assert (top[:, 2] > top[:, 0] + 40).all()  # sky: clearly blue
    centre = frame[52:, 24:40].reshape(-1, 3).astype(int)
    grey = (centre.max(axis=1) - centre.min(axis=1) < 25) & (centre.mean(axis=1) < 130)
    assert grey.mean() > 0.8  # road: dark grey in the lower centre


def test_birdseye_frame_shows_road_under_the_ego(make_env):
    env = make_env(observation="birdseye")
    lane = _straight_lane(env)
    frame, _ = env.reset(seed=0, options={"spawn": {"lane": lane.id, "s": 5.0}})
    assert frame.shape == (64, 64, 3)
    row = int(0.75 * 63)
    ego_pixel = frame[row, 32].astype(int)
    assert ego_pixel[0] > 150 and ego_pixel[1] < 100  # the red ego box
    ahead = frame[row - 20, 32].astype(int)
    assert abs(ahead[0] - ahead[2]) < 30  # road (grey or marking), not grass


def test_render_rgb_array(make_env):
    env = make_env(render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.0, 0.5], np.float32))
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.shape[1] == 512


def test_infraction_weight_sets_the_terminal_reward(make_env):
    env = make_env(observation="kinematics", reward={"weights": {"infraction": -20.0}})
    lane = _straight_lane(env)
    reward, terminated, info = _drive(env, [1.0, 1.0], 200, {"spawn": {"lane": lane.id,
                                                                        "s": 10.0}})
    assert terminated and info["reason"] == "off_road" and reward == -20.0
    assert info["rewards"] == {"progress": 0.0, "live": 0.0, "infraction": 1.0, "red_light": 0.0,
                               "steer": 0.0, "collision": 0.0}


def test_config_and_keywords_merge_deeply(make_env):
    env = make_env(config={"observation": {"camera": {"width": 96}}}, observation="camera",
                   reward={"v_target": 6.0})
    assert env.config["observation"]["camera"]["width"] == 96
    assert env.observation_space.shape == (64, 96, 3)
    assert env.config["reward"]["v_target"] == 6.0


def test_public_api_for_drivers_and_tools(make_env):
    camera = make_env()
    camera.reset(seed=0)
    assert camera.vehicle_model.wheelbase == camera.config["ego"]["wheelbase"]
    obs, *_ = camera.step(np.array([0.0, 0.5], np.float32))
    assert camera.observation_type.last_frame is obs
    assert camera.observation_type.sense_range() == camera.config["observation"]["camera"][
        "fade_end"] + 10.0
    seconds = camera.time_parts()
    assert set(seconds) == {"sumo", "checks", "observe"} and not any(seconds.values())
    for _ in range(5):
        camera.step(np.array([0.0, 0.5], np.float32))
    assert all(value > 0 for value in seconds.values())
    kinematics = make_env(observation="kinematics")
    kinematics.reset(seed=0)
    kinematics.step(np.array([0.0, 0.5], np.float32))
    assert kinematics.observation_type.last_frame is None
    assert kinematics.observation_type.sense_range() == 0.0


def test_steering_change_limit_and_steering_term(make_env):
    env = make_env(observation="kinematics", ego={"max_steer_change": 0.15},
                   reward={"weights": {"steer": -0.1}})
    env.reset(seed=0)
    applied = []
    for command in (1.0, 1.0, -1.0, 0.0):
        _, _, _, _, info = env.step(np.array([command, 0.3], np.float32))
        applied.append(env.last_action[0])
        assert info["rewards"]["steer"] == pytest.approx(applied[-1] ** 2)
    assert applied == pytest.approx([0.15, 0.30, 0.15, 0.0])
    free = make_env(observation="kinematics")
    free.reset(seed=0)
    free.step(np.array([1.0, 0.3], np.float32))
    assert free.last_action[0] == 1.0
