"""Does a camera CNN read the lane pose better from more towns, at the same number of
frames? An offline fit on the town encoder's frames (``studies/town_encoder.sh``:
procedural towns 0-199, 100 consecutive frames each, the collection driver with its
drifts), scored on the generalisation study's held-out procedural frames (towns
1000-1049, ``runs/probe_heldout/procedural.npz``) off junctions.

Each arm (:data:`ARMS`, fixed before any ran) fits a fresh CNN (the paper's four
convolutions, 256 features) and a 256-unit head to the lateral offset [m] and heading
error [rad], standardised, by Huber loss, Adam at 1e-3 decaying to 0 (cosine), for the
same ``STEPS`` batches of ``BATCH`` frames from seed 0:

- ``few_towns``: towns 0-39, all 100 frames each (4,000 frames);
- ``many_towns``: towns 0-199, the first 20 frames of each (4,000 frames);
- ``all``: towns 0-199, all their frames (20,000);
- ``many_towns_spread``: towns 0-199, every fifth frame of each (4,000 frames). Added
  after ``many_towns`` ran: a drive's first 20 frames start at the lane's centre, before
  the collection driver's drifts, so that arm's lateral offsets are narrower than the
  other arms' and than the held-out frames'.

    python scripts/perception_diversity.py --arm many_towns \\
        --out results/privileged_student/perception_diversity/many_towns.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from urbandrive.agents.features import PaperCNN
from urbandrive.io import atomic_write_text
from urbandrive.vae.data import LABELS, load_frames, load_labels

TRAIN = Path("runs/town_encoder/procedural.npz")
HELD_OUT = Path("runs/probe_heldout/procedural.npz")
PER_TOWN = 100  # frames per town in TRAIN, consecutive
STEPS, BATCH = 1500, 128
ARMS = {"few_towns": (40, 100, 1), "many_towns": (200, 20, 1), "all": (200, 100, 1),
        "many_towns_spread": (200, 20, 5)}  # towns, frames per town, frame stride
TARGETS = ("lateral_offset", "heading_error")


def chosen_frames(towns: int, per_town: int, stride: int = 1) -> np.ndarray:
    """Indices of ``per_town`` frames, every ``stride``-th from the first, of each of the
    first ``towns`` towns."""
    return (np.arange(towns)[:, None] * PER_TOWN
            + stride * np.arange(per_town)[None]).ravel()


def tensors(frames: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(frames).permute(0, 3, 1, 2).float().div_(255.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arm", choices=tuple(ARMS), required=True)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    columns = [LABELS.index(name) for name in TARGETS]
    frames, _ = load_frames(TRAIN)
    labels = load_labels(TRAIN)
    index = chosen_frames(*ARMS[args.arm])
    images, targets = frames[index], labels[index][:, columns]
    mean, std = targets.mean(axis=0), targets.std(axis=0)
    held_frames, _ = load_frames(HELD_OUT)
    held_labels = load_labels(HELD_OUT)
    road = held_labels[:, LABELS.index("on_junction")] < 0.5
    held_images, held_targets = held_frames[road], held_labels[road][:, columns]
    space = spaces.Box(0, 255, (3, *images.shape[1:3]), np.uint8)
    model = nn.Sequential(PaperCNN(space, 256, channels_last=False), nn.Linear(256, 256),
                          nn.ReLU(), nn.Linear(256, len(TARGETS)))
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-3)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, STEPS)
    wanted = torch.from_numpy((targets - mean) / std)
    rng = np.random.default_rng(0)
    began, losses = time.perf_counter(), []
    for _ in range(STEPS):
        batch = rng.integers(0, len(images), BATCH)
        loss = nn.functional.huber_loss(model(tensors(images[batch])), wanted[batch])
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        schedule.step()
        losses.append(loss.item())
    model.eval()
    with torch.no_grad():
        guess = torch.cat([model(tensors(held_images[i:i + 500]))
                           for i in range(0, len(held_images), 500)]).numpy() * std + mean
    error = guess - held_targets
    result = {"arm": args.arm, "towns": ARMS[args.arm][0], "frames_per_town":
              ARMS[args.arm][1], "frame_stride": ARMS[args.arm][2],
              "training_frames": len(index), "training_lateral_offset_std":
              float(targets[:, 0].std()), "steps": STEPS,
              "batch": BATCH, "wall_s": round(time.perf_counter() - began, 1),
              "final_train_loss": float(np.mean(losses[-100:])),
              "held_out_frames": int(len(held_images))}
    for k, name in enumerate(TARGETS):
        result[f"{name}_rmse"] = float(np.sqrt((error[:, k] ** 2).mean()))
        result[f"{name}_r2"] = float(1 - (error[:, k] ** 2).mean() / held_targets[:, k].var())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, json.dumps(result, indent=1) + "\n")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
