"""Does the latent carry the road? A linear (ridge) probe from the latent to the lateral
offset and heading error, scored by R^2 on held-out frames.

``python -m urbandrive.vae.probe --vae models/vae_grid.pt --data data/frames_grid.npz
[--data data/frames_other.npz ...] --out docs/vae/probe.json``

Each dataset is split 80/20 (shuffled by seed); the probe is fitted on the first
dataset's training part and scored on every dataset's held-out part, so a second
dataset from a town the VAE never saw measures transfer.

Frames on junction-internal lanes are left out: there several internal lanes overlap,
and the label depends on which of them SUMO maps the car to, not on the image.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from urbandrive.io import atomic_write_text
from urbandrive.vae.data import LABELS, load_frames, load_labels
from urbandrive.vae.model import FrozenEncoder, check_camera, load_vae

TARGETS = ("lateral_offset", "heading_error")


def fit_ridge(x: np.ndarray, y: np.ndarray, alpha: float = 1.0) -> tuple[np.ndarray, ...]:
    """Ridge regression on standardised inputs; returns (mean, scale, weights, bias)."""
    mean, scale = x.mean(axis=0), x.std(axis=0) + 1e-8
    z = (x - mean) / scale
    weights = np.linalg.solve(z.T @ z + alpha * np.eye(z.shape[1]), z.T @ (y - y.mean(0)))
    return mean, scale, weights, y.mean(axis=0)


def predict_ridge(model: tuple[np.ndarray, ...], x: np.ndarray) -> np.ndarray:
    mean, scale, weights, bias = model
    return (x - mean) / scale @ weights + bias


def r_squared(y: np.ndarray, prediction: np.ndarray) -> np.ndarray:
    """Coefficient of determination per output column."""
    residual = ((y - prediction) ** 2).sum(axis=0)
    total = ((y - y.mean(axis=0)) ** 2).sum(axis=0)
    return 1.0 - residual / np.maximum(total, 1e-12)


def _split(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    order = np.random.default_rng(seed).permutation(count)
    cut = int(0.8 * count)
    return order[:cut], order[cut:]


def probe(vae_path: str, data_paths: list[str], seed: int = 0) -> dict:
    """Fit on the first dataset, score on each one's held-out frames."""
    model, meta = load_vae(vae_path)
    encoder = FrozenEncoder(model)
    columns = [LABELS.index(name) for name in TARGETS]
    results, ridge = {}, None
    for path in data_paths:
        frames, data_meta = load_frames(path)
        check_camera(meta, data_meta["camera"], vae_path)
        latents = np.concatenate([encoder(frames[i:i + 500]) for i in range(0, len(frames), 500)])
        labels = load_labels(path)
        targets = labels[:, columns].astype(np.float64)
        on_road = labels[:, LABELS.index("on_junction")] == 0
        train, test = _split(len(frames), seed)
        train, test = train[on_road[train]], test[on_road[test]]
        if ridge is None:
            ridge = fit_ridge(latents[train], targets[train])
        scores = r_squared(targets[test], predict_ridge(ridge, latents[test]))
        nets = [Path(n["path"]).name for n in data_meta["nets"]]
        results[str(path)] = {"nets": nets, "test_frames": len(test),
                              **{f"r2_{name}": float(s) for name, s in zip(TARGETS, scores,
                                                                            strict=True)}}
    return {"vae": str(vae_path), "fitted_on": str(data_paths[0]), "results": results}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m urbandrive.vae.probe", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--vae", required=True)
    parser.add_argument("--data", action="append", required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    report = probe(args.vae, args.data, args.seed)
    for path, row in report["results"].items():
        print(f"{path}: R2 lateral offset {row['r2_lateral_offset']:.3f},"
              f" heading error {row['r2_heading_error']:.3f} ({row['test_frames']} frames)")
    if args.out:
        atomic_write_text(args.out, json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    from urbandrive.cli import run_cli

    sys.exit(run_cli(main))
