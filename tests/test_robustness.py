"""Robustness: fuzzed configs and actions, SUMO faults, soak, cross-process determinism."""

import gzip
import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import TINY_NET
from urbandrive.config import INFRACTIONS
from urbandrive.diagnostics.soak import child_pids, soak
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.sim.network import NetworkError, load_network

REASONS = set(INFRACTIONS) | {"time_limit"}

configs = st.fixed_dictionaries({
    "observation": st.fixed_dictionaries({
        "type": st.sampled_from(["camera", "birdseye", "kinematics"]),
        "camera": st.fixed_dictionaries({
            "width": st.integers(8, 96), "height": st.integers(8, 96),
            "hfov_deg": st.floats(30.0, 150.0), "pitch_deg": st.floats(-10.0, 60.0),
            "mount_height": st.floats(0.5, 4.0), "supersample": st.integers(1, 3)}),
        "birdseye": st.fixed_dictionaries({
            "width": st.integers(8, 96), "height": st.integers(8, 96),
            "m_per_px": st.floats(0.05, 2.0)})}),
    "ego": st.fixed_dictionaries({
        "max_steer_deg": st.floats(5.0, 60.0), "allow_reverse": st.booleans(),
        "initial_speed": st.floats(0.0, 12.0)}),
    "traffic": st.fixed_dictionaries({"vehicles": st.integers(0, 6)}),
    "termination": st.fixed_dictionaries({"max_episode_steps": st.integers(1, 60)}),
})
actions = st.lists(st.one_of(
    st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
    st.tuples(st.sampled_from([-1.0, 1.0]), st.sampled_from([-1.0, 1.0])),  # full lock
    st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)),  # far out of range: clipped
), min_size=1, max_size=80)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(config=configs, plan=actions, seed=st.integers(0, 2**16))
def test_fuzzed_configs_and_actions_stay_inside_the_spaces(config, plan, seed):
    env = LaneFollowEnv(net=str(TINY_NET), **config)
    try:
        obs, _ = env.reset(seed=seed)
        assert env.observation_space.contains(obs)
        for i in range(len(plan) * 2):
            steer, throttle = plan[i % len(plan)]
            if i % 2:  # oscillate: every other step the mirror image
                steer = -steer
            obs, reward, terminated, truncated, info = env.step([steer, throttle])
            assert env.observation_space.contains(obs)
            assert np.isfinite(reward)
            if terminated or truncated:
                assert info["reason"] in REASONS
                obs, _ = env.reset()
    finally:
        env.close()


def test_reversing_at_full_lock_stays_consistent(make_env):
    env = make_env(observation="kinematics", ego={"allow_reverse": True})
    env.reset(seed=1)
    for step in range(200):
        obs, reward, terminated, truncated, info = env.step([1.0 if step % 40 < 20 else -1.0,
                                                             -1.0])
        assert env.observation_space.contains(obs) and np.isfinite(reward)
        if terminated or truncated:
            assert info["reason"] in REASONS
            env.reset()


def test_ego_removed_by_sumo_ends_the_episode_with_sim_error(make_env):
    env = make_env(observation="kinematics")
    env.reset(seed=0)
    env.step([0.0, 0.5])
    env._sim.remove_vehicle("ego")  # as SUMO does when it teleports or drops a vehicle
    with pytest.warns(RuntimeWarning, match="sim_error"):
        _, _, terminated, _, info = env.step([0.0, 0.5])
    assert terminated and info["reason"] == "sim_error"
    obs, _ = env.reset()  # the next reset restarts SUMO and works
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(20):
            obs, _, terminated, _, _ = env.step([0.0, 0.5])
    assert env.observation_space.contains(obs) and not terminated


@pytest.mark.parametrize("content, message", [
    (b"", "is empty"),
    (b"<net version='1.20'><edge id='a'", "Is the file complete"),
    (b"<routes/>", "is not a SUMO network"),
])
def test_malformed_net_files(tmp_path, content, message):
    path = tmp_path / "bad.net.xml"
    path.write_bytes(content)
    with pytest.raises(NetworkError, match=message):
        load_network(path)


def test_truncated_gzip_net(tmp_path):
    whole = gzip.compress(TINY_NET.read_bytes())
    path = tmp_path / "cut.net.xml.gz"
    path.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(NetworkError, match="SUMO network"):
        load_network(path)


@pytest.mark.slow  # the default run stays under 10 min on 2 cores
def test_short_soak_holds_memory_descriptors_and_processes():
    result = soak(steps=16_000, every=2_000, towns=["grid", "curvy"], steps_per_town=4_000,
                  seed=3, observation="kinematics")
    verdict = result["verdict"]
    assert result["steps"] == 16_000
    assert verdict["rss_growth"] < 0.25  # looser than the soak's 10 % over 1M steps
    assert len(verdict["fds"]) == 1 and len(verdict["children"]) == 1
    assert set(result["episodes_by_reason"]) <= REASONS


TRAJECTORY = """
import hashlib, numpy as np
from urbandrive.envs.lane_follow import LaneFollowEnv
env = LaneFollowEnv(net="grid", observation="camera", traffic={"vehicles": 25})
digest = hashlib.sha256()
obs, _ = env.reset(seed=42)
rng = np.random.default_rng(0)
for _ in range(1000):
    obs, reward, terminated, truncated, info = env.step(rng.uniform(-0.3, 1.0, 2))
    digest.update(obs.tobytes() + np.float64(reward).tobytes() + str(info["infraction"]).encode())
    if terminated or truncated:
        obs, _ = env.reset()
print(digest.hexdigest())
"""


def test_same_seed_same_trajectory_in_two_processes():
    hashes = {subprocess.run([sys.executable, "-c", TRAJECTORY], capture_output=True,
                             text=True, check=True).stdout.strip() for _ in range(2)}
    assert len(hashes) == 1 and len(hashes.pop()) == 64


def _kill_a_worker_mid_run(tmp_path, vectorizer):
    """Train PPO on 2 envs with ``vectorizer``, kill one env worker after the first
    checkpoint; the finished process, its stderr and the run folder."""
    import os
    import signal
    import time

    import yaml

    overrides = tmp_path / "env.yml"
    overrides.write_text(yaml.safe_dump({"termination": {"max_episode_steps": 30}}))
    run = tmp_path / "run"
    command = [sys.executable, "train.py", "agent", "--algo", "ppo", "--obs", "camera",
               "--net", str(TINY_NET), "--n-envs", "2", "--episodes", "16", "--out", str(run),
               "--config", str(overrides), "--checkpoint-every", "5", "--vectorizer",
               vectorizer, "--hyperparams", "n_steps=64", "n_epochs=1"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (run / "state.json").is_file():
        time.sleep(0.2)
    workers = [w for child in child_pids(process.pid) for w in child_pids(child)]
    assert workers, "no env workers found"
    os.kill(workers[0], signal.SIGKILL)
    _, err = process.communicate(timeout=120)
    return process, err, run


@pytest.mark.slow  # the default run stays under 10 min on 2 cores
def test_a_killed_shared_memory_worker_is_restarted_and_the_run_finishes(tmp_path):
    """The default vectorizer replaces a worker that dies; only its episode is lost."""
    import json

    process, err, run = _kill_a_worker_mid_run(tmp_path, "shm")
    assert process.returncode == 0, err[-3000:]
    assert "restarted" in err and "episode is lost" in err
    state = json.loads((run / "state.json").read_text())
    assert state["finished"] and state["lost_episodes"] == 1
    rows = (run / "episodes.csv").read_text().strip().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == list(range(1, 17))


@pytest.mark.slow  # the default run stays under 10 min on 2 cores
def test_a_killed_subproc_worker_gives_a_clear_error_and_the_run_resumes(tmp_path):
    process, err, run = _kill_a_worker_mid_run(tmp_path, "subproc")
    assert process.returncode == 2
    lines = [line for line in err.strip().splitlines() if line.startswith("error:")]
    assert len(lines) == 1, err[-3000:]
    assert "worker" in lines[-1] and "died" in lines[-1] and "--resume" in lines[-1]
    assert f"net {TINY_NET}" in lines[-1] and "observation camera" in lines[-1]
    resumed = subprocess.run([sys.executable, "train.py", "agent", "--resume", str(run)],
                             capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    rows = (run / "episodes.csv").read_text().strip().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == list(range(1, 17))


def test_unwritable_run_directory_fails_before_training(capsys):
    from urbandrive.cli.train import main as train_main

    code = run_train(["agent", "--algo", "sac", "--obs", "camera", "--net", str(TINY_NET),
                      "--episodes", "1", "--out", "/proc/urbandrive-run"], train_main)
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write the run directory /proc/urbandrive-run" in err[0]


def test_nearly_full_disk_fails_before_training(tmp_path, capsys, monkeypatch):
    import shutil
    from collections import namedtuple

    from urbandrive.cli.train import main as train_main

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 10**7, 10**7))
    code = run_train(["agent", "--algo", "sac", "--obs", "camera", "--net", str(TINY_NET),
                      "--episodes", "1", "--out", str(tmp_path / "run")], train_main)
    assert code == 2
    err = capsys.readouterr().err
    assert "0.01 GB free" in err and "GB (replay buffer included)" in err
    assert not (tmp_path / "run" / "config.yml").exists()


def test_interrupted_checkpoint_write_keeps_the_previous_one(tmp_path, make_env):
    from stable_baselines3 import PPO

    from urbandrive.agents.run import RunDir

    run = RunDir(tmp_path / "run")
    run.path.mkdir()
    env = make_env(observation="kinematics")
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0)
    first = run.save_checkpoint(model, episodes=1, wall_time=1.0)

    def crash(buffer, *args, **kwargs):  # the process dies half-way through a save
        buffer.write(b"PK\x03\x04 partial")
        raise KeyboardInterrupt

    model.save = crash
    with pytest.raises(KeyboardInterrupt):
        run.save_checkpoint(model, episodes=2, wall_time=2.0)
    assert run.state() == first
    restored = PPO.load(run.model_path())
    assert restored.n_steps == 32
    assert sorted(p.name for p in (run.path / "checkpoints").iterdir()) == ["ep_000001.zip"]


def run_train(args, main):
    from urbandrive.cli import run_cli

    return run_cli(main, args)


def test_episodes_csv_from_an_older_version_still_reads(tmp_path):
    from urbandrive.agents.run import CSV_FIELDS, RunDir

    run = RunDir(tmp_path)
    old = [name for name in CSV_FIELDS if name != "train_time"]
    lines = [",".join(old), ",".join(["1"] * len(old)), ",".join(["2"] * len(old))]
    (tmp_path / "episodes.csv").write_text("\n".join(lines) + "\n")
    rows = run.episodes()
    assert [r["episode"] for r in rows] == ["1", "2"] and rows[0]["train_time"] == ""
