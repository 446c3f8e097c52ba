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
4. The report (:mod:`urbandrive.study_report`) is written from the archived CSVs.

Ctrl-C or SIGTERM stops the running trainings at their next episode with a checkpoint.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from urbandrive.config import ConfigError, load_yaml_config, make_config, overlay
from urbandrive.hyperparams import check_profile

PIXEL_COST = 20.0  # a pixel episode's wall time over a latent one's (docs/bench/agents.json)

STUDY_DEFAULTS: dict[str, Any] = {
    "out": "runs/study",  # run directories with checkpoints (git-ignored)
    "results": "docs/results/study",  # archived raw files and the report (committed)
    "frames": 10000,  # VAE training frames, split evenly over the training towns
    "vae_time_limit": 600.0,  # [s]
    "vae_epochs": 30,
    "episodes": 100,  # training episodes per run
    "eval_episodes": 20,
    "eval_seed": 1000,
    "eval_nets": [],  # towns no agent trains on, for the generalisation matrix
    "jobs": 2,  # runs at once, one torch thread each
    "env": {},  # env overrides for every run (e.g. latent extras)
    "agents": {},  # name -> {algo, obs, profile, hyperparams: [key=value, ...], env: {...}}; an
    #                agent's env overrides go over the study's (lists are replaced)
    "runs": [],  # [{towns: [...], agents: [...], seeds: [...]}, ...]
    "baseline": None,  # the agent every other one is compared with
}
RAW_FILES = ("config.yml", "episodes.csv", "state.json", "eval.json", "versions.json")


@dataclass(frozen=True)
class RunSpec:
    agent: str
    algo: str
    obs: str
    town: str
    seed: int
    hyperparams: tuple[str, ...] = ()
    profile: str = "sb3"  # hyperparameter profile (urbandrive/hyperparams/profiles/)
    online_vae: str | None = None  # scratch | pretrained: the online-VAE ablation

    @property
    def town_name(self) -> str:
        """The town's short name (a path's file stem)."""
        return Path(self.town).name.split(".")[0]

    @property
    def name(self) -> str:
        return f"{self.agent}_{self.town_name}_s{self.seed}"


def load_study(path: str | Path) -> dict[str, Any]:
    """The study config merged over :data:`STUDY_DEFAULTS`, checked."""
    given = load_yaml_config(path)
    overlay({key: None for key in STUDY_DEFAULTS}, {key: None for key in given})  # keys
    study = {**STUDY_DEFAULTS, **given}
    if not study["agents"] or not study["runs"]:
        raise ConfigError(f"{path}: a study needs 'agents' and 'runs'")
    try:
        make_config(study["env"])
    except ConfigError as exc:
        raise ConfigError(f"{path}: env: {exc}") from None
    for name, agent in study["agents"].items():
        unknown = set(agent) - {"algo", "obs", "profile", "hyperparams", "online_vae", "env"}
        if unknown or "algo" not in agent or "obs" not in agent:
            raise ConfigError(f"{path}: agent '{name}' needs 'algo' and 'obs' (and may have"
                              f" 'profile', 'hyperparams', 'online_vae', 'env'); got keys"
                              f" {sorted(agent)}")
        try:
            check_profile(agent.get("profile", "sb3"))
        except ValueError as exc:
            raise ConfigError(f"{path}: agent '{name}': {exc}") from None
        if agent.get("env"):  # the study's own env was checked above
            try:
                make_config(agent_env(study, name))
            except ConfigError as exc:
                raise ConfigError(f"{path}: agent '{name}': {exc}") from None
    for group in study["runs"]:
        if set(group) != {"towns", "agents", "seeds"}:
            raise ConfigError(f"{path}: each entry of 'runs' has towns, agents and seeds;"
                              f" got {sorted(group)}")
        missing = set(group["agents"]) - set(study["agents"])
        if missing:
            raise ConfigError(f"{path}: runs name undefined agents {sorted(missing)}")
    return study


def agent_env(study: dict[str, Any], agent: str) -> dict[str, Any]:
    """The env overrides of an agent's runs: its own ``env`` over the study's."""
    return overlay(study["env"], study["agents"][agent].get("env") or {}, strict=False)


def run_specs(study: dict[str, Any]) -> list[RunSpec]:
    """All runs of the study, pixel (slowest) runs first."""
    specs = []
    for group in study["runs"]:
        for town in group["towns"]:
            for agent in group["agents"]:
                for seed in group["seeds"]:
                    a = study["agents"][agent]
                    specs.append(RunSpec(agent, a["algo"], a["obs"], town, int(seed),
                                         tuple(a.get("hyperparams", [])),
                                         a.get("profile", "sb3"), a.get("online_vae")))
    unique = list(dict.fromkeys(specs))
    return sorted(unique, key=lambda s: (s.obs != "camera", s.town, s.agent, s.seed))


def training_towns(study: dict[str, Any]) -> list[str]:
    return list(dict.fromkeys(town for group in study["runs"] for town in group["towns"]))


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
        specs = self.pending()
        print(f"study {self.config_path}: {len(chosen) - len(specs)} runs archived,"
              f" {len(specs)} to do, {self.jobs} at a time", flush=True)
        failures: list[str] = []
        with self._stop_on_signals():
            try:
                self._write_env_overrides()
                vae = self.vae_path()
                if any(s.obs == "latent" for s in specs) and not vae.is_file():
                    self._prepare_vae(vae)
                self._archive_vae(vae)
                with ThreadPoolExecutor(max_workers=self.jobs) as pool:
                    failures = [f for f in pool.map(self._run_one, specs) if f]
            except RuntimeError:
                if not self._stopping:  # a failed frame collection or VAE training
                    raise
        return self._finish(failures)

    def reevaluate(self) -> int:
        """Evaluate the chosen archived runs again from their trained models, for those
        whose archived eval.json predates the current metrics (``METRICS_VERSION``), and
        replace it; then rewrite the report. Resumable the same way: a run done is
        current. A run whose model is not on this machine is named and left as it is."""
        stale = [s for s in self.chosen() if self.archived(s) and not self._eval_current(s)]
        here = [s for s in stale if (self.out / s.name / "final.zip").is_file()]
        for spec in stale:
            if spec not in here:
                print(f"skip   {spec.name}: no {self.out / spec.name / 'final.zip'} here",
                      file=sys.stderr)
        print(f"study {self.config_path}: {len(here)} runs to evaluate again,"
              f" {self.jobs} at a time", flush=True)
        with self._stop_on_signals(), ThreadPoolExecutor(max_workers=self.jobs) as pool:
            failures = [f for f in pool.map(self._reevaluate_one, here) if f]
        return self._finish(failures, skipped=len(stale) - len(here))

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
            print("study stopped; run the same command again to resume", file=sys.stderr)
            return 130
        from urbandrive.study_report import write_report

        write_report(self.results, self.study)
        for failure in failures:
            print(f"failed: {failure}", file=sys.stderr)
        return 1 if failures or skipped else 0

    def _eval_current(self, spec: RunSpec) -> bool:
        from urbandrive.metrics import METRICS_VERSION

        report = json.loads((self.results / "raw" / spec.name / "eval.json").read_text())
        return all(result["summary"].get("metrics_version") == METRICS_VERSION
                   for per_net in report.values() for result in per_net.values())

    def _reevaluate_one(self, spec: RunSpec) -> str | None:
        if self._stopping:
            return None

        def work(run_dir: Path, log: Path) -> None:
            print(f"eval   {spec.name}", flush=True)
            self._evaluate(spec, run_dir, log)
            target = self.results / "raw" / spec.name / "eval.json"
            partial = target.with_name("eval.json.partial")
            shutil.copy2(run_dir / "eval.json", partial)
            os.replace(partial, target)

        return self._attempt(spec, work)

    def status(self) -> list[dict[str, Any]]:
        """Where every run of the study stands, from its files only (safe while the study
        runs): archived, trained (evaluation to do), started, or to do; episodes logged,
        the latest checkpoint's episode, and the wall time so far."""
        from urbandrive.agents.run import RunDir

        rows = []
        for spec in self.chosen():
            run = RunDir(self.out / spec.name)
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
        return (self.results / "raw" / spec.name / "eval.json").is_file()

    def vae_path(self) -> Path:
        return self.out / "vae.pt"

    def _stop(self, signum, _frame) -> None:
        self._stopping = True
        print(f"study: {signal.Signals(signum).name}, stopping the runs after a checkpoint",
              file=sys.stderr, flush=True)
        with self._lock:
            for child in self._children:
                child.send_signal(signal.SIGTERM)

    # -- the VAE -----------------------------------------------------------------------
    def _prepare_vae(self, vae: Path) -> None:
        frames = self.out / "frames.npz"
        towns = training_towns(self.study)
        if not frames.is_file():
            nets = [arg for town in towns for arg in ("--net", town)]
            self._call(["collect", *nets, "--frames", str(self.study["frames"]), "--out",
                        str(frames)], self.out / "logs" / "collect.log", threads=0)
        self._call(["vae", "--data", str(frames), "--out", str(vae), "--time-limit",
                    str(self.study["vae_time_limit"]), "--epochs",
                    str(self.study["vae_epochs"])], self.out / "logs" / "vae.log", threads=0)

    def _write_env_overrides(self) -> None:
        """The study's env overrides as the file new runs are created with (rewritten at
        every start, so edits to the study apply to runs not yet begun)."""
        import yaml

        from urbandrive.io import atomic_write_text

        self.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.out / "env.yml", yaml.safe_dump(self.study["env"]))
        for agent in self.study["agents"]:
            if self.study["agents"][agent].get("env"):
                atomic_write_text(self._env_file(agent),
                                  yaml.safe_dump(agent_env(self.study, agent)))

    def _env_file(self, agent: str) -> Path:
        own = self.study["agents"][agent].get("env")
        return self.out / (f"env_{agent}.yml" if own else "env.yml")

    def _archive_vae(self, vae: Path) -> None:
        """Copy the VAE's training record (history CSV, loss and reconstruction PNGs)
        and its SHA-256 to ``<results>/vae/``; the checkpoint itself stays in ``out``."""
        if not vae.is_file():
            return
        from urbandrive.io import atomic_write_text, file_sha256

        target = self.results / "vae"
        target.mkdir(parents=True, exist_ok=True)
        for suffix in (".history.csv", ".losses.png", ".recon.png"):
            source = vae.with_name(vae.stem + suffix)
            if source.is_file():
                shutil.copy2(source, target / f"vae{suffix}")
        atomic_write_text(target / "vae.sha256", file_sha256(vae) + "\n")

    # -- one run -----------------------------------------------------------------------
    def _run_one(self, spec: RunSpec) -> str | None:
        """Train (or resume), evaluate, archive; the failure text, or None."""
        if self._stopping or self.archived(spec):  # archived since: by another study process
            return None

        def work(run_dir: Path, log: Path) -> None:
            print(f"start  {spec.name}", flush=True)
            self._call(self._train_args(spec, run_dir), log)
            self._evaluate(spec, run_dir, log)
            self._archive(spec, run_dir)

        return self._attempt(spec, work)

    def _attempt(self, spec: RunSpec, work: Callable[[Path, Path], None]) -> str | None:
        """``work(run_dir, log)``, then "done"; the failure text, or None (also when the
        study is stopping)."""
        try:
            work(self.out / spec.name, self.out / "logs" / f"{spec.name}.log")
            print(f"done   {spec.name}", flush=True)
            return None
        except RuntimeError as exc:
            if self._stopping:
                return None
            print(f"FAILED {spec.name}: {exc}", flush=True)
            return f"{spec.name}: {exc}"

    def _evaluate(self, spec: RunSpec, run_dir: Path, log: Path) -> None:
        """evaluate.py on the run's town and the unseen towns, into run_dir/eval.json."""
        nets = [arg for net in dict.fromkeys([spec.town, *self.study["eval_nets"]])
                for arg in ("--net", net)]
        self._call([str(run_dir), *nets, "--episodes", str(self.study["eval_episodes"]),
                    "--seed", str(self.study["eval_seed"]), "--jobs", "1", "--out",
                    str(run_dir / "eval.json")], log, module="urbandrive.cli.evaluate")

    def _train_args(self, spec: RunSpec, run_dir: Path) -> list[str]:
        if (run_dir / "config.yml").is_file():
            return ["agent", "--resume", str(run_dir)]
        env_file = self._env_file(spec.agent)
        args = ["agent", "--algo", spec.algo, "--obs", spec.obs, "--net", spec.town,
                "--seed", str(spec.seed), "--episodes", str(self.study["episodes"]),
                "--out", str(run_dir), "--config", str(env_file)]
        if spec.obs == "latent":
            args += ["--vae", str(self.vae_path())]
        if spec.hyperparams:
            args += ["--hyperparams", *spec.hyperparams]
        if spec.profile != "sb3":
            args += ["--profile", spec.profile]
        if spec.online_vae:
            args += ["--online-vae", spec.online_vae]
        return args

    def _archive(self, spec: RunSpec, run_dir: Path) -> None:
        target = self.results / "raw" / spec.name
        partial = target.with_name(target.name + ".partial")
        shutil.rmtree(partial, ignore_errors=True)
        partial.mkdir(parents=True)
        for name in RAW_FILES:
            if (run_dir / name).is_file():
                shutil.copy2(run_dir / name, partial / name)
        shutil.rmtree(target, ignore_errors=True)
        partial.rename(target)  # eval.json appears in raw/ only with the rest

    def _call(self, args: list[str], log: Path, module: str = "urbandrive.cli.train",
              threads: int = 1) -> None:
        """Run a CLI in a child process, output appended to ``log``; RuntimeError if it
        fails. ``threads`` caps torch's threads (0: as many as it likes)."""
        if self._stopping:
            raise RuntimeError("stopping")
        log.parent.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ)
        if threads and self.jobs > 1:
            env.update(OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
        with log.open("a") as handle:
            handle.write(f"$ python -m {module} {' '.join(args)}\n")
            handle.flush()
            child = subprocess.Popen([sys.executable, "-m", module, *args], stdout=handle,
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
