"""A training run directory: everything needed to reproduce, resume and evaluate.

```
runs/NAME/
  config.yml        algo, observation, env config, hyperparameters, budget, seed
  command.txt       the command line that created the run
  versions.json     torch, SB3, SUMO, urbandrive versions
  episodes.csv      one row per training episode (appended and flushed as they end)
  state.json        the latest complete checkpoint (written last, atomically)
  checkpoints/      ep_NNNNNN.zip (+ ep_NNNNNN.replay.pkl for off-policy agents)
  tb/               TensorBoard logs
  final.zip         the trained agent
```

Every file is written atomically; ``state.json`` only ever names checkpoint files that
are complete, so a run killed at any moment resumes from its last checkpoint.
"""

from __future__ import annotations

import csv
import io
import json
import os
import platform
import shlex
import shutil
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from urbandrive.agents.run_config import RunConfig
from urbandrive.errors import InputNotFoundError, RunDirError
from urbandrive.io import atomic_write, atomic_write_text
from urbandrive.results import results_path

CSV_FIELDS = ["episode", "timesteps", "return", "length", "distance", "road_covered",
              "mean_speed", "reason", "lateral_rmse", "success", "wall_time", "train_time"]
# wall_time [s]: the run's training wall clock at the episode's end; train_time [s]: the
# part of it spent in gradient updates (between rollouts), both over all sessions
KEEP_CHECKPOINTS = 2


class RunDir:
    """Files of one run; see the module docstring for the layout."""

    def __init__(self, path: str | Path) -> None:
        self.path = results_path(path)  # an archive's path under docs/ maps to results/
        # called with (checkpoints folder, stem) after the model files are written and
        # before state.json names them: other parts of a run save their state beside it
        self.checkpoint_hooks: list[Callable[[Path, str], None]] = []

    # -- creation --------------------------------------------------------------------
    def create(self, config: RunConfig | dict[str, Any], argv: list[str]) -> None:
        """Start a new run; refuses a folder that already holds one."""
        if not isinstance(config, RunConfig):  # a mapping: the fields it lacks at their defaults
            config = RunConfig.from_dict(config, complete=False)
        if (self.path / "config.yml").exists():
            raise RunDirError(f"{self.path} already holds a run; resume it with --resume"
                              f" {self.path}, or choose another --out")
        self.check_writable()
        self.check_space(estimate_run_bytes(config))
        atomic_write_text(self.path / "config.yml", config.dump())
        atomic_write_text(self.path / "command.txt", shlex.join(argv) + "\n")
        atomic_write_text(self.path / "versions.json", json.dumps(versions(), indent=2))

    def check_writable(self) -> None:
        """Fail before training if the folder cannot be written."""
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.path / ".write_test", "ok")
            (self.path / ".write_test").unlink()
        except OSError as exc:
            raise RunDirError(f"cannot write the run directory {self.path}: {exc}") from None

    def check_space(self, needed: int) -> None:
        """Fail before training if the disk cannot hold the run's checkpoints."""
        free = shutil.disk_usage(self.path).free
        if free < needed:
            raise RunDirError(f"the run directory {self.path} has {free / 1e9:.2f} GB free, but"
                              f" this run's checkpoints need about {needed / 1e9:.2f} GB (replay"
                              " buffer included); free some space or choose another --out")

    def load_config(self) -> RunConfig:
        """The run's ``config.yml``."""
        path = self.path / "config.yml"
        if not path.is_file():
            raise InputNotFoundError(f"{self.path} is not a run directory (no config.yml)")
        return RunConfig.load(path)

    # -- episodes.csv ----------------------------------------------------------------
    @property
    def csv_path(self) -> Path:
        return self.path / "episodes.csv"

    def append_episode(self, row: dict[str, Any]) -> None:
        """Append one row; a file begun by an older version keeps its own columns."""
        new = not self.csv_path.exists() or self.csv_path.stat().st_size == 0
        fields = CSV_FIELDS if new else self._csv_header()
        with self.csv_path.open("a", newline="") as handle:
            writer = csv.DictWriter(handle, fields)
            if new:
                writer.writeheader()
            writer.writerow({key: row.get(key, "") for key in fields})
            handle.flush()
            os.fsync(handle.fileno())

    def _csv_header(self) -> list[str]:
        with self.csv_path.open(newline="") as handle:
            return next(csv.reader(handle), None) or CSV_FIELDS

    def episodes(self) -> list[dict[str, str]]:
        """Complete rows of ``episodes.csv`` (a torn last line is skipped)."""
        if not self.csv_path.exists():
            return []
        with self.csv_path.open(newline="") as handle:
            reader = csv.DictReader(handle)
            header = reader.fieldnames or []
            rows = [row for row in reader if None not in row.values() and len(row) == len(header)]
        missing = [name for name in CSV_FIELDS if name not in header]  # older runs' files
        return [{**{name: "" for name in missing}, **row} for row in rows]

    def keep_episodes(self, count: int) -> None:
        """Keep the first ``count`` rows; later ones (after the checkpoint being resumed)
        move to ``episodes.discarded.csv`` so nothing is silently lost. The file keeps
        its own columns (an older version's, for a run begun by one)."""
        rows = self.episodes()
        fields = self._csv_header() if self.csv_path.exists() else CSV_FIELDS
        kept, dropped = rows[:count], rows[count:]
        if dropped:
            with (self.path / "episodes.discarded.csv").open("a", newline="") as handle:
                csv.DictWriter(handle, fields, extrasaction="ignore").writerows(dropped)
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(kept)
        atomic_write_text(self.csv_path, buffer.getvalue())

    # -- checkpoints -----------------------------------------------------------------
    def save_checkpoint(self, model: BaseAlgorithm, episodes: int, wall_time: float,
                        finished: bool = False, lost_episodes: int = 0) -> dict[str, Any]:
        """Write model (and replay buffer) files, then point ``state.json`` at them."""
        folder = self.path / "checkpoints"
        stem = f"ep_{episodes:06d}"
        _save_model(model, folder / f"{stem}.zip")
        for hook in self.checkpoint_hooks:
            hook(folder, stem)
        state = {"episodes": episodes, "timesteps": int(model.num_timesteps),
                 "wall_time": wall_time, "checkpoint": f"checkpoints/{stem}.zip",
                 "replay_buffer": None, "finished": finished,
                 "lost_episodes": lost_episodes}  # cut short by an env worker that died
        if isinstance(model, OffPolicyAlgorithm):
            buffer = io.BytesIO()
            model.save_replay_buffer(buffer)
            with atomic_write(folder / f"{stem}.replay.pkl") as handle:
                handle.write(buffer.getvalue())
            state["replay_buffer"] = f"checkpoints/{stem}.replay.pkl"
        atomic_write_text(self.path / "state.json", json.dumps(state, indent=2))
        self._prune_checkpoints(keep=stem)
        return state

    def save_final(self, model: BaseAlgorithm) -> Path:
        _save_model(model, self.path / "final.zip")
        return self.path / "final.zip"

    def state(self) -> dict[str, Any] | None:
        """The latest complete checkpoint, or None before the first one."""
        path = self.path / "state.json"
        return json.loads(path.read_text()) if path.is_file() else None

    def model_path(self) -> Path:
        """``final.zip``, else the latest checkpoint."""
        if (self.path / "final.zip").is_file():
            return self.path / "final.zip"
        state = self.state()
        if state is None:
            raise InputNotFoundError(f"{self.path} has no model yet (no final.zip and no"
                                     " checkpoint); train it with 'train.py agent'")
        return self.path / state["checkpoint"]

    def _prune_checkpoints(self, keep: str) -> None:
        stems = sorted({p.name.split(".")[0] for p in (self.path / "checkpoints").glob("ep_*")})
        for stem in stems[:-KEEP_CHECKPOINTS]:
            if stem == keep:
                continue
            for path in (self.path / "checkpoints").glob(f"{stem}.*"):
                path.unlink()
        for path in (self.path / "checkpoints").glob("*.replay.pkl"):
            if not path.name.startswith(keep):  # one replay buffer is enough (they are big)
                path.unlink()


def estimate_run_bytes(config: Mapping[str, Any]) -> int:
    """Rough disk need of a run [bytes]: the kept replay buffer (observations stored twice,
    as SB3 does), two model checkpoints and the final model, plus logs."""
    observation = config.get("env", {}).get("observation", {})
    if observation.get("type") == "camera":
        camera = {"width": 64, "height": 64, **observation.get("camera", {})}
        obs_bytes = camera["width"] * camera["height"] * 3
    else:
        obs_bytes = 4 * (64 + 4)  # float32 latent and extras
    buffer = int(config.get("hyperparams", {}).get("buffer_size", 0)) * 2 * obs_bytes
    model = 3 * 8_000_000 if observation.get("type") == "camera" else 3 * 1_000_000
    return buffer + model + 20_000_000


def _save_model(model: BaseAlgorithm, path: Path) -> None:
    buffer = io.BytesIO()
    model.save(buffer)
    with atomic_write(path) as handle:
        handle.write(buffer.getvalue())


def versions() -> dict[str, str]:
    import stable_baselines3
    import torch

    import urbandrive
    from urbandrive.sim.sumo import sumo_version

    return {"urbandrive": urbandrive.__version__, "torch": torch.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "gymnasium": gymnasium.__version__, "sumo": sumo_version(),
            "python": sys.version.split()[0], "platform": platform.platform()}
