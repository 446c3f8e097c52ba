"""Offline VAE training on collected frames: train/validation split, progress bar,
early stopping on validation loss, atomic checkpoint, reconstruction and loss PNGs.

Speed on a 2-core CPU comes from keeping the frames as one uint8 tensor in memory
(converted per batch), channels-last convolutions and all cores for torch.
"""

from __future__ import annotations

import copy
import logging
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from urbandrive.errors import CheckpointError, ConfigError, VAEQualityError
from urbandrive.render.semantic import CLASSES
from urbandrive.vae.model import VAE, TownTargets, frames_to_tensor, save_vae

logger = logging.getLogger(__name__)

# A VAE whose reconstructions explain less of the pixel variance than this decodes every
# frame to about the mean image: the plateau VAEs with a KL tolerance start on, and that
# a too-high learning rate can throw them back onto. Patience starts counting only after
# a VAE has left it, and a VAE still on it after training is reported (and refused
# with ``min_recon_r2``).
PLATEAU_R2 = 0.05


@dataclass
class VAETrainConfig:
    """Defaults are the paper's (Adam, lr 1e-4, batch 100, 64-d latent)."""

    epochs: int = 30
    batch_size: int = 100
    lr: float = 1e-4
    latent_dim: int = 64
    kl_tolerance: float = 0.5  # free nats per latent dimension
    val_fraction: float = 0.1
    patience: int = 5  # epochs without validation improvement before stopping
    warmup: int = 0  # [batches] the learning rate rises linearly to lr over these
    time_limit: float | None = None  # [s] stop after the epoch that passes it
    # Stop after the first epoch that passes both (each off when None): the reconstruction
    # explains this share of the validation frames' pixel variance, and a linear probe
    # from the latent predicts the lateral offset on held-out episodes with this R^2
    # (vae.probe.probe_scores). Both are independent of wall time, unlike time_limit.
    stop_recon_r2: float | None = None
    stop_probe_r2: float | None = None
    # Refuse (raise VAEQualityError, write nothing) a VAE whose reconstructions explain
    # less than this share after training: a study should not train agents on a VAE
    # left on the mean-image plateau. None: accept any, with a warning on the plateau.
    min_recon_r2: float | None = None
    # Each pixel that other vehicles or traffic signals drew counts 1 + traffic_weight
    # times in the reconstruction loss (0: the paper's plain loss). Needs datasets with
    # traffic masks (vae.data.load_traffic_masks).
    traffic_weight: float = 0.0
    # A town encoder (vae.model.TownTargets): the weights of its class (cross-entropy per
    # pixel, classes weighted by inverse square-root frequency), depth and affordance
    # terms beside the reconstruction (0: the term and its head are off). Needs datasets
    # with the semantic pass ('train.py collect --semantic').
    class_weight: float = 0.0
    depth_weight: float = 0.0
    affordance_weight: float = 0.0
    seed: int = 0

    def check(self) -> None:
        if self.epochs < 1 or self.batch_size < 1 or self.lr <= 0 or self.warmup < 0:
            raise ConfigError("epochs, batch_size and lr must be positive")
        for name in ("traffic_weight", "class_weight", "depth_weight", "affordance_weight"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must be at least 0, got {getattr(self, name)}")
        if not 0.0 < self.val_fraction < 0.5:
            raise ConfigError(f"val_fraction must be in (0, 0.5), got {self.val_fraction}")
        for name in ("stop_recon_r2", "stop_probe_r2", "min_recon_r2"):
            value = getattr(self, name)
            if value is not None and not 0.0 < value < 1.0:
                raise ConfigError(f"{name} must be in (0, 1), got {value}")

    @property
    def town_encoder(self) -> bool:
        """Whether any semantic target is on (a town encoder, not the paper's VAE)."""
        return bool(self.class_weight or self.depth_weight or self.affordance_weight)

    @property
    def stops_on_quality(self) -> bool:
        return self.stop_recon_r2 is not None or self.stop_probe_r2 is not None


@dataclass
class EpochStats:
    epoch: int
    train_loss: float
    train_recon: float
    train_kl: float
    val_loss: float
    val_mse: float  # per-pixel, per-channel mean squared error of the mean decoding
    seconds: float  # [s] since training started
    recon_r2: float = float("nan")  # 1 - val_mse / the validation pixel variance
    r2_lateral_offset: float = float("nan")  # held-out probe R^2 (with stop_probe_r2)
    r2_heading_error: float = float("nan")


def split_indices(count: int, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Shuffled train and validation indices."""
    order = np.random.default_rng(seed).permutation(count)
    n_val = max(1, int(round(count * val_fraction)))
    if count - n_val < 1:
        raise CheckpointError(f"need at least 2 frames to train a VAE, got {count}")
    return order[n_val:], order[:n_val]


def train_vae(frames: np.ndarray, config: VAETrainConfig, progress: bool = True,
              labels: np.ndarray | None = None, traffic_masks: np.ndarray | None = None,
              semantic: dict[str, np.ndarray] | None = None
              ) -> tuple[VAE, list[EpochStats]]:
    """Train on uint8 frames (N, H, W, 3); return the best model by validation loss, or,
    with ``config.stop_recon_r2`` / ``stop_probe_r2``, the first epoch's model that passes
    (the probe uses ``labels``, the frames' label columns, ``vae.data.load_labels``), else
    the best. ``config.traffic_weight`` needs ``traffic_masks`` (N, H, W) bool; a town
    encoder's weights need ``semantic`` (``vae.data.load_semantic``)."""
    config.check()
    if config.town_encoder and (semantic is None or len(semantic["classes"]) != len(frames)):
        raise CheckpointError("class_weight, depth_weight and affordance_weight need the"
                              " frames' semantic pass (a dataset from 'train.py collect"
                              " --semantic')")
    if config.traffic_weight and (traffic_masks is None
                                  or traffic_masks.shape != frames.shape[:3]):
        raise CheckpointError("traffic_weight needs the frames' traffic masks (a dataset from"
                              " 'train.py collect')")
    masks = torch.from_numpy(traffic_masks) if config.traffic_weight else None
    if config.stop_probe_r2 is not None and (labels is None or len(labels) != len(frames)):
        raise CheckpointError("stop_probe_r2 needs the frames' labels (a dataset from 'train.py"
                              " collect')")
    torch.manual_seed(config.seed)
    torch.set_num_threads(os.cpu_count() or 1)
    data = torch.from_numpy(np.ascontiguousarray(frames))
    train_idx, val_idx = split_indices(len(data), config.val_fraction, config.seed)
    targets = _Targets(semantic, config, train_idx) if config.town_encoder else None
    model = VAE(frames.shape[1], frames.shape[2], config.latent_dim, config.kl_tolerance,
                **(targets.heads if targets is not None else {}))
    model.init_output_bias(frames_to_tensor(data[train_idx[:2000]]).mean(dim=0))
    model = model.to(memory_format=torch.channels_last)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr)
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimiser, lambda step: min(1.0, (step + 1) / config.warmup) if config.warmup else 1.0)
    rng = np.random.default_rng(config.seed + 1)
    history: list[EpochStats] = []
    variance = pixel_variance(data[val_idx])
    best_loss, best_state, stale, start = math.inf, None, 0, time.perf_counter()
    left_plateau, best_r2 = False, math.nan
    for epoch in range(1, config.epochs + 1):
        sums = _train_epoch(model, optimiser, schedule, data, rng.permutation(train_idx),
                            config.batch_size, epoch, progress,
                            _PixelWeights(masks, config.traffic_weight), targets)
        val_loss, val_mse = evaluate_vae(model, data[val_idx], config.batch_size,
                                         targets, val_idx)
        scores = {"recon_r2": 1.0 - val_mse / variance}
        if config.stop_probe_r2 is not None:
            scores.update(latent_probe(model, data, labels, config.seed))
        history.append(EpochStats(epoch, *sums, val_loss, val_mse,
                                  time.perf_counter() - start, **scores))
        left_plateau = left_plateau or scores["recon_r2"] >= PLATEAU_R2
        if val_loss < best_loss - 1e-6:
            best_loss, best_state, stale = val_loss, copy.deepcopy(model.state_dict()), 0
            best_r2 = scores["recon_r2"]
        elif left_plateau:
            stale += 1
        if progress:
            probed = "".join(f"  {k} {v:.3f}" for k, v in scores.items())
            tqdm.write(f"epoch {epoch}: val loss {val_loss:.1f}  val MSE {val_mse:.5f}{probed}")
        if config.stops_on_quality and _passes(config, scores):
            best_state, best_r2 = copy.deepcopy(model.state_dict()), scores["recon_r2"]
            break
        if stale >= config.patience or (config.time_limit is not None
                                        and time.perf_counter() - start > config.time_limit):
            break
    _check_quality(best_r2, len(history), config.min_recon_r2)
    model.load_state_dict(best_state)
    return model.eval(), history


def _check_quality(recon_r2: float, epochs: int, least: float | None) -> None:
    """Refuse a VAE below ``least`` (NaN: no finite validation loss), warn of one on the
    mean-image plateau."""
    plateau = not recon_r2 >= PLATEAU_R2
    what = (f"its reconstructions explain {recon_r2:.0%} of the validation frames' pixel"
            f" variance after {epochs} epochs")
    if plateau:
        what += ": it is on the mean-image plateau, and gives every frame about the same latent"
    if least is not None and not recon_r2 >= least:
        raise VAEQualityError(f"the VAE is below min_recon_r2 {least} ({what}); train"
                              f" longer (--epochs), or with a lower --lr or a longer --warmup")
    if plateau:
        logger.warning(f"warning: {what}")


class _Targets:
    """A town encoder's targets over the whole dataset, cut into batches by index."""

    def __init__(self, semantic: dict[str, np.ndarray], config: VAETrainConfig,
                 train_idx: np.ndarray) -> None:
        from urbandrive.affordances import AFFORDANCES, SCALE

        names = semantic.get("affordance_names", AFFORDANCES)  # the dataset's columns
        scale = SCALE[[AFFORDANCES.index(str(name)) for name in names]]
        self.classes = torch.from_numpy(semantic["classes"])
        self.depth = torch.from_numpy(semantic["depth"].astype(np.float32))
        self.affordances = torch.from_numpy(semantic["affordances"] * scale)
        self.weights = (config.class_weight, config.depth_weight, config.affordance_weight)
        count = len(CLASSES)
        sample = semantic["classes"][train_idx[:2000]]
        frequency = np.bincount(sample.ravel(), minlength=count) / sample.size
        present = frequency > 0
        weights = np.zeros(count)
        weights[present] = 1.0 / np.sqrt(frequency[present])
        weights *= present.sum() / weights.sum()  # mean 1 over the classes present
        self.class_weights = torch.tensor(weights, dtype=torch.float32)
        self.heads = {"classes": count if config.class_weight else 0,
                      "depth": bool(config.depth_weight),
                      "affordances": self.affordances.shape[1] if config.affordance_weight
                      else 0}

    def __call__(self, index: np.ndarray) -> TownTargets:
        index = torch.as_tensor(index)
        return TownTargets(self.classes[index].long(), self.depth[index],
                           self.affordances[index], self.class_weights, self.weights)


class _PixelWeights:
    """Per-pixel loss weights of a batch: 1 + weight on the masked pixels, or None."""

    def __init__(self, masks: torch.Tensor | None, weight: float) -> None:
        self.masks, self.weight = masks, weight

    def __call__(self, index: np.ndarray) -> torch.Tensor | None:
        if self.masks is None:
            return None
        return 1.0 + self.weight * self.masks[index].unsqueeze(1).float()


def _train_epoch(model: VAE, optimiser: torch.optim.Optimizer, schedule, data: torch.Tensor,
                 order: np.ndarray, batch_size: int, epoch: int,
                 progress: bool, weights: _PixelWeights, targets: _Targets | None = None
                 ) -> tuple[float, float, float]:
    model.train()
    totals = np.zeros(3)
    batches = range(0, len(order), batch_size)
    bar = tqdm(batches, desc=f"vae epoch {epoch}", unit="batch", disable=not progress,
               leave=False)
    for count, begin in enumerate(bar, start=1):
        index = order[begin:begin + batch_size]
        loss, recon, kl = model.loss(frames_to_tensor(data[index]), weights(index),
                                     targets(index) if targets is not None else None)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        schedule.step()
        totals += [loss.item(), recon.item(), kl.item()]
        bar.set_postfix(loss=f"{totals[0] / count:.1f}", recon=f"{totals[1] / count:.1f}",
                        kl=f"{totals[2] / count:.1f}")
    return tuple(totals / max(len(batches), 1))


def _passes(config: VAETrainConfig, scores: dict[str, float]) -> bool:
    recon = config.stop_recon_r2 is None or scores["recon_r2"] >= config.stop_recon_r2
    probe = config.stop_probe_r2 is None or scores["r2_lateral_offset"] >= config.stop_probe_r2
    return recon and probe


def pixel_variance(frames: torch.Tensor, batch_size: int = 500) -> float:
    """Per-pixel, per-channel variance of uint8 frames in [0, 1] units: the MSE of the
    best constant image (their mean), the scale of ``recon_r2``."""
    total, squares, count = 0.0, 0.0, len(frames)
    for begin in range(0, count, batch_size):
        x = frames[begin:begin + batch_size].double() / 255.0
        total = total + x.sum(dim=0)
        squares = squares + (x * x).sum(dim=0)
    mean = total / count
    return float((squares / count - mean * mean).mean().clamp_min(1e-12))


@torch.inference_mode()
def latent_probe(model: VAE, data: torch.Tensor, labels: np.ndarray, seed: int,
                 batch_size: int = 500) -> dict[str, float]:
    """The held-out probe R^2 per target of the model's latent means (vae.probe)."""
    from urbandrive.vae.probe import probe_scores

    model.eval()
    latents = np.concatenate([model.encode(frames_to_tensor(data[i:i + batch_size]))[0].numpy()
                              for i in range(0, len(data), batch_size)])
    return probe_scores(latents, labels, seed)[0]


@torch.inference_mode()
def evaluate_vae(model: VAE, frames: torch.Tensor | np.ndarray,
                 batch_size: int = 200, targets: _Targets | None = None,
                 index: np.ndarray | None = None) -> tuple[float, float]:
    """(loss, per-pixel MSE of the mean reconstruction) over uint8 frames (a town
    encoder's loss with its ``targets`` at the frames' dataset ``index``)."""
    model.eval()
    loss_sum, sq_sum, count = 0.0, 0.0, 0
    for begin in range(0, len(frames), batch_size):
        x = frames_to_tensor(frames[begin:begin + batch_size])
        batch_targets = None if targets is None else targets(index[begin:begin + batch_size])
        loss, _, _ = model.loss(x, targets=batch_targets)
        mu, _ = model.encode(x)
        sq_sum += float(((model.decode(mu) - x) ** 2).sum())
        loss_sum += float(loss) * len(x)
        count += len(x)
    return loss_sum / count, sq_sum / (count * int(np.prod(frames.shape[1:])))


@torch.inference_mode()
def reconstruct(model: VAE, frames: np.ndarray) -> np.ndarray:
    """uint8 mean reconstructions of uint8 frames."""
    mu, _ = model.encode(frames_to_tensor(frames))
    out = model.decode(mu).permute(0, 2, 3, 1).numpy()
    return np.clip(out * 255.0 + 0.5, 0, 255).astype(np.uint8)


def save_outputs(out: Path, model: VAE, camera: dict[str, Any], frames: np.ndarray,
                 history: list[EpochStats], config: VAETrainConfig,
                 datasets: list[dict[str, Any]]) -> dict[str, Path]:
    """Checkpoint plus ``<out>.recon.png``, ``<out>.losses.png`` and ``<out>.history.csv``."""
    import cv2

    _, val_idx = split_indices(len(frames), config.val_fraction, config.seed)
    summary = {"train": asdict(config), "datasets": datasets,
               "history": [asdict(h) for h in history]}
    paths = {"checkpoint": save_vae(out, model, camera, summary)}
    sample = frames[np.sort(val_idx)[:16]]
    grid = np.concatenate([np.concatenate(list(sample), axis=1),
                           np.concatenate(list(reconstruct(model, sample)), axis=1)], axis=0)
    grid = cv2.resize(grid, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
    paths["recon"] = out.with_suffix(".recon.png")
    cv2.imwrite(str(paths["recon"]), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR))
    paths["losses"] = out.with_suffix(".losses.png")
    _plot_losses(history, paths["losses"])
    paths["history"] = out.with_suffix(".history.csv")
    _write_history(history, paths["history"])
    return paths


def _plot_losses(history: list[EpochStats], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    epochs = [h.epoch for h in history]
    fig, (left, right) = plt.subplots(1, 2, figsize=(9, 3.2))
    left.plot(epochs, [h.train_loss for h in history], label="train loss")
    left.plot(epochs, [h.val_loss for h in history], label="validation loss")
    left.set_xlabel("epoch")
    left.legend()
    right.plot(epochs, [h.val_mse for h in history], color="C2")
    right.set_xlabel("epoch")
    right.set_ylabel("validation MSE per pixel")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _write_history(history: list[EpochStats], path: Path) -> None:
    from urbandrive.io import atomic_write_text

    fields = list(asdict(history[0]))
    lines = [",".join(fields)] + [",".join(str(v) for v in asdict(h).values()) for h in history]
    atomic_write_text(path, "\n".join(lines) + "\n")
