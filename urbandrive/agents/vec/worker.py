"""The worker process of a :class:`~urbandrive.agents.vec.shm_vec_env.SharedMemoryVecEnv`:
one env, stepping on its row of the shared block when the parent wakes it; and the setup
every worker process of the package runs first."""

from __future__ import annotations

import math
import multiprocessing as mp
import pickle
import signal
import traceback
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.env_util import is_wrapped
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper
from stable_baselines3.common.vec_env.patch_gym import _patch_env

from urbandrive.agents.vec.shared_memory import (
    EPISODE_END,
    FAILED,
    OK,
    STEP,
    array_views,
    open_block,
)


def worker_process_setup() -> None:
    """In a worker process: one torch thread (the cores are shared by the workers), and
    Ctrl-C is left to the main process, which stops training and writes a checkpoint."""
    import torch

    torch.set_num_threads(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def error_payload(exc: BaseException) -> bytes:
    """The exception (or, when it does not pickle, a RuntimeError naming it) and its
    traceback text."""
    text = traceback.format_exc()
    try:
        return pickle.dumps((exc, text))
    except Exception:  # noqa: BLE001 - any pickling failure
        return pickle.dumps((RuntimeError(f"{type(exc).__name__}: {exc}"), text))


class ShmWorker:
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
            payload, self.status[i] = error_payload(exc), FAILED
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
            reply = pickle.dumps((False, pickle.loads(error_payload(exc))))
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
            return is_wrapped(env, data)
        raise NotImplementedError(f"unknown worker command {command!r}")


def worker_main(index: int, conn, wake, done, env_fn: CloudpickleWrapper,
                 slices: list[tuple[str, int, int]]) -> None:
    """A worker process: build the env, report its spaces, map the shared block, serve."""
    worker_process_setup()
    try:
        env = _patch_env(env_fn.var())
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
        conn.send_bytes(pickle.dumps((False, pickle.loads(error_payload(exc)))))
        return
    worker = None
    try:
        conn.send_bytes(pickle.dumps((True, (env.observation_space, env.action_space))))
        path, size, layout = pickle.loads(conn.recv_bytes())
        block = open_block(path, size)
        conn.send_bytes(pickle.dumps((True, None)))
        worker = ShmWorker(index, conn, env, array_views(block, layout), slices)
        worker.run(wake, done)
    except (EOFError, BrokenPipeError, ConnectionResetError):
        pass  # the parent is gone
    finally:
        if worker is None or not worker.closed:
            env.close()
