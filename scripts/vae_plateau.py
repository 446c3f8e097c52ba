"""The VAE's mean-image plateau on a real town's frames: the pipeline's VAE settings from
two starts, a few epochs each, one torch thread.

    python scripts/vae_plateau.py VARIANT FRAMES.npz [EPOCHS]

VARIANT: ``base`` (the pipeline's VAE: learning rate 1e-3 rising over 100 batches),
``logvar`` (the same with the log-variance head's bias at -6, so that the latent starts
nearly noise-free) or ``whiten`` (each pixel's squared error weighted by the inverse of
its variance over the frames, normalised to a mean of 1 and clipped to 0.2-5: the thin
lane markings weigh as much as the broad road). Prints ``variant epoch recon_r2
seconds`` per epoch. Raw output of the runs reported in docs/agents.md:
results/pipeline_real/vae_plateau_hamburg.txt.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import torch

import urbandrive.vae.train as vae_train
from urbandrive.vae.model import VAE


def variant_class(variant: str, frames: np.ndarray) -> type[VAE]:
    variance = frames[:2000].astype(np.float32).var(axis=(0, 3)) / 255.0 ** 2  # (H, W)
    weights = variance.mean() / (variance + 1e-6)
    weights = np.clip(weights / weights.mean(), 0.2, 5.0)
    pixel_weights = torch.from_numpy(weights / weights.mean())[None, None]

    class Variant(VAE):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            if variant == "logvar":
                torch.nn.init.constant_(self.fc_logvar.bias, -6.0)

        def loss(self, x, pixel_weights_given=None):
            if variant == "whiten":
                return super().loss(x, pixel_weights.expand(x.shape[0], 1, -1, -1))
            return super().loss(x, pixel_weights_given)

    return Variant


def main() -> int:
    variant, data = sys.argv[1], sys.argv[2]
    epochs = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    torch.set_num_threads(1)
    frames = np.load(data)["frames"]
    vae_train.VAE = variant_class(variant, frames)
    start = time.time()
    _, history = vae_train.train_vae(frames, vae_train.VAETrainConfig(lr=1e-3, warmup=100,
                                                                      epochs=epochs),
                                     progress=False)
    for stats in history:
        print(variant, stats.epoch, round(stats.recon_r2, 3), round(time.time() - start))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
