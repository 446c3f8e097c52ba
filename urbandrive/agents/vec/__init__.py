"""Vectorised envs, laid out as SB3's ``common/vec_env``:

- :mod:`~urbandrive.agents.vec.shared_memory`: the block the workers step on;
- :mod:`~urbandrive.agents.vec.worker`: the worker process (and the setup every worker
  process of the package runs);
- :mod:`~urbandrive.agents.vec.shm_vec_env`: :class:`SharedMemoryVecEnv`, one process
  per env, nothing pickled per step;
- :mod:`~urbandrive.agents.vec.batched_latent`: :class:`BatchedLatentVecEnv`, camera
  workers whose frames are encoded by the VAE in one batched call in the learner;
- :mod:`~urbandrive.agents.vec.builders`: vec envs from an env config, all built by one
  env builder (:func:`env_fn`).
"""

from urbandrive.agents.vec.batched_latent import (
    EXTRAS_KEY,
    BatchedLatentVecEnv,
    LatentExtrasInfo,
    latent_info_keys,
)
from urbandrive.agents.vec.builders import (
    VECTORIZERS,
    env_fn,
    make_batched_latent_vec_env,
    make_shared_memory_vec_env,
    make_vec_env,
    split_latent_config,
)
from urbandrive.agents.vec.shm_vec_env import (
    STEP_INFO_KEYS,
    SharedMemoryVecEnv,
    VecWorkerDiedError,
)
from urbandrive.agents.vec.worker import worker_process_setup

__all__ = [
    "EXTRAS_KEY", "STEP_INFO_KEYS", "VECTORIZERS", "BatchedLatentVecEnv", "LatentExtrasInfo",
    "SharedMemoryVecEnv", "VecWorkerDiedError", "env_fn", "latent_info_keys",
    "make_batched_latent_vec_env", "make_shared_memory_vec_env", "make_vec_env",
    "split_latent_config", "worker_process_setup",
]
