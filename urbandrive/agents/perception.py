"""A camera student that perceives what a privileged student sees, and drives with its
policy (conditional affordance learning, Sauer et al. 2018; the "learning by cheating"
decomposition of Chen et al. 2019).

The privileged student of distillation (``--obs kinematics``, the ``standardise``
features extractor) drives from the lane pose, the route's driving line ahead and the
affordances, read from the simulator. The camera student keeps that student's policy
(its standardisation and its actor's layers, frozen) and learns the rest: a CNN on the
front camera frame, with the inputs a camera car has (e.g. the speed, the last action,
the route's command and junction exits), predicts the privileged inputs it lacks, in the
privileged student's standardised units; the policy then acts on them as on its own.

DAgger (:mod:`urbandrive.agents.imitation`, ``imitation.policy_from``) trains the CNN by
mean squared error against the simulator's values of the same inputs, on the frames
of the scripted driver's (DART-noised) drives and of the student's own. The predicted
inputs are the perception's auxiliary targets; the actions follow from them.

``policy_kwargs: {features_extractor: perceive, features_extractor_kwargs: {visible,
privileged, route_points}}`` builds it (``train.py agent --imitate-policy RUN`` fills
them in from the privileged run's config).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
import yaml
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from urbandrive.agents.features import PaperCNN, Standardised
from urbandrive.config import LATENT_EXTRAS
from urbandrive.errors import CheckpointError, ConfigError
from urbandrive.io import file_sha256

if TYPE_CHECKING:
    from urbandrive.envs.lane_follow import LaneFollowEnv

POSE = "pose"  # the kinematics observation's lateral offset, heading error, curvature
IMAGE_FEATURES = 256  # the CNN's features, before the visible inputs join them
HIDDEN = 256  # the perception head's hidden layer


def observation_slots(extras: Sequence[str], route_points: int, kinematics: bool = False
                      ) -> list[tuple[str, int]]:
    """The named blocks of a vector observation, in order, with their sizes: the
    kinematics observation's speed and pose (``kinematics``), then the ``extras`` named
    (in :data:`urbandrive.config.LATENT_EXTRAS` order, as they are appended)."""
    from urbandrive.observations import LATENT_EXTRA_SIZES

    unknown = sorted(set(extras) - set(LATENT_EXTRAS))
    if unknown:
        raise ConfigError(f"unknown latent_extras {unknown}; choose from {list(LATENT_EXTRAS)}")
    slots = [("speed", 1), (POSE, 3)] if kinematics else []
    for name in LATENT_EXTRAS:
        if name in extras and not (kinematics and name == "speed"):
            size = LATENT_EXTRA_SIZES[name]
            slots.append((name, size * route_points if name == "route_points" else size))
    return slots


def slot_indices(slots: list[tuple[str, int]], names: set[str]) -> list[int]:
    """The positions of the named slots' values in the vector ``slots`` lays out."""
    out, start = [], 0
    for name, size in slots:
        if name in names:
            out.extend(range(start, start + size))
        start += size
    return out


class Perceived(BaseFeaturesExtractor):
    """``{"image", "extras"}`` -> the privileged student's standardised input vector:
    its ``visible`` blocks copied from the extras, the others predicted from the frame
    and the extras (module docstring). Features: the privileged vector's size.

    :param visible: the camera observation's ``latent_extras``
    :param privileged: the privileged (kinematics) student's ``latent_extras``
    :param route_points: the env's ``route.points``
    """

    def __init__(self, observation_space: spaces.Dict, visible: Sequence[str],
                 privileged: Sequence[str], route_points: int = 3,
                 features_dim: int | None = None, channels_last: bool = True) -> None:
        visible_slots = observation_slots(visible, route_points)
        teacher_slots = observation_slots(privileged, route_points, kinematics=True)
        size = sum(n for _, n in teacher_slots)
        super().__init__(observation_space, size)
        extras = int(observation_space["extras"].shape[0])
        if extras != sum(n for _, n in visible_slots):
            raise ConfigError(f"the perceive extractor expects extras {list(visible)}, which"
                              f" are {sum(n for _, n in visible_slots)} values, got {extras}")
        shared = {name for name, _ in visible_slots} & {name for name, _ in teacher_slots}
        self.visible_names, self.privileged_names = list(visible), list(privileged)
        self.register_buffer("from_extras", torch.tensor(slot_indices(visible_slots, shared)))
        self.register_buffer("copied", torch.tensor(slot_indices(teacher_slots, shared)))
        predicted = {name for name, _ in teacher_slots} - shared
        self.register_buffer("predicted", torch.tensor(slot_indices(teacher_slots, predicted)))
        self.image = PaperCNN(observation_space["image"], IMAGE_FEATURES, channels_last)
        self.head = nn.Sequential(nn.Linear(IMAGE_FEATURES + extras, HIDDEN), nn.ReLU(),
                                  nn.Linear(HIDDEN, len(self.predicted)))
        self.standardise = Standardised(spaces.Box(-np.inf, np.inf, (size,), np.float32))

    def perceive(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        """The predicted inputs (N, len(predicted)), in standardised units."""
        extras = observations["extras"].float()
        return self.head(torch.cat([self.image(observations["image"]), extras], dim=1))

    def targets(self, privileged: torch.Tensor) -> torch.Tensor:
        """What :meth:`perceive` should give for the privileged vectors (N, features)."""
        return self.standardise(privileged)[:, self.predicted]

    def perception_parameters(self) -> list[nn.Parameter]:
        return [*self.image.parameters(), *self.head.parameters()]

    def assemble(self, extras: torch.Tensor, predicted: torch.Tensor) -> torch.Tensor:
        """The policy's standardised input vector from the ``extras`` and the
        :meth:`perceive` output ``predicted``."""
        extras = extras.float()
        standard = self.standardise
        out = torch.empty((len(extras), self.features_dim), dtype=extras.dtype,
                          device=extras.device)
        copied = extras[:, self.from_extras]
        out[:, self.copied] = ((copied - standard.mean[self.copied])
                               / standard.std[self.copied]).clamp(-standard.CLIP,
                                                                  standard.CLIP)
        out[:, self.predicted] = predicted.clamp(-standard.CLIP, standard.CLIP)
        return out

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.assemble(observations["extras"], self.perceive(observations))


def action_from_features(actor, features: torch.Tensor) -> torch.Tensor:
    """SAC's deterministic action (``tanh`` of its mean, scaled to [-1, 1]) on features
    already extracted, e.g. assembled from perceived or noisy inputs."""
    return torch.tanh(actor.mu(actor.latent_pi(features)))


def privileged_vector(env: LaneFollowEnv, privileged: Sequence[str]) -> np.ndarray:
    """The privileged student's observation in ``env``'s current state (float32)."""
    from urbandrive.observations import KinematicsObservation

    return KinematicsObservation(env, {"latent_extras": list(privileged)}).observe()


def policy_source(run: str | Path) -> dict[str, Any]:
    """What a camera student needs of the privileged run ``run``: its model's path, the
    privileged extras and route points. A clear error for a run that cannot serve."""

    folder = Path(run)
    model = folder / "final.zip"
    config_file = folder / "config.yml"
    if not model.is_file() or not config_file.is_file():
        raise ConfigError(f"--imitate-policy {run}: no finished run there (it needs"
                          " config.yml and final.zip, from 'train.py agent --obs kinematics"
                          " --imitate ...')")
    config = yaml.safe_load(config_file.read_text())
    observation = config["env"].get("observation", {})
    extractor = ((config.get("hyperparams") or {}).get("policy_kwargs") or {}).get(
        "features_extractor")
    if config.get("algo") != "sac" or observation.get("type") != "kinematics" \
            or extractor != "standardise":
        raise ConfigError(f"--imitate-policy {run}: the run must be a SAC student on --obs"
                          " kinematics with the standardise features extractor (got"
                          f" {config.get('algo')}, {observation.get('type')},"
                          f" {extractor})")
    route = config["env"].get("route", {})
    return {"model": str(model.resolve()), "sha256": file_sha256(model),
            "privileged": list(observation.get("latent_extras", [])),
            "route_points": int(route.get("points", 3))}


def load_policy(model, source: dict[str, Any]) -> None:
    """Put the privileged run's policy (``source``, from :func:`policy_source`) into the
    camera student ``model``: the actor's layers after the features and the
    standardisation, its own CNN left as it is."""
    from stable_baselines3.common.save_util import load_from_zip_file

    path = Path(source["model"])
    if not path.is_file() or file_sha256(path) != source["sha256"]:
        raise CheckpointError(f"the privileged policy {path} is missing or changed since the"
                              " run was created; start a new run")
    _, params, _ = load_from_zip_file(path, device="cpu", load_data=False)
    teacher = params["policy"]
    actor = model.actor
    extractor = actor.features_extractor
    if not isinstance(extractor, Perceived):
        raise ConfigError("imitation.policy_from needs the perceive features extractor")
    with torch.no_grad():
        for name in ("mean", "std", "fitted"):
            getattr(extractor.standardise, name).copy_(
                teacher[f"actor.features_extractor.{name}"])
    head = {key[len("actor."):]: value for key, value in teacher.items()
            if key.startswith("actor.") and not key.startswith("actor.features_extractor.")}
    try:
        missing = actor.load_state_dict(head, strict=False).missing_keys
    except RuntimeError as exc:
        raise CheckpointError(f"the privileged policy {path} does not fit this student: {exc}"
                              ) from None
    unfilled = [key for key in missing if not key.startswith("features_extractor.")]
    if unfilled:
        raise CheckpointError(f"the privileged policy {path} lacks {unfilled}")


def perceiver(model) -> Perceived | None:
    """The model's perceive extractor, if its actor has one."""
    extractor = getattr(getattr(model, "actor", None), "features_extractor", None)
    return extractor if isinstance(extractor, Perceived) else None
