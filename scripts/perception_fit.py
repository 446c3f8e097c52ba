"""Offline fits of a perceiving camera student's perception (urbandrive.agents.perception)
on a DAgger run's saved frames: does the CNN that reads the privileged inputs from the
frame underfit for want of training, or for its loss?

The frames, the extras and the simulator's privileged values come from a run's last
saved iteration (``RUN/imitation/iteration_*.pt``). Blocks of ``BLOCK`` consecutive
frames alternate between the splits: every ``VALIDATION_EVERY``-th block is validation,
the rest training (an episode rarely spans two blocks' worth of frames, so validation
frames are mostly from drives the fit never saw). Each arm (:data:`ARMS`, fixed before
any was run) starts a fresh CNN and head from seed 0, keeps the run's standardisation
and trains for ``--epochs`` passes; after each pass it scores the validation frames:
the mean squared error in the policy's standardised units over the predicted inputs,
and the lateral offset [m], heading error [rad] and driving-line points [m] in their
own units, on all frames and on those outside junctions.

    python scripts/perception_fit.py RUN --arm mse --epochs 6 \\
        --out results/privileged_student/perception_fit/mse.json
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.preprocessing import preprocess_obs

from urbandrive.agents.evaluation import load_agent
from urbandrive.agents.perception import Perceived
from urbandrive.agents.run import RunDir
from urbandrive.io import atomic_write_text

BLOCK = 1000  # frames per split block
VALIDATION_EVERY = 10  # every this-th block is validation
BATCH = 256
ARMS = {  # loss, learning-rate schedule, learning rate
    "mse": {"loss": "mse", "schedule": "constant", "lr": 1e-3},  # the DAgger loop's fit
    "huber_cosine": {"loss": "huber", "schedule": "cosine", "lr": 1e-3},
    # a learning-curve point: half the training blocks (every other one), the same
    # validation, to tell whether more frames would help
    "huber_cosine_half": {"loss": "huber", "schedule": "cosine", "lr": 1e-3, "share": 0.5},
    # a stronger bias near the car: the frame's ground view (urbandrive.agents.ground_view)
    # stacked on it as three more channels, so the lane's markings run along the columns
    "ground_huber_cosine": {"loss": "huber", "schedule": "cosine", "lr": 1e-3,
                            "ground": True},
}


def arm_share(arm: str) -> float:
    """The share of the training blocks the arm fits on."""
    return float(ARMS[arm].get("share", 1.0))


def splits(count: int) -> tuple[np.ndarray, np.ndarray]:
    """Training and validation frame indices (module docstring)."""
    block = np.arange(count) // BLOCK
    validation = block % VALIDATION_EVERY == VALIDATION_EVERY - 1
    return np.flatnonzero(~validation), np.flatnonzero(validation)


class GroundPerceived(Perceived):
    """:class:`Perceived` whose CNN reads the frame and its ground view, stacked."""

    def __init__(self, observation_space, visible, privileged, route_points: int,
                 ground: torch.nn.Module) -> None:
        from gymnasium import spaces
        image = observation_space["image"]
        stacked = spaces.Box(0, 255, (2 * image.shape[0], *image.shape[1:]), np.uint8)
        super().__init__(spaces.Dict({**observation_space.spaces, "image": stacked}), visible,
                         privileged, route_points=route_points)
        self.ground = ground

    def perceive(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        image = observations["image"]
        return super().perceive({**observations,
                                 "image": torch.cat([image, self.ground(image)], dim=1)})


def fresh_perception(extractor: Perceived, ground: torch.nn.Module | None = None
                     ) -> Perceived:
    """A copy of ``extractor``'s structure and standardisation with new weights (seed 0);
    with ``ground``, a :class:`GroundPerceived`."""
    torch.manual_seed(0)
    kind = Perceived if ground is None else GroundPerceived
    fresh = kind(extractor._observation_space, extractor.visible_names,
                 extractor.privileged_names, route_points=_route_points(extractor),
                 **({} if ground is None else {"ground": ground}))
    fresh.standardise.load_state_dict(extractor.standardise.state_dict())
    return fresh


def _route_points(extractor: Perceived) -> int:
    from urbandrive.agents.perception import observation_slots
    for points in range(1, 9):
        slots = observation_slots(extractor.visible_names, points)
        if sum(n for _, n in slots) == extractor._observation_space["extras"].shape[0]:
            return points
    raise ValueError("cannot tell the route's point count from the extras")


def batch_inputs(extractor: Perceived, space, images: torch.Tensor, extras: torch.Tensor,
                 index: np.ndarray) -> dict[str, torch.Tensor]:
    batch = {"image": images[index].permute(0, 3, 1, 2), "extras": extras[index]}
    return preprocess_obs(batch, space)


def evaluate(extractor: Perceived, space, data: dict, index: np.ndarray, names: dict
             ) -> dict[str, float]:
    """Validation scores (module docstring)."""
    predicted = []
    with torch.no_grad():
        for part in np.array_split(index, max(1, len(index) // 1024)):
            predicted.append(extractor.perceive(batch_inputs(
                extractor, space, data["images"], data["extras"], part)))
    predicted = torch.cat(predicted)
    wanted = data["wanted"][index]
    out = {"mse_std": float((predicted - wanted).square().mean())}
    std = extractor.standardise.std[extractor.predicted]
    error = (predicted - wanted) * std  # in the inputs' own units
    outside = data["outside_junction"][index]
    for label, columns in names.items():
        for where, rows in (("all", slice(None)), ("road", outside)):
            part = error[rows][:, columns]
            out[f"{label}_rmse_{where}"] = float(part.square().mean().sqrt())
    return out


def column_names(extractor: Perceived) -> dict[str, list[int]]:
    """Columns of the predicted vector for the lateral offset, heading error and the
    driving line's points."""
    slots = slot_starts(extractor)
    predicted = extractor.predicted.tolist()
    pose = slots["pose"][0]
    out = {"lateral_offset": [predicted.index(pose)],
           "heading_error": [predicted.index(pose + 1)]}
    if "route_path" in slots:
        first, size = slots["route_path"]
        out["route_path"] = [predicted.index(i) for i in range(first, first + size)]
    return out


def slot_starts(extractor: Perceived) -> dict[str, tuple[int, int]]:
    """Each block of the privileged vector: its first position and its size."""
    from urbandrive.agents.perception import observation_slots
    out, position = {}, 0
    for name, size in observation_slots(extractor.privileged_names, _route_points(extractor),
                                        kinematics=True):
        out[name] = (position, size)
        position += size
    return out


def load(run: Path, model) -> dict:
    saved = sorted((run / "imitation").glob("iteration_*.pt"))
    if not saved:
        raise SystemExit(f"no saved DAgger iteration in {run / 'imitation'}")
    data = torch.load(saved[-1], weights_only=True)
    extractor = model.actor.features_extractor
    targets = data["targets"].float()
    with torch.no_grad():
        wanted = extractor.targets(targets)
    from urbandrive.affordances import AFFORDANCES
    junction = slot_starts(extractor)["affordances"][0] + AFFORDANCES.index("junction_distance")
    return {"images": data["observations"]["image"], "extras": data["observations"]["extras"],
            "wanted": wanted, "weights": data["weights"].float(),
            "outside_junction": targets[:, junction] > 0, "file": str(saved[-1])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--arm", choices=tuple(ARMS), required=True)
    parser.add_argument("--epochs", type=int, default=6)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, config = load_agent(RunDir(args.run))
    teacher = model.actor.features_extractor
    space = model.actor.observation_space
    data = load(args.run, model)
    train, validation = splits(len(data["wanted"]))
    if arm_share(args.arm) < 1.0:  # every k-th training block
        every = round(1.0 / arm_share(args.arm))
        train = train[(train // BLOCK) % every == 0]
    ground = None
    if ARMS[args.arm].get("ground"):
        from urbandrive.agents.ground_view import GroundView
        from urbandrive.config import make_config
        from urbandrive.render.camera import CameraSpec
        camera = make_config(config["env"])["observation"]["camera"]
        ground = GroundView(CameraSpec.from_config(camera))
    extractor = fresh_perception(teacher, ground)
    names = column_names(extractor)
    arm = {key: value for key, value in ARMS[args.arm].items()
           if key not in ("share", "ground")}
    optimiser = torch.optim.Adam(extractor.perception_parameters(), lr=arm["lr"])
    steps = args.epochs * math.ceil(len(train) / BATCH)
    schedule = (torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, steps)
                if arm["schedule"] == "cosine" else None)
    rng = np.random.default_rng(0)
    result = {"run": str(args.run), "data": data["file"], "arm": args.arm,
              "share": arm_share(args.arm), **arm,
              "training_frames": len(train), "validation_frames": len(validation),
              "epochs": []}
    began = time.perf_counter()
    for epoch in range(args.epochs):
        losses = []
        for batch in np.array_split(rng.permutation(train), math.ceil(len(train) / BATCH)):
            predicted = extractor.perceive(batch_inputs(extractor, space, data["images"],
                                                        data["extras"], batch))
            wanted, weights = data["wanted"][batch], data["weights"][batch]
            errors = ((predicted - wanted).square() if arm["loss"] == "mse" else
                      torch.nn.functional.huber_loss(predicted, wanted, reduction="none",
                                                     delta=1.0)).mean(dim=1)
            loss = (errors * weights).sum() / weights.sum()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            if schedule is not None:
                schedule.step()
            losses.append(loss.item())
        scores = evaluate(extractor, space, data, validation, names)
        row = {"epoch": epoch + 1, "train_loss": float(np.mean(losses)),
               "wall_s": round(time.perf_counter() - began, 1), **scores}
        result["epochs"].append(row)
        print(json.dumps({k: round(v, 4) if isinstance(v, float) else v
                          for k, v in row.items()}), flush=True)
        atomic_write_text(args.out, json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
