"""How well each traffic VAE keeps the vehicles: the reconstruction error on the pixels
that vehicles and signals drew (the traffic mask) and on the rest, on the validation
frames of the weighted VAE's dataset (the same frames as the first approach's).

    python studies/traffic_vae_masks.py --out results/benchmark_traffic/vae_masks.json
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from urbandrive.io import atomic_write_text
from urbandrive.vae.data import load_frames, load_traffic_masks
from urbandrive.vae.model import load_vae
from urbandrive.vae.train import VAETrainConfig, reconstruct, split_indices

DATA = "runs/traffic_w/data/frames_grid_traffic.npz"
VAES = {"plain loss (first approach)": "runs/traffic/models/vae_grid_traffic.pt",
        "traffic-weighted loss, 30 (second approach)": "runs/traffic_w/models/vae_grid_traffic.pt"}


def mask_errors(vae_path: str, frames: np.ndarray, masks: np.ndarray) -> dict[str, float]:
    model, _ = load_vae(vae_path)
    recon = np.concatenate([reconstruct(model, frames[i:i + 200])
                            for i in range(0, len(frames), 200)])
    squared = ((recon.astype(np.float64) - frames) / 255.0) ** 2
    per_pixel = squared.mean(axis=3)
    variance = frames.astype(np.float64).var(axis=0).mean() / 255.0 ** 2
    return {"mse_traffic_pixels": float(per_pixel[masks].mean()),
            "mse_other_pixels": float(per_pixel[~masks].mean()),
            "recon_r2": float(1.0 - squared.mean() / variance)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    frames, _ = load_frames(DATA)
    masks = load_traffic_masks(DATA)
    _, val = split_indices(len(frames), VAETrainConfig().val_fraction, 0)  # the seed-0 split
    val = np.sort(val)
    result = {"data": DATA, "validation_frames": int(len(val)),
              "traffic_pixel_share": float(masks[val].mean()),
              "vaes": {name: {"path": path, **mask_errors(path, frames[val], masks[val])}
                       for name, path in VAES.items()}}
    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
