"""Parallel envs: one libsumo simulation per process through SubprocVecEnv."""

import numpy as np
from stable_baselines3.common.vec_env import SubprocVecEnv

from tests.conftest import TINY_NET


def _make(rank):
    def thunk():
        import urbandrive  # noqa: F401  (registers the ids in the worker)
        from urbandrive.envs.lane_follow import LaneFollowEnv

        return LaneFollowEnv(net=str(TINY_NET))
    return thunk


def test_subproc_vec_env_two_workers():
    vec = SubprocVecEnv([_make(0), _make(1)], start_method="forkserver")
    try:
        vec.seed(3)
        obs = vec.reset()
        assert obs.shape == (2, 64, 64, 3)
        assert not np.array_equal(obs[0], obs[1])  # different spawns per worker
        for _ in range(20):
            obs, rewards, dones, infos = vec.step(np.tile([0.0, 0.5], (2, 1)).astype(np.float32))
        assert obs.shape == (2, 64, 64, 3) and np.isfinite(rewards).all()
        assert all("distance" in info for info in infos)
    finally:
        vec.close()
