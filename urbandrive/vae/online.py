"""The paper's ablation: a VAE optimised in alternate phases with the agent, on the
agent's own frames, instead of pre-trained offline and frozen.

``python train.py agent --algo sac --obs latent --vae BASE.pt --online-vae scratch``

The run keeps its own VAE, ``<run>/online_vae.pt``: a copy of ``BASE.pt`` (its
architecture and camera; with ``scratch`` its weights are re-initialised from the
run's seed, with ``pretrained`` they are kept). During every rollout the camera frames
the agent sees go into a ring buffer; after it (for SAC and DDPG: after each episode)
the VAE takes ``steps`` Adam steps on random batches of that buffer, the env's
encoder is swapped for the new weights, and the file is rewritten atomically.
Transitions already in the replay buffer keep the latents of the encoder that made
them, which is the point of the comparison. On resume the VAE is reloaded from the
file saved with the agent checkpoint being resumed (``checkpoints/<stem>.vae.pt``), so
policy and VAE stay in step; Adam's moments and the frame buffer start afresh.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from urbandrive.errors import ConfigError
from urbandrive.vae.model import VAE, FrozenEncoder, frames_to_tensor, load_vae, save_vae

ONLINE_VAE_FILE = "online_vae.pt"


@dataclass(frozen=True)
class OnlineVAESettings:
    init: str = "scratch"  # scratch | pretrained
    steps: int = 50  # Adam steps after every rollout
    batch_size: int = 100
    lr: float = 1e-4  # the paper's VAE learning rate
    buffer: int = 10000  # frames kept (the newest)

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> OnlineVAESettings:
        unknown = set(config) - set(cls.__dataclass_fields__)
        if unknown or config.get("init", "scratch") not in ("scratch", "pretrained"):
            raise ConfigError(f"online_vae takes init (scratch | pretrained), steps,"
                              f" batch_size, lr and buffer; got {config}")
        return cls(**config)


def start_online_vae(base: str | Path, run_dir: Path, settings: OnlineVAESettings,
                     seed: int) -> Path:
    """Write the run's own VAE file from ``base``; returns its path."""
    model, meta = load_vae(base)
    if settings.init == "scratch":
        torch.manual_seed(seed)
        fresh = VAE(**model.kwargs)  # new weights; the decoder starts at grey
        model = fresh
    path = Path(run_dir) / ONLINE_VAE_FILE
    save_vae(path, model, meta["camera"], {"online": True, "init": settings.init})
    return path


class OnlineVAECallback(BaseCallback):
    """Collects the agent's frames and trains the run's VAE between rollouts."""

    def __init__(self, path: Path, settings: OnlineVAESettings, seed: int,
                 run=None) -> None:
        super().__init__()
        self.path = Path(path)
        if run is not None:  # the VAE is saved with every agent checkpoint, to resume both
            run.checkpoint_hooks.append(self.save_with_checkpoint)
        self.settings = settings
        self.rng = np.random.default_rng(seed)
        self.updates = 0

    def _on_training_start(self) -> None:
        envs = getattr(self.training_env, "envs", None)
        if not envs or len(envs) != 1:
            raise ConfigError("--online-vae trains the VAE in the training process: use"
                              " --n-envs 1")
        self.observation = envs[0].unwrapped.observation_type
        if not hasattr(self.observation, "set_encoder"):
            raise ConfigError("--online-vae needs --obs latent")
        self.vae, self.meta = load_vae(self.path)
        self.vae.train()
        self.optimizer = torch.optim.Adam(self.vae.parameters(), lr=self.settings.lr)
        spec = self.observation.camera.spec
        self.frames = np.zeros((self.settings.buffer, spec.height, spec.width, 3), np.uint8)
        self.count = 0  # frames ever stored

    def save_with_checkpoint(self, folder: Path, stem: str) -> None:
        """Write the current VAE as ``<stem>.vae.pt`` beside an agent checkpoint."""
        if hasattr(self, "vae"):
            save_vae(folder / f"{stem}.vae.pt", self.vae, self.meta["camera"], self._extra())
        elif self.path.is_file():  # before training started: the file as it is
            folder.mkdir(parents=True, exist_ok=True)
            model, meta = load_vae(self.path)
            save_vae(folder / f"{stem}.vae.pt", model, meta["camera"])

    def _extra(self) -> dict:
        return {key: value for key, value in self.meta.items()
                if key not in ("format", "kwargs", "camera")}

    def _on_step(self) -> bool:
        frame = self.observation.last_frame
        if frame is not None:
            self.frames[self.count % len(self.frames)] = frame
            self.count += 1
        return True

    def _on_rollout_end(self) -> None:
        stored = min(self.count, len(self.frames))
        if stored < self.settings.batch_size:
            return
        self.vae.train()
        for _ in range(self.settings.steps):
            batch = self.frames[self.rng.integers(0, stored, self.settings.batch_size)]
            loss, _recon, _kl = self.vae.loss(frames_to_tensor(batch))
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
        self.vae.eval()
        self.observation.set_encoder(FrozenEncoder(_copy(self.vae)))
        save_vae(self.path, self.vae, self.meta["camera"], self._extra())
        self.updates += 1


def _copy(model: VAE) -> VAE:
    """A separate copy for the frozen encoder (FrozenEncoder freezes its model)."""
    clone = VAE(**model.kwargs)
    clone.load_state_dict(model.state_dict())
    return clone
