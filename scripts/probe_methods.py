"""The probe's methodology, compared on one VAE and dataset: the first probe of 0.1.0
(random 80/20 frame split, ridge strength fixed at 1) against the current one (split by whole
400-frame episodes, strength by block cross-validation). Writes probe_methods.json:

    python scripts/probe_methods.py models/vae_grid.pt data/frames_grid.npz
"""

import json
import sys
from pathlib import Path

import numpy as np

from urbandrive.vae.data import LABELS, load_frames, load_labels
from urbandrive.vae.model import FrozenEncoder, load_vae
from urbandrive.vae.probe import (
    BLOCK,
    TARGETS,
    choose_alpha,
    fit_ridge,
    predict_ridge,
    r_squared,
    split_by_episode,
)


def random_split(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    order = np.random.default_rng(seed).permutation(count)
    return order[: int(0.8 * count)], order[int(0.8 * count):]


def main(vae: str, data: str) -> dict:
    encoder = FrozenEncoder(load_vae(vae)[0])
    frames, _ = load_frames(data)
    latents = np.concatenate([encoder(frames[i:i + 500]) for i in range(0, len(frames), 500)])
    labels = load_labels(data)
    targets = labels[:, [LABELS.index(t) for t in TARGETS]].astype(np.float64)
    on_road = labels[:, LABELS.index("on_junction")] == 0
    rows = []
    splits = (("random frames", random_split), ("whole episodes", split_by_episode))
    for split_name, split in splits:
        train, test = split(len(frames), 0)
        train, test = train[on_road[train]], test[on_road[test]]
        for strength in ("1 (fixed)", "cross-validated"):
            alpha = 1.0 if strength == "1 (fixed)" else \
                choose_alpha(latents[train], targets[train], train // BLOCK)
            scores = r_squared(targets[test], predict_ridge(
                fit_ridge(latents[train], targets[train], alpha), latents[test]))
            rows.append({"split": split_name, "strength": strength, "alpha": alpha,
                         **{f"r2_{t}": float(s) for t, s in zip(TARGETS, scores, strict=True)}})
            print(rows[-1])
    return {"vae": vae, "data": data, "rows": rows}


if __name__ == "__main__":
    result = main(sys.argv[1], sys.argv[2])
    out = Path("results/vae/experiments/probe_methods.json")
    out.write_text(json.dumps(result, indent=2))
