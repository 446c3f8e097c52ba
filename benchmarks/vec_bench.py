"""Vectorised envs side by side: steps/s in total of one env in this process (SB3's
DummyVecEnv, the baseline), SB3's SubprocVecEnv, Gymnasium's AsyncVectorEnv with shared
memory, and urbandrive's SharedMemoryVecEnv, for the camera, kinematics and latent
observations on town ``grid``; and where SubprocVecEnv's step time goes.

    python benchmarks/vec_bench.py --steps 10000 --out results/bench/vector.json \\
        --vae /tmp/vb/vae.pt

Every row drives the fixed action [steer 0.0, throttle 0.3] for ``--steps`` env steps in
total, autoreset included; construction and ``--warmup`` vec steps are not timed. The
vec envs of one observation are built together and timed in ``--rounds`` interleaved
chunks, so that a background load hits all of them alike; a row's steps/s is the median
of its rounds. Before each round the bench waits (up to ``--max-wait`` s) while the
1-minute load average is above ``--max-load`` and the CPUs are busy, and records the
load and the CPU busy in the second before it; each chunk records the load average
before it. PufferLib is measured by this module run in a separate venv that has it
(``--puffer-python``, e.g. /tmp/puffenv/bin/python; its rows go to ``pufferlib``), else
the JSON records why not (``--puffer-note``).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import pickle
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from urbandrive.cli import Parser, positive_int, run_cli
from urbandrive.io import atomic_write_text

ACTION = (0.0, 0.3)  # [steer, throttle]
NET = "grid"
QUIET_CORES = 0.25  # [cores] busy below this (the bench idle): no other load to wait for


# -- machine load -------------------------------------------------------------------------
def _cpu_times() -> tuple[float, float]:
    """(busy, total) jiffies of all CPUs since boot (Linux /proc/stat)."""
    with open("/proc/stat") as handle:
        values = [float(v) for v in handle.readline().split()[1:]]
    idle = values[3] + values[4]
    return sum(values) - idle, sum(values)


def busy_cores(seconds: float = 1.0) -> float:
    """[cores] CPU in use by anything on the machine over the next ``seconds``."""
    busy0, total0 = _cpu_times()
    time.sleep(seconds)
    busy1, total1 = _cpu_times()
    return (busy1 - busy0) / max(total1 - total0, 1e-9) * (os.cpu_count() or 1)


def wait_for_quiet(max_load: float, max_wait: float) -> dict[str, Any]:
    """Wait while the 1-minute load average is above ``max_load`` (at most ``max_wait``
    seconds), unless the CPUs are idle: the load average trails by a minute and counts
    the bench's own last rows. The load and the busy cores just before the round."""
    before, start = os.getloadavg(), time.perf_counter()
    busy = busy_cores()
    while (os.getloadavg()[0] > max_load and busy > QUIET_CORES
           and time.perf_counter() - start < max_wait):
        time.sleep(4.0)
        busy = busy_cores()
    return {"loadavg_before": [round(v, 2) for v in before],
            "waited_s": round(time.perf_counter() - start, 1),
            "loadavg_at_start": [round(v, 2) for v in os.getloadavg()],
            "busy_cores_1s_before": round(busy, 2)}


# -- env configs and builders ---------------------------------------------------------------
def env_config(observation: str, vae: str | None) -> dict[str, Any]:
    obs: dict[str, Any] = {"type": observation}
    if observation == "latent":
        obs.update(vae=vae, latent_extras=["speed", "action"])
    return {"net": NET, "observation": obs}


def _dummy(config: dict[str, Any], workers: int):
    from stable_baselines3.common.vec_env import DummyVecEnv

    from urbandrive.agents.vec import env_fn

    return DummyVecEnv([env_fn(config)])


def _subproc(config: dict[str, Any], workers: int):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from urbandrive.agents.vec import env_fn

    return SubprocVecEnv([env_fn(config) for _ in range(workers)], start_method="forkserver")


def _shm(config: dict[str, Any], workers: int):
    from urbandrive.agents.vec import make_shared_memory_vec_env

    return make_shared_memory_vec_env(config, workers, batched_latent=False)


def _shm_batched(config: dict[str, Any], workers: int):
    from urbandrive.agents.vec import make_batched_latent_vec_env

    return make_batched_latent_vec_env(config, workers)


class _ForeignVec:
    """A vec env of another library behind the calls :func:`time_row` makes: its
    ``reset(seed=...)`` returns (obs, infos); ``step`` is the subclass's."""

    env: Any
    num_envs: int

    def seed(self, seed: int) -> None:
        self.seed_value = seed

    def reset(self):
        return self.env.reset(seed=self.seed_value)[0]

    def close(self) -> None:
        self.env.close()


class _GymAsync(_ForeignVec):
    """Gymnasium's AsyncVectorEnv(shared_memory=True), driven through its own API (reset
    returns (obs, infos), step five arrays; next-step autoreset, Gymnasium's default)."""

    def __init__(self, config: dict[str, Any], workers: int) -> None:
        from gymnasium.vector import AsyncVectorEnv

        from urbandrive.agents.vec import env_fn

        self.env = AsyncVectorEnv([env_fn(config, monitor=False) for _ in range(workers)],
                                  shared_memory=True, context="forkserver")
        self.num_envs = workers

    def step(self, actions: np.ndarray):
        return self.env.step(actions)


BUILDERS: dict[str, tuple[Callable[[dict[str, Any], int], Any], bool, str]] = {
    # name: (builder, in_process, what it is)
    "dummy": (_dummy, True, "SB3 DummyVecEnv, 1 env in this process (the baseline)"),
    "subproc": (_subproc, False, "SB3 SubprocVecEnv (forkserver): obs and info pickled per"
                                 " step through a pipe"),
    "gym_async_shm": (lambda c, w: _GymAsync(c, w), False,
                      "Gymnasium AsyncVectorEnv(shared_memory=True, forkserver), raw"
                      " Gymnasium API (not wrapped for SB3; infos merged into arrays)"),
    "shm": (_shm, False, "urbandrive SharedMemoryVecEnv (forkserver); a latent obs is"
                         " encoded in each worker, one frame at a time"),
    "shm_batched_latent": (_shm_batched, False, "SharedMemoryVecEnv of camera workers +"
                                                " BatchedLatentVecEnv: one batched encoder"
                                                " call per step in this process"),
}
ALL = 0  # torch threads: all cores
# per observation: (vec env, torch threads of the learner process; 1 as urbandrive bench)
ROWS = {"camera": [("dummy", 1), ("subproc", 1), ("gym_async_shm", 1), ("shm", 1)],
        "kinematics": [("dummy", 1), ("subproc", 1), ("gym_async_shm", 1), ("shm", 1)],
        "latent": [("dummy", 1), ("dummy", ALL), ("subproc", 1), ("shm", 1),
                   ("shm_batched_latent", 1), ("shm_batched_latent", ALL)]}


def _actions(vec) -> np.ndarray:
    return np.tile(np.array(ACTION, np.float32), (vec.num_envs, 1))


def warm_up(vec, warmup: int) -> None:
    """Seed, reset and step ``vec`` untimed."""
    vec.seed(0)
    vec.reset()
    actions = _actions(vec)
    for _ in range(warmup):
        vec.step(actions)


def time_chunk(vec, steps: int) -> dict[str, Any]:
    """Step ``vec`` with the fixed action for about ``steps`` env steps: [steps/s] in
    total, the learner process's CPU time, episodes that ended."""
    actions = _actions(vec)
    calls, ended = max(steps // vec.num_envs, 1), 0
    load = os.getloadavg()[0]
    cpu0, start = time.process_time(), time.perf_counter()
    for _ in range(calls):
        result = vec.step(actions)
        ended += int(np.sum(result[2] if len(result) == 4 else result[2] | result[3]))
    elapsed = time.perf_counter() - start
    return {"steps": calls * vec.num_envs, "wall_s": elapsed,
            "learner_cpu_s": time.process_time() - cpu0, "episodes_ended": ended,
            "loadavg_1min_before": round(load, 2)}


def _summary(row: dict[str, Any]) -> dict[str, Any]:
    """A row's figures: the median of its rounds' steps/s (robust to a burst of load in
    one round), the rate over all its steps, and each round's."""
    chunks = row.pop("chunks")
    steps, wall = sum(c["steps"] for c in chunks), sum(c["wall_s"] for c in chunks)
    rates = [c["steps"] / c["wall_s"] for c in chunks]
    return {**row, "steps": steps, "wall_s": round(wall, 3),
            "steps_per_s": round(float(np.median(rates)), 1),
            "steps_per_s_all_rounds": round(steps / wall, 1),
            "steps_per_s_per_round": [round(rate, 1) for rate in rates],
            "learner_cpu_us_per_step": round(sum(c["learner_cpu_s"] for c in chunks) / steps
                                             * 1e6, 1),
            "episodes_ended": sum(c["episodes_ended"] for c in chunks),
            "loadavg_1min_before_each_round": [c["loadavg_1min_before"] for c in chunks]}


def measure(observation: str, specs: list[tuple[str, int]], workers: int, args,
            build=None) -> list[dict[str, Any]]:
    """The rows of one observation. All its vec envs are built first (one in-process env
    at most: libsumo runs one simulation per process); then, round after round, each row
    steps ``steps / rounds`` (each round starting at the next row), so the rows share
    the machine's ups and downs."""
    import torch

    build = build or (lambda name, n: BUILDERS[name][0](env_config(observation, args.vae), n))
    vecs: dict[str, Any] = {}
    rows: dict[tuple[str, int], dict[str, Any]] = {}
    try:
        for name, threads in specs:
            n = 1 if BUILDERS.get(name, (None, False))[1] else workers
            if name not in vecs:
                vecs[name] = build(name, n)
                warm_up(vecs[name], args.warmup)
            rows[name, threads] = {"observation": observation, "vec_env": name, "workers": n,
                                   "learner_torch_threads": threads or os.cpu_count(),
                                   "what": BUILDERS[name][2] if name in BUILDERS else
                                   PUFFER_HOW, "chunks": [], "rounds": []}
        order = list(rows.items())
        for round_index in range(args.rounds):
            quiet = wait_for_quiet(args.max_load, args.max_wait)
            shift = round_index % len(order)  # each round starts at another row
            for (name, threads), row in order[shift:] + order[:shift]:
                torch.set_num_threads(threads or os.cpu_count() or 1)
                row["chunks"].append(time_chunk(vecs[name], args.steps // args.rounds))
                row["rounds"].append(quiet)
    finally:
        for vec in vecs.values():
            vec.close()
    out = [_summary(row) for row in rows.values()]
    for row in out:
        print(f"{observation:10s} {row['vec_env']:20s} {row['learner_torch_threads']}t"
              f" {row['steps_per_s']:9.1f} steps/s  {row['steps_per_s_per_round']}", flush=True)
    return out


# -- where SubprocVecEnv's step time goes ---------------------------------------------------
def _echo(conn) -> None:
    """A worker that answers every message with an empty one (pipe round trips)."""
    while True:
        message = conn.recv_bytes()
        if message == b"q":
            return
        conn.send_bytes(b"")


def _semaphore_echo(wake, done) -> None:
    while wake.acquire(timeout=5.0):
        done.release()


def _mean_us(fn: Callable[[], Any], repeats: int) -> float:
    for _ in range(min(repeats // 10, 200)):
        fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats * 1e6


def pipe_round_trip_us(repeats: int) -> dict[str, float]:
    """[us] an empty message to a forkserver process and back, through a pipe as
    SubprocVecEnv's, and through a semaphore pair as SharedMemoryVecEnv's."""
    ctx = mp.get_context("forkserver")
    parent, child = ctx.Pipe()
    process = ctx.Process(target=_echo, args=(child,), daemon=True)
    process.start()
    child.close()

    def pipe() -> None:
        parent.send_bytes(b"s")
        parent.recv_bytes()

    wake, done = ctx.Semaphore(0), ctx.Semaphore(0)
    sem_process = ctx.Process(target=_semaphore_echo, args=(wake, done), daemon=True)
    sem_process.start()

    def semaphore() -> None:
        wake.release()
        done.acquire()

    try:
        return {"pipe_round_trip_us": round(_mean_us(pipe, repeats), 1),
                "semaphore_round_trip_us": round(_mean_us(semaphore, repeats), 1)}
    finally:
        parent.send_bytes(b"q")
        process.join(5.0)
        sem_process.terminate()


def breakdown(workers: int, repeats: int) -> dict[str, Any]:
    """Approximate parts of one SubprocVecEnv step for the camera observation."""
    from urbandrive.agents.vec import env_fn

    env = env_fn(env_config("camera", None))()
    action = np.array(ACTION, np.float32)
    env.reset(seed=0)
    for _ in range(50):
        env.step(action)
    step_us = _mean_us(lambda: _step_or_reset(env, action), repeats)
    obs, reward, terminated, truncated, info = env.step(action)
    info["TimeLimit.truncated"] = False
    message = (obs, reward, terminated or truncated, info, {})  # what a worker sends
    blob = pickle.dumps(message)
    dumps_us = _mean_us(lambda: pickle.dumps(message), repeats)
    loads_us = _mean_us(lambda: pickle.loads(blob), repeats)
    obs_only_us = _mean_us(lambda: pickle.dumps(obs), repeats)
    info_only_us = _mean_us(lambda: pickle.dumps(info), repeats)
    env.close()
    return {"observation": "camera", "workers": workers, "env_step_us": round(step_us, 1),
            "pickle_dumps_step_result_us": round(dumps_us, 1),
            "pickle_loads_step_result_us": round(loads_us, 1),
            "pickle_dumps_obs_only_us": round(obs_only_us, 1),
            "pickle_dumps_info_only_us": round(info_only_us, 1),
            "step_result_bytes": len(blob), **pipe_round_trip_us(repeats * 2),
            "how": "means over repeated calls in one process: env.step of a Monitor-wrapped"
                   " camera env (autoreset on episode ends); pickle.dumps / loads of one"
                   " step's (obs, reward, done, info, reset_info) tuple as a SubprocVecEnv"
                   " worker sends it; an empty message to a forkserver child and back"
                   " (send_bytes / recv_bytes), and a semaphore release / acquire pair"
                   " with a child, which is what SharedMemoryVecEnv uses per worker and"
                   " step. Per SubprocVecEnv step each worker pays env step + dumps, the"
                   " learner pays one loads per worker plus the wake-ups."}


def _step_or_reset(env, action) -> None:
    _, _, terminated, truncated, _ = env.step(action)
    if terminated or truncated:
        env.reset()


def encoder_costs(vae: str, repeats: int) -> dict[str, Any]:
    """[us] the frozen VAE encoder on camera frames, per call: one frame (the latent
    observation's path in each env) and a batch of 2 (BatchedLatentVecEnv's call with 2
    workers), with 1 torch thread and with all cores."""
    import torch

    from urbandrive.vae.model import FrozenEncoder, load_vae_cached

    encoder = FrozenEncoder(load_vae_cached(vae)[0])
    frames = np.random.default_rng(0).integers(0, 256, (2, 64, 64, 3), dtype=np.uint8)
    previous, out = torch.get_num_threads(), {}
    for threads in (1, os.cpu_count() or 1):
        torch.set_num_threads(threads)
        for batch in (1, 2):
            us = _mean_us(lambda b=batch: encoder(frames[:b]), repeats)
            out[f"batch_{batch}_threads_{threads}_us"] = round(us, 1)
    torch.set_num_threads(previous)
    return {**out, "how": "mean over repeated FrozenEncoder calls on random uint8 64x64"
                          " frames, in the learner process before the rows"}


# -- PufferLib --------------------------------------------------------------------------------
PUFFER_HOW = ("pufferlib-core's pufferlib.vector.Multiprocessing (RawArray buffers, workers"
              " busy-wait on a shared flag), num_envs = num_workers, overwork=True (it refuses"
              " more workers than psutil's physical cores), envs wrapped in its"
              " GymnasiumPufferEnv; run in its own venv with this repo and the project venv's"
              " packages on PYTHONPATH; the default start method set to forkserver, since it"
              " builds a driver env in the parent (libsumo loaded) and starts its workers with"
              " the default method (fork on Linux)")


def _puffer_creator(observation: str, buf=None, seed: int = 0):
    import pufferlib.emulation

    from urbandrive.agents.vec import env_fn

    env = env_fn(env_config(observation, None), monitor=False)()
    return pufferlib.emulation.GymnasiumPufferEnv(env=env, buf=buf, seed=seed)


class _Puffer(_ForeignVec):
    """PufferLib's vec env with the calls :func:`time_row` makes."""

    def __init__(self, observation: str, workers: int) -> None:
        import pufferlib.vector

        self.env = pufferlib.vector.make(_puffer_creator, env_args=[observation],
                                         backend=pufferlib.vector.Multiprocessing,
                                         num_envs=workers, num_workers=workers, overwork=True)
        self.num_envs = workers

    def step(self, actions: np.ndarray):
        return self.env.step(actions)[:4]


def puffer_run(args) -> list[dict[str, Any]]:
    """In a venv with pufferlib: its rows for the camera and kinematics observations."""
    import importlib.metadata

    mp.set_start_method("forkserver", force=True)
    version = importlib.metadata.version("pufferlib-core")
    rows = []
    for observation in ("camera", "kinematics"):
        found = measure(observation, [("pufferlib", 1)], args.workers, args,
                        build=lambda name, n, obs=observation: _Puffer(obs, n))
        rows += [{**row, "pufferlib_core": version} for row in found]
    return rows


def puffer_rows(python: str | None, args) -> dict[str, Any]:
    """PufferLib's rows, measured by this module in the venv that has it."""
    if python is None:
        return {"status": "not measured", "why": args.puffer_note}
    import sysconfig
    from pathlib import Path

    root = str(Path(__file__).resolve().parents[1])  # the repository root
    path = os.pathsep.join([root, sysconfig.get_paths()["purelib"]])
    command = [python, str(Path(__file__).resolve()), "--puffer-run", "--steps",
               str(args.steps), "--warmup", str(args.warmup), "--workers", str(args.workers),
               "--rounds", str(args.rounds), "--max-load", str(args.max_load), "--max-wait",
               str(args.max_wait)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=900, check=False,
                          env={**os.environ, "PYTHONPATH": path})
    if done.returncode != 0:
        return {"status": "failed", "why": done.stderr.strip()[-2000:]}
    rows = json.loads(done.stdout.strip().splitlines()[-1])
    for row in rows:
        print(f"{row['observation']:10s} {'pufferlib':20s} {row['steps_per_s']:9.1f} steps/s",
              flush=True)
    return {"status": "measured", "note": args.puffer_note, "rows": rows}


# -- the whole bench --------------------------------------------------------------------------
def targets(rows: list[dict[str, Any]], cpus: int) -> dict[str, Any]:
    """The issue's targets, each with its figures and whether it is met: the best row of
    each kind (over the learner's torch threads) against the best in-process row."""
    def best(observation: str, name: str) -> float | None:
        found = [r["steps_per_s"] for r in rows
                 if r["observation"] == observation and r["vec_env"] == name]
        return max(found) if found else None

    out: dict[str, Any] = {}
    for observation, name in (("camera", "shm"), ("latent", "shm_batched_latent")):
        base, fast = best(observation, "dummy"), best(observation, name)
        if base and fast:
            out[f"{observation}_{name}_vs_1_in_process"] = {
                "target": 1.5, "value": round(fast / base, 2), "met": fast / base >= 1.5}
    latent = best("latent", "shm_batched_latent")
    if latent:
        out["latent_batched_steps_per_s_per_core"] = {
            "target": 1000, "value": round(latent / cpus, 1), "met": latent / cpus >= 1000}
    return out


def run_bench(args) -> dict[str, Any]:
    import torch

    observations = ["camera", "kinematics"] + (["latent"] if args.vae else [])
    result: dict[str, Any] = {
        "net": NET, "action": list(ACTION), "steps_per_row": args.steps,
        "warmup_vec_steps": args.warmup, "rounds": args.rounds, "workers": args.workers,
        "cpu_count": os.cpu_count(), "loadavg_at_start": [round(v, 2) for v in os.getloadavg()],
        "torch_threads_default": torch.get_num_threads(), "python": platform.python_version(),
        "vae": args.vae, "max_load": args.max_load, "rows": [],
        "breakdown": breakdown(args.workers, args.repeats)}
    if args.vae:
        result["encoder"] = encoder_costs(args.vae, args.repeats // 4)
    for observation in observations:
        result["rows"] += measure(observation, ROWS[observation], args.workers, args)
    result["pufferlib"] = puffer_rows(args.puffer_python, args)
    result["targets"] = targets(result["rows"], os.cpu_count() or 1)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python benchmarks/vec_bench.py", description=__doc__)
    parser.add_argument("--steps", type=positive_int, default=10000,
                        help="env steps per row, all workers together")
    parser.add_argument("--warmup", type=positive_int, default=50, help="vec steps untimed")
    parser.add_argument("--workers", type=positive_int, default=2)
    parser.add_argument("--rounds", type=positive_int, default=5,
                        help="each row's steps are timed in this many interleaved chunks")
    parser.add_argument("--vae", help="a VAE checkpoint for the latent rows (none: no rows)")
    parser.add_argument("--repeats", type=positive_int, default=2000,
                        help="calls per mean in the breakdown")
    parser.add_argument("--max-load", type=float, default=1.2)
    parser.add_argument("--max-wait", type=float, default=60.0, help="[s] per row")
    parser.add_argument("--puffer-python", help="python of a venv with pufferlib")
    parser.add_argument("--puffer-note", default="no venv with pufferlib given",
                        help="why PufferLib was not measured (recorded in the JSON)")
    parser.add_argument("--puffer-run", action="store_true",
                        help="(internal) measure PufferLib's rows, print them as JSON")
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    if args.puffer_run:
        print(json.dumps(puffer_run(args)))
        return 0
    result = run_bench(args)
    print(json.dumps({"breakdown": result["breakdown"], "targets": result["targets"]},
                     indent=2))
    if args.out:
        atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
