"""The pipeline: frames -> VAE -> SAC on the latent -> evaluation, on one town, reusing
the steps whose files exist. Its settings are :class:`PipelineSettings`, whose defaults are the
profile ``urbandrive/profiles/pipeline.yml``; ``python train.py`` runs it with them.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from urbandrive.agents.run import RunDir
from urbandrive.agents.train import agent_config, run_draft, train_agent
from urbandrive.config import TypedConfig, load_yaml_config, make_config, overlay, yaml_load
from urbandrive.drivers import DriverOptions
from urbandrive.errors import CheckpointError
from urbandrive.io import atomic_write_text
from urbandrive.metrics import format_summary, summarize
from urbandrive.vae.data import (
    COLLECT_DRIVER,
    collect_frames,
    load_datasets,
    load_labels,
    load_semantic,
    load_traffic_masks,
    save_frames,
)
from urbandrive.vae.train import VAETrainConfig, save_outputs, train_vae

logger = logging.getLogger(__name__)

PROFILE = "pipeline.yml"  # in urbandrive/profiles/


@dataclass(eq=False)
class PipelineSettings(TypedConfig):
    """The pipeline's settings; see ``urbandrive/profiles/pipeline.yml`` for each."""

    net: str = "grid"
    frames: int = 10000
    seed: int = 0
    data_dir: str = "data"
    model_dir: str = "models"
    run_dir: str = "runs"
    vae: dict[str, Any] = field(default_factory=dict)  # VAETrainConfig fields
    episodes: int | None = None
    max_episodes: int = 100
    stop_at_success: float | None = 1.0
    competence_episodes: int = 10
    checkpoint_every: int = 10  # [episodes]
    eval_episodes: int = 20
    eval_seed: int = 1000
    backend: str = "sb3"
    demonstrations: int = 0  # [steps]
    sac_hyperparams: list[str] = field(default_factory=list)
    sb3_hyperparams: list[str] = field(default_factory=list)
    env: dict[str, Any] = field(default_factory=dict)  # env overrides of every step
    hyperparams: list[str] = field(default_factory=list)  # the user's, over the profile's
    config: str | None = None  # a YAML file of env overrides; its name joins the files'
    fresh: bool = False  # redo every step

    @property
    def vae_config(self) -> VAETrainConfig:
        return VAETrainConfig(**{**self.vae, "seed": self.seed})

    @property
    def name(self) -> str:
        """What the frames', VAE's and run's files are named by: the town, and the
        ``config`` file's name when there is one (another env is another file)."""
        name = Path(self.net).name.split(".")[0]
        return f"{name}_{Path(self.config).name.split('.')[0]}" if self.config else name


def pipeline_profile() -> PipelineSettings:
    """The pipeline's settings as the profile file gives them."""
    text = files("urbandrive.profiles").joinpath(PROFILE).read_text()
    return PipelineSettings.from_dict(yaml_load(text), f"urbandrive/profiles/{PROFILE}")


def run_pipeline(settings: PipelineSettings, command: list[str]) -> dict[str, Any]:
    """Frames -> VAE -> SAC on the latent -> evaluation, reusing finished steps (all redone
    with ``settings.fresh``). ``command``: the command line, for the run's command.txt.
    Returns the files and the evaluation's summary."""
    start, times = time.perf_counter(), {}
    overrides = load_yaml_config(settings.config) if settings.config else {}
    make_config(overrides)  # a bad key or value now, before anything is written
    frames = Path(settings.data_dir) / f"frames_{settings.name}.npz"
    vae = Path(settings.model_dir) / f"vae_{settings.name}.pt"
    run = RunDir(Path(settings.run_dir) / f"sac_latent_{settings.name}_s{settings.seed}")
    competence = competence_stop(settings.stop_at_success, settings.episodes,
                                 settings.competence_episodes)
    if settings.fresh or not frames.is_file():
        collect([settings.net], settings.frames, settings.seed, frames, overrides or None)
    else:
        logger.info(f"reusing frames {frames}")
    times["collect"] = _lap(start)
    if settings.fresh or not vae.is_file():
        train_vae_file([str(frames)], vae, settings.vae_config)
    else:
        logger.info(f"reusing VAE {vae}")
    times["vae"] = _lap(start, times)
    if settings.fresh and run.path.exists():
        shutil.rmtree(run.path)
    if not (run.path / "config.yml").exists():
        run.create(_agent_config(settings, vae, overrides, competence), command)
    state = train_agent(run)
    stopped = f", competent at episode {state['competent_at']} (the agent kept)" \
        if state.get("competent_at") else ""
    logger.info(f"agent: {state['episodes']} episodes, {state['timesteps']} steps{stopped};"
                f" run {run.path}")
    times["agent"] = _lap(start, times)
    from urbandrive.agents.evaluation import evaluate_in_parallel

    summary = summarize(evaluate_in_parallel(run.path, settings.eval_episodes,
                                             settings.eval_seed))
    atomic_write_text(run.path / "eval.json", json.dumps(summary, indent=2))
    times["evaluate"] = _lap(start, times)
    logger.info(f"== SAC + VAE on {settings.net}, {settings.eval_episodes} evaluation"
                f" episodes\n{format_summary(summary)}")
    steps = ", ".join(f"{step} {seconds:.0f} s" for step, seconds in times.items())
    logger.info(f"\nframes {frames}\nVAE {vae}\nrun {run.path} (eval.json, episodes.csv,"
                f" final.zip)\ntotal {time.perf_counter() - start:.0f} s ({steps})")
    return {"frames": frames, "vae": vae, "run": run.path, "summary": summary}


def _agent_config(settings: PipelineSettings, vae: Path, overrides: dict[str, Any], competence):
    """The pipeline's SAC run: the profile's hyperparameters, then the user's."""
    extra = settings.sb3_hyperparams if settings.backend == "sb3" else []
    draft = run_draft("sac", "latent", settings.net, settings.seed,
                      settings.episodes or settings.max_episodes,
                      env=overlay(overrides, settings.env, strict=False),
                      checkpoint_every=settings.checkpoint_every, backend=settings.backend,
                      demonstrations={"steps": settings.demonstrations}
                      if settings.demonstrations else None)
    config = agent_config(draft, [*extra, *settings.sac_hyperparams, *settings.hyperparams],
                          str(vae))
    if competence is not None:
        config.competence = competence.as_config()
    return config


def competence_stop(threshold: float | None, fixed_episodes: int | None, episodes: int):
    """The stop on competence at success rate ``threshold`` over ``episodes`` evaluation
    episodes, or None: off (no threshold), or a fixed budget of ``fixed_episodes`` (which
    wins, and says so)."""
    from urbandrive.agents.competence import CompetenceSettings

    if threshold is None:
        return None
    if fixed_episodes is not None:
        logger.info(f"--episodes {fixed_episodes}: a fixed budget, no stop on competence")
        return None
    settings = CompetenceSettings(threshold=threshold, episodes=episodes)
    settings.check()
    return settings


def _lap(start: float, times: dict[str, float] | None = None) -> float:
    """[s] since ``start`` less the steps already timed."""
    return time.perf_counter() - start - sum((times or {}).values())


def train_vae_file(data_paths: list[str], out: Path, config: VAETrainConfig) -> Path:
    """Train a VAE on the frame datasets ``data_paths`` and write it (with its curves) to
    ``out``; prints what it wrote."""
    frames, camera, datasets = load_datasets(data_paths)
    labels = np.concatenate([load_labels(path) for path in data_paths]) \
        if config.stop_probe_r2 is not None else None
    start = time.perf_counter()
    masks = np.concatenate([load_traffic_masks(path) for path in data_paths]) \
        if config.traffic_weight else None
    semantic = _load_semantic(data_paths) if config.town_encoder else None
    model, history = train_vae(frames, config, labels=labels, traffic_masks=masks,
                               semantic=semantic)
    elapsed = time.perf_counter() - start
    paths = save_outputs(out, model, camera, frames, history, config, datasets)
    best = min(history, key=lambda h: h.val_loss)
    logger.info(f"trained on {len(frames)} frames in {elapsed:.0f} s ({len(history)} epochs);"
                f" best validation MSE {best.val_mse:.5f} at epoch {best.epoch}")
    for name, path in paths.items():
        logger.info(f"  {name:10s} {path}")
    return out


def _load_semantic(data_paths: list[str]) -> dict[str, np.ndarray]:
    """The datasets' semantic passes and affordances, concatenated in their order; their
    affordances must be the same ones."""
    parts = [load_semantic(path) for path in data_paths]
    names = [part.pop("affordance_names").tolist() for part in parts]
    if any(other != names[0] for other in names[1:]):
        raise CheckpointError("the frame datasets record different affordances ("
                              + "; ".join(f"{p}: {', '.join(n)}" for p, n in
                                          zip(data_paths, names, strict=True))
                              + "); collect them again with one version of 'train.py"
                              " collect --semantic'")
    joined = {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}
    joined["affordance_names"] = np.array(names[0])
    return joined


def collect(nets: list[str], frames: int, seed: int, out: Path,
            overrides: dict | None = None, driver: DriverOptions = COLLECT_DRIVER,
            semantic: bool = False, stride: int = 1) -> Path:
    """Record ``frames`` camera frames on ``nets`` into ``out`` (.npz) with a contact
    sheet beside it (``semantic``: with each frame's semantic pass and affordances; one
    frame every ``stride`` steps); prints what it wrote."""
    start = time.perf_counter()
    passes: dict | None = {} if semantic else None
    data, labels, masks, meta = collect_frames(nets, frames, seed, overrides, driver=driver,
                                               semantic=passes, stride=stride)
    path = save_frames(out, data, labels, meta, masks, passes)
    elapsed = time.perf_counter() - start
    preview = path.with_suffix(".preview.png")
    cv2.imwrite(str(preview), cv2.cvtColor(contact_sheet(data), cv2.COLOR_RGB2BGR))
    logger.info(f"wrote {len(data)} frames {data.shape[1:]} to {path} in {elapsed:.1f} s"
                f" ({len(data) / elapsed:.0f} frames/s); preview {preview}")
    return path


def contact_sheet(frames: np.ndarray, columns: int = 8, rows: int = 4) -> np.ndarray:
    """A grid of evenly spaced frames, each shown at 2x."""
    picks = np.linspace(0, len(frames) - 1, min(columns * rows, len(frames))).astype(int)
    tiles = [cv2.resize(frames[i], None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
             for i in picks]
    tiles += [np.zeros_like(tiles[0])] * (columns * rows - len(tiles))
    return np.concatenate([np.concatenate(tiles[r * columns:(r + 1) * columns], axis=1)
                           for r in range(rows)], axis=0)

