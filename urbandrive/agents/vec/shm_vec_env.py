""":class:`SharedMemoryVecEnv`, an SB3 ``VecEnv`` with one process per env (libsumo runs
one simulation per process), like SB3's ``SubprocVecEnv``, but nothing is pickled per
step: observations, actions, rewards, dones and a fixed set of numeric info values live
in one shared-memory block (:mod:`~urbandrive.agents.vec.shared_memory`, a ``/dev/shm``
file unlinked as soon as every worker has mapped it, so nothing is left behind even if
the learner is killed). A step costs two semaphore operations per worker; the full info
dict (with ``terminal_observation`` and Monitor's ``episode``) is pickled only at an
episode's end.

Per-step infos. On a step that does not end an episode, ``infos[i]`` holds only the
``info_keys`` (default :data:`STEP_INFO_KEYS`: ``speed`` [m/s], ``lateral_offset`` [m],
``heading_error`` [rad], ``distance`` [m], ``road_covered`` [m]; Python floats, NaN where
the env's info lacks the key; a key given with a size above 1 comes as a float64 array)
and ``TimeLimit.truncated`` (False). On the step that ends an episode it is the env's
whole info dict, as SB3's ``SubprocVecEnv`` gives it: ``TimeLimit.truncated``,
``terminal_observation``, ``reason``, ``success``, Monitor's ``episode``... The returned
observation is then the first of the next episode (SB3's autoreset), and the reset info
goes to ``reset_infos[i]``.
"""

from __future__ import annotations

import contextlib
import mmap
import multiprocessing as mp
import os
import pickle
import signal
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import (
    CloudpickleWrapper,
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from urbandrive.agents import WorkerDiedError
from urbandrive.agents.vec.shared_memory import (
    FAILED,
    MESSAGE,
    OK,
    STEP,
    array_views,
    block_offsets,
    create_block,
    info_columns,
    step_layout,
)
from urbandrive.agents.vec.worker import worker_main

STEP_INFO_KEYS = ("speed", "lateral_offset", "heading_error", "distance", "road_covered")
START_METHODS = ("forkserver", "spawn")  # never fork a parent that has loaded libsumo
POLL = 0.25  # [s] how often a waiting process checks that the other side still lives
RESTART_SEED = 900_001  # base of the seeds a restarted worker's env is reset with


class VecWorkerDiedError(WorkerDiedError, EOFError):
    """A :class:`SharedMemoryVecEnv` worker process ended. An ``EOFError`` too, so code
    that handles a ``SubprocVecEnv``'s closed pipe handles this as well."""


class SharedMemoryVecEnv(VecEnv):
    """SB3 ``VecEnv``: one worker process per env, stepping on shared memory (see the
    module docstring for what each step's infos hold).

    :param env_fns: callables that build the envs, one per worker (called in the worker)
    :param start_method: ``"forkserver"`` or ``"spawn"`` (never fork: libsumo)
    :param info_keys: numeric info keys passed through shared memory every step; a
        mapping gives each key's size (for an array-valued key)
    :param timeout: [s] the longest a step or command may take before TimeoutError
        (None: wait as long as the worker lives)
    :param restart_workers: a worker that dies during a step is replaced in place by a
        new one, reset with a new seed, and its episode reported as lost (``info
        ["lost_episode"]``, a warning, :attr:`lost_episodes`); False raises
        :class:`VecWorkerDiedError` instead
    """

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]],
                 start_method: str = "forkserver",
                 info_keys: Sequence[str] | Mapping[str, int] = STEP_INFO_KEYS,
                 timeout: float | None = None, restart_workers: bool = True) -> None:
        self.restart_workers = restart_workers
        if start_method not in START_METHODS:
            raise ValueError(f"start_method must be one of {', '.join(START_METHODS)}, got"
                             f" {start_method!r} (libsumo must not be forked)")
        if not env_fns:
            raise ValueError("SharedMemoryVecEnv needs at least one env")
        self.waiting, self.closed, self.timeout = False, False, timeout
        self._slices = info_columns(info_keys)
        self._scalars = [(key, start) for key, start, stop in self._slices if stop - start == 1]
        self._arrays = [entry for entry in self._slices if entry[2] - entry[1] > 1]
        self._block: mmap.mmap | None = None
        self._block_path: str | None = None  # kept until close, for restarted workers
        self._views: dict[str, np.ndarray] = {}
        self._env_fns, self._ctx = list(env_fns), mp.get_context(start_method)
        self.lost_episodes = 0  # episodes cut short by a worker that died (restarted)
        self._start(self._env_fns, self._ctx)
        try:
            observation_space, action_space = self._handshake()
            super().__init__(len(env_fns), observation_space, action_space)
        except BaseException:
            self._shutdown()
            raise

    def _start(self, env_fns: list[Callable[[], gym.Env]], ctx) -> None:
        self.processes, self._conns, self._wake, self._done = [], [], [], []
        for index, env_fn in enumerate(env_fns):
            process, conn, wake, done = self._spawn(index, env_fn, ctx)
            self.processes.append(process)
            self._conns.append(conn)
            self._wake.append(wake)
            self._done.append(done)

    def _spawn(self, index: int, env_fn: Callable[[], gym.Env], ctx):
        """Start worker ``index``: its process, pipe and semaphores."""
        conn, child = ctx.Pipe()
        wake, done = ctx.Semaphore(0), ctx.Semaphore(0)
        process = ctx.Process(target=worker_main, daemon=True, name=f"shm-vec-{index}",
                              args=(index, child, wake, done, CloudpickleWrapper(env_fn),
                                    self._slices))
        process.start()
        child.close()
        return process, conn, wake, done

    def _handshake(self) -> tuple[spaces.Space, spaces.Space]:
        """Each worker's spaces, then the shared block, mapped by every worker."""
        found = [self._reply(i) for i in range(len(self.processes))]
        observation_space, action_space = found[0]
        for i, (obs_space, act_space) in enumerate(found):
            if obs_space != observation_space or act_space != action_space:
                raise ValueError(f"worker {i}'s env has spaces {obs_space}, {act_space};"
                                 f" worker 0's {observation_space}, {action_space}")
        width = self._slices[-1][2] if self._slices else 0
        layout = step_layout(len(found), observation_space, action_space, width)
        size = block_offsets(layout)[1]
        self._block, path = create_block(size)
        self._block_path, self._block_spec = path, (size, layout)
        try:
            for conn in self._conns:
                conn.send_bytes(pickle.dumps((path, size, layout)))
            for i in range(len(self._conns)):
                self._reply(i)
        except BaseException:
            self._unlink_block()
            raise
        self._views = array_views(self._block, layout)
        return observation_space, action_space

    def _unlink_block(self) -> None:
        """Remove the shared block's file (the memory lives until the last unmap)."""
        if self._block_path is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self._block_path)
            self._block_path = None

    def _restart(self, i: int, cause: BaseException) -> dict[str, Any]:
        """Replace worker ``i``, which died, with a new one on the same shared row, reset
        with a new seed; the step's info for the lost episode (ended, no record)."""
        old = self.processes[i]
        with contextlib.suppress(Exception):
            self._conns[i].close()
        self.lost_episodes += 1
        process, conn, wake, done = self._spawn(i, self._env_fns[i], self._ctx)
        self.processes[i], self._conns[i], self._wake[i], self._done[i] = \
            process, conn, wake, done
        self._reply(i)  # its spaces (the same env config, so the same spaces)
        conn.send_bytes(pickle.dumps((self._block_path, *self._block_spec)))
        self._reply(i)
        seed = RESTART_SEED + 7919 * self.lost_episodes + i
        self._send(i, "reset", (seed, None))
        self.reset_infos[i] = self._reply(i)
        warnings.warn(f"SharedMemoryVecEnv worker {i} (pid {old.pid}) died ({cause}); it was"
                      f" restarted with seed {seed} and its episode is lost"
                      f" ({self.lost_episodes} lost so far)", RuntimeWarning, stacklevel=3)
        obs = self._views["obs"][i].copy()
        self._views["rewards"][i], self._views["dones"][i] = 0.0, True
        return {"lost_episode": True, "terminal_observation": obs,
                "TimeLimit.truncated": True}

    # -- stepping ---------------------------------------------------------------------
    def step_async(self, actions: np.ndarray) -> None:
        self._check_open()
        self._views["actions"][...] = np.asarray(actions).reshape(
            self._views["actions"].shape)
        self._views["command"][...] = STEP
        for wake in self._wake:
            wake.release()
        self.waiting = True

    def step_wait(self) -> VecEnvStepReturn:
        lost: dict[int, dict[str, Any]] = {}
        for i in range(self.num_envs):
            try:
                self._await_step(i)
            except VecWorkerDiedError as exc:
                if not self.restart_workers:
                    raise
                lost[i] = exc  # restarted once every other worker has answered
        self.waiting = False
        views = self._views
        status = views["status"].copy()
        status[list(lost)] = OK  # nothing on their pipes
        infos = self._step_infos(status)
        for i, cause in lost.items():
            infos[i] = self._restart(i, cause)
        return views["obs"].copy(), views["rewards"].copy(), views["dones"].copy(), infos

    def _step_infos(self, status: np.ndarray) -> list[dict[str, Any]]:
        """The per-step infos, the full ones (and reset infos) of episodes that ended;
        raises the first worker error after all payloads are read."""
        rows, infos, error = self._views["info"].tolist(), [], None
        for i, code in enumerate(status.tolist()):
            if code == OK:
                infos.append(self._short_info(rows[i]))
                continue
            payload = pickle.loads(self._recv(i))
            if code == FAILED:
                error = error or self._worker_error(i, *payload)
                infos.append({})
                continue
            info, self.reset_infos[i] = payload
            infos.append(info)
        if error is not None:
            raise error
        return infos

    def _short_info(self, row: list[float]) -> dict[str, Any]:
        info: dict[str, Any] = {key: row[start] for key, start in self._scalars}
        for key, start, stop in self._arrays:
            info[key] = np.array(row[start:stop])
        info["TimeLimit.truncated"] = False
        return info

    def reset(self) -> VecEnvObs:
        self._finish_step()
        for i in range(self.num_envs):
            self._send(i, "reset", (self._seeds[i], self._options[i]))
        self.reset_infos = [self._reply(i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return self._views["obs"].copy()

    # -- waiting on workers -----------------------------------------------------------
    def _await_step(self, i: int) -> None:
        done, waited = self._done[i], 0.0
        while not done.acquire(timeout=POLL):
            waited += POLL
            self._check_alive(i, waited)

    def _check_alive(self, i: int, waited: float) -> None:
        process = self.processes[i]
        if not process.is_alive():
            process.join(1.0)
            self.waiting = False
            raise VecWorkerDiedError(
                f"SharedMemoryVecEnv worker {i} (pid {process.pid}) died, exit code"
                f" {process.exitcode}{_signal_name(process.exitcode)}")
        if self.timeout is not None and waited >= self.timeout:
            raise TimeoutError(f"SharedMemoryVecEnv worker {i} (pid {process.pid}) did not"
                               f" answer within {self.timeout} s")

    def _recv(self, i: int) -> bytes:
        conn, waited = self._conns[i], 0.0
        try:
            while not conn.poll(POLL):
                waited += POLL
                self._check_alive(i, waited)
            return conn.recv_bytes()
        except (EOFError, ConnectionResetError, BrokenPipeError):
            self._check_alive(i, 0.0)
            raise VecWorkerDiedError(f"SharedMemoryVecEnv worker {i} closed its pipe") from None

    def _send(self, i: int, command: str, data: Any) -> None:
        self._check_open()
        try:
            self._conns[i].send_bytes(pickle.dumps((command, data), pickle.HIGHEST_PROTOCOL))
        except (BrokenPipeError, ConnectionResetError, OSError):
            self._check_alive(i, 0.0)
            raise
        self._views["command"][i] = MESSAGE
        self._wake[i].release()

    def _reply(self, i: int) -> Any:
        ok, result = pickle.loads(self._recv(i))
        if not ok:
            raise self._worker_error(i, *result)
        return result

    def _worker_error(self, i: int, exc: BaseException, text: str) -> BaseException:
        """The worker's exception, its traceback added as a note (Python 3.11+)."""
        if hasattr(exc, "add_note"):
            exc.add_note(f"raised in SharedMemoryVecEnv worker {i} (pid"
                         f" {self.processes[i].pid}):\n{text.rstrip()}")
        return exc

    def _check_open(self) -> None:
        if self.closed:
            raise RuntimeError("this SharedMemoryVecEnv is closed")

    def _finish_step(self) -> None:
        """Collect a step still running (its results are dropped), so that no stale
        answer is left for the next command."""
        if self.waiting:
            self.step_wait()

    def _call(self, command: str, data: Any, indices: VecEnvIndices) -> list[Any]:
        self._finish_step()
        targets = list(self._get_indices(indices))
        for i in targets:
            self._send(i, command, data)
        return [self._reply(i) for i in targets]

    # -- the rest of SB3's VecEnv API -------------------------------------------------
    def close(self) -> None:
        if self.closed:
            return
        if self.waiting:
            with contextlib.suppress(Exception):
                self.step_wait()
        for i, process in enumerate(self.processes):
            if process.is_alive():
                with contextlib.suppress(Exception):
                    self._send(i, "close", None)
                    self._reply(i)
        self._shutdown()

    def _shutdown(self) -> None:
        """Stop the processes (terminating any that do not end) and free the memory."""
        for conn in self._conns:  # a worker still waiting on its pipe ends on EOF
            conn.close()
        for process in self.processes:
            process.join(5.0)
            if process.is_alive():
                process.terminate()
                process.join(1.0)
        self._views = {}
        self._unlink_block()
        if self._block is not None:
            with contextlib.suppress(BufferError):  # an array still points into it
                self._block.close()
        self.closed, self.waiting = True, False

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            raise ValueError(f"render needs the envs built with render_mode='rgb_array',"
                             f" not {self.render_mode!r}")
        return self._call("render", None, None)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._call("get_attr", attr_name, indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._call("set_attr", (attr_name, value), indices)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        return self._call("env_method", (method_name, method_args, method_kwargs), indices)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        return self._call("is_wrapped", wrapper_class, indices)


def _signal_name(exitcode: int | None) -> str:
    if exitcode is None or exitcode >= 0:
        return ""
    try:
        return f" ({signal.Signals(-exitcode).name})"
    except ValueError:
        return ""
