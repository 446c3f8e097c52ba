"""How much of the expert's actions a student's inputs explain: fit a fresh MLP (the
size of SAC's actor, 2 x 256) to a DAgger run's saved observations and labels (its last
``imitation/iteration_NNN.pt``) on 90 % of them, and report the mean squared error and
R^2 of steering and throttle on the other 10 %. A low R^2 with plenty of data says the
labels depend on something the inputs do not show. ``--standardise``: the inputs
standardised first by the training part's statistics, as the ``standardise`` features
extractor does.

    python scripts/dagger_fit_check.py RUN_DIR --out results/privileged_student/ARM/fit_check.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from urbandrive.agents.features import Standardised
from urbandrive.io import atomic_write_text


def fit_check(run: Path, epochs: int = 15, seed: int = 0, standardise: bool = False
              ) -> dict:
    saved = sorted((run / "imitation").glob("iteration_*.pt"))[-1]
    data = torch.load(saved, weights_only=True)
    inputs, labels = data["observations"], data["labels"].clamp(-0.99, 0.99)
    torch.manual_seed(seed)
    order = torch.randperm(len(inputs))
    train, held = order[: int(0.9 * len(order))], order[int(0.9 * len(order)):]
    if standardise:
        inputs = inputs.float()
        mean, std = inputs[train].mean(0), inputs[train].std(0).clamp_min(Standardised.MIN_STD)
        inputs = ((inputs - mean) / std).clamp(-Standardised.CLIP, Standardised.CLIP)
    net = torch.nn.Sequential(torch.nn.Linear(inputs.shape[1], 256), torch.nn.ReLU(),
                              torch.nn.Linear(256, 256), torch.nn.ReLU(),
                              torch.nn.Linear(256, 2), torch.nn.Tanh())
    optimiser = torch.optim.Adam(net.parameters(), lr=1e-3)
    for _ in range(epochs):
        for batch in train[torch.randperm(len(train))].split(256):
            loss = ((net(inputs[batch]) - labels[batch]) ** 2).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    with torch.no_grad():
        error = ((net(inputs[held]) - labels[held]) ** 2).mean(0)
    variance = labels[held].var(0)
    return {"run": str(run), "iteration_file": saved.name, "samples": len(inputs),
            "inputs": inputs.shape[1], "epochs": epochs, "standardise": standardise,
            "held_out_mse": {"steer": float(error[0]), "throttle": float(error[1])},
            "held_out_r2": {"steer": float(1 - error[0] / variance[0]),
                            "throttle": float(1 - error[1] / variance[1])}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--standardise", action="store_true")
    args = parser.parse_args()
    result = fit_check(args.run, standardise=args.standardise)
    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
