"""Routes the agent can see (urbandrive.route): planned at reset, followed by the
scripted driver, told as a command and junction exits, off_route when left."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import urbandrive  # noqa: F401  (registers the ids)
from urbandrive.agents.evaluation import evaluate_scripted
from urbandrive.drivers import DriverOptions, ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.errors import ConfigError
from urbandrive.metrics import summarize
from urbandrive.route import COMMANDS

ROUTE = {"route": {"enabled": True}}


def _drive(env, driver, steps=1000):
    infos = []
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(driver.act())
        infos.append(info)
        if terminated or truncated:
            break
    return infos


@pytest.mark.parametrize("net", ["grid", "lights", "organic"])
def test_the_scripted_driver_follows_the_route_through_its_junctions(net):
    env = gym.make("urbandrive/RouteFollow-v0", net=net, observation="kinematics")
    try:
        _, info = env.reset(seed=3)
        assert info["route"]["command"] in COMMANDS and len(info["route"]["points"]) == 3
        driver = ScriptedDriver(env.unwrapped, np.random.default_rng(0))
        driver.reset()
        unwrapped, told = env.unwrapped, []  # does SUMO hold the route ahead (in_sumo)?
        infos = []
        for _ in range(1000):
            _, _, terminated, truncated, info = env.step(driver.act())
            infos.append(info)
            if not unwrapped.lane.internal and unwrapped.lane.edge_id == unwrapped.route.edge:
                told.append(unwrapped._sim.ego_route() == tuple(unwrapped.route.edges_ahead()))
            if terminated or truncated:
                break
        route = unwrapped.route
        assert infos[-1]["reason"] in ("time_limit", "arrived") and infos[-1]["success"]
        assert route.passed >= 2  # it drove through junctions, each the route's
        assert len(told) > 100 and all(told)
        completions = [i["route"]["completion"] for i in infos]
        assert completions == sorted(completions) and completions[-1] > 0.5
    finally:
        env.close()


def test_the_same_seed_plans_the_same_route_and_points_come_in_the_ego_frame():
    routes = []
    for _ in range(2):
        env = LaneFollowEnv(net="grid", observation="kinematics",
                            route={"enabled": True, "point_noise": 2.0})
        _, info = env.reset(seed=11)
        routes.append([(s.edge, s.to_edge, s.command, s.exit_point)
                       for s in (env.route.step(i) for i in range(6))])
        forward, left = info["route"]["points"][0]
        x, y = env.route.step(0).exit_point
        assert math.isclose(math.hypot(forward, left), math.hypot(x - env.ego.x, y - env.ego.y))
        env.close()
    assert routes[0] == routes[1]


def test_leaving_the_route_is_off_route_and_ends_the_episode_by_default():
    ends = []
    for terminate_on in (None, ["off_road", "wrong_way", "collision", "stuck"]):
        config = {**ROUTE, "termination": {"terminate_on": terminate_on}} if terminate_on \
            else ROUTE
        env = LaneFollowEnv(net="grid", observation="kinematics", **config)
        driver = ScriptedDriver(env, np.random.default_rng(5), DriverOptions(follow_route=False))
        reasons, off_route = [], 0
        for seed in range(6):
            env.reset(seed=seed)
            driver.reset()
            infos = _drive(env, driver)
            off_route += sum(i["infraction"] == "off_route" for i in infos)
            reasons.append(infos[-1]["reason"])
        env.close()
        ends.append((reasons, off_route))
    (ended, counted), (kept, counted_kept) = ends
    assert "off_route" in ended and counted == ended.count("off_route")
    assert "off_route" not in kept and counted_kept > 0  # counted, the route planned again


def test_route_extras_join_the_latent_and_need_a_route(checkpoint):
    observation = {"type": "latent", "vae": str(checkpoint),
                   "latent_extras": ["speed", "command", "route_points"]}
    env = LaneFollowEnv(net="grid", observation=observation, route={"enabled": True,
                                                                    "points": 2})
    try:
        obs, info = env.reset(seed=0)
        latent = env.observation_type.encoder.latent_dim
        assert obs.shape == (latent + 1 + len(COMMANDS) + 4,)
        command = obs[latent + 1:latent + 1 + len(COMMANDS)]
        assert command.sum() == 1 and COMMANDS[int(command.argmax())] == info["route"]["command"]
        scale = env.config["route"]["point_scale"]
        assert np.allclose(obs[-4:], np.ravel(info["route"]["points"]) / scale, atol=1e-5)
    finally:
        env.close()
    with pytest.raises(ConfigError, match="route.enabled"):
        LaneFollowEnv(net="grid", observation=observation)


def test_the_paper_task_has_no_route_and_the_benchmark_reports_completion():
    env = LaneFollowEnv(net="grid", observation="kinematics")
    try:
        _, info = env.reset(seed=0)
        assert env.route is None and "route" not in info
    finally:
        env.close()
    summary = summarize(evaluate_scripted("grid", 2, 0, ROUTE))
    assert summary["success_rate"] == 1.0 and summary["route_completion_mean"] > 0.5
    assert "route_completion_mean" not in summarize(evaluate_scripted("grid", 1, 0))


def test_a_roundabouts_short_edges_do_not_lose_the_route():
    """SUMO reports no step on a ring edge a few metres long: the route still follows
    the ego there (it matches the next junctions), and its length counts the ring."""
    env = LaneFollowEnv(net="procedural_2000", observation="kinematics", **ROUTE)
    driver = ScriptedDriver(env)
    try:
        for seed in (1001, 1005):  # episodes through a roundabout of this town
            env.reset(seed=seed)
            driver.reset()
            infos = _drive(env, driver)
            assert infos[-1]["reason"] == "time_limit", infos[-1]["reason"]
            assert infos[-1]["route"]["completion"] == 1.0
    finally:
        env.close()


def test_in_a_roundabout_the_route_path_goes_on_and_the_lane_is_where_the_ego_is():
    """A procedural roundabout's ring edges are 0.2 m long, so SUMO reports the ego on
    its junction lanes only: the path ahead still runs past the next ring piece, and
    the env does not hold the ego on a junction lane whose end it has passed."""
    env = LaneFollowEnv(net="procedural_2000", observation="kinematics", **ROUTE)
    driver = ScriptedDriver(env)
    ring_steps = 0
    try:
        for seed in (1001, 1005):
            env.reset(seed=seed)
            driver.reset()
            for _ in range(1000):
                _, _, terminated, truncated, _ = env.step(driver.act())
                lane = env.lane
                assert lane.project(env.ego.x, env.ego.y)[1] < 2.5, lane.id
                if lane.id.startswith(":rb"):
                    ring_steps += 1
                    path = env.route_path()  # 18 and 26 m along it: not cut short
                    assert np.hypot(*(path[-1] - path[-2])) > 2.0, (lane.id, path)
                if terminated or truncated:
                    break
    finally:
        env.close()
    assert ring_steps > 50


def test_a_route_round_a_ring_is_not_taken_for_a_skipped_lap():
    """A route may meet a ring's edges twice within a few junctions (once round the
    roundabout and on): the junction lane of its next move is not read as the ego
    having skipped a lap, so the scripted driver stays on its route."""
    env = LaneFollowEnv(net="procedural_2000", observation="kinematics", **ROUTE)
    driver = ScriptedDriver(env)
    try:
        for seed in (1015, 1018, 1031):  # routes with a ring edge twice in 5 steps
            env.reset(seed=seed)
            edges = [step.to_edge for step in env.route.steps]
            assert any(e in edges[i + 1:i + 5] for i, e in enumerate(edges))
            driver.reset()
            infos = _drive(env, driver)
            assert all(i["infraction"] != "off_route" for i in infos), seed
    finally:
        env.close()


def test_leaving_a_roundabout_early_is_off_route():
    """A driver that takes its own exits leaves the route there, though SUMO never
    reported it on the ring piece it left from: the route knows where the ego is."""
    env = LaneFollowEnv(net="procedural_2000", observation="kinematics", **ROUTE)
    driver = ScriptedDriver(env, np.random.default_rng(2), DriverOptions(follow_route=False))
    reasons = []
    try:
        for seed in range(1000, 1012):
            env.reset(seed=seed)
            driver.reset()
            for _ in range(1000):
                _, _, terminated, truncated, info = env.step(driver.act())
                lane = env.lane
                if not (terminated or truncated) and not lane.internal:
                    assert lane.edge_id == env.route.edge, (lane.id, env.route.edge)
                if terminated or truncated:
                    reasons.append(info["reason"])
                    break
    finally:
        env.close()
    assert "off_route" in reasons


def test_a_driver_reset_mid_episode_goes_on_along_the_route():
    """DAgger re-plans the expert where the student left its path: it picks the route up
    at the junction the ego has reached."""
    env = LaneFollowEnv(net="grid", observation="kinematics", **ROUTE)
    driver = ScriptedDriver(env, np.random.default_rng(1))
    try:
        env.reset(seed=4)
        driver.reset()
        infos = _drive(env, driver, 400)
        while env.lane.internal:
            infos += _drive(env, driver, 1)
        passed = env.route.passed
        driver.reset()
        infos += _drive(env, driver, 1000 - len(infos))
        assert infos[-1]["reason"] == "time_limit" and env.route.passed > passed
    finally:
        env.close()


def test_the_privileged_route_path_lies_ahead_along_the_route():
    """route_path: the route's lane centre line 4-26 m ahead; each point no farther from
    the ego than its distance along the path (a chord), and in the observation."""
    from urbandrive.route import PATH_DISTANCES

    observation = {"type": "kinematics", "latent_extras": ["route_path"]}
    env = LaneFollowEnv(net="organic", observation=observation, **ROUTE)
    driver = ScriptedDriver(env, np.random.default_rng(2))
    try:
        obs, _ = env.reset(seed=2)
        driver.reset()
        for _ in range(400):
            path = env.route_path()
            chords = np.hypot(path[:, 0], path[:, 1])
            assert (chords <= np.array(PATH_DISTANCES) + 2.5).all()  # lane_s is ~2 m ahead
            assert (path[:, 0] > -2.0).all()  # ahead of the ego
            assert np.allclose(obs[-len(path) * 2:], (path / 5.0).ravel(), atol=1e-4)
            obs, _, terminated, truncated, _ = env.step(driver.act())
            if terminated or truncated:
                break
    finally:
        env.close()


def test_the_near_route_path_starts_a_metre_ahead():
    from urbandrive.route import NEAR_PATH_DISTANCES

    observation = {"type": "kinematics", "latent_extras": ["route_path_near"]}
    env = LaneFollowEnv(net="grid", observation=observation, **ROUTE)
    try:
        obs, _ = env.reset(seed=1)
        near = env.route_path(distances=NEAR_PATH_DISTANCES)
        assert obs.shape == (4 + 2 * len(NEAR_PATH_DISTANCES),)
        assert np.allclose(obs[4:], (near / 5.0).ravel(), atol=1e-4)
        steps = np.hypot(*np.diff(near, axis=0).T)  # consecutive points along a straight
        assert np.allclose(steps, np.diff(NEAR_PATH_DISTANCES), atol=0.05)
    finally:
        env.close()


def test_the_pursuit_point_is_the_route_path_where_the_driver_aims():
    """route_pursuit: the route's path at the scripted driver's pure-pursuit lookahead for
    the ego's speed (from the rear axle), over route.path_scale."""
    from urbandrive.route import pursuit_lookahead

    observation = {"type": "kinematics", "latent_extras": ["route_pursuit"]}
    env = LaneFollowEnv(net="curvy", observation=observation, **ROUTE)
    driver = ScriptedDriver(env, np.random.default_rng(0))
    try:
        obs, _ = env.reset(seed=4)
        driver.reset()
        for _ in range(200):
            obs, _, terminated, truncated, _ = env.step(driver.act())
            ahead = pursuit_lookahead(env.ego.speed) - 0.5 * env.vehicle_model.wheelbase
            point = env.route_path(distances=(ahead,))[0]
            assert np.allclose(obs[4:6], point / 5.0, atol=1e-5)
            assert 0.0 < point[0] <= 10.0  # ahead of the ego, within the longest lookahead
            if terminated or truncated:
                break
        assert pursuit_lookahead(0.0) == 2.0 and pursuit_lookahead(30.0) == 10.0
    finally:
        env.close()


def _pursuit_error(net: str, path_line: str, steps: int = 500) -> float:
    """RMS gap between the scripted driver's steering and pure pursuit on the route
    path's point where it aims, over one episode (scripts/path_label_check.py)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
    from path_label_check import check

    return check(net, path_line, episodes=1, steps=steps)["steer_rmse"]


def test_the_driving_line_shows_the_path_the_scripted_driver_steers_by():
    """On a procedural town's junctions (lanes entered front first, tight bends), the
    steering the driving line implies is closer to the driver's label than the centre
    line's, and close to it."""
    driving = _pursuit_error("procedural_1000", "driving")
    centre = _pursuit_error("procedural_1000", "centre")
    assert driving < 0.06 < centre, (driving, centre)


def test_a_negative_lane_position_extends_the_lane_backwards_and_a_lane_change_is_found():
    from urbandrive.route import _before_start, blend_position, lane_change_points

    env = LaneFollowEnv(net="arterial", observation="kinematics", **ROUTE)
    try:
        env.reset(seed=0)
        network = env.network
        lane = network.lanes[network.spawn_lanes[0]]
        x, y, heading = lane.pose_at(0.0)
        back = _before_start(lane, -2.0)
        assert np.allclose(back, (x - 2 * math.cos(heading), y - 2 * math.sin(heading)))
        lane, target = next(
            (network.lanes[ids[0]], network.lanes[ids[1]])
            for ids in network.edge_lanes.values() if len(ids) > 1
            and not network.lanes[ids[0]].internal and network.lanes[ids[0]].length > 30)
        s = lane.length - 5.0  # [m] well into the lane change's easing
        px, py = lane_change_points(lane, target, np.array([s]))[0]
        assert abs(blend_position(lane, target, px, py, s - 6.0) - s) <= 0.25
    finally:
        env.close()


def test_an_unknown_path_line_is_a_config_error():
    with pytest.raises(ConfigError, match="path_line"):
        LaneFollowEnv(net="grid", route={"enabled": True, "path_line": "middle"})


def test_overlapping_junction_lanes_keep_the_ego_on_its_route_in_sumo():
    """Replayed actions drive the ego through a junction of procedural_16 where another
    move's lane overlaps its own. Unhinted, SUMO mapped the ego onto that lane, gave it
    that move's route, and crashed (segfault) in its next step. With the env's lane as
    the hint, the ego stays on its lane and drives on."""
    import json
    from pathlib import Path

    record = json.loads((Path(__file__).parents[1] / "fixtures/junction_remap_actions.json")
                        .read_text())
    env = LaneFollowEnv(net=record["net"], observation="kinematics", **ROUTE)
    try:
        env.reset(seed=record["seed"])
        lanes = []
        for action in record["actions"]:
            env.step(np.array(action, np.float32))
            lanes.append(env.lane.id)
        *_, info = env.step(np.array(record["actions"][-1], np.float32))
        assert ":D5_6_0" not in lanes[-5:]  # the other move's lane
        assert lanes[-2] == ":D5_3_0" and env.lane.id in (":D5_3_0", "D5D6_0")
    finally:
        env.close()
