"""DAgger from the scripted driver: a privileged expert teaches the camera agent.

The scripted driver (:mod:`urbandrive.drivers`) sees the lane geometry; the agent sees
only what its observation gives (the frozen VAE's latent and its extras). As in
"learning by cheating" (Chen et al., 2019), the privileged driver is the teacher, and
DAgger (Ross et al., 2011) keeps the student's data on the student's own mistakes:

1. iteration ``i`` drives ``steps`` env steps (in episodes of at most
   ``episode_steps``, when set, so that a town pool shows more towns); each step, the
   expert drives with probability ``expert_decay ** i`` (all of iteration 0; the β
   schedule) and the student's deterministic action otherwise; every observation is
   labelled with the expert's clean action there. With ``steer_noise``, the expert's
   driven steering carries Gaussian noise (DART), so its data shows recoveries;
2. the labels of all iterations so far train the policy's deterministic action
   (SAC's actor: ``tanh`` of its mean) by mean squared error, ``epochs`` passes. With
   ``hazard_weight``, the steps where one of ``hazards`` is ahead (``signal``: a light
   that says stop, ``yield``: a junction not clear, ``crossing``: a crossing not clear,
   ``follow``: a vehicle or walker on the path within 40 m, ``closing``: one whose limit
   binds, below the ego's speed plus ``CLOSING_MARGIN``; from the speed limits the
   expert sets itself, :attr:`ScriptedDriver.hazard_limits`) weigh that many times the others:
   they are few, and a student that brakes late on them runs the light or hits the car.

The expert's junction moves are random, as the env's, or with ``expert_turns:
prefer_straight`` straight, else right, else left: a choice the student can tell from
the road ahead, where a random one it cannot (its mean squared error would average a
left and a right into the kerb). Where the student has taken another turn than the
expert planned (the ego more than
``replan_distance`` from the expert's path, off a junction), the expert plans again from
the ego's lane, so its labels always lead along the road the ego is on.

A policy with the ``standardise`` features extractor gets its input statistics from
iteration 0's expert data, fixed from then on (``--hyperparams
'policy_kwargs={features_extractor: standardise}'``).

With ``input_noise`` such a policy (a privileged student) acts and is fitted on its
``noisy_inputs`` (by default what a camera student must perceive, ``PERCEIVED_INPUTS``:
the lane pose, the route's path ahead, the affordances) with Gaussian noise of that std
in the standardised units, drawn from the iteration's generator; its labels stay the
expert's. The camera student that keeps it then meets perception errors the policy has
seen.

With ``policy_from`` (a privileged student's model, :mod:`urbandrive.agents.perception`)
the camera student keeps that student's policy and step 2 trains its perception
instead: the mean squared error of the privileged inputs it predicts, in the policy's
standardised units, against the simulator's values recorded with each frame.

Each iteration is saved (``imitation/iteration_NNN.pt``: the actor's weights and the
data so far, torch ``weights_only``), so a stopped run resumes at the next iteration
with the same result; ``imitation.csv`` logs each iteration. The steps do not count
towards the RL budget: a run with ``--episodes 0`` is the imitated agent alone.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from urbandrive.drivers import HAZARDS, DriverOptions, ScriptedDriver
from urbandrive.errors import ConfigError
from urbandrive.io import atomic_write, atomic_write_text

IMITATION_SEED_OFFSET = 15_485_863  # imitation episodes draw other spawns than training's
EXPERT = DriverOptions(target_speed=7.5)  # [m/s] clean: no noise, no drift
EXPERT_TURNS = ("random", "prefer_straight")
PERCEIVED_INPUTS = ("pose", "route_path", "route_path_near", "affordances")  # what a
#   camera student must perceive of a privileged student's inputs (input_noise's default)
HAZARD_NAMES = (*HAZARDS, "closing")  # what hazard_weight may weigh (module docstring)
CLOSING_MARGIN = 1.0  # [m/s] "closing": the follow limit is below the speed plus this
LOG_FIELDS = ["iteration", "expert_share", "steps", "samples", "episodes", "successes",
              "student_episodes", "loss", "wall_time", "towns"]  # towns: distinct ones drawn


@dataclass(frozen=True)
class ImitationSettings:
    """``config["imitation"]`` of a run."""

    iterations: int = 10
    steps: int = 10_000  # env steps per iteration
    expert_decay: float = 0.5  # the expert drives a step with probability decay**iteration
    epochs: int = 10  # passes over all labels after each iteration
    batch_size: int = 256
    lr: float = 1e-3
    replan_distance: float = 2.0  # [m] the expert plans again when the ego is this far off
    expert_turns: str = "random"  # the expert's junction moves (DriverOptions.turns):
    #   random, or prefer_straight (a choice the student can tell from the road ahead)
    steer_noise: float = 0.0  # std of Gaussian steering noise on the actions the expert
    #   drives (DART, Laskey et al. 2017); its labels stay clean
    hazard_weight: float = 1.0  # the loss weight of a step with one of hazards ahead,
    #   the others weighing 1
    hazards: tuple[str, ...] = ("signal", "yield", "crossing")  # of HAZARD_NAMES
    policy_from: str | None = None  # a privileged student's model zip: keep its policy
    #   and learn to perceive its inputs (agents.perception)
    policy_sha256: str | None = None  # that file's hash, checked when the run starts
    privileged: tuple[str, ...] = ()  # that student's latent_extras
    action_weight: float = 0.0  # with policy_from: the weight of the action's squared
    #   error beside the perception's; above 0 the kept policy is fine-tuned too
    expert: dict[str, Any] = dataclasses.field(default_factory=dict)  # DriverOptions
    #   overrides for the expert, e.g. {stop_margin: 2.0} (turns: expert_turns)
    episode_steps: int | None = None  # end a collection episode after this many steps
    #   (none: the env's own end), so that an iteration visits more towns of a pool
    input_noise: float = 0.0  # std of Gaussian noise on a privileged student's
    #   noisy_inputs, in its standardise extractor's units, where it acts and where it is
    #   fitted: a policy for inputs a camera perceives with errors (module docstring)
    noisy_inputs: tuple[str, ...] | None = None  # the observation blocks
    #   (perception.observation_slots names) input_noise perturbs; none: those of
    #   PERCEIVED_INPUTS the observation has

    def __post_init__(self) -> None:
        if self.iterations < 1 or self.steps < 1 or self.epochs < 1 or self.batch_size < 1:
            raise ConfigError("imitation: iterations, steps, epochs and batch_size must be at"
                              " least 1")
        if self.episode_steps is not None and self.episode_steps < 1:
            raise ConfigError(f"imitation: episode_steps is at least 1 (or unset), got"
                              f" {self.episode_steps}")
        if self.expert_turns not in EXPERT_TURNS:
            raise ConfigError(f"imitation: expert_turns is one of {', '.join(EXPERT_TURNS)},"
                              f" got {self.expert_turns!r}")
        if not 0.0 <= self.expert_decay <= 1.0 or self.lr <= 0 or self.replan_distance <= 0:
            raise ConfigError("imitation: expert_decay is in [0, 1], lr and replan_distance"
                              " are positive")
        if not set(self.hazards) <= set(HAZARD_NAMES) or not self.hazards:
            raise ConfigError(f"imitation: hazards are some of {', '.join(HAZARD_NAMES)}, got"
                              f" {list(self.hazards)}")
        if not 1.0 <= self.hazard_weight <= 100.0:
            raise ConfigError("imitation: hazard_weight is in [1, 100], got"
                              f" {self.hazard_weight}")
        if not 0.0 <= self.action_weight <= 1000.0:
            raise ConfigError(f"imitation: action_weight is in [0, 1000], got"
                              f" {self.action_weight}")
        if not 0.0 <= self.steer_noise <= 1.0:
            raise ConfigError(f"imitation: steer_noise is in [0, 1], got {self.steer_noise}")
        if not 0.0 <= self.input_noise <= 5.0:
            raise ConfigError(f"imitation: input_noise is in [0, 5], got {self.input_noise}")
        if self.input_noise and self.policy_from:
            raise ConfigError("imitation: input_noise is for a privileged student; a camera"
                              " student (policy_from) perceives its own errors")
        self.expert_options()  # raises on an unknown or bad override

    def expert_options(self) -> DriverOptions:
        """The expert's driver: EXPERT with ``expert_turns`` and the ``expert`` overrides."""
        known = {f.name for f in dataclasses.fields(DriverOptions)} - {"turns"}
        unknown = sorted(set(self.expert) - known)
        if unknown:
            raise ConfigError(f"imitation: expert takes DriverOptions fields"
                              f" ({', '.join(sorted(known))}; the turns are expert_turns),"
                              f" got {unknown}")
        changes = {key: tuple(value) if isinstance(value, list) else value
                   for key, value in self.expert.items()}
        try:
            return dataclasses.replace(EXPERT, turns=self.expert_turns, **changes)
        except TypeError as error:
            raise ConfigError(f"imitation: a bad expert override in {self.expert}: {error}"
                              ) from None

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> ImitationSettings:
        unknown = set(config) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ConfigError(f"imitation: unknown keys {sorted(unknown)}; they are"
                              f" {', '.join(f.name for f in dataclasses.fields(cls))}")
        for key in ("hazards", "privileged", "noisy_inputs"):
            if key in config:
                config = {**config, key: tuple(config[key])}
        return cls(**config)


def imitate(model, env, settings: ImitationSettings, seed: int, folder: Path
            ) -> dict[str, Any]:
    """Train ``model``'s actor by DAgger in ``env`` (a single env, or a town pool),
    resuming from ``folder``'s last saved iteration. Returns the last log row (only
    ``wall_time`` when every iteration was done before)."""
    folder.mkdir(parents=True, exist_ok=True)
    noise = _input_noise(model, env, settings)
    start, observations, labels, weights, targets, wall = _resume(folder, model)
    if start > 0:  # the critics' statistics are not saved with the actor's
        _fit_input_statistics(model, _first(observations, settings.steps))
    row: dict[str, Any] = {"wall_time": wall}  # all iterations done already
    for iteration in range(start, settings.iterations):
        began = time.perf_counter()
        rng = np.random.default_rng([seed + IMITATION_SEED_OFFSET, iteration])
        share = settings.expert_decay ** iteration
        new_obs, new_labels, new_weights, new_targets, stats = _drive(
            model, env, settings, share, rng, seed + IMITATION_SEED_OFFSET + iteration, noise)
        observations = _concatenate(observations, new_obs)
        targets = np.concatenate([targets, new_targets]) if len(targets) else new_targets
        if iteration == 0:
            _fit_input_statistics(model, observations)
        labels = np.concatenate([labels, new_labels]) if len(labels) else new_labels
        weights = np.concatenate([weights, new_weights])
        loss = (_fit_perception(model, observations, targets, labels, weights, settings,
                                rng)
                if settings.policy_from else
                _fit(model, observations, labels, weights, settings, rng, noise))
        wall += time.perf_counter() - began
        row = {"iteration": iteration, "expert_share": round(share, 6),
               "steps": settings.steps, "samples": len(labels), **stats,
               "loss": round(loss, 6), "wall_time": round(wall, 3)}
        _save(folder, iteration, model, observations, labels, weights, targets, wall, row)
    return row


@dataclass(frozen=True)
class InputNoise:
    """Gaussian noise of ``std`` on the standardised inputs at ``indices``
    (``ImitationSettings.input_noise``)."""

    indices: tuple[int, ...]
    std: float


def _input_noise(model, env, settings: ImitationSettings) -> InputNoise | None:
    """The noise ``settings`` asks for on ``model``'s inputs in ``env``, or None; a clear
    error where the policy or the observation cannot take it."""
    if not settings.input_noise:
        return None
    from urbandrive.agents.features import Standardised
    from urbandrive.agents.perception import observation_slots, slot_indices
    from urbandrive.config import DEFAULT_CONFIG, overlay

    if not isinstance(getattr(getattr(model, "actor", None), "features_extractor", None),
                      Standardised):
        raise ConfigError("imitation: input_noise needs a SAC policy with the standardise"
                          " features extractor (--hyperparams 'policy_kwargs="
                          "{features_extractor: standardise}')")
    config = overlay(DEFAULT_CONFIG, env.unwrapped.config, strict=False)
    observation = config["observation"]
    if observation["type"] != "kinematics":
        raise ConfigError(f"imitation: input_noise is for --obs kinematics (a privileged"
                          f" student), got {observation['type']}")
    slots = observation_slots(observation["latent_extras"], config["route"]["points"],
                              kinematics=True)
    names = [name for name, _ in slots]
    wanted = settings.noisy_inputs
    if wanted is None:
        wanted = tuple(name for name in PERCEIVED_INPUTS if name in names)
    unknown = sorted(set(wanted) - set(names))
    if unknown or not wanted:
        raise ConfigError(f"imitation: noisy_inputs {unknown or list(wanted)} are not blocks"
                          f" of the observation, which are {names}")
    return InputNoise(tuple(slot_indices(slots, set(wanted))), settings.input_noise)


def _deterministic_action(actor, inputs, noise: InputNoise | None,
                          rng: np.random.Generator):
    """SAC's deterministic action (``tanh`` of its mean) on ``inputs``; with ``noise``,
    on its standardised features with that noise added at its indices."""
    import torch

    from urbandrive.agents.perception import action_from_features

    if noise is None:
        return actor(inputs, deterministic=True)
    features = actor.features_extractor(inputs)
    draw = torch.zeros_like(features)
    draw[:, list(noise.indices)] = torch.as_tensor(
        rng.normal(0.0, noise.std, (len(features), len(noise.indices))), dtype=features.dtype)
    return action_from_features(actor, features + draw)


def _drive(model, env, settings: ImitationSettings, share: float,
           rng: np.random.Generator, reset_seed: int, noise: InputNoise | None = None
           ) -> tuple[Observations, np.ndarray, np.ndarray, np.ndarray, dict[str, int]]:
    """One iteration's steps: observations, the expert's (scaled) actions there, their
    loss weights, and with ``policy_from`` the privileged inputs there (else empty)."""
    import torch

    from urbandrive.agents.perception import privileged_vector

    expert_env = env.unwrapped  # a pool forwards ego, lane and network of its town
    driver = ScriptedDriver(expert_env, rng, settings.expert_options())
    obs, info = env.reset(seed=reset_seed)
    towns = {info.get("town")}  # a pool names the town it drew (one env: None)
    driver.reset()
    observations, labels, weights, targets = [], [], [], []
    episodes = successes = student_episodes = 0
    student_drove = False
    episode_step = 0
    for _ in range(settings.steps):
        expert = driver.act()
        lane = expert_env.lane
        if driver.distance_from_path() > settings.replan_distance and lane is not None \
                and not lane.internal:
            driver.reset()  # the student took another way: lead along the ego's road
            expert = driver.act()
        observations.append(_stored(obs))
        labels.append(model.policy.scale_action(expert))
        if settings.policy_from:
            targets.append(privileged_vector(expert_env, settings.privileged))
        hazard = _hazard_ahead(driver.hazard_limits, settings.hazards, expert_env.ego.speed)
        weights.append(settings.hazard_weight if hazard else 1.0)
        if rng.random() < share:
            action = expert.copy()
            if settings.steer_noise:
                action[0] = np.clip(action[0] + rng.normal(0.0, settings.steer_noise), -1, 1)
        else:
            student_drove = True
            with torch.no_grad():
                scaled = _deterministic_action(
                    model.actor, _model_input(_stack([_stored(obs)])), noise, rng).numpy()[0]
            action = model.policy.unscale_action(scaled)
        obs, _, terminated, truncated, info = env.step(action)
        episode_step += 1
        if episode_step == settings.episode_steps:
            truncated = True  # the collection's own end: the next episode, another town
        if terminated or truncated:
            episode_step = 0
            episodes += 1
            successes += bool(info.get("success"))
            student_episodes += student_drove
            student_drove = False
            obs, info = env.reset()
            towns.add(info.get("town"))
            driver.reset()
    stats = {"episodes": episodes, "successes": successes,
             "student_episodes": student_episodes, "towns": len(towns)}
    return (_stack(observations), np.stack(labels).astype(np.float32),
            np.asarray(weights, np.float32),
            np.stack(targets) if targets else np.empty((0,), np.float32), stats)


def _fit_input_statistics(model, observations: Observations) -> None:
    """Fix the statistics of the policy's standardising extractors (the
    ``standardise`` features extractor, actor's and critics' alike) from the first
    iteration's expert data."""
    import torch

    from urbandrive.agents.features import Standardised

    if isinstance(observations, dict):
        return
    data = torch.as_tensor(observations, dtype=torch.float32)
    for module in model.policy.modules():
        if isinstance(module, Standardised) and not bool(module.fitted):
            module.fit(data)


def _hazard_ahead(limits: dict[str, float], hazards: tuple[str, ...], speed: float) -> bool:
    """Whether one of ``hazards`` is ahead, by the expert's speed ``limits`` [m/s] and
    the ego's ``speed`` [m/s] (module docstring)."""
    for name in hazards:
        if name == "closing":
            if limits["follow"] < speed + CLOSING_MARGIN:
                return True
        elif limits[name] < math.inf:
            return True
    return False


Observations = np.ndarray | dict[str, np.ndarray]  # a camera with extras gives a Dict


def _stored(obs) -> Observations:
    """One observation as kept: float32, or a Dict's arrays (a frame stays uint8)."""
    if isinstance(obs, dict):
        return {key: np.array(value) for key, value in obs.items()}
    return np.asarray(obs, np.float32)


def _stack(items: list) -> Observations:
    if isinstance(items[0], dict):
        return {key: np.stack([item[key] for item in items]) for key in items[0]}
    return np.stack(items)


def _concatenate(first: Observations, second: Observations) -> Observations:
    if isinstance(second, dict):
        if not isinstance(first, dict):  # nothing saved yet
            return second
        return {key: np.concatenate([first[key], second[key]]) for key in second}
    return np.concatenate([first, second]) if len(first) else second


def _first(observations: Observations, count: int) -> Observations:
    if isinstance(observations, dict):
        return {key: value[:count] for key, value in observations.items()}
    return observations[:count]


def _count(observations: Observations) -> int:
    return len(next(iter(observations.values())) if isinstance(observations, dict)
               else observations)


def _model_input(batch: Observations, index=None):
    """A batch as SB3's actor takes it: float32 tensors, a frame (N, H, W, 3) uint8 as
    (N, 3, H, W), which the policy scales (SB3 transposes images when it wraps the env)."""
    import torch

    if isinstance(batch, dict):
        out = {}
        for key, value in batch.items():
            value = value if index is None else value[index]
            tensor = torch.as_tensor(value)
            out[key] = tensor.permute(0, 3, 1, 2) if tensor.ndim == 4 else tensor.float()
        return out
    return torch.as_tensor(batch if index is None else batch[index], dtype=torch.float32)


def _fit(model, observations: Observations, labels: np.ndarray, weights: np.ndarray,
         settings: ImitationSettings, rng: np.random.Generator,
         noise: InputNoise | None = None) -> float:
    """``epochs`` passes of weighted mean squared error on the actor's deterministic
    action (each batch normalised by its weights; on noisy inputs with ``noise``); the
    last pass's mean loss."""
    import torch

    actor = model.actor
    targets = torch.as_tensor(labels).clamp(-0.99, 0.99)  # tanh reaches +-1 only at infinity

    def errors(batch: np.ndarray):
        acted = _deterministic_action(actor, _model_input(observations, batch), noise, rng)
        return (acted - targets[batch]).square().mean(dim=1)

    return _weighted_epochs(torch.optim.Adam(actor.parameters(), lr=settings.lr), errors,
                            weights, settings, rng)


def _fit_perception(model, observations: Observations, targets: np.ndarray,
                    labels: np.ndarray, weights: np.ndarray, settings: ImitationSettings,
                    rng: np.random.Generator) -> float:
    """``epochs`` passes of weighted mean squared error of the perceive extractor's
    predicted inputs against the privileged ones, in the policy's standardised units,
    plus ``action_weight`` times the actor's against the expert's ``labels`` (with 0, the
    policy stays as the privileged student left it); the last pass's mean loss."""
    import torch
    from stable_baselines3.common.preprocessing import preprocess_obs

    from urbandrive.agents.perception import action_from_features, perceiver

    extractor = perceiver(model)
    if extractor is None:
        raise ConfigError("imitation.policy_from needs the perceive features extractor")
    actor = model.actor
    parameters = (list(actor.parameters()) if settings.action_weight
                  else extractor.perception_parameters())
    with torch.no_grad():
        wanted = extractor.targets(torch.as_tensor(targets, dtype=torch.float32))
    actions = torch.as_tensor(labels).clamp(-0.99, 0.99)

    def errors(batch: np.ndarray):
        inputs = preprocess_obs(_model_input(observations, batch), actor.observation_space,
                                normalize_images=actor.normalize_images)
        predicted = extractor.perceive(inputs)
        found = (predicted - wanted[batch]).square().mean(dim=1)
        if settings.action_weight:  # SAC's deterministic action on the same prediction
            features = extractor.assemble(inputs["extras"], predicted)
            acted = action_from_features(actor, features)
            found = found + settings.action_weight * (
                acted - actions[batch]).square().mean(dim=1)
        return found

    return _weighted_epochs(torch.optim.Adam(parameters, lr=settings.lr), errors, weights,
                            settings, rng)


def _weighted_epochs(optimiser, errors, weights: np.ndarray, settings: ImitationSettings,
                     rng: np.random.Generator) -> float:
    """``epochs`` passes in shuffled batches, each step on the batch's ``errors(indices)``
    (per sample) weighted by ``weights`` and normalised by their sum; the last pass's
    mean loss."""
    import torch

    sample_weights = torch.as_tensor(weights, dtype=torch.float32)
    losses: list[float] = []
    for _ in range(settings.epochs):
        losses = []
        for batch in torch.as_tensor(rng.permutation(len(weights))).split(settings.batch_size):
            batch_weights = sample_weights[batch]
            loss = (errors(batch.numpy()) * batch_weights).sum() / batch_weights.sum()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            losses.append(loss.item())
    return float(np.mean(losses))


def _save(folder: Path, iteration: int, model, observations: Observations,
          labels: np.ndarray, weights: np.ndarray, targets: np.ndarray, wall: float,
          row: dict[str, Any]) -> None:
    import torch

    buffer = io.BytesIO()
    kept = ({key: torch.as_tensor(value) for key, value in observations.items()}
            if isinstance(observations, dict) else torch.as_tensor(observations))
    torch.save({"iteration": iteration, "actor": model.actor.state_dict(),
                "observations": kept,
                "labels": torch.as_tensor(labels), "weights": torch.as_tensor(weights),
                "targets": torch.as_tensor(targets), "wall_time": wall}, buffer)
    with atomic_write(folder / f"iteration_{iteration:03d}.pt") as handle:
        handle.write(buffer.getvalue())
    for old in sorted(folder.glob("iteration_*.pt"))[:-1]:
        old.unlink()
    log = folder.parent / "imitation.csv"
    rows = _log_rows(log)[:iteration] + [row]
    text = io.StringIO()
    writer = csv.DictWriter(text, LOG_FIELDS)
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(log, text.getvalue())


def _log_rows(log: Path) -> list[dict[str, str]]:
    if not log.is_file():
        return []
    with log.open(newline="") as handle:
        return list(csv.DictReader(handle))


def _resume(folder: Path, model
            ) -> tuple[int, Observations, np.ndarray, np.ndarray, np.ndarray, float]:
    """The next iteration, the data so far (observations, labels, weights, privileged
    targets) and the wall time, from the last saved one (weights 1 where it saved
    none)."""
    import torch

    saved = sorted(folder.glob("iteration_*.pt"))
    if not saved:
        empty = np.empty((0,), np.float32)
        return 0, np.empty((0,)), np.empty((0,)), empty, empty, 0.0
    state = torch.load(saved[-1], weights_only=True)
    model.actor.load_state_dict(state["actor"])
    saved_obs = state["observations"]
    observations = ({key: value.numpy() for key, value in saved_obs.items()}
                    if isinstance(saved_obs, dict) else saved_obs.numpy())
    labels = state["labels"].numpy()
    weights = state["weights"].numpy() if "weights" in state else \
        np.ones(len(labels), np.float32)
    targets = state["targets"].numpy() if "targets" in state else np.empty((0,), np.float32)
    return (int(state["iteration"]) + 1, observations, labels, weights, targets,
            float(state["wall_time"]))
