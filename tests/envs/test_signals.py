"""Traffic lights you can see: each signal-controlled stop line has a post whose lamp
shows the lane's state from SUMO, where the camera model projects it, and the bird's-eye
view colours the stop line by that state."""

import numpy as np
import pytest

from tests.netgen import grid_net
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.render.signals import (
    HEAD_BASE,
    HEAD_SIZE,
    HEAD_STEP,
    LAMP,
    SIGNAL_GREEN,
    SIGNAL_RED,
)

CAMERA = {"width": 256, "height": 256, "fade_start": 60.0, "fade_end": 90.0}


@pytest.fixture(scope="module")
def lights_net(tmp_path_factory):
    """A 3 x 3 grid whose junctions netgenerate gives traffic lights."""
    return grid_net(tmp_path_factory.mktemp("tls") / "lights.net.xml",
                    "--default.junctions.type", "traffic_light",
                    length=120.0)


def _facing_a_stop_line(env: LaneFollowEnv, before: float = 18.0) -> int:
    """Reset the ego onto a signal-controlled lane, ``before`` metres ahead of its stop
    line; returns the stop's index."""
    stops = env.network.signal_stops
    assert stops.lanes, "the test net has no traffic lights"
    index = next(i for i, lane in enumerate(stops.lanes)
                 if env.network.lanes[lane].length > before + 10.0)
    lane = env.network.lanes[stops.lanes[index]]
    env.reset(seed=0, options={"spawn": {"lane": lane.id, "s": lane.length - before}})
    return index


def _hold(env: LaneFollowEnv, index: int, state: str) -> None:
    """Hold the stop's light at ``state`` on every link, then step once (standing)."""
    tls = env.network.signal_stops.tls[index]
    links = len(env.sim.signal_states(tls))
    env.sim.set_signal_states(tls, state * links)
    env.step(np.array([0.0, -1.0], np.float32))


def _lamp_pixel(env: LaneFollowEnv, index: int) -> tuple[int, int]:
    x, y, _, level, _ = env.network.signal_stops.poles[index]
    centre = np.array([[x, y, HEAD_BASE + level * HEAD_STEP + HEAD_SIZE[2] / 2]])
    camera = env.observation_type.camera
    ego = env.ego
    col, row = camera.project(ego.x, ego.y, ego.yaw, centre)[0]
    assert 0 <= col < CAMERA["width"] and 0 <= row < CAMERA["height"]
    return int(round(row)), int(round(col))


def test_the_lamp_shows_the_phase_where_the_camera_projects_it(lights_net):
    env = LaneFollowEnv(net=str(lights_net), observation={"type": "camera", "camera": CAMERA})
    try:
        index = _facing_a_stop_line(env)
        colours = {}
        for state, name in (("r", "red"), ("G", "green"), ("y", "yellow")):
            _hold(env, index, state)
            row, col = _lamp_pixel(env, index)
            frame = env.observation_type.last_frame
            colours[name] = frame[row - 1:row + 2, col - 1:col + 2].reshape(-1, 3).mean(axis=0)
    finally:
        env.close()
    red, green, yellow = colours["red"], colours["green"], colours["yellow"]
    assert red[0] > 150 and red[1] < 90, red
    assert green[1] > 150 and green[0] < 120, green
    assert yellow[0] > 150 and yellow[1] > 120 and yellow[2] < 100, yellow


def test_the_birdseye_stop_line_takes_the_state_colour(lights_net):
    env = LaneFollowEnv(net=str(lights_net), observation={
        "type": "birdseye", "birdseye": {"width": 128, "height": 128, "m_per_px": 0.25}})
    try:
        index = _facing_a_stop_line(env, before=8.0)
        x1, y1, x2, y2 = env.network.signal_stops.lines[index]
        ego = env.ego
        view = env.observation_type.view
        to_view = np.linalg.inv(view.view_to_world(ego.x, ego.y, ego.yaw))
        col, row, _ = to_view @ ((x1 + x2) / 2, (y1 + y2) / 2, 1.0)
        seen = {}
        for state, code in (("r", SIGNAL_RED), ("G", SIGNAL_GREEN)):
            _hold(env, index, state)
            image = env.observation_type.observe()
            seen[code] = image[int(round(row)), int(round(col))].astype(int)
    finally:
        env.close()
    for code, pixel in seen.items():
        assert np.abs(pixel - np.array(LAMP[code])).max() < 40, (code, pixel)


def test_a_net_without_lights_has_no_signals(make_env):
    env = make_env()
    env.reset(seed=0)
    assert not env.network.signal_stops.lanes and not len(env.signals_near(100.0))


def test_the_scripted_driver_stops_at_red_waits_and_goes_on_green(lights_net):
    from urbandrive.drivers import ScriptedDriver

    env = LaneFollowEnv(net=str(lights_net), observation="kinematics")
    try:
        index = _facing_a_stop_line(env, before=45.0)
        lane = env.network.lanes[env.network.signal_stops.lanes[index]]
        tls = env.network.signal_stops.tls[index]
        links = len(env.sim.signal_states(tls))
        env.sim.set_signal_states(tls, "r" * links)
        driver = ScriptedDriver(env)
        driver.reset()
        for _ in range(200):  # 20 s at red: longer than the 5 s stuck timeout
            _, _, terminated, truncated, info = env.step(driver.act())
            assert not (terminated or truncated), info.get("reason")
        assert env.lane.id == lane.id and env.ego.speed < 0.3
        front = env.lane_s + env.limits.length / 2
        assert lane.length - 4.0 < front <= lane.length, (front, lane.length)
        assert env.red_lights == 0
        env.sim.set_signal_states(tls, "G" * links)
        for _ in range(80):
            _, _, terminated, truncated, info = env.step(driver.act())
            if env.lane is None or env.lane.id != lane.id:
                break
        assert env.lane is None or env.lane.id != lane.id  # it drove on
        assert env.red_lights == 0
    finally:
        env.close()


def test_the_benchmark_runs_every_cell_resumes_and_names_bad_levels(tmp_path, capsys):
    import json

    from tests.conftest import TINY_NET
    from urbandrive.cli import run_cli
    from urbandrive.cli.evaluate import main as evaluate_main

    out = tmp_path / "bench"
    args = ["benchmark", "scripted", "--net", str(TINY_NET), "--traffic", "empty",
            "--traffic", "dense", "--episodes", "2", "--out", str(out)]
    assert run_cli(evaluate_main, args) == 0
    report = json.loads((out / "benchmark.json").read_text())
    assert {c["level"] for c in report["cells"]} == {"empty", "dense"}
    assert all(0.0 <= c["driving_score"] <= 1.0 for c in report["cells"])
    assert "(no lights, no pedestrians)" in (out / "table.md").read_text()
    cell = out / "cells" / "tiny_empty.json"
    before = cell.stat().st_mtime_ns
    assert run_cli(evaluate_main, args) == 0  # resumes: finished cells are kept
    assert cell.stat().st_mtime_ns == before
    capsys.readouterr()
    try:
        code = run_cli(evaluate_main, ["benchmark", "scripted", "--traffic", "rush",
                                       "--out", str(out)])
    except SystemExit as exc:
        code = exc.code
    assert code == 2 and "empty" in capsys.readouterr().err


def test_a_benchmark_level_replaces_a_run_trained_on_a_traffic_mix():
    from urbandrive.agents.evaluation import traffic_layer
    from urbandrive.config import overlay, traffic_level

    trained = {"net": "grid", "observation": {"type": "kinematics"},
               "traffic": {"mix": [15.0]}}  # a run trained on a (dense-only) mix
    counts = {}
    for level in ("empty", "dense"):
        env = LaneFollowEnv(overlay(trained, traffic_layer(traffic_level(level)),
                                    strict=False))
        try:
            env.reset(seed=1000)
            counts[level] = env.sim.traffic_count()
        finally:
            env.close()
    assert counts["empty"] == 0 and counts["dense"] > 10, counts
    section = overlay(trained, traffic_layer(40), strict=False)["traffic"]
    assert section["vehicles"] == 40 and section["mix"] == []  # evaluate.py --traffic 40


@pytest.mark.parametrize("turn_light", ["G", "r"])
def test_a_turn_is_judged_by_its_own_light_not_the_junction_lane_sumo_maps_first(
        lights_net, turn_light):
    """SUMO maps an ego entering a junction onto whichever overlapping junction lane fits
    first; a right turn taken on its own green is no red light even when the straight
    move beside it is red, and one taken on its own red is."""
    from urbandrive.drivers import ScriptedDriver

    env = LaneFollowEnv(net=str(lights_net), observation="kinematics",
                        termination={"terminate_on": ["off_road", "wrong_way", "collision"]})
    try:
        stops = env.network.signal_stops
        index = next(i for i, lane in enumerate(stops.lanes)
                     if {m.direction for m in env.network.outgoing[lane]} >= {"r", "s"})
        lane = env.network.lanes[stops.lanes[index]]
        env.reset(seed=0, options={"spawn": {"lane": lane.id, "s": lane.length - 15.0}})
        turn = next(m for m in env.network.outgoing[lane.id] if m.direction == "r")
        tls = turn.tls
        states = ["r"] * len(env.sim.signal_states(tls))
        states[turn.tls_index] = turn_light
        env.sim.set_signal_states(tls, "".join(states))
        driver = ScriptedDriver(env)
        driver.reset()
        driver._moves[0] = (lane.edge_id, turn)
        for _ in range(120):
            action = driver.act()
            action[1] = max(action[1], 0.3)  # through, whatever the light
            env.step(action)
            if env.lane is not None and env.lane.id == turn.to_lane:
                break
        assert env.lane.id == turn.to_lane
        assert env.red_lights == (turn_light == "r")
    finally:
        env.close()


def test_lights_holds_no_move_red_for_a_whole_wait_timeout():
    """Waiting at red is never `stuck` (metrics version 5); version 4 ended such a wait
    after `termination.wait_timeout`. On `lights` no move stays red that long, so the two
    versions judge its episodes alike."""
    import xml.etree.ElementTree as ET

    from urbandrive.config import DEFAULT_CONFIG
    from urbandrive.sim.network import resolve_net_path

    longest = 0.0
    for logic in ET.parse(resolve_net_path("lights")).getroot().iter("tlLogic"):
        phases = [(float(p.get("duration")), p.get("state")) for p in logic.iter("phase")]
        cycle = sum(duration for duration, _ in phases)
        for link in range(len(phases[0][1])):
            run = best = 0.0
            for duration, state in phases + phases:  # twice: a red run may wrap around
                run = run + duration if state[link] in "rs" else 0.0
                best = max(best, run)
            longest = max(longest, min(best, cycle))
    assert 0 < longest < DEFAULT_CONFIG["termination"]["wait_timeout"]


def test_a_stop_margin_and_a_slow_approach_stop_the_driver_earlier_and_gently(lights_net):
    """DriverOptions.stop_margin moves the stop back by its length; stop_approach caps
    the speed by the distance left, so the last metres are driven slowly."""
    from urbandrive.drivers import STOP_LINE_GAP, DriverOptions, ScriptedDriver

    def stop_at_red(options: DriverOptions) -> tuple[float, float]:
        """[m] of the front bumper before the stop line once stopped, and the fastest
        speed [m/s] within 1 m of the stop point on the way."""
        env = LaneFollowEnv(net=str(lights_net), observation="kinematics")
        try:
            index = _facing_a_stop_line(env, before=45.0)
            lane = env.network.lanes[env.network.signal_stops.lanes[index]]
            tls = env.network.signal_stops.tls[index]
            env.sim.set_signal_states(tls, "r" * len(env.sim.signal_states(tls)))
            driver = ScriptedDriver(env, options=options)
            driver.reset()
            near = 0.0
            for _ in range(200):
                env.step(driver.act())
                left = lane.length - env.lane_s - env.limits.length / 2
                if left - STOP_LINE_GAP - options.stop_margin < 1.0:
                    near = max(near, env.ego.speed)
            assert env.red_lights == 0 and env.ego.speed < 0.3
            return left, near
        finally:
            env.close()

    plain, plain_near = stop_at_red(DriverOptions())
    margin, margin_near = stop_at_red(DriverOptions(stop_margin=2.0, stop_approach=1.0))
    assert margin - plain == pytest.approx(2.0, abs=0.6), (plain, margin)
    assert margin_near < 1.5 < plain_near, (margin_near, plain_near)
    with pytest.raises(ValueError, match="stop_margin"):
        DriverOptions(stop_margin=-1.0)
