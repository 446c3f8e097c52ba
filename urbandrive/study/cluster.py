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

Every node needs the same urbandrive and Ray (``pip install 'urbandrive[ray]'``); a
task on a node with other versions fails with one line naming both. The driver builds no
env of its own, and nothing is imported into the workers before their task starts.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import tempfile
from pathlib import Path
from typing import Any

from urbandrive.config import ConfigError
from urbandrive.study.archive import archive_run, archive_vae
from urbandrive.study.remote import POLL, RunStore, run_task, versions, write_snapshot
from urbandrive.study.runner import Study, run_lock
from urbandrive.study.spec import RunSpec

logger = logging.getLogger(__name__)

RETRIES = 3  # tries of a run after its first, when its worker or node dies


def import_ray():
    """Ray, or one clear line on how to install it."""
    try:
        import ray
    except ImportError:
        raise ConfigError("--ray needs Ray: pip install 'urbandrive[ray]'") from None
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
    refused = getattr(ray.exceptions, "AuthenticationError", ())
    with tempfile.TemporaryFile() as chatter, _stderr_to(chatter):
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)
        except refused:
            raise ConfigError(
                f"--ray {address}: the cluster asks for Ray's authentication token, and this"
                " machine has none (or another); copy the head's ~/.ray/auth_token here, or"
                " point RAY_AUTH_TOKEN_PATH at a copy (docs/cluster.md)") from None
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
        self._import_reused()
        chosen, specs = self.chosen(), self.pending()
        where = self.address or "a local Ray"
        logger.info(f"study {self.config_path} on {where}: {len(chosen) - len(specs)} runs"
                    f" archived, {len(specs)} to do")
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
            logger.info(f"skip   {spec.name}: another study process has it")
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
                    logger.info(f"FAILED {spec.name}: {exc}")
                    failures.append(f"{spec.name}: {exc}")
                    continue
                logger.info(f"start  {spec.name}")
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
            logger.info(f"FAILED {spec.name}: {text}")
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
        logger.info(f"done   {spec.name}")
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
                "run_key": str(self.out / spec.name),  # as the local runner names the run
                "files": sent, "eval_nets": nets,
                "eval": {"episodes": self.study["eval_episodes"],
                         "seed": self.study["eval_seed"], "jobs": 1},  # EvalSpec fields
                "versions": versions()}


def _first_line(exc: BaseException) -> str:
    """The readable cause of a Ray task's failure, in one line."""
    cause = getattr(exc, "cause", None)
    text = str(cause) if cause is not None else str(exc)
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    messages = [line for line in lines if line.startswith(("RuntimeError:", "ValueError:"))]
    return (messages[-1] if messages else lines[-1] if lines else type(exc).__name__)[:500]
