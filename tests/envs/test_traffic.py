"""Background traffic on real SUMO: density, reactions to the ego, collisions, red lights."""

import hashlib
import math

import gymnasium as gym
import numpy as np
import pytest

from tests.netgen import grid_net
from urbandrive.affordances import affordances
from urbandrive.config import ConfigError
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.sim.traffic import box_corners, overlapping, traffic_count

NO_STUCK = {"terminate_on": ["off_road", "wrong_way", "collision"]}
STRAIGHT = "A0A1_0"  # a 101 m straight lane of the grid town


def _spawn(lane=STRAIGHT, s=60.0):
    return {"spawn": {"lane": lane, "s": s}}


def test_density_holds_over_2000_steps():
    env = LaneFollowEnv(net="grid", observation="kinematics", traffic={"vehicles": 30})
    try:
        env.reset(seed=4)
        counts, moved = [], 0
        for step in range(2000):
            _, _, terminated, truncated, _ = env.step([0.0, 0.3])
            if step % 100 == 99:
                counts.append(env._sim.traffic_count())
            if terminated or truncated:
                env.reset()
        moved = env.traffic._serial  # vehicles ever added: arrivals were replaced
    finally:
        env.close()
    assert counts == [30] * len(counts)
    assert moved > 30


def test_auto_density_scales_with_the_town():
    from urbandrive.config import make_config
    from urbandrive.sim.network import load_network

    config = make_config({"traffic": {"vehicles": "auto", "density": 5.0}})
    grid, arterial = load_network("grid"), load_network("arterial")
    assert traffic_count(config, grid) == round(5.0 * grid.drivable_km)
    assert traffic_count(config, arterial) > traffic_count(config, grid)


def test_bad_traffic_config_is_refused():
    with pytest.raises(ConfigError, match="traffic.vehicles"):
        LaneFollowEnv(net="grid", traffic={"vehicles": -3})
    with pytest.raises(ConfigError, match="traffic.vehicles"):
        LaneFollowEnv(net="grid", traffic={"vehicles": "lots"})


def test_follower_brakes_for_the_stopped_ego():
    env = LaneFollowEnv(net="grid", observation="kinematics", termination=NO_STUCK)
    try:
        env.reset(seed=0, options=_spawn(s=70.0))
        env._sim.add_vehicle_at("follower", STRAIGHT, 10.0, 10.0)
        speeds, reasons = [], []
        for _ in range(100):
            _, _, terminated, _, info = env.step([0.0, -1.0])
            reasons.append(info["infraction"])
            if "follower" in env.nearby_ids:
                speeds.append(env._sim.vehicle_speed("follower"))
        assert not terminated
    finally:
        env.close()
    assert max(speeds) > 8.0  # it came at speed ...
    assert speeds[-1] < 0.1  # ... and stopped behind the ego
    assert "collision" not in reasons  # without touching it


def _drive_into_parked(env: LaneFollowEnv, spawn_s: float, parked_s: float, throttle: float,
                       steps: int) -> tuple[float, dict]:
    """Spawn the ego ``spawn_s`` [m] along STRAIGHT, park a car at ``parked_s`` [m] ahead
    on it, drive straight at ``throttle`` until the episode ends or ``steps`` pass, close
    the env; returns the last reward and info."""
    try:
        env.reset(seed=0, options=_spawn(s=spawn_s))
        env._sim.add_vehicle_at("parked", STRAIGHT, parked_s, 0.0, hold_speed=True)
        for _ in range(steps):
            _, reward, terminated, _, info = env.step([0.0, throttle])
            if terminated:
                break
    finally:
        env.close()
    return reward, info


@pytest.mark.parametrize("sumo_check", [True, False])
def test_driving_into_a_stopped_vehicle_is_a_collision(sumo_check):
    env = LaneFollowEnv(net="grid", observation="kinematics", termination=NO_STUCK,
                        sim={"collision_check": sumo_check}, ego={"initial_speed": 8.0})
    _, info = _drive_into_parked(env, spawn_s=20.0, parked_s=45.0, throttle=0.5, steps=60)
    assert info["reason"] == "collision"
    assert info["collision_with"] == "parked"


def test_footprint_overlap_geometry():
    ego = (0.0, 0.0, 0.0, 4.5, 1.8)
    boxes = np.array([[4.4, 0.0, 0.0, 0.0, 4.5, 1.8, 1.5],  # nose to tail, overlapping
                      [4.6, 0.0, 0.0, 0.0, 4.5, 1.8, 1.5],  # 10 cm gap
                      [0.0, 1.7, 0.0, 0.0, 4.5, 1.8, 1.5],  # side by side, overlapping
                      [4.0, 2.6, np.pi / 4, 0.0, 4.5, 1.8, 1.5]])  # rotated, 20 cm apart
    assert overlapping(ego, ["a", "b", "c", "d"], boxes) == ("a", "c")
    corners = box_corners(1.0, 2.0, np.pi / 2, 4.0, 2.0)
    assert np.allclose(sorted(map(tuple, corners.round(6))),
                       [(0.0, 0.0), (0.0, 4.0), (2.0, 0.0), (2.0, 4.0)])


def test_traffic_is_seen_in_camera_and_birdseye():
    env = LaneFollowEnv(net="grid", observation="camera")
    birdseye = LaneFollowEnv(net="grid", observation="birdseye")
    try:
        frames = {}
        for name, e in (("camera", env), ("birdseye", birdseye)):
            e.reset(seed=0, options=_spawn(s=20.0))
            empty, *_ = e.step([0.0, -1.0])
            e._sim.add_vehicle_at("parked", STRAIGHT, 40.0, 0.0, hold_speed=True)
            with_car, *_ = e.step([0.0, -1.0])
            frames[name] = (empty, with_car, e.nearby_ids)
    finally:
        env.close()
        birdseye.close()
    for empty, with_car, ids in frames.values():
        assert ids == ("parked",)
        changed = np.abs(empty.astype(int) - with_car.astype(int)).sum(axis=2) > 30
        assert changed.sum() > 20


def test_traffic_mask_marks_the_pixels_a_vehicle_drew():
    """The mask a dataset records for a VAE loss is the car's pixels: none without one,
    and exactly the pixels where the frame differs from the road-only view with one."""
    env = LaneFollowEnv(net="grid", observation="camera")
    try:
        env.reset(seed=0, options=_spawn(s=20.0))
        empty, *_ = env.step([0.0, -1.0])
        assert not env.observation_type.traffic_mask().any()
        env._sim.add_vehicle_at("parked", STRAIGHT, 40.0, 0.0, hold_speed=True)
        with_car, *_ = env.step([0.0, -1.0])
        mask = env.observation_type.traffic_mask()
    finally:
        env.close()
    changed = (empty != with_car).any(axis=2)
    assert mask.shape == with_car.shape[:2] and mask.sum() > 20
    assert mask.sum() <= changed.sum() + 4  # the car's pixels, not the road moving by
    assert changed[mask].mean() > 0.9


def test_same_seed_same_traffic_trajectory():
    def run() -> str:
        env = LaneFollowEnv(net="grid", observation="kinematics", traffic={"vehicles": 20})
        digest = hashlib.sha256()
        try:
            obs, _ = env.reset(seed=11)
            for _ in range(300):
                obs, reward, terminated, truncated, _ = env.step([0.05, 0.4])
                digest.update(obs.tobytes() + np.float64(reward).tobytes())
                digest.update(env.nearby.round(6).tobytes())
                if terminated or truncated:
                    env.reset()
        finally:
            env.close()
        return digest.hexdigest()

    assert run() == run()


def test_traffic_env_id_has_traffic():
    env = gym.make("urbandrive/LaneFollowTraffic-v0", net="grid", observation="kinematics")
    try:
        env.reset(seed=0)
        for _ in range(20):
            env.step([0.0, 0.2])
        assert env.unwrapped.traffic.count == round(5.0 * env.unwrapped.network.drivable_km)
        assert env.unwrapped._sim.traffic_count() == env.unwrapped.traffic.count
    finally:
        env.close()


@pytest.fixture(scope="module")
def tls_net(tmp_path_factory):
    return grid_net(tmp_path_factory.mktemp("tls") / "tls.net.xml",
                    "--default-junction-type", "traffic_light", length=150.0)


def _drive_through_on(env, want_red: bool) -> dict:
    """Wait at the stop line of A1B1_0 (heading east to B1) until the light is red (or
    green), then drive through; return the info of the step that entered the junction."""
    lane_id = "A1B1_0"
    lane = env.network.lanes[lane_id]
    env.reset(seed=0, options=_spawn(lane=lane_id, s=lane.length - 4.0))
    move = next(m for m in env.network.outgoing[lane_id] if m.direction == "s")
    for _ in range(1000):
        state = env._sim.signal_state(move.tls, move.tls_index)
        if (state == "r") == want_red and (want_red or state in "gG"):
            break
        env.step([0.0, -1.0])
    for _ in range(40):
        _, _, terminated, _, info = env.step([0.0, 1.0])
        if info["red_light"] or env.lane.internal or terminated:
            return info
    raise AssertionError("the ego never entered the junction")


def test_red_light_pass_is_counted_not_penalised(tls_net):
    env = LaneFollowEnv(net=str(tls_net), observation="kinematics", termination=NO_STUCK)
    try:
        assert env.network.has_traffic_lights
        info = _drive_through_on(env, want_red=True)
        assert info["red_light"] and info["red_lights"] == 1
        assert info["infraction"] == "red_light" and "reason" not in info
        info = _drive_through_on(env, want_red=False)
        assert not info["red_light"] and info["red_lights"] == 0
    finally:
        env.close()


def test_red_light_can_end_the_episode(tls_net):
    env = LaneFollowEnv(net=str(tls_net), observation="kinematics",
                        termination={"terminate_on": ["off_road", "red_light"]},
                        reward={"weights": {"red_light": -5.0}})
    try:
        info = _drive_through_on(env, want_red=True)
    finally:
        env.close()
    assert info["reason"] == "red_light"


def test_cli_traffic_flags(tmp_path, capsys):
    from urbandrive.cli.evaluate import main as evaluate_main
    from urbandrive.cli.train import agent_parser

    out = tmp_path / "eval.json"
    assert evaluate_main(["--driver", "scripted", "--net", "grid", "--episodes", "1",
                          "--traffic", "10", "--out", str(out)]) == 0
    import json

    summary = json.loads(out.read_text())["scripted"]["grid"]["summary"]
    assert "red_light" in summary["infraction_counts"]
    args = agent_parser().parse_args(["--traffic", "auto"])
    assert args.traffic == "auto"
    with pytest.raises(SystemExit):
        agent_parser().parse_args(["--traffic", "-2"])
    capsys.readouterr()


def test_scripted_driver_stops_behind_a_parked_car():
    from urbandrive.drivers import ScriptedDriver

    env = LaneFollowEnv(net="grid", observation="kinematics", termination=NO_STUCK)
    try:
        env.reset(seed=0, options=_spawn(s=10.0))
        env._sim.add_vehicle_at("parked", STRAIGHT, 70.0, 0.0, hold_speed=True)
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        for _ in range(250):
            _, _, terminated, _, info = env.step(driver.act())
            assert not terminated, info["reason"]
        parked = env.nearby[env.nearby_ids.index("parked")]
        centres = float(np.hypot(parked[0] - env.ego.x, parked[1] - env.ego.y))
        gap = centres - 0.5 * (parked[4] + env.limits.length)  # bumper to bumper [m]
    finally:
        env.close()
    assert abs(env.ego.speed) < 0.3 and 1.0 < gap < 6.0


def _yield_scene(network):
    """A straight move that gives way, with a straight link it gives way to: (the ego's
    lane, the other's link)."""
    for lane_id, moves in sorted(network.outgoing.items()):
        if network.lanes[lane_id].length < 60.0:
            continue
        for move in moves:
            links = network.junction_links[move.junction]
            for index in move.yields_to:
                link = links.get(index)
                if move.direction == "s" and link is not None and link.via_lanes and \
                        network.lanes[link.from_lane].length > 60.0:
                    other = next(m for m in network.outgoing[link.from_lane]
                                 if m.link_index == index)
                    if other.direction == "s":
                        return lane_id, link, other
    raise AssertionError("no junction where a straight move gives way to another")


def test_right_of_way_is_sumos():
    """Each move gives way exactly when SUMO's own link says it has no priority."""
    import libsumo

    from urbandrive.sim.network import load_network, resolve_net_path

    network = load_network("grid")
    libsumo.start(["sumo", "-n", str(resolve_net_path("grid")), "--no-step-log"])
    try:
        for lane_id, moves in network.outgoing.items():
            priority = {link[0]: link[1] for link in libsumo.lane.getLinks(lane_id)}
            for move in moves:
                assert priority[move.to_lane] == (not move.yields_to), (lane_id, move)
                assert set(move.yields_to) <= set(move.foes)
    finally:
        libsumo.close()
    assert any(move.yields_to for moves in network.outgoing.values() for move in moves)


def test_scripted_driver_gives_way_at_a_junction():
    """A car on the link the ego's move gives way to crosses first: the ego waits before
    its stop line (which is not being stuck) and enters only once the car has left."""
    from urbandrive.drivers import ScriptedDriver

    env = LaneFollowEnv(net="grid", observation="kinematics")
    try:
        lane_id, link, other = _yield_scene(env.network)
        lane = env.network.lanes[lane_id]
        env.reset(seed=0, options=_spawn(lane_id, lane.length - 22.0))
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        move = next(m for m in env.network.outgoing[lane_id] if m.direction == "s")
        driver._moves[0] = (lane.edge_id, move)  # the straight move (the path beyond is unused)
        crossing = env.network.lanes[link.from_lane]
        onward = env.network.lanes[other.to_lane].edge_id
        env._sim.add_vehicle_at("crossing", link.from_lane, crossing.sumo_length - 45.0,
                                10.0, onward=(onward,))
        seen_inside, left_at, entered_at, waited, give_way = False, None, None, 0, 0
        for step in range(300):
            _, _, terminated, truncated, info = env.step(driver.act())
            assert not (terminated or truncated), info["reason"]
            give_way += affordances(env)["give_way"] == 1.0
            lanes = dict(zip(env.nearby_ids, env.nearby_lanes, strict=True))
            inside = "crossing" in lanes and lanes["crossing"][0] in link.via_lanes
            seen_inside |= inside
            if seen_inside and not inside and left_at is None:
                left_at = step
            waited += abs(env.ego.speed) < 0.28
            if env.lane is not None and env.lane.internal and entered_at is None:
                entered_at = step
                break
    finally:
        env.close()
    assert seen_inside and left_at is not None and entered_at is not None
    assert entered_at >= left_at and waited > 0 and give_way > 0


def _minor_car_speed(in_sumo: bool) -> float:
    """The ego drives its route straight over a junction where its move has priority; a
    car on a link that gives way to it arrives at about the same time. Returns the car's
    lowest speed [m/s] before it entered the junction."""
    from urbandrive.drivers import ScriptedDriver

    env = LaneFollowEnv(net="grid", observation="kinematics",
                        route={"enabled": True, "in_sumo": in_sumo})
    try:
        minor_lane, link, priority_move = _yield_scene(env.network)
        lane = env.network.lanes[link.from_lane]
        onward = env.network.lanes[priority_move.to_lane].edge_id
        for seed in range(40):  # a start whose route goes straight on
            env.reset(seed=seed, options=_spawn(link.from_lane, lane.length - 45.0))
            if env.route.step(0).to_edge == onward:
                break
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        move = next(m for m in env.network.outgoing[minor_lane] if m.direction == "s")
        env._sim.add_vehicle_at("minor", minor_lane, env.network.lanes[minor_lane].sumo_length
                                - 35.0, 10.0, onward=(env.network.lanes[move.to_lane].edge_id,))
        lowest, entered_at, left_at = math.inf, None, None
        for step in range(200):  # 20 s
            _, _, terminated, _, info = env.step(driver.act())
            assert not terminated, info["reason"]
            lanes = dict(zip(env.nearby_ids, env.nearby_lanes, strict=True))
            if entered_at is None and "minor" in lanes:
                lowest = min(lowest, env._sim.vehicle_speed("minor"))
                entered_at = step if lanes["minor"][0] in move.via_lanes else None
            if left_at is None and env.lane.edge_id == onward:
                left_at = step
    finally:
        env.close()
    assert env.route.step(0).to_edge == onward and entered_at is not None and left_at
    return lowest


def test_sumo_traffic_gives_way_to_the_ego_once_sumo_holds_its_route():
    """route.in_sumo: SUMO registers the ego's approach, so a car on a link that gives
    way to the ego's move stops for it; unaware of the route, it drives on at speed."""
    assert _minor_car_speed(in_sumo=True) < 0.5
    assert _minor_car_speed(in_sumo=False) > 5.0


def test_waiting_in_a_queue_is_not_stuck_until_the_wait_timeout():
    from urbandrive.drivers import ScriptedDriver

    env = LaneFollowEnv(net="grid", observation="kinematics",
                        termination={"wait_timeout": 12.0})
    try:
        env.reset(seed=0, options=_spawn(s=10.0))
        env._sim.add_vehicle_at("parked", STRAIGHT, 60.0, 0.0, hold_speed=True)
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        steps = 0
        for steps in range(1, 401):  # noqa: B007 - the count is the result
            _, _, terminated, _, info = env.step(driver.act())
            if terminated:
                break
    finally:
        env.close()
    assert info["reason"] == "stuck"
    assert 150 < steps < 260, steps  # about 8 s to reach the queue, then 12 s of waiting


def test_a_traffic_mix_draws_a_density_per_episode_and_trims_to_it():
    env = LaneFollowEnv(net="grid", observation="kinematics",
                        traffic={"mix": [0.0, 5.0, 15.0]})
    try:
        km = env.network.drivable_km
        env.reset(seed=3)
        counts = []
        for _ in range(12):
            counts.append((env.traffic.count, env._sim.traffic_count()))
            env.reset()
        env.reset(seed=3)
        again = env.traffic.count
    finally:
        env.close()
    assert {c for c, _ in counts} == {0, round(5.0 * km), round(15.0 * km)}
    # trimmed down, or topped up (less the few removed from the ego's spawn)
    assert all(want - 5 <= live <= want for want, live in counts), counts
    assert any(want == 0 and previous > 0 for (want, _), (previous, _)
               in zip(counts[1:], counts, strict=False))  # a dense episode was trimmed
    assert again == counts[0][0]  # the same seed draws the same density


def test_a_bad_traffic_mix_is_refused():
    with pytest.raises(ConfigError, match="traffic.mix"):
        LaneFollowEnv(net="grid", traffic={"mix": [5, "dense"]})


def test_the_collision_term_rewards_the_crash_step():
    env = LaneFollowEnv(net="grid", observation="kinematics",
                        reward={"weights": {"collision": -50.0}})
    reward, info = _drive_into_parked(env, spawn_s=10.0, parked_s=30.0, throttle=1.0,
                                      steps=200)
    assert info["reason"] == "collision" and info["rewards"]["collision"] == 1.0
    assert reward == -50.0


def test_traffic_keeps_to_a_region_around_the_ego_on_a_net_larger_than_its_radius():
    """traffic.radius: trips start and end within it of the spawn and the density counts
    only that region; a reset that moves the region empties the old one. The default
    radius (2 km) covers every bundled town, so their traffic is the whole net's."""
    import libsumo

    from urbandrive.config import make_config

    whole = make_config({"traffic": {"vehicles": "auto", "radius": 0.0}})
    env = LaneFollowEnv(net="arterial", observation="kinematics",
                        traffic={"vehicles": "auto", "radius": 400.0})
    try:
        all_count = traffic_count(whole, env.network)
        spawns = []
        for seed in (1, 2, 3, 4):
            env.reset(seed=seed)
            for _ in range(3):
                env.step(np.array([0.0, 0.0], np.float32))
            spawn = np.array([env.ego.x, env.ego.y])
            spawns.append(spawn)
            assert 0 < env.traffic.count < all_count
            far = [np.hypot(*(np.array(libsumo.vehicle.getPosition(v)) - spawn))
                   for v in libsumo.vehicle.getIDList() if v.startswith("traffic.")]
            # departed on region edges (centres within 400 m), a few metres driven since
            assert far and max(far) < 400.0 + 150.0, max(far)
        assert max(np.hypot(*(a - b)) for a in spawns for b in spawns) > 400.0  # it moved
    finally:
        env.close()
    env = LaneFollowEnv(net="arterial", observation="kinematics", traffic={"vehicles": "auto"})
    try:
        env.reset(seed=1)
        assert env.traffic.count == all_count  # the default radius: the whole net
    finally:
        env.close()
