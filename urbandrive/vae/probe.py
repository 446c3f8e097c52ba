"""Does the latent carry the road? A linear (ridge) probe from the latent to the lateral
offset and heading error, scored by R^2 on held-out frames.

``python -m urbandrive.vae.probe --vae models/vae_grid.pt --data data/frames_grid.npz
[--data data/frames_other.npz ...] --out results/vae/probe.json``

Each dataset is split 80/20 by blocks of 400 consecutive frames (one collection
episode), so held-out frames are never the neighbours of training frames. The probe is
fitted on the first dataset's training part, with the ridge strength chosen by 5-fold
cross-validation over training blocks, and scored on its held-out part. Every further
dataset is scored on all its frames: one from a town the VAE never saw measures
transfer.

Frames on junction-internal lanes are left out: there several internal lanes overlap,
and the label depends on which of them SUMO maps the car to, not on the image.

Where every dataset was collected with ``--semantic``, two traffic probes join, fitted on
all of the first dataset's frames and scored on each further one's: the lead vehicle's
gap where one is within 30 m (R^2), and the light ahead, red or green, within 40 m (the
accuracy of a linear classifier, the sign of a ridge fit on +-1).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from urbandrive.affordances import AFFORDANCES
from urbandrive.vae.data import LABELS, load_frames, load_labels, load_semantic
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


BLOCK = 400  # [frames] one collection episode (vae.data.EPISODE_STEPS)
ALPHAS = (1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0)  # ridge strengths tried


def split_by_episode(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, test) frame indices: 80/20 by whole blocks of consecutive frames."""
    blocks = np.arange(count) // BLOCK
    order = np.random.default_rng(seed).permutation(blocks[-1] + 1)
    test = np.isin(blocks, order[: max(1, round(0.2 * len(order)))])
    if test.all():  # a single block: fall back to its last fifth
        test = np.arange(count) >= int(0.8 * count)
    return np.nonzero(~test)[0], np.nonzero(test)[0]


def choose_alpha(x: np.ndarray, y: np.ndarray, blocks: np.ndarray, folds: int = 5) -> float:
    """The ridge strength with the best mean R^2 over ``folds`` block-wise folds."""
    fold_of = np.unique(blocks, return_inverse=True)[1] % folds
    if fold_of.max() == 0:
        return 1.0
    scores = []
    for alpha in ALPHAS:
        per_fold = [r_squared(y[fold_of == k], predict_ridge(
            fit_ridge(x[fold_of != k], y[fold_of != k], alpha), x[fold_of == k])).mean()
            for k in range(fold_of.max() + 1)]
        scores.append(np.mean(per_fold))
    return float(ALPHAS[int(np.argmax(scores))])


def probe_scores(latents: np.ndarray, labels: np.ndarray, seed: int = 0,
                 ridge: tuple[np.ndarray, ...] | None = None
                 ) -> tuple[dict[str, float], tuple[np.ndarray, ...], float | None, int]:
    """R^2 per target of a ridge probe from ``latents`` to ``labels`` (a dataset's label
    columns) on held-out frames. Without ``ridge``, one is fitted on the 80 % training
    blocks (its strength by block-wise cross-validation) and scored on the other 20 %;
    with one, it is scored on every frame. Returns (scores, ridge, alpha, frames scored)."""
    columns = [LABELS.index(name) for name in TARGETS]
    targets = labels[:, columns].astype(np.float64)
    on_road = labels[:, LABELS.index("on_junction")] == 0
    train, test = split_by_episode(len(latents), seed)
    alpha = None
    if ridge is not None:  # not fitted on: every frame is held out
        test = np.arange(len(latents))
    train, test = train[on_road[train]], test[on_road[test]]
    if ridge is None:
        alpha = choose_alpha(latents[train], targets[train], train // BLOCK)
        ridge = fit_ridge(latents[train], targets[train], alpha)
    scores = r_squared(targets[test], predict_ridge(ridge, latents[test]))
    return ({f"r2_{name}": float(s) for name, s in zip(TARGETS, scores, strict=True)},
            ridge, alpha, len(test))


LEAD_RANGE = 30.0  # [m] the lead-vehicle probe's frames: a lead vehicle this close
SIGNAL_RANGE = 40.0  # [m] the signal probe's frames: a red or green light this close


def traffic_targets(affordances: np.ndarray, names: Sequence[str] = AFFORDANCES
                    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The traffic probes' frames and targets from a dataset's affordances
    (``vae.data.load_semantic``): ``lead_gap`` [m] where a lead vehicle is within
    LEAD_RANGE, and ``signal`` (+1 red, -1 green) where a red or green light is within
    SIGNAL_RANGE. Each: (frame indices, target). ``names``: the affordances' columns."""
    names = list(names)
    gap = affordances[:, names.index("lead_gap")]
    red = affordances[:, names.index("signal_red")] > 0
    green = affordances[:, names.index("signal_green")] > 0
    near = affordances[:, names.index("stop_distance")] < SIGNAL_RANGE
    lead = np.flatnonzero(gap < LEAD_RANGE)
    lit = np.flatnonzero(near & (red | green))
    return {"lead_gap": (lead, gap[lead]),
            "signal": (lit, np.where(red[lit], 1.0, -1.0))}


def traffic_probe(latents: list[np.ndarray],
                  affordances: list[tuple[np.ndarray, list[str]]]) -> dict:
    """Ridge probes for the lead gap (R^2) and the light's colour (accuracy of the sign of
    a ridge fit on +-1: a linear classifier), fitted on the first dataset's frames and
    scored on each further one's (frame counts alongside). ``affordances``: per dataset,
    its affordances and their names."""
    fitted = traffic_targets(*affordances[0])
    models = {}
    for name, (index, target) in fitted.items():
        if len(index) >= 20 and np.unique(target).size > 1:
            models[name] = fit_ridge(latents[0][index], target[:, None], 1.0)
    rows = []
    for latent, found in zip(latents[1:], affordances[1:], strict=True):
        row: dict[str, float | int | None] = {}
        for name, (index, target) in traffic_targets(*found).items():
            row[f"{name}_frames"] = len(index)
            if name not in models or len(index) == 0:
                row["r2_lead_gap" if name == "lead_gap" else "signal_accuracy"] = None
                continue
            guess = predict_ridge(models[name], latent[index])[:, 0]
            if name == "lead_gap":
                row["r2_lead_gap"] = float(r_squared(target[:, None], guess[:, None])[0])
            else:
                row["signal_accuracy"] = float((np.sign(guess) == target).mean())
        rows.append(row)
    return {"fitted_frames": {name: len(index) for name, (index, _) in fitted.items()},
            "results": rows}


def encode_all(encoder: FrozenEncoder, frames: np.ndarray, batch: int = 500) -> np.ndarray:
    """Latent means of uint8 frames, in batches."""
    return np.concatenate([encoder(frames[i:i + batch]) for i in range(0, len(frames), batch)])


def probe(vae_path: str, data_paths: list[str], seed: int = 0) -> dict:
    """Fit on the first dataset, score on each one's held-out frames."""
    model, meta = load_vae(vae_path)
    encoder = FrozenEncoder(model)
    results, ridge, alpha = {}, None, None
    latents, affordances = [], []
    for path in data_paths:
        frames, data_meta = load_frames(path)
        check_camera(meta, data_meta["camera"], vae_path)
        latent = encode_all(encoder, frames)
        scores, fitted, chosen, count = probe_scores(latent, load_labels(path), seed, ridge)
        if ridge is None:
            ridge, alpha = fitted, chosen
        nets = [Path(n["path"]).name for n in data_meta["nets"]]
        results[str(path)] = {"nets": nets, "test_frames": count, **scores}
        if "semantic" in data_meta:
            latents.append(latent)
            found = load_semantic(path)
            affordances.append((found["affordances"], found["affordance_names"].tolist()))
    report = {"vae": str(vae_path), "fitted_on": str(data_paths[0]), "ridge_alpha": alpha,
              "split": f"80/20 by blocks of {BLOCK} frames, seed {seed}", "results": results}
    if len(latents) == len(data_paths) > 1:  # every dataset has its affordances
        traffic = traffic_probe(latents, affordances)
        for path, row in zip(data_paths[1:], traffic["results"], strict=True):
            results[str(path)].update(row)
        report["traffic_fitted_frames"] = traffic["fitted_frames"]
    return report


if __name__ == "__main__":  # the command itself lives in urbandrive.cli.probe
    from urbandrive.cli.probe import entry

    entry()
