"""The study on a Ray cluster: ``train.py study --config X --ray [ADDRESS]``.

The same study as :mod:`urbandrive.study.runner`, its runs spread over the machines of a
Ray cluster (``auto``, an address such as ``10.0.0.5:6379``, or no address for a Ray
started on this machine). The local runner stays the default.

How a run travels
-----------------
- The driver (this process) makes the frames and the VAE as the local runner does, writes
  each run's ``config.yml`` into its own ``out/<run>/``, and submits one Ray task per run.
- Each task reserves 1 CPU and runs in a worker process of its own (``max_calls=1``: libsumo
  holds one simulation per process, and a worker is never reused). It builds a private
  folder on its node, with the VAE and any net file sent from the driver, so nothing on the
  nodes is shared: no two runs, and no two tries of one run, write to the same file. There
  it trains with ``train.py agent --resume`` and evaluates with ``evaluate.py``, each in a
  child process that dies with the worker.
- Every checkpoint the run writes (``state.json`` and the files it names, with
  ``episodes.csv``) is sent at once to a :class:`RunStore` actor on the driver's machine,
  which writes it atomically into the driver's ``out/<run>/``. So the driver's ``out``
  always holds each run's latest checkpoint, whatever machine trains it.
- A task whose node dies is run again by Ray on another node (up to ``RETRIES`` times); the
  new try starts from the checkpoint in the driver's ``out`` and resumes there, so
  ``episodes.csv`` holds each episode once (rows after the checkpoint are dropped on
  resume, as for any run). Only the latest try of a run may write to the store.
- A finished task returns the run's raw files and ``final.zip``; the driver writes them into
  ``out/<run>/`` and archives and reports exactly as the local runner does.
- Ctrl-C or SIGTERM of the driver asks every running task to stop with a checkpoint; the
  driver waits for those checkpoints and exits with code 130. The same command resumes.

Every node needs the same urbandrive and Ray (``pip install 'urbandrive[cluster]'``); a
task on a node with other versions fails with one line naming both. The driver builds no
env of its own, and nothing is imported into the workers before their task starts.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from urbandrive.config import ConfigError
from urbandrive.io import atomic_write
from urbandrive.study.archive import RAW_FILES, archive_run, archive_vae
from urbandrive.study.runner import Study, run_lock
from urbandrive.study.spec import RunSpec

RETRIES = 3  # tries of a run after its first, when its worker or node dies
POLL = 1.0  # [s] how often a task looks for a new checkpoint and for a stop request
KEEP_STEMS = 2  # checkpoint stems the driver's out/<run>/checkpoints keeps, as RunDir
RESULT_FILES = (*RAW_FILES, "final.zip", "competence.json")


def import_ray():
    """Ray, or one clear line on how to install it."""
    try:
        import ray
    except ImportError:
        raise ConfigError("--ray needs Ray: pip install 'urbandrive[cluster]'") from None
    return ray


def connect_ray(ray, address: str | None) -> None:
    """``ray.init`` for urbandrive: the cluster at ``address`` (``auto``, host:port), or a
    Ray of its own on this machine for None. Ray's own start-up chatter is kept off the
    terminal; an address nobody answers at is one ConfigError naming it."""
    # Ray starts its workers at nice 15, below any other process; the runs are the work
    # itself, so a Ray started here runs them at normal priority
    os.environ.setdefault("RAY_worker_niceness", "0")
    if address and address != "auto" and not _answers(address):
        raise ConfigError(f"--ray {address}: no Ray cluster answers at that address; start"
                          " one there with 'ray start --head', or give the address it"
                          " printed")
    with tempfile.TemporaryFile() as chatter, _stderr_to(chatter):
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)
        except ConnectionError:
            pass
        else:
            return
    raise ConfigError(f"--ray {address}: no Ray cluster answers at that address; start one"
                      " there with 'ray start --head', or give the address it printed")


def _answers(address: str, timeout: float = 5.0) -> bool:
    """Whether anything accepts a TCP connection at ``host:port`` (Ray itself would retry
    a refused address for minutes)."""
    import socket

    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        return True  # not host:port (e.g. ray://...): Ray's own check decides
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            return True
    except OSError:
        return False


@contextlib.contextmanager
def _stderr_to(handle):
    """File descriptor 2 (C++ logs included) into ``handle`` for the block."""
    sys.stderr.flush()
    saved = os.dup(2)
    os.dup2(handle.fileno(), 2)
    try:
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)


# -- snapshots: a run's latest checkpoint as {relative path: bytes} ---------------------
def read_snapshot(run_dir: Path) -> dict[str, bytes] | None:
    """The run's latest complete checkpoint: ``state.json``, every file of the checkpoint it
    names, ``episodes.csv`` and the run's other top-level files (``tb/`` and older
    checkpoints left out); None before the first checkpoint, or if the trainer replaced the
    checkpoint while it was read (the next look finds the new one)."""
    state_path = run_dir / "state.json"
    if not state_path.is_file():
        return None
    state_bytes = state_path.read_bytes()
    state = json.loads(state_bytes)
    stem = Path(state["checkpoint"]).name.split(".")[0]
    files = {}
    try:
        for path in sorted((run_dir / "checkpoints").glob(f"{stem}.*")):
            if not path.name.endswith(".tmp"):
                files[f"checkpoints/{path.name}"] = path.read_bytes()
        for path in sorted(run_dir.iterdir()):
            if path.is_file() and path.name != "state.json" and not path.name.startswith("."):
                files[path.name] = path.read_bytes()
    except FileNotFoundError:  # pruned by the trainer's next checkpoint meanwhile
        return None
    if f"checkpoints/{Path(state['checkpoint']).name}" not in files:
        return None
    files["state.json"] = state_bytes
    return files


def write_snapshot(run_dir: Path, files: dict[str, bytes], skip: tuple[str, ...] = ()) -> None:
    """Write a snapshot into ``run_dir``: every file atomically, ``state.json`` last, then
    prune the checkpoints: the one state.json names and the newest older one stay (as
    RunDir keeps them); others, newer ones left by an abandoned try included, go."""
    for name, data in files.items():
        if name != "state.json" and name not in skip:
            with atomic_write(run_dir / name) as handle:
                handle.write(data)
    if "state.json" not in files:
        return
    with atomic_write(run_dir / "state.json") as handle:
        handle.write(files["state.json"])
    current = Path(json.loads(files["state.json"])["checkpoint"]).name.split(".")[0]
    folder = run_dir / "checkpoints"
    stems = sorted({p.name.split(".")[0] for p in folder.glob("ep_*")})
    keep = {current, *[stem for stem in stems if stem < current][-(KEEP_STEMS - 1):]}
    for stem in set(stems) - keep:
        for path in folder.glob(f"{stem}.*"):
            path.unlink()


class RunStore:
    """The driver's ``out`` folder, as a Ray actor on the driver's machine: tasks fetch the
    checkpoint to resume from and send each new one. Each try of a run gets a token from
    :meth:`begin`; only the latest try's snapshots are written, so a try on a node that is
    dying can never overwrite the work of the try that replaced it."""

    def __init__(self, out: str) -> None:
        self.out = Path(out)
        self.tries: dict[str, int] = {}
        self.stop = False

    def begin(self, run: str) -> tuple[int, dict[str, bytes] | None]:
        """A new try of ``run``: its token and the checkpoint to resume from (None: start
        from the config alone)."""
        self.tries[run] = self.tries.get(run, 0) + 1
        return self.tries[run], read_snapshot(self.out / run) or self._config_only(run)

    def _config_only(self, run: str) -> dict[str, bytes]:
        folder = self.out / run
        return {p.name: p.read_bytes() for p in sorted(folder.iterdir())
                if p.is_file() and not p.name.startswith(".")}

    def put(self, run: str, token: int, files: dict[str, bytes]) -> bool:
        """Write a checkpoint of the run's latest try; False (nothing written) for an older
        try's. ``config.yml`` is the driver's and is never replaced."""
        if self.tries.get(run) != token:
            return False
        write_snapshot(self.out / run, files, skip=("config.yml",))
        return True

    def request_stop(self) -> None:
        self.stop = True

    def stopping(self) -> bool:
        return self.stop


# -- the task: one run on some node -----------------------------------------------------
def die_with_parent() -> None:
    """In a child: be killed when the worker that started it dies (with its node)."""
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    os.setpgrp()  # the driver's Ctrl-C reaches the child only through the task


def _versions() -> dict[str, str]:
    import ray

    import urbandrive

    return {"urbandrive": urbandrive.__version__, "ray": ray.__version__}


def _local_paths(config: dict[str, Any], sent: dict[str, str], driver_run: str,
                 local_run: Path) -> dict[str, Any]:
    """``config`` with the driver's file paths replaced by this node's copies: the VAE and
    net files sent, and paths inside the driver's run folder."""
    def local(value):
        if isinstance(value, str):
            if value in sent:
                return sent[value]
            if value.startswith(driver_run + os.sep):
                return str(local_run / value[len(driver_run) + 1:])
        if isinstance(value, list):
            return [local(item) for item in value]
        return value

    env = dict(config["env"])
    env["net"] = local(env["net"])
    if env.get("observation", {}).get("vae"):
        env["observation"] = {**env["observation"], "vae": local(env["observation"]["vae"])}
    return {**config, "env": env}


def run_task(job: dict[str, Any], store) -> dict[str, Any]:
    """Train, evaluate and return one run (the body of the Ray task; see the module
    docstring). ``job``: the run's name, the driver's run folder, the files to send
    (driver path -> bytes), the evaluation's arguments and the driver's versions."""
    import ray
    import yaml

    here = _versions()
    if here != job["versions"]:
        raise RuntimeError(f"this node has {here}, the driver {job['versions']}: install the"
                           " same urbandrive and Ray on every node")
    token, snapshot = ray.get(store.begin.remote(job["run"]))
    root = Path(tempfile.mkdtemp(prefix=f"urbandrive-{job['run']}-"))
    try:
        sent, written = {}, {}
        for index, (driver_path, ref) in enumerate(job["files"].items()):
            if ref not in written:  # a file named by two paths (as given, resolved) once
                local = root / "sent" / f"{index}_{Path(driver_path).name}"
                local.parent.mkdir(parents=True, exist_ok=True)
                local.write_bytes(ray.get(ref))
                written[ref] = str(local)
            sent[driver_path] = written[ref]
        run_dir = root / job["run"]
        write_snapshot(run_dir, snapshot)
        config = yaml.safe_load(snapshot["config.yml"])
        local_config = _local_paths(config, sent, job["driver_run"], run_dir)
        (run_dir / "config.yml").write_text(yaml.safe_dump(local_config, sort_keys=False))
        log = root / "run.log"
        stopped = _train(run_dir, log, store, job["run"], token)
        node = ray.get_runtime_context().get_node_id()
        if stopped:
            return {"stopped": True, "node": node, "log": _read_log(log)}
        nets = [sent.get(net, net) for net in job["eval_nets"]]
        _child(["-m", "urbandrive.cli.evaluate", str(run_dir),
                *[arg for net in nets for arg in ("--net", net)], *job["eval_args"],
                "--out", str(run_dir / "eval.json")], log)
        files = {name: (run_dir / name).read_bytes() for name in RESULT_FILES
                 if name != "config.yml" and (run_dir / name).is_file()}
        return {"stopped": False, "files": files, "node": node, "log": _read_log(log)}
    finally:
        shutil.rmtree(root, ignore_errors=True)


def _child(args: list[str], log: Path) -> None:
    """A CLI in a child process that dies with this worker; RuntimeError with its log's
    tail if it fails."""
    with log.open("a") as handle:
        code = subprocess.call([sys.executable, *args], stdout=handle, stderr=subprocess.STDOUT,
                               env=child_env(), preexec_fn=die_with_parent)
    if code != 0:
        raise RuntimeError(f"exit code {code}: {_tail(log)}")


def child_env() -> dict[str, str]:
    return {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _read_log(log: Path) -> str:
    """The task's log, without progress-bar redraws."""
    text = log.read_text(errors="replace") if log.is_file() else ""
    return "\n".join(line.rsplit("\r", 1)[-1] for line in text.splitlines()) + "\n"


def _tail(log: Path, lines: int = 5) -> str:
    text = log.read_text(errors="replace").replace("\r", "\n") if log.is_file() else ""
    return " | ".join(line for line in text.splitlines()[-lines:] if line.strip())


def _train(run_dir: Path, log: Path, store, run: str, token: int) -> bool:
    """``train.py agent --resume run_dir`` in a child; each new checkpoint goes to the
    store. True if the driver asked it to stop (the child then writes a checkpoint, which
    is sent before returning)."""
    import ray

    sent_state = (run_dir / "state.json").read_bytes() if (run_dir / "state.json").is_file() \
        else None
    with log.open("a") as handle:
        child = subprocess.Popen([sys.executable, "-m", "urbandrive.cli.train", "agent",
                                  "--resume", str(run_dir)], stdout=handle,
                                 stderr=subprocess.STDOUT, env=child_env(),
                                 preexec_fn=die_with_parent)
        stop_sent = False
        while child.poll() is None:
            time.sleep(POLL)
            sent_state = _send_new_checkpoint(run_dir, store, run, token, sent_state)
            if not stop_sent and ray.get(store.stopping.remote()):
                child.send_signal(signal.SIGTERM)  # a checkpoint, then exit
                stop_sent = True
        _send_new_checkpoint(run_dir, store, run, token, sent_state)
    if stop_sent:
        return True
    if child.returncode != 0:
        raise RuntimeError(f"exit code {child.returncode}: {_tail(log)}")
    return False


def _send_new_checkpoint(run_dir: Path, store, run: str, token: int,
                         sent_state: bytes | None) -> bytes | None:
    """Send the run's checkpoint to the store if it is newer than the last one sent; the
    ``state.json`` bytes now sent."""
    import ray

    path = run_dir / "state.json"
    if not path.is_file() or path.read_bytes() == sent_state:
        return sent_state
    snapshot = read_snapshot(run_dir)
    if snapshot is None:
        return sent_state
    ray.get(store.put.remote(run, token, snapshot))
    return snapshot["state.json"]


# -- the driver -------------------------------------------------------------------------
class RayStudy(Study):
    """:class:`Study` with its runs as Ray tasks; see the module docstring."""

    def __init__(self, config_path: str | Path, address: str | None, jobs: int | None = None,
                 agents: list[str] | None = None, seeds: list[int] | None = None) -> None:
        super().__init__(config_path, jobs, agents, seeds)
        self.address = address  # None: a Ray on this machine
        self.max_in_flight = jobs  # None: as many as the cluster has CPUs for
        self._store = None

    def run(self) -> int:
        ray = import_ray()
        chosen, specs = self.chosen(), self.pending()
        where = self.address or "a local Ray"
        print(f"study {self.config_path} on {where}: {len(chosen) - len(specs)} runs"
              f" archived, {len(specs)} to do", flush=True)
        failures: list[str] = []
        with self._stop_on_signals():
            vae = self.vae_path()
            if any(s.obs == "latent" for s in specs) and not vae.is_file():
                try:
                    self._prepare_vae(vae)
                except RuntimeError:
                    if not self._stopping:
                        raise
                    return self._finish(failures)
            archive_vae(vae, self.results)
            if specs and not self._stopping:
                failures = self._run_on_ray(ray, specs)
        return self._finish(failures)

    def _run_on_ray(self, ray, specs: list[RunSpec]) -> list[str]:
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        connect_ray(ray, self.address)
        for sig in (signal.SIGINT, signal.SIGTERM):  # ours again, whatever Ray installed
            signal.signal(sig, self._stop)
        try:
            here = NodeAffinitySchedulingStrategy(ray.get_runtime_context().get_node_id(),
                                                  soft=False)
            self._store = ray.remote(num_cpus=0)(RunStore).options(
                scheduling_strategy=here).remote(str(self.out.resolve()))
            task = ray.remote(num_cpus=1, max_calls=1, max_retries=RETRIES,
                              retry_exceptions=False)(run_task)
            with contextlib.ExitStack() as locks:
                mine = [s for s in specs if self._take_lock(locks, s)]
                return self._drive(ray, task, mine)
        finally:
            self._store = None
            ray.shutdown()

    def _take_lock(self, locks: contextlib.ExitStack, spec: RunSpec) -> bool:
        held = locks.enter_context(run_lock(self.out / "locks" / f"{spec.name}.lock"))
        if not held:
            print(f"skip   {spec.name}: another study process has it", flush=True)
        return held

    def _drive(self, ray, task, specs: list[RunSpec]) -> list[str]:
        """Submit the runs (at most ``max_in_flight`` at once when set) and collect each as
        it ends; the failure texts."""
        waiting, running, failures = list(specs), {}, []
        sent = self._files_to_send(specs)
        asked_to_stop = False
        while waiting or running:
            if self._stopping and not asked_to_stop:  # Study._stop set it (Ctrl-C, SIGTERM)
                self._store.request_stop.remote()
                asked_to_stop = True
            while waiting and not self._stopping and \
                    (self.max_in_flight is None or len(running) < self.max_in_flight):
                spec = waiting.pop(0)
                try:
                    self._create_run(spec, self.out / spec.name)
                except RuntimeError as exc:  # a config the run cannot take: named, skipped
                    print(f"FAILED {spec.name}: {exc}", flush=True)
                    failures.append(f"{spec.name}: {exc}")
                    continue
                print(f"start  {spec.name}", flush=True)
                running[task.remote(self._job(spec, sent), self._store)] = spec
            if self._stopping:
                waiting.clear()
            ready, _ = ray.wait(list(running), num_returns=1, timeout=POLL)
            for ref in ready:
                failure = self._collect(ray, ref, running.pop(ref))
                if failure:
                    failures.append(failure)
        return failures

    def _collect(self, ray, ref, spec: RunSpec) -> str | None:
        """A run's task ended: write its files into out/<run>, archive it; the failure text,
        or None."""
        try:
            result = ray.get(ref)
        except ray.exceptions.RayError as exc:
            text = _first_line(exc)
            print(f"FAILED {spec.name}: {text}", flush=True)
            return f"{spec.name}: {text}"
        log = self.out / "logs" / f"{spec.name}.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        with log.open("a") as handle:
            handle.write(f"# node {result['node']}\n{result['log']}")
        if result["stopped"]:
            return None
        run_dir = self.out / spec.name
        write_snapshot(run_dir, result["files"])
        archive_run(run_dir, self.results / "raw" / spec.name)
        print(f"done   {spec.name}", flush=True)
        return None

    def _files_to_send(self, specs: list[RunSpec]) -> dict[str, Any]:
        """The driver's files the runs need (the VAE, net files), each put in Ray's object
        store once: path as the configs name it (and resolved) -> object ref."""
        import ray

        paths = [str(self.vae_path())] if any(s.obs == "latent" for s in specs) else []
        nets = [s.town for s in specs] + [n for s in specs for n in self.eval_nets(s)]
        paths += [net for net in dict.fromkeys(nets) if Path(net).is_file()]
        sent = {}
        for path in paths:
            ref = ray.put(Path(path).read_bytes())
            sent[path] = sent[str(Path(path).resolve())] = ref
        return sent

    def _job(self, spec: RunSpec, sent: dict[str, Any]) -> dict[str, Any]:

        nets = self.eval_nets(spec)
        return {"run": spec.name, "driver_run": str((self.out / spec.name).resolve()),
                "files": sent, "eval_nets": nets,
                "eval_args": ["--episodes", str(self.study["eval_episodes"]), "--seed",
                              str(self.study["eval_seed"]), "--jobs", "1"],
                "versions": _versions()}


def _first_line(exc: BaseException) -> str:
    """The readable cause of a Ray task's failure, in one line."""
    cause = getattr(exc, "cause", None)
    text = str(cause) if cause is not None else str(exc)
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    messages = [line for line in lines if line.startswith(("RuntimeError:", "ValueError:"))]
    return (messages[-1] if messages else lines[-1] if lines else type(exc).__name__)[:500]
