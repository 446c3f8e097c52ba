"""The study: the paper's comparison as one resumable command.

``python train.py study --config studies/paper.yml``

1. Frames from every training town of the study, then one VAE on them (both reused
   when their files exist).
2. Every (agent, town, seed) run, each in its own process (libsumo runs one
   simulation per process), ``jobs`` at a time with one torch thread each. The runs
   with the most work left go first (pixel runs weigh ``PIXEL_COST`` latent ones, by
   episodes left), so a long run never starts last and keeps one core busy alone. A
   run that has a checkpoint resumes from it; a run whose results are archived is
   skipped.
3. Each finished run is evaluated on its training town and the study's unseen towns,
   and its raw files (config.yml, episodes.csv, state.json, eval.json) are copied to
   ``<results>/raw/<run>/``. Commit that folder: it is what the report reads, and what
   lets a study span sessions on fresh machines.
4. The report (:mod:`urbandrive.study.report`) is written from the archived CSVs.

The runner creates each run directory with its full ``config.yml``
(:func:`urbandrive.study.spec.run_config`); the child processes
(:mod:`urbandrive.study.child`) take the run directory, and a spec file for an
evaluation, so no config goes through the command line.

Ctrl-C or SIGTERM stops the running trainings at their next episode with a checkpoint.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shlex
import signal
import subprocess
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from urbandrive.config import ConfigError
from urbandrive.errors import InputNotFoundError
from urbandrive.study.archive import (
    archive_run,
    archive_vae,
    eval_is_current,
    is_archived,
    replace_eval,
)
from urbandrive.study.child import child_command, write_spec
from urbandrive.study.report import write_report
from urbandrive.study.spec import (
    PIXEL_COST,
    RunSpec,
    expand_towns,
    load_study,
    procedural_range,
    run_config,
    run_specs,
    training_towns,
)

logger = logging.getLogger(__name__)

ONLINE_VAE_STEPS = 50  # VAE Adam steps after each rollout in the online-VAE ablation

@contextlib.contextmanager
def run_lock(path: Path):
    """An exclusive, non-blocking lock on ``path`` (``fcntl.flock``, released when the
    process ends, however it ends); yields whether this process got it."""
    import fcntl

    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def format_status(rows: list[dict[str, Any]]) -> str:
    """``train.py study --status``: one line per run, then the totals."""
    lines = [f"{'run':28s} {'status':9s} {'episodes':>9s} {'checkpoint':>10s} {'wall':>8s}"]
    for row in rows:
        lines.append(f"{row['run']:28s} {row['status']:9s}"
                     f" {row['episodes']:>4d}/{row['budget']:<4d} {row['checkpoint_episode']:>10d}"
                     f" {row['wall_time_s'] / 60:>6.0f} m")
    counts = {key: sum(row["status"] == key for row in rows)
              for key in ("archived", "trained", "started", "to do")}
    lines.append(", ".join(f"{count} {key}" for key, count in counts.items()))
    return "\n".join(lines)


class Study:
    """Runs a study config; see the module docstring."""

    def __init__(self, config_path: str | Path, jobs: int | None = None,
                 agents: list[str] | None = None, seeds: list[int] | None = None) -> None:
        self.config_path = Path(config_path)
        self.study = load_study(config_path)
        self.jobs = jobs or self.study["jobs"]
        self.out = Path(self.study["out"])
        self.results = Path(self.study["results"])
        self._children: set[subprocess.Popen] = set()
        self._lock = threading.RLock()  # also taken by the signal handler
        self._stopping = False
        unknown = set(agents or []) - set(self.study["agents"])
        if unknown:
            raise ConfigError(f"--agents: {sorted(unknown)} are not agents of"
                              f" {config_path}; it has {sorted(self.study['agents'])}")
        self.agents = set(agents or self.study["agents"])
        self.seeds = set(seeds) if seeds else None  # None: every seed
        unknown_seeds = (self.seeds or set()) - {spec.seed for spec in run_specs(self.study)}
        if unknown_seeds:
            raise ConfigError(f"--seeds: {sorted(unknown_seeds)} are not seeds of"
                              f" {config_path}")

    # -- the whole study ---------------------------------------------------------------
    def run(self) -> int:
        chosen = self.chosen()
        self._import_reused()
        specs = self.pending()
        logger.info(f"study {self.config_path}: {len(chosen) - len(specs)} runs archived,"
                    f" {len(specs)} to do, {self.jobs} at a time")
        failures: list[str] = []
        with self._stop_on_signals():
            try:
                vae = self.vae_path()
                if any(s.obs == "latent" for s in specs) and not vae.is_file():
                    if self.study["vae"]:
                        raise InputNotFoundError(
                            f"the study's vae {vae} is not there: build it first (for the"
                            " town encoder: bash studies/town_encoder.sh)")
                    self._prepare_vae(vae)
                archive_vae(vae, self.results)
                with ThreadPoolExecutor(max_workers=self.jobs) as pool:
                    failures = [f for f in pool.map(self._run_one, specs) if f]
            except RuntimeError:
                if not self._stopping:  # a failed frame collection or VAE training
                    raise
        return self._finish(failures)

    def _import_reused(self) -> None:
        """Archive the chosen runs that the study takes from another study's archive
        (``reuse``; :mod:`urbandrive.study.reuse`) instead of training them."""
        from urbandrive.study.reuse import import_reused_run

        for spec in self.chosen():
            if spec.agent in self.study["reuse"] and not self.archived(spec):
                config = run_config(self.study, spec, self.vae_path())
                import_reused_run(self.study, spec, config, self.eval_nets(spec),
                                  self.results / "raw" / spec.name)
                source = self.study["reuse"][spec.agent]["study"]
                logger.info(f"reused {spec.name} from {source}")

    def reevaluate(self) -> int:
        """Evaluate the chosen archived runs again from their trained models, for those
        whose archived eval.json predates the current metrics (``METRICS_VERSION``), and
        replace it; then rewrite the report. Resumable the same way: a run done is
        current. A run whose model is not on this machine is named and left as it is."""
        stale = [s for s in self.chosen() if self.archived(s) and not self._eval_current(s)]
        here = [s for s in stale if (self.out / s.name / "final.zip").is_file()]
        for spec in stale:
            if spec not in here:
                logger.warning(f"skip   {spec.name}: no {self.out / spec.name / 'final.zip'}"
                               " here")
        logger.info(f"study {self.config_path}: {len(here)} runs to evaluate again,"
                    f" {self.jobs} at a time")
        with self._stop_on_signals(), ThreadPoolExecutor(max_workers=self.jobs) as pool:
            failures = [f for f in pool.map(self._reevaluate_one, here) if f]
        return self._finish(failures, skipped=len(stale) - len(here))

    def validate(self) -> int:
        """Evaluate every trained run of the chosen ones on the study's validation towns,
        resumably, then write the validation report and its choice
        (:mod:`urbandrive.study.validation`). Runs not trained yet are named and left."""
        from urbandrive.study.validation import (
            check_validation_nets,
            validation_file,
            write_validation_report,
        )

        if not self.study["validation_nets"]:
            raise ConfigError(f"{self.config_path}: no validation_nets to validate on; add"
                              " e.g. 'validation_nets: [procedural_900-919]' (towns neither"
                              " trained on nor held out)")
        try:
            nets = check_validation_nets(self.study)
        except ValueError as exc:
            raise ConfigError(f"{self.config_path}: {exc}") from None
        trained = [s for s in self.chosen() if (self.out / s.name / "final.zip").is_file()]
        for spec in self.chosen():
            if spec in trained or validation_file(self.results, spec).is_file():
                continue  # to validate, or validated before
            why = (f"archived, but its model is not in {self.out}" if self.archived(spec)
                   else "not trained yet")
            logger.warning(f"skip   {spec.name}: {why}")
        todo = [s for s in trained if not validation_file(self.results, s).is_file()]
        logger.info(f"study {self.config_path}: {len(todo)} runs to validate on {len(nets)}"
                    f" towns, {self.jobs} at a time")

        def one(spec: RunSpec) -> str | None:
            def work(run_dir: Path, log: Path) -> None:
                out = validation_file(self.results, spec)
                out.parent.mkdir(parents=True, exist_ok=True)
                self._call(self._evaluation(spec, run_dir, nets, out, "validation",
                                            self.study["validation_episodes"]), log)

            # a trained run's final.zip is complete: validate it beside its evaluation
            return None if self._stopping else self._attempt(spec, work, ".validation")

        with self._stop_on_signals(), ThreadPoolExecutor(max_workers=self.jobs) as pool:
            failures = [f for f in pool.map(one, todo) if f]
        if self._stopping:
            logger.warning("study stopped; run the same command again to resume")
            return 130
        for failure in failures:
            logger.warning(f"failed: {failure}")
        if any(validation_file(self.results, s).is_file() for s in trained):
            report = write_validation_report(self.results, self.study)
            logger.info(f"chosen run: {report['chosen_run']}"
                        f" (see {self.results / 'validation.md'})")
        return 1 if failures else 0

    @contextlib.contextmanager
    def _stop_on_signals(self):
        """Ctrl-C and SIGTERM stop the children with a checkpoint (``_stop``) meanwhile."""
        old = {sig: signal.signal(sig, self._stop) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for sig, handler in old.items():
                signal.signal(sig, handler)

    def _finish(self, failures: list[str], skipped: int = 0) -> int:
        """The exit code; the report is rewritten unless the study was stopped."""
        if self._stopping:
            logger.warning("study stopped; run the same command again to resume")
            return 130
        write_report(self.results, self.study)
        for failure in failures:
            logger.warning(f"failed: {failure}")
        return 1 if failures or skipped else 0

    def _eval_current(self, spec: RunSpec) -> bool:
        return eval_is_current(self.results / "raw" / spec.name)

    def _reevaluate_one(self, spec: RunSpec) -> str | None:
        if self._stopping:
            return None

        def work(run_dir: Path, log: Path) -> None:
            logger.info(f"eval   {spec.name}")
            self._evaluate(spec, run_dir, log)
            replace_eval(run_dir, self.results / "raw" / spec.name)

        return self._attempt(spec, work)

    def status(self) -> list[dict[str, Any]]:
        """Where every run of the study stands, from its files only (safe while the study
        runs): archived, trained (evaluation to do), started, or to do; episodes logged,
        the latest checkpoint's episode, and the wall time so far."""
        from urbandrive.agents.run import RunDir

        rows = []
        for spec in self.chosen():
            run = RunDir(self.out / spec.name)
            if self.archived(spec) and not run.path.is_dir():  # e.g. reused, or trained
                run = RunDir(self.results / "raw" / spec.name)  # on another machine
            state = run.state() if run.path.is_dir() else None
            logged = run.episodes() if (run.path / "episodes.csv").is_file() else []
            if self.archived(spec):
                where = "archived"
            elif state and state.get("finished"):
                where = "trained"
            else:
                where = "started" if state or logged else "to do"
            rows.append({"run": spec.name, "status": where, "episodes": len(logged),
                         "budget": self.study["episodes"],
                         "checkpoint_episode": state["episodes"] if state else 0,
                         "wall_time_s": float(logged[-1]["wall_time"]) if logged else 0.0})
        return rows

    def chosen(self) -> list[RunSpec]:
        """The study's runs of the chosen agents and seeds, in config order."""
        return [s for s in run_specs(self.study) if s.agent in self.agents
                and (self.seeds is None or s.seed in self.seeds)]

    def pending(self) -> list[RunSpec]:
        """The chosen runs not archived yet, most work left first (config order on ties)."""
        return sorted((s for s in self.chosen() if not self.archived(s)), key=self._work_left,
                      reverse=True)

    def _work_left(self, spec: RunSpec) -> float:
        """Episodes left to train, in latent-episode units (for the run order)."""
        from urbandrive.agents.run import RunDir

        run = RunDir(self.out / spec.name)
        state = run.state() if run.path.is_dir() else None
        left = self.study["episodes"] - (state["episodes"] if state else 0)
        return left * (PIXEL_COST if spec.obs == "camera" else 1.0)

    def archived(self, spec: RunSpec) -> bool:
        return is_archived(self.results / "raw" / spec.name)

    def vae_path(self) -> Path:
        """The study's own VAE in its ``out``, or the checkpoint its ``vae`` names (a path,
        or a shipped VAE's name such as ``town``)."""
        from urbandrive.vae.model import vae_path

        return vae_path(self.study["vae"]) if self.study["vae"] else self.out / "vae.pt"

    def _stop(self, signum, _frame) -> None:
        self._stopping = True
        logger.warning(f"study: {signal.Signals(signum).name}, stopping the runs after a"
                       " checkpoint")
        with self._lock:
            for child in self._children:
                child.send_signal(signal.SIGTERM)

    # -- the VAE -----------------------------------------------------------------------
    def _prepare_vae(self, vae: Path) -> None:
        frames = self.out / "frames.npz"
        towns = training_towns(self.study)
        logs = self.out / "logs"
        if not frames.is_file():
            spec = write_spec(logs / "frames.yml", towns=towns, frames=self.study["frames"],
                              seed=0)
            self._call(child_command("frames", frames, spec), logs / "collect.log", threads=0)
        options = self.study["vae_options"] or {"time_limit": self.study["vae_time_limit"],
                                                "epochs": self.study["vae_epochs"]}
        spec = write_spec(logs / "vae.yml", data=[str(frames)], options=dict(options))
        self._call(child_command("vae", vae, spec), logs / "vae.log", threads=0)

    # -- one run -----------------------------------------------------------------------
    def _run_one(self, spec: RunSpec) -> str | None:
        """Train (or resume), evaluate, archive; the failure text, or None."""
        if self._stopping or self.archived(spec):  # archived since: by another study process
            return None

        def train_and_archive(run_dir: Path, log: Path) -> None:
            if self.archived(spec):  # by another study process, while we waited for it
                return
            logger.info(f"start  {spec.name}")
            self._create_run(spec, run_dir)
            self._call(child_command("train", run_dir), log)
            self._evaluate(spec, run_dir, log)
            archive_run(run_dir, self.results / "raw" / spec.name)

        return self._attempt(spec, train_and_archive)

    def _attempt(self, spec: RunSpec, work: Callable[[Path, Path], None],
                 lock: str = "") -> str | None:
        """``work(run_dir, log)`` under the run's lock, then "done"; the failure text, or
        None (also when the study is stopping, and when another study process holds the
        run: two processes never train or evaluate one run at once). ``lock`` names
        another lock of the run, for work that may go on beside those (validation)."""
        try:
            with run_lock(self.out / "locks" / f"{spec.name}{lock}.lock") as held:
                if not held:
                    logger.info(f"skip   {spec.name}: another study process has it")
                    return None
                work(self.out / spec.name, self.out / "logs" / f"{spec.name}.log")
            logger.info(f"done   {spec.name}")
            return None
        except RuntimeError as exc:
            if self._stopping:
                return None
            logger.info(f"FAILED {spec.name}: {exc}")
            return f"{spec.name}: {exc}"

    def _create_run(self, spec: RunSpec, run_dir: Path) -> None:
        """The run directory with its full config.yml, unless it holds one already (the
        child process only ever resumes)."""
        from urbandrive.agents.run import RunDir
        from urbandrive.agents.train import with_online_vae

        run = RunDir(run_dir)
        if (run_dir / "config.yml").is_file():
            return
        try:
            config = run_config(self.study, spec, self.vae_path())
            if spec.online_vae:
                config = with_online_vae(config, run, spec.online_vae, ONLINE_VAE_STEPS)
        except (ValueError, FileNotFoundError) as exc:
            raise RuntimeError(str(exc)) from None
        run.create(config, ["python", "train.py", "study", "--config", str(self.config_path)])

    def eval_nets(self, spec: RunSpec) -> list[str]:
        """The nets a finished run is evaluated on: its training town (unless it trained on
        a procedural pool) and the study's unseen towns, procedural ranges expanded."""
        own = [] if procedural_range(spec.town) else [spec.town]
        return expand_towns([*own, *self.study["eval_nets"]])

    def _evaluate(self, spec: RunSpec, run_dir: Path, log: Path) -> None:
        """The run on :meth:`eval_nets`, into run_dir/eval.json."""
        self._call(self._evaluation(spec, run_dir, self.eval_nets(spec), run_dir /
                                    "eval.json", "eval", self.study["eval_episodes"]), log)

    def _evaluation(self, spec: RunSpec, run_dir: Path, nets: list[str], out: Path,
                    kind: str, episodes: int) -> list[str]:
        """The command of a child evaluating ``run_dir`` on ``nets`` into ``out``; its
        spec is written beside the run's log."""
        spec_file = write_spec(self.out / "logs" / f"{spec.name}.{kind}.yml", net=nets,
                               episodes=episodes, seed=self.study["eval_seed"], jobs=1,
                               out=str(out))
        return child_command("evaluate", run_dir, spec_file)

    def _call(self, command: list[str], log: Path, threads: int = 1) -> None:
        """Run ``command`` (a :mod:`urbandrive.study.child`) in a child process, output
        appended to ``log``; RuntimeError if it fails. ``threads`` caps torch's threads
        (0: as many as it likes)."""
        if self._stopping:
            raise RuntimeError("stopping")
        log.parent.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ)
        if threads and self.jobs > 1:
            env.update(OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
        with log.open("a") as handle:
            handle.write(f"$ {shlex.join(command)}\n")
            handle.flush()
            child = subprocess.Popen(command, stdout=handle,
                                     stderr=subprocess.STDOUT, env=env,
                                     start_new_session=True)  # signals come from us only
            with self._lock:
                self._children.add(child)
                if self._stopping:  # the signal came before the child was registered
                    child.send_signal(signal.SIGTERM)
            code = child.wait()
            with self._lock:
                self._children.discard(child)
        if code != 0:
            raise RuntimeError(f"exit code {code}; see {log}")
