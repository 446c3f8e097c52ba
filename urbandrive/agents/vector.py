"""Vectorised envs whose workers step on shared memory, and batched VAE encoding.

:class:`SharedMemoryVecEnv` is an SB3 ``VecEnv`` with one process per env (libsumo runs
one simulation per process), like SB3's ``SubprocVecEnv``, but nothing is pickled per
step: observations, actions, rewards, dones and a fixed set of numeric info values live
in one shared-memory block (a ``/dev/shm`` file, unlinked as soon as every worker has
mapped it, so nothing is left behind even if the learner is killed). A step costs two
semaphore operations per worker; the full info dict (with ``terminal_observation`` and
Monitor's ``episode``) is pickled only at an episode's end.

Per-step infos. On a step that does not end an episode, ``infos[i]`` holds only the
``info_keys`` (default :data:`STEP_INFO_KEYS`: ``speed`` [m/s], ``lateral_offset`` [m],
``heading_error`` [rad], ``distance`` [m], ``road_covered`` [m]; Python floats, NaN where
the env's info lacks the key; a key given with a size above 1 comes as a float64 array)
and ``TimeLimit.truncated`` (False). On the step that ends an episode it is the env's
whole info dict, as SB3's ``SubprocVecEnv`` gives it: ``TimeLimit.truncated``,
``terminal_observation``, ``reason``, ``success``, Monitor's ``episode``... The returned
observation is then the first of the next episode (SB3's autoreset), and the reset info
goes to ``reset_infos[i]``.

:class:`BatchedLatentVecEnv` wraps a vec env of *camera* workers and encodes all frames
of a step in one batched call of the frozen VAE encoder in the learner process, giving
what the ``latent`` observation type gives (latent mean, then ``latent_extras``);
:func:`make_batched_latent_vec_env` builds it from an env config of type ``latent``.
"""

from __future__ import annotations

import contextlib
import functools
import math
import mmap
import multiprocessing as mp
import os
import pickle
import tempfile
import traceback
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
    VecEnvWrapper,
)

from urbandrive.agents import WorkerDiedError

STEP_INFO_KEYS = ("speed", "lateral_offset", "heading_error", "distance", "road_covered")
EXTRAS_KEY = "latent_extras"  # the info key the camera workers put the latent extras in
EXTRA_SIZES = {"speed": 1, "speed_fraction": 1, "action": 2}  # in this order
START_METHODS = ("forkserver", "spawn")  # never fork a parent that has loaded libsumo
POLL = 0.25  # [s] how often a waiting process checks that the other side still lives
RESTART_SEED = 900_001  # base of the seeds a restarted worker's env is reset with
ALIGN = 64  # [bytes] each shared array starts on a cache line

# worker status after a step, in shared memory
OK, EPISODE_END, FAILED = 0, 1, 2
# command codes in shared memory: a step, or a pickled message waiting on the pipe
STEP, MESSAGE = 1, 2

Layout = list[tuple[str, tuple[int, ...], str]]  # (name, shape, numpy dtype string)


class VecWorkerDiedError(WorkerDiedError, EOFError):
    """A :class:`SharedMemoryVecEnv` worker process ended. An ``EOFError`` too, so code
    that handles a ``SubprocVecEnv``'s closed pipe handles this as well."""


# -- shared memory ----------------------------------------------------------------------
def _offsets(layout: Layout) -> tuple[list[int], int]:
    """Byte offsets of the arrays of ``layout`` and the block's total size."""
    offsets, size = [], 0
    for _, shape, dtype in layout:
        offsets.append(size)
        nbytes = int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize
        size += -(-nbytes // ALIGN) * ALIGN
    return offsets, max(size, ALIGN)


def _views(block: mmap.mmap, layout: Layout) -> dict[str, np.ndarray]:
    """Numpy arrays over ``block``, one per entry of ``layout``."""
    offsets, _ = _offsets(layout)
    return {name: np.ndarray(shape, np.dtype(dtype), buffer=block, offset=offset)
            for (name, shape, dtype), offset in zip(layout, offsets, strict=True)}


def _create_block(size: int) -> tuple[mmap.mmap, str]:
    """A new zeroed shared-memory file of ``size`` bytes, mapped; and its path."""
    folder = "/dev/shm" if os.path.isdir("/dev/shm") else None
    fd, path = tempfile.mkstemp(prefix="urbandrive-vec-", dir=folder)
    try:
        os.ftruncate(fd, size)
        return mmap.mmap(fd, size), path
    finally:
        os.close(fd)


def _open_block(path: str, size: int) -> mmap.mmap:
    fd = os.open(path, os.O_RDWR)
    try:
        return mmap.mmap(fd, size)
    finally:
        os.close(fd)


def _info_slices(info_keys: Sequence[str] | Mapping[str, int]) -> list[tuple[str, int, int]]:
    """``(key, start, stop)`` columns of the per-step info array."""
    sizes = dict(info_keys) if isinstance(info_keys, Mapping) else dict.fromkeys(info_keys, 1)
    slices, start = [], 0
    for key, size in sizes.items():
        if size < 1:
            raise ValueError(f"info key {key!r} needs a size of at least 1, got {size}")
        slices.append((key, start, start + size))
        start += size
    return slices


def _layout(num_envs: int, observation_space: spaces.Space, action_space: spaces.Space,
            info_width: int) -> Layout:
    for name, space in (("observation", observation_space), ("action", action_space)):
        if isinstance(space, (spaces.Dict, spaces.Tuple)) or space.shape is None:
            raise TypeError(f"SharedMemoryVecEnv takes array {name} spaces (Box, Discrete,"
                            f" MultiBinary, ...), not {space}")
    n = num_envs
    return [("obs", (n, *observation_space.shape), observation_space.dtype.str),
            ("actions", (n, *action_space.shape), action_space.dtype.str),
            ("rewards", (n,), "<f8"), ("dones", (n,), "|b1"), ("status", (n,), "|u1"),
            ("command", (n,), "|u1"), ("info", (n, max(info_width, 1)), "<f8")]


# -- the worker process -----------------------------------------------------------------
def _error_payload(exc: BaseException) -> bytes:
    """The exception (or, when it does not pickle, a RuntimeError naming it) and its
    traceback text."""
    text = traceback.format_exc()
    try:
        return pickle.dumps((exc, text))
    except Exception:  # noqa: BLE001 - any pickling failure
        return pickle.dumps((RuntimeError(f"{type(exc).__name__}: {exc}"), text))


class _Worker:
    """One env in its own process, stepping on row ``index`` of the shared arrays."""

    def __init__(self, index: int, conn, env: gym.Env, views: dict[str, np.ndarray],
                 slices: list[tuple[str, int, int]]) -> None:
        self.index, self.conn, self.env, self.slices = index, conn, env, slices
        self.obs, self.action = views["obs"][index], views["actions"][index]
        self.rewards, self.dones = views["rewards"], views["dones"]
        self.status, self.command = views["status"], views["command"]
        self.info = views["info"][index]
        self.closed = False

    def run(self, wake, done) -> None:
        """Serve commands until ``close`` or until the parent process is gone."""
        parent = mp.parent_process()
        while True:
            while not wake.acquire(timeout=1.0):
                if parent is not None and not parent.is_alive():
                    return
            if self.command[self.index] == STEP:
                self.step(done)
            elif not self.serve(pickle.loads(self.conn.recv_bytes())):
                return

    def step(self, done) -> None:
        i = self.index
        try:
            obs, reward, terminated, truncated, info = self.env.step(self.action.copy())
            ended = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            reset_info: dict[str, Any] = {}
            if ended:
                info["terminal_observation"] = obs
                obs, reset_info = self.env.reset()
            self.obs[...] = obs
            self.rewards[i], self.dones[i] = reward, ended
            self._write_info(info)
            payload = pickle.dumps((info, reset_info), pickle.HIGHEST_PROTOCOL) if ended else b""
            self.status[i] = EPISODE_END if ended else OK
        except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
            payload, self.status[i] = _error_payload(exc), FAILED
        done.release()  # the payload follows on the pipe: no deadlock on a full pipe
        if payload:
            self.conn.send_bytes(payload)

    def _write_info(self, info: dict[str, Any]) -> None:
        for key, start, stop in self.slices:
            value = info.get(key)
            try:
                self.info[start:stop] = math.nan if value is None else value
            except (TypeError, ValueError):
                raise TypeError(f"info[{key!r}] is {value!r}: SharedMemoryVecEnv's info_keys"
                                f" must name numbers (or arrays of {stop - start})") from None

    def serve(self, message: tuple[str, Any]) -> bool:
        """Answer one pickled command; False after ``close``."""
        command, data = message
        try:
            result = self._answer(command, data)
            reply = pickle.dumps((True, result), pickle.HIGHEST_PROTOCOL)
        except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
            reply = pickle.dumps((False, pickle.loads(_error_payload(exc))))
        self.conn.send_bytes(reply)
        return command != "close"

    def _answer(self, command: str, data: Any) -> Any:
        env = self.env
        if command == "reset":
            seed, options = data
            obs, reset_info = env.reset(seed=seed, **({"options": options} if options else {}))
            self.obs[...] = obs
            return reset_info
        if command == "close":
            self.closed = True
            return env.close()
        if command == "render":
            return env.render()
        if command == "get_attr":
            return env.get_wrapper_attr(data)
        if command == "set_attr":
            return setattr(env, data[0], data[1])
        if command == "env_method":
            name, args, kwargs = data
            return env.get_wrapper_attr(name)(*args, **kwargs)
        if command == "is_wrapped":
            from stable_baselines3.common.env_util import is_wrapped

            return is_wrapped(env, data)
        raise NotImplementedError(f"unknown worker command {command!r}")


def _worker_main(index: int, conn, wake, done, env_fn: CloudpickleWrapper,
                 slices: list[tuple[str, int, int]]) -> None:
    """A worker process: build the env, report its spaces, map the shared block, serve."""
    from stable_baselines3.common.vec_env.patch_gym import _patch_env

    from urbandrive.agents.factory import worker_process_setup

    worker_process_setup()
    try:
        env = _patch_env(env_fn.var())
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
        conn.send_bytes(pickle.dumps((False, pickle.loads(_error_payload(exc)))))
        return
    worker = None
    try:
        conn.send_bytes(pickle.dumps((True, (env.observation_space, env.action_space))))
        path, size, layout = pickle.loads(conn.recv_bytes())
        block = _open_block(path, size)
        conn.send_bytes(pickle.dumps((True, None)))
        worker = _Worker(index, conn, env, _views(block, layout), slices)
        worker.run(wake, done)
    except (EOFError, BrokenPipeError, ConnectionResetError):
        pass  # the parent is gone
    finally:
        if worker is None or not worker.closed:
            env.close()


# -- the vec env ------------------------------------------------------------------------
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
        self._slices = _info_slices(info_keys)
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
        process = ctx.Process(target=_worker_main, daemon=True, name=f"shm-vec-{index}",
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
        layout = _layout(len(found), observation_space, action_space, width)
        size = _offsets(layout)[1]
        self._block, path = _create_block(size)
        self._block_path, self._block_spec = path, (size, layout)
        try:
            for conn in self._conns:
                conn.send_bytes(pickle.dumps((path, size, layout)))
            for i in range(len(self._conns)):
                self._reply(i)
        except BaseException:
            self._unlink_block()
            raise
        self._views = _views(self._block, layout)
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
    import signal

    try:
        return f" ({signal.Signals(-exitcode).name})"
    except ValueError:
        return ""


# -- batched latent encoding ------------------------------------------------------------
def extras_size(extras: Sequence[str]) -> int:
    """Values that ``latent_extras`` append to the latent."""
    unknown = sorted(set(extras) - set(EXTRA_SIZES))
    if unknown:
        raise ValueError(f"unknown latent_extras {unknown}; choose from {list(EXTRA_SIZES)}")
    return sum(size for name, size in EXTRA_SIZES.items() if name in extras)


def latent_extras(env: Any, extras: Sequence[str]) -> np.ndarray:
    """What the latent observation appends to the latent, from the env's state: speed
    [m/s], speed as a fraction of the vType's top speed, the last action (in that order,
    those named)."""
    parts: list[float] = []
    if "speed" in extras:
        parts.append(env.ego.speed)
    if "speed_fraction" in extras:
        parts.append(env.ego.speed / env.limits.max_speed)
    if "action" in extras:
        parts.extend(env.last_action)
    return np.array(parts, np.float32)


class LatentExtrasInfo(gym.Wrapper):
    """Puts :func:`latent_extras` in ``info["latent_extras"]`` at every reset and step (in
    the camera workers of a :class:`BatchedLatentVecEnv`)."""

    def __init__(self, env: gym.Env, extras: Sequence[str]) -> None:
        super().__init__(env)
        extras_size(extras)
        self.extras = list(extras)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        info[EXTRAS_KEY] = latent_extras(self.env.unwrapped, self.extras)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info[EXTRAS_KEY] = latent_extras(self.env.unwrapped, self.extras)
        return obs, reward, terminated, truncated, info


class BatchedLatentVecEnv(VecEnvWrapper):
    """Camera workers, latent observations: each step's frames (and the terminal frames
    of episodes that ended) go through the frozen VAE encoder in one batched call in this
    process. Observations equal the ``latent`` type's to float rounding: the clipped
    latent mean, then the ``extras`` that the workers report in ``info["latent_extras"]``
    (wrap their envs in :class:`LatentExtrasInfo`; with a :class:`SharedMemoryVecEnv`
    give it ``info_keys`` from :func:`latent_info_keys`). The key is removed from the
    infos returned.

    :param venv: a vec env of camera observations, uint8 (H, W, 3)
    :param encoder: a :class:`urbandrive.vae.model.FrozenEncoder`
    :param extras: the ``latent_extras`` names, as in the env config
    """

    def __init__(self, venv: VecEnv, encoder, extras: Sequence[str] = ()) -> None:
        frames = venv.observation_space
        if not (isinstance(frames, spaces.Box) and frames.dtype == np.uint8
                and len(frames.shape) == 3 and frames.shape[2] == 3):
            raise ValueError(f"BatchedLatentVecEnv needs camera frames, uint8 (H, W, 3), got"
                             f" {frames}")
        from urbandrive.observations import LATENT_BOUND

        self.encoder, self.extras, self.bound = encoder, list(extras), LATENT_BOUND
        size = encoder.latent_dim + extras_size(self.extras)
        space = spaces.Box(-LATENT_BOUND, LATENT_BOUND, (size,), np.float32)
        super().__init__(venv, observation_space=space)

    def reset(self) -> VecEnvObs:
        frames = self.venv.reset()
        extras = [self._extras(info, i, pop=False) for i, info in
                  enumerate(self.venv.reset_infos)]
        return self._encode(frames, extras)

    def step_wait(self) -> VecEnvStepReturn:
        frames, rewards, dones, infos = self.venv.step_wait()
        ended = np.flatnonzero(dones).tolist()
        terminal = [self._extras(infos[i], i, pop=True) for i in ended]
        extras = [self._extras(self.venv.reset_infos[i], i, pop=False) if dones[i]
                  else self._extras(infos[i], i, pop=True) for i in range(len(infos))]
        if ended:
            last = np.stack([infos[i]["terminal_observation"] for i in ended])
            latents = self._encode(np.concatenate([frames, last]), extras + terminal)
            for row, i in enumerate(ended, start=len(infos)):
                infos[i]["terminal_observation"] = latents[row]
            return latents[:len(infos)], rewards, dones, infos
        return self._encode(frames, extras), rewards, dones, infos

    def _extras(self, info: dict[str, Any], i: int, pop: bool) -> np.ndarray:
        if not self.extras:
            if pop:
                info.pop(EXTRAS_KEY, None)
            return np.zeros(0, np.float32)
        if EXTRAS_KEY not in info:
            raise KeyError(f"env {i}'s info has no {EXTRAS_KEY!r}: wrap the worker envs in"
                           " LatentExtrasInfo (make_batched_latent_vec_env does)")
        value = info.pop(EXTRAS_KEY) if pop else info[EXTRAS_KEY]
        return np.asarray(value, np.float32)

    def _encode(self, frames: np.ndarray, extras: list[np.ndarray]) -> np.ndarray:
        """(N, H, W, 3) uint8 frames and N extras -> (N, size) float32, one encoder call."""
        latents = np.clip(self.encoder(frames), -self.bound, self.bound)
        return np.concatenate([latents, np.stack(extras)], axis=1, dtype=np.float32)


# -- building from an env config --------------------------------------------------------
def _make_env(config: dict[str, Any], extras: list[str] | None, monitor: bool) -> gym.Env:
    import urbandrive  # noqa: F401  (registers the ids in a worker process)
    from urbandrive.envs.town_pool import make_lane_follow

    if mp.parent_process() is not None:  # in any worker (SubprocVecEnv's too)
        from urbandrive.agents.factory import worker_process_setup

        worker_process_setup()
    env = make_lane_follow(config)
    if extras is not None:
        env = LatentExtrasInfo(env, extras)
    if monitor:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env)
    return env


def env_fn(config: dict[str, Any], extras: Sequence[str] | None = None,
           monitor: bool = True) -> Callable[[], gym.Env]:
    """A picklable builder of one env from ``config`` (a pool of towns or one), wrapped
    in :class:`LatentExtrasInfo` when ``extras`` is given and in SB3's Monitor. In a
    worker process it first calls ``worker_process_setup`` (one torch thread, no SIGINT)."""
    return functools.partial(_make_env, config, None if extras is None else list(extras),
                             monitor)


def latent_info_keys(extras: Sequence[str]) -> dict[str, int]:
    """``info_keys`` for a :class:`SharedMemoryVecEnv` of :class:`LatentExtrasInfo` envs."""
    keys = dict.fromkeys(STEP_INFO_KEYS, 1)
    size = extras_size(extras)
    if size:
        keys[EXTRAS_KEY] = size
    return keys


def split_latent_config(env_config: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """An env config of observation type ``latent`` -> (the workers' config, of type
    camera, without the VAE; the learner's latent settings: the full observation config,
    ``vae``, ``latent_extras`` and ``camera`` included)."""
    from urbandrive.config import DEFAULT_CONFIG, overlay
    from urbandrive.envs.lane_follow import expand_shorthands

    config = expand_shorthands(env_config)
    observation = overlay(DEFAULT_CONFIG["observation"], config.get("observation"))
    if observation["type"] != "latent":
        raise ValueError(f"a batched latent env needs observation.type latent, got"
                         f" {observation['type']!r}")
    if not observation["vae"]:
        raise ValueError("observation type 'latent' needs observation.vae, the path of a"
                         " checkpoint from 'python train.py vae'.")
    camera_only = {"type": "camera", "vae": None, "latent_extras": []}
    worker = overlay(config, {"observation": camera_only}, strict=False)
    return worker, observation


def make_batched_latent_vec_env(env_config: dict[str, Any], n_envs: int,
                                seed: int | None = None, start_method: str = "forkserver",
                                monitor: bool = True) -> BatchedLatentVecEnv:
    """``n_envs`` camera workers on shared memory, encoded in this process in batches:
    the observations of ``env_config`` (observation type ``latent``)."""
    from urbandrive.vae.model import FrozenEncoder, check_camera, load_vae_cached

    worker, observation = split_latent_config(env_config)
    model, meta = load_vae_cached(observation["vae"])  # a bad checkpoint fails here
    check_camera(meta, observation["camera"], observation["vae"])
    extras = list(observation["latent_extras"])
    venv = SharedMemoryVecEnv([env_fn(worker, extras, monitor) for _ in range(n_envs)],
                              start_method, info_keys=latent_info_keys(extras))
    try:
        vec = BatchedLatentVecEnv(venv, FrozenEncoder(model), extras)
    except BaseException:
        venv.close()
        raise
    if seed is not None:
        vec.seed(seed)
    return vec


def make_shared_memory_vec_env(env_config: dict[str, Any], n_envs: int,
                               seed: int | None = None, start_method: str = "forkserver",
                               monitor: bool = True, batched_latent: bool = True) -> VecEnv:
    """``n_envs`` envs of ``env_config``, one worker process each, on shared memory; a
    ``latent`` observation is encoded in this process in batches unless
    ``batched_latent`` is False (then each worker encodes its own frames)."""
    if n_envs < 1:
        raise ValueError(f"n_envs must be at least 1, got {n_envs}")
    from urbandrive.envs.lane_follow import expand_shorthands

    observation = expand_shorthands(env_config).get("observation") or {}
    if batched_latent and observation.get("type") == "latent":
        return make_batched_latent_vec_env(env_config, n_envs, seed, start_method, monitor)
    vec = SharedMemoryVecEnv([env_fn(env_config, None, monitor) for _ in range(n_envs)],
                             start_method)
    if seed is not None:
        vec.seed(seed)
    return vec
