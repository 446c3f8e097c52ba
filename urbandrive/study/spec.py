"""A study's config and its runs: what to train, never how.

A study YAML (``studies/*.yml``) is merged over :data:`STUDY_DEFAULTS` and checked by
:func:`load_study`; :func:`run_specs` expands it into one :class:`RunSpec` per (agent,
town, seed), and :func:`run_config` gives a run's full ``config.yml``, which the runner
writes into the run directory before the child process trains it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from urbandrive.config import ConfigError, load_yaml_config, make_config, overlay
from urbandrive.hyperparams import DEFAULT_PROFILE, check_profile

PIXEL_COST = 20.0  # a pixel episode's wall time over a latent one's (docs/bench/agents.json)

STUDY_DEFAULTS: dict[str, Any] = {
    "out": "runs/study",  # run directories with checkpoints (git-ignored)
    "results": "docs/results/study",  # archived raw files and the report (committed)
    "frames": 10000,  # VAE training frames, split evenly over the training towns
    "vae_time_limit": 600.0,  # [s]
    "vae_epochs": 30,
    "episodes": 100,  # training episodes per run
    "checkpoint_every": 10,  # [episodes]
    "eval_episodes": 20,
    "eval_seed": 1000,
    "eval_nets": [],  # towns no agent trains on, for the generalisation matrix
    "jobs": 2,  # runs at once, one torch thread each
    "env": {},  # env overrides for every run (e.g. latent extras)
    "agents": {},  # name -> {algo, obs, profile, hyperparams: [key=value, ...], env: {...}}; an
    #                agent's env overrides go over the study's (lists are replaced)
    "runs": [],  # [{towns: [...], agents: [...], seeds: [...]}, ...]
    "baseline": None,  # the agent every other one is compared with
}


@dataclass(frozen=True)
class RunSpec:
    agent: str
    algo: str
    obs: str
    town: str
    seed: int
    hyperparams: tuple[str, ...] = ()
    profile: str = DEFAULT_PROFILE  # hyperparameter profile (urbandrive/hyperparams/profiles/)
    online_vae: str | None = None  # scratch | pretrained: the online-VAE ablation

    @property
    def town_name(self) -> str:
        """The town's short name (a path's file stem)."""
        return Path(self.town).name.split(".")[0]

    @property
    def name(self) -> str:
        return f"{self.agent}_{self.town_name}_s{self.seed}"


def load_study(path: str | Path) -> dict[str, Any]:
    """The study config merged over :data:`STUDY_DEFAULTS`, checked."""
    given = load_yaml_config(path)
    overlay({key: None for key in STUDY_DEFAULTS}, {key: None for key in given})  # keys
    study = {**STUDY_DEFAULTS, **given}
    if not study["agents"] or not study["runs"]:
        raise ConfigError(f"{path}: a study needs 'agents' and 'runs'")
    try:
        make_config(study["env"])
    except ConfigError as exc:
        raise ConfigError(f"{path}: env: {exc}") from None
    for name, agent in study["agents"].items():
        unknown = set(agent) - {"algo", "obs", "profile", "hyperparams", "online_vae", "env"}
        if unknown or "algo" not in agent or "obs" not in agent:
            raise ConfigError(f"{path}: agent '{name}' needs 'algo' and 'obs' (and may have"
                              f" 'profile', 'hyperparams', 'online_vae', 'env'); got keys"
                              f" {sorted(agent)}")
        try:
            check_profile(agent.get("profile", DEFAULT_PROFILE))
        except ValueError as exc:
            raise ConfigError(f"{path}: agent '{name}': {exc}") from None
        if agent.get("env"):  # the study's own env was checked above
            try:
                make_config(agent_env(study, name))
            except ConfigError as exc:
                raise ConfigError(f"{path}: agent '{name}': {exc}") from None
    for group in study["runs"]:
        if set(group) != {"towns", "agents", "seeds"}:
            raise ConfigError(f"{path}: each entry of 'runs' has towns, agents and seeds;"
                              f" got {sorted(group)}")
        missing = set(group["agents"]) - set(study["agents"])
        if missing:
            raise ConfigError(f"{path}: runs name undefined agents {sorted(missing)}")
    return study


def agent_env(study: dict[str, Any], agent: str) -> dict[str, Any]:
    """The env overrides of an agent's runs: its own ``env`` over the study's."""
    return overlay(study["env"], study["agents"][agent].get("env") or {}, strict=False)


def run_specs(study: dict[str, Any]) -> list[RunSpec]:
    """All runs of the study, pixel (slowest) runs first."""
    specs = []
    for group in study["runs"]:
        for town in group["towns"]:
            for agent in group["agents"]:
                for seed in group["seeds"]:
                    a = study["agents"][agent]
                    specs.append(RunSpec(agent, a["algo"], a["obs"], town, int(seed),
                                         tuple(a.get("hyperparams", [])),
                                         a.get("profile", DEFAULT_PROFILE), a.get("online_vae")))
    unique = list(dict.fromkeys(specs))
    return sorted(unique, key=lambda s: (s.obs != "camera", s.town, s.agent, s.seed))


def training_towns(study: dict[str, Any]) -> list[str]:
    return list(dict.fromkeys(town for group in study["runs"] for town in group["towns"]))


def run_config(study: dict[str, Any], spec: RunSpec, vae: Path) -> dict[str, Any]:
    """The full ``config.yml`` of ``spec``'s run, as ``train.py agent`` would write it."""
    from urbandrive.agents.train import agent_config

    return agent_config(spec.algo, spec.obs, spec.town, str(vae) if spec.obs == "latent"
                        else None, spec.seed, study["episodes"], None, 1,
                        list(spec.hyperparams), agent_env(study, spec.agent),
                        study["checkpoint_every"], spec.profile)
