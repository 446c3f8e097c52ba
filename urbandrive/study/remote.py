"""The part of a Ray study that runs on the nodes: the task that trains one run, the
store actor that keeps checkpoints on the driver's machine, and the snapshot format they
exchange (see :mod:`urbandrive.study.cluster` for the whole design).

Kept apart from the driver's code and free of torch, SB3 and the study report, so that a
worker starts its task without importing them; the children it starts do the training.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import yaml

from urbandrive.io import atomic_write
from urbandrive.study.child import child_command, write_spec

POLL = 1.0  # [s] how often a task looks for a new checkpoint and for a stop request
KEEP_STEMS = 2  # checkpoint stems the driver's out/<run>/checkpoints keeps, as RunDir
RAW_FILES = ("config.yml", "episodes.csv", "state.json", "eval.json", "versions.json")
RESULT_FILES = (*RAW_FILES, "final.zip", "competence.json")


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


def versions() -> dict[str, str]:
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
    (driver path -> bytes), the evaluation's settings (EvalSpec fields) and the driver's
    versions."""
    import ray

    here = versions()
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
        spec = write_spec(root / "eval.yml", **job["eval"], net=nets,
                          out=str(run_dir / "eval.json"))
        _child(child_command("evaluate", run_dir, spec), log)
        _name_as_the_driver(run_dir / "eval.json", job["run_key"],
                            dict(zip(nets, job["eval_nets"], strict=True)))
        files = {name: (run_dir / name).read_bytes() for name in RESULT_FILES
                 if name != "config.yml" and (run_dir / name).is_file()}
        return {"stopped": False, "files": files, "node": node, "log": _read_log(log)}
    finally:
        shutil.rmtree(root, ignore_errors=True)


def _name_as_the_driver(path: Path, run_key: str, nets: dict[str, str]) -> None:
    """Key ``eval.json`` by the run and nets as the driver names them (the local runner's
    keys), not by this node's private paths."""
    report = json.loads(path.read_text())
    named = {run_key: {nets.get(net, net): result for per_net in report.values()
                       for net, result in per_net.items()}}
    path.write_text(json.dumps(named, indent=2))


def _child(command: list[str], log: Path) -> None:
    """``command`` in a child process that dies with this worker; RuntimeError with its
    log's tail if it fails."""
    with log.open("a") as handle:
        code = subprocess.call(command, stdout=handle, stderr=subprocess.STDOUT,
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
    """The child that trains ``run_dir`` (:mod:`urbandrive.study.child`); each new
    checkpoint goes to the store. True if the driver asked it to stop (the child then
    writes a checkpoint, which is sent before returning)."""
    import ray

    sent_state = (run_dir / "state.json").read_bytes() if (run_dir / "state.json").is_file() \
        else None
    with log.open("a") as handle:
        child = subprocess.Popen(child_command("train", run_dir), stdout=handle,
                                 stderr=subprocess.STDOUT, env=child_env(),
                                 preexec_fn=die_with_parent)
        stop_sent = False
        while child.poll() is None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.wait(timeout=POLL)  # back at once when the child ends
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
