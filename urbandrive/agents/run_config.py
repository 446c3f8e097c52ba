"""A run's ``config.yml`` as a type: :class:`RunConfig`.

It reads every ``config.yml`` urbandrive has written and writes the same keys back: the
optional parts (a backend other than sb3, the vectorizer of several envs, the
demonstrations, imitation, competence, online-VAE and fine-tuning settings) appear only
in the runs that have them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import yaml

from urbandrive.config import ConfigError, TypedConfig
from urbandrive.hyperparams import DEFAULT_PROFILE

DEFAULT_EPISODES = 100  # a run's training budget when neither episodes nor steps is given


@dataclass(eq=False)
class Budget(TypedConfig):
    """A run's training budget: episodes or env steps (one of them; none with 0
    episodes for an imitation-only run)."""

    episodes: int | None = None
    steps: int | None = None


@dataclass(eq=False)
class RunConfig(TypedConfig):
    """The full, self-contained description of a run, in ``config.yml``'s key order."""

    algo: str = "sac"  # sac | ppo | ddpg
    backend: str = "sb3"  # sb3 | sbx
    obs: str = "latent"  # latent | camera
    seed: int = 0
    profile: str | None = None  # hyperparameter profile; None in runs from before profiles
    budget: Budget = field(default_factory=Budget)
    n_envs: int = 1
    vectorizer: str | None = None  # shm | subproc, for n_envs above 1
    checkpoint_every: int = 10  # [episodes]
    hyperparams: dict[str, Any] = field(default_factory=dict)  # SB3 constructor arguments
    env: dict[str, Any] = field(default_factory=dict)  # env overrides (urbandrive.config)
    demonstrations: dict[str, Any] | None = None  # {steps: N} of the scripted driver
    imitation: dict[str, Any] | None = None  # DAgger settings (agents/imitation.py)
    vae_sha256: str | None = None  # the latent's VAE file, checked on resume
    init_from: dict[str, Any] | None = None  # the starting weights: source, model, sha256
    competence: dict[str, Any] | None = None  # the stop on competence (agents/competence.py)
    online_vae: dict[str, Any] | None = None  # the online-VAE ablation (vae/online.py)
    vae_base: str | None = None  # online VAE: the VAE it started from, and its hash
    vae_base_sha256: str | None = None
    shield: bool | str = False  # evaluation applies the emergency-brake shield
    #   (agents/shield.py): true (its default rules) or a rule set's name

    OPTIONAL: ClassVar[tuple[str, ...]] = (
        "backend", "profile", "vectorizer", "demonstrations", "imitation", "vae_sha256",
        "init_from", "competence", "online_vae", "vae_base", "vae_base_sha256", "shield")
    REQUIRED: ClassVar[tuple[str, ...]] = ("algo", "obs", "seed", "budget", "n_envs",
                                           "checkpoint_every", "hyperparams", "env")
    NESTED: ClassVar[dict[str, type[TypedConfig]]] = {"budget": Budget}

    @property
    def hyperparam_profile(self) -> str:
        """The profile, ``sb3`` for a run from before profiles."""
        return self.profile or DEFAULT_PROFILE

    @property
    def vae(self) -> str | None:
        """The latent observation's VAE checkpoint."""
        return self.env.get("observation", {}).get("vae")

    @classmethod
    def load(cls, path: str | Path) -> RunConfig:
        """Read a ``config.yml``; ConfigError naming the file for one that is no run's."""
        path = Path(path)
        try:
            return cls.from_dict(yaml.safe_load(path.read_text()), str(path))
        except yaml.YAMLError as exc:
            raise ConfigError(f"{path} is no YAML file: {exc}") from None

    def dump(self) -> str:
        """The ``config.yml`` text."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False)
