"""The emergency-brake shield (urbandrive.agents.shield): it brakes a student that would
run a red light or rear-end a vehicle, reading only the student's own inputs."""

import numpy as np
import pytest

from tests.netgen import grid_net
from urbandrive.affordances import AFFORDANCES, RANGE, SCALE
from urbandrive.agents.shield import TRIGGER, BrakeShield, shielded
from urbandrive.cli import run_cli
from urbandrive.cli.evaluate import main as evaluate_main
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.errors import ConfigError

CONFIG = {"observation": {"type": "kinematics", "latent_extras": ["speed", "affordances"]}}


@pytest.fixture(scope="module")
def lights_net(tmp_path_factory):
    return grid_net(tmp_path_factory.mktemp("shield") / "lights.net.xml",
                    "--default.junctions.type", "traffic_light", length=120.0)


def _red_ahead(env: LaneFollowEnv, before: float) -> str:
    """Reset the ego ``before`` m ahead of a stop line and hold its light red; the
    lane's id."""
    stops = env.network.signal_stops
    index = next(i for i, lane in enumerate(stops.lanes)
                 if env.network.lanes[lane].length > before + 10.0)
    lane = env.network.lanes[stops.lanes[index]]
    env.reset(seed=0, options={"spawn": {"lane": lane.id, "s": lane.length - before}})
    tls = stops.tls[index]
    env.sim.set_signal_states(tls, "r" * len(env.sim.signal_states(tls)))
    return lane.id


def _drive(env: LaneFollowEnv, policy, steps: int) -> int:
    obs = env.observation_type.observe()
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        if terminated or truncated:
            break
    return env.red_lights


def test_the_shield_stops_a_full_throttle_driver_before_a_red_line(lights_net):
    """Real SUMO: a driver at full throttle runs the red light; shielded, it stops."""
    def full_throttle(_obs):
        return np.array([0.0, 1.0], np.float32)

    env = LaneFollowEnv({**CONFIG, "net": str(lights_net)})
    try:
        _red_ahead(env, 40.0)
        assert _drive(env, full_throttle, 150) >= 1
        lane = _red_ahead(env, 40.0)
        shield = BrakeShield.for_env_config({**CONFIG, "net": str(lights_net)})
        assert _drive(env, shielded(full_throttle, shield), 150) == 0
        assert env.lane.id == lane  # held before the line, still red
    finally:
        env.close()


def _observation(speed: float, **affordances: float) -> np.ndarray:
    """A kinematics observation with the speed and affordances extras."""
    values = dict.fromkeys(AFFORDANCES, 0.0)
    values.update(lead_gap=RANGE, stop_distance=RANGE)
    values.update(affordances)
    extras = np.array([values[name] for name in AFFORDANCES], np.float32) * SCALE
    return np.concatenate([[speed, 0.0, 0.0, 0.0], extras]).astype(np.float32)


def test_the_shield_brakes_for_a_stopped_car_only_when_the_student_would_not():
    shield = BrakeShield(affordances=4, full_brake=4.5)
    coast = np.array([0.1, 0.0], np.float32)
    late = _observation(7.0, lead_gap=8.0, lead_speed=-7.0)  # needs 4.1 m/s^2
    assert shield.needed(late)[0] > TRIGGER
    braked = shield.limit(late, coast)
    assert braked[0] == coast[0] and braked[1] == pytest.approx(-49.0 / 12.0 / 4.5, abs=1e-3)
    early = _observation(7.0, lead_gap=40.0, lead_speed=-7.0)  # needs 0.6 m/s^2
    assert np.array_equal(shield.limit(early, coast), coast)
    firmer = np.array([0.0, -1.0], np.float32)
    assert np.array_equal(shield.limit(late, firmer), firmer)  # never brakes less
    creeping = _observation(0.5, lead_gap=2.2, lead_speed=-0.5)  # inside the hold zone
    assert shield.limit(creeping, np.array([0.0, 0.2], np.float32))[1] <= -0.5
    green = _observation(7.0, stop_distance=8.0, signal_green=1.0)
    assert np.array_equal(shield.limit(green, coast), coast)


def test_the_shield_names_a_student_it_cannot_read(capsys):
    with pytest.raises(ConfigError, match="affordances"):
        BrakeShield.for_env_config({"observation": {"type": "camera"}})
    code = run_cli(evaluate_main, ["benchmark", "scripted", "--out", "/nonexistent/x",
                                   "--shield"])
    assert code != 0 and "scripted driver brakes itself" in capsys.readouterr().err


def test_brake_yield_also_stops_before_a_junction_that_is_not_clear():
    config = {**CONFIG, "route": {"points": 3}}
    plain = BrakeShield.for_env_config(config)
    yields = BrakeShield.for_env_config(config, "brake_yield")
    coast = np.array([0.0, 0.0], np.float32)
    busy = _observation(7.0, give_way=1.0, junction_distance=9.0)  # needs 3.1 m/s^2
    assert np.array_equal(plain.limit(busy, coast), coast)
    assert yields.limit(busy, coast)[1] < -0.6
    inside = _observation(7.0, give_way=1.0, junction_distance=0.0)  # already in it
    assert np.array_equal(yields.limit(inside, coast), coast)
    with pytest.raises(ConfigError, match="brake_yield"):
        BrakeShield.for_env_config(config, "swerve")


def test_brake_path_brakes_for_a_car_on_the_driving_line_that_is_not_the_lead():
    from urbandrive.affordances import PATH_SCALE

    config = {"observation": {"type": "kinematics",
                              "latent_extras": ["affordances", "path_obstacle"]},
              "route": {"enabled": True}}
    shield = BrakeShield.for_env_config(config, "brake_path")
    crossing = np.concatenate([_observation(7.0), np.array([8.0, -7.0]) * PATH_SCALE])
    coast = np.array([0.0, 0.0], np.float32)
    assert shield.limit(crossing, coast)[1] < -0.8  # no lead, a stopped car on the line
    assert np.array_equal(BrakeShield.for_env_config(config).limit(crossing, coast), coast)
    with pytest.raises(ConfigError, match="path_obstacle"):
        BrakeShield.for_env_config(CONFIG, "brake_path")


def test_brake_hold_keeps_a_standing_ego_behind_what_is_close_ahead():
    """brake_path lets a stopped ego creep (it no longer closes); brake_hold does not,
    and lets it go once the gap has opened."""
    from urbandrive.affordances import PATH_SCALE

    config = {"observation": {"type": "kinematics",
                              "latent_extras": ["affordances", "path_obstacle"]},
              "route": {"enabled": True}}
    path, hold = (BrakeShield.for_env_config(config, rules)
                  for rules in ("brake_path", "brake_hold"))
    go = np.array([0.0, 0.6], np.float32)
    for standing in (_observation(0.0, lead_gap=2.2, lead_speed=0.0),
                     np.concatenate([_observation(0.0), np.array([2.1, 0.2]) * PATH_SCALE])):
        if len(standing) == len(_observation(0.0)):
            standing = np.concatenate([standing, np.array([RANGE, 0.0]) * PATH_SCALE])
        assert np.array_equal(path.limit(standing, go), go)
        assert hold.limit(standing, go)[1] <= -0.5
    opened = np.concatenate([_observation(0.0, lead_gap=4.0, lead_speed=1.0),
                             np.array([RANGE, 0.0]) * PATH_SCALE])
    assert np.array_equal(hold.limit(opened, go), go)
