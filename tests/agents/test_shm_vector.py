"""SharedMemoryVecEnv and BatchedLatentVecEnv: real SUMO in worker processes, real frames."""

import os
import signal
import time

import numpy as np
import pytest
from stable_baselines3 import SAC
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import SubprocVecEnv

from tests.conftest import TINY_NET
from urbandrive.agents.vec import (
    BatchedLatentVecEnv,
    SharedMemoryVecEnv,
    VecWorkerDiedError,
    env_fn,
    make_batched_latent_vec_env,
)
from urbandrive.observations import latent_extras_size

SHORT = {"max_episode_steps": 20}  # episodes end within the test: autoreset happens


def _config(**observation):
    return {"net": str(TINY_NET), "termination": SHORT,
            "observation": observation or {"type": "camera"}}


def _actions(steps, n=2, seed=0):
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, n, 2)).astype(np.float32)
    actions[..., 1] = np.abs(actions[..., 1])  # mostly forwards
    return actions


def _roll(vec, actions, seed=3):
    vec.seed(seed)
    out = [(vec.reset(), None, None, None)]
    out += [vec.step(action) for action in actions]
    return out


def _gone(pid, wait=5.0):
    """Whether process ``pid`` has ended (within ``wait`` seconds)."""
    end = time.monotonic() + wait
    while time.monotonic() < end:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def test_same_steps_as_subproc_vec_env():
    actions = _actions(50)
    reference = SubprocVecEnv([env_fn(_config()) for _ in range(2)], start_method="forkserver")
    shm = SharedMemoryVecEnv([env_fn(_config()) for _ in range(2)])
    try:
        expected, got = _roll(reference, actions), _roll(shm, actions)
        assert shm.env_is_wrapped(Monitor) == [True, True]
        assert shm.get_attr("dt") == reference.get_attr("dt")
        shm.set_attr("probe", 7, indices=[1])
        assert shm.get_attr("probe", indices=1) == [7]
        assert shm.env_method("get_wrapper_attr", "dt") == [0.1, 0.1]
    finally:
        reference.close()
        shm.close()
    ends = 0
    for (obs, rewards, dones, infos), (obs2, rewards2, dones2, infos2) in zip(expected, got,
                                                                               strict=True):
        np.testing.assert_array_equal(obs2, obs)
        if rewards is None:
            continue
        np.testing.assert_allclose(rewards2, rewards, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(dones2, dones)
        for done, info, info2 in zip(dones, infos, infos2, strict=True):
            assert info2["speed"] == pytest.approx(info["speed"])
            assert info2["lateral_offset"] == pytest.approx(info["lateral_offset"])
            assert info2["TimeLimit.truncated"] == info["TimeLimit.truncated"]
            if done:
                ends += 1
                np.testing.assert_array_equal(info2["terminal_observation"],
                                              info["terminal_observation"])
                assert info2["reason"] == info["reason"] and "episode" in info2
    assert ends >= 2
    assert all(not p.is_alive() and _gone(p.pid) for p in shm.processes)


def test_dead_worker_raises_instead_of_hanging():
    vec = SharedMemoryVecEnv([env_fn(_config(type="kinematics"))], restart_workers=False)
    try:
        vec.reset()
        with pytest.raises(ValueError, match="NaN"):  # an env error comes back as itself
            vec.step(np.array([[np.nan, 0.0]], np.float32))
        vec.step(np.array([[0.0, 0.5]], np.float32))  # the worker still serves
        os.kill(vec.processes[0].pid, signal.SIGKILL)
        start = time.monotonic()
        with pytest.raises(VecWorkerDiedError, match="worker 0 .* died") as caught:
            vec.step(np.array([[0.0, 0.5]], np.float32))
        assert time.monotonic() - start < 5.0
        assert isinstance(caught.value, EOFError)  # the training loop's dead-pipe handler
    finally:
        vec.close()
    assert vec.closed and not vec.processes[0].is_alive()


def test_a_worker_killed_mid_episode_is_restarted_and_its_episode_lost():
    vec = SharedMemoryVecEnv([env_fn(_config()) for _ in range(2)])
    try:
        vec.seed(5)
        vec.reset()
        forward = np.array([[0.0, 0.5], [0.0, 0.5]], np.float32)
        vec.step(forward)
        dead = vec.processes[1].pid
        os.kill(dead, signal.SIGKILL)
        with pytest.warns(RuntimeWarning, match="worker 1 .* restarted with seed"):
            obs, rewards, dones, infos = vec.step(forward)
        assert dones.tolist() == [False, True] and rewards[1] == 0.0
        assert infos[1]["lost_episode"] and "lost_episode" not in infos[0]
        np.testing.assert_array_equal(infos[1]["terminal_observation"], obs[1])
        assert vec.lost_episodes == 1 and vec.processes[1].pid != dead and _gone(dead)
        for _ in range(30):  # both workers go on, autoreset included
            obs, rewards, dones, infos = vec.step(forward)
        assert obs.shape == (2, 64, 64, 3) and obs[1].any()
        assert vec.processes[1].is_alive() and vec.lost_episodes == 1
    finally:
        vec.close()
    assert all(not p.is_alive() for p in vec.processes)


LATENT_EXTRAS = ["speed", "speed_fraction", "action"]


@pytest.fixture(scope="module")
def batched(checkpoint):
    vec = make_batched_latent_vec_env(_latent(checkpoint), 2)
    yield vec
    vec.close()


def _latent(checkpoint):
    return _config(type="latent", vae=str(checkpoint), latent_extras=LATENT_EXTRAS)


def _reference_latent(checkpoint, actions, seed):
    """Each env's latent observations, per frame, in this process, with SB3's autoreset:
    [(obs, done, terminal obs or None) per step] per env."""
    from urbandrive.envs.town_pool import make_lane_follow

    env = make_lane_follow(_latent(checkpoint))
    rows = []
    try:
        for i in range(actions.shape[1]):
            obs, _ = env.reset(seed=seed + i)
            steps = [(obs, False, None)]
            for action in actions[:, i]:
                obs, _, terminated, truncated, _ = env.step(action)
                last = None
                if terminated or truncated:
                    last, (obs, _) = obs, env.reset()
                steps.append((obs, terminated or truncated, last))
            rows.append(steps)
    finally:
        env.close()
    return rows


def test_batched_latent_matches_latent_observation(checkpoint, batched):
    """The latent to float rounding (batched encoding), the extras bit for bit (one
    implementation, urbandrive.observations.latent_extras, behind both paths)."""
    actions = _actions(30, seed=1)
    expected = _reference_latent(checkpoint, actions, seed=5)
    assert isinstance(batched, BatchedLatentVecEnv)
    assert batched.observation_space.shape == expected[0][0][0].shape
    extras = -latent_extras_size(LATENT_EXTRAS)
    got = _roll(batched, actions, seed=5)
    ends = 0
    for t, (obs, _, dones, infos) in enumerate(got):
        assert obs.dtype == np.float32
        for i, steps in enumerate(expected):
            reference, done, last = steps[t]
            np.testing.assert_allclose(obs[i], reference, rtol=0, atol=1e-4)
            np.testing.assert_array_equal(obs[i][extras:], reference[extras:])
            if dones is None:
                continue
            assert dones[i] == done
            if done:
                ends += 1
                np.testing.assert_allclose(infos[i]["terminal_observation"], last, rtol=0,
                                           atol=1e-4)
        assert infos is None or all("latent_extras" not in info for info in infos)
    assert ends >= 2


def test_sac_trains_on_batched_latent(batched):
    model = SAC("MlpPolicy", batched, learning_starts=16, buffer_size=500, batch_size=16,
                gradient_steps=2, seed=0, verbose=0)
    model.learn(64)
    assert model.num_timesteps >= 64 and model.replay_buffer.size() > 16


def test_training_goes_on_after_a_worker_dies_and_counts_the_lost_episode(tmp_path):
    """The training monitor, the run folder and the vec env together: a worker killed
    mid-episode costs that episode only; the run reaches its budget, every episode row
    once, and state.json counts the lost one."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from urbandrive.agents.callbacks import TrainingMonitor
    from urbandrive.agents.run import RunDir

    vec = SharedMemoryVecEnv([env_fn(_config(type="kinematics")) for _ in range(2)])

    class KillWorker(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps == 30:
                os.kill(vec.processes[1].pid, signal.SIGKILL)
            return True

    run = RunDir(tmp_path / "run")
    run.path.mkdir()
    monitor = TrainingMonitor(run, budget_episodes=6, checkpoint_every=3, progress=False)
    try:
        model = PPO("MlpPolicy", vec, n_steps=16, batch_size=16, n_epochs=1, seed=0)
        with pytest.warns(RuntimeWarning, match="restarted"):
            model.learn(10_000, callback=[KillWorker(), monitor])
    finally:
        vec.close()
    assert monitor.episodes == 6 and monitor.lost_episodes == 1
    assert [int(r["episode"]) for r in run.episodes()] == list(range(1, 7))
    assert run.state()["lost_episodes"] == 1 and run.state()["episodes"] == 6
