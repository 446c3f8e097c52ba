"""A study's config and its runs: what to train, never how.

A study YAML (``studies/*.yml``) is read over :class:`StudyConfig`'s defaults and checked by
:func:`load_study`; :func:`run_specs` expands it into one :class:`RunSpec` per (agent,
town, seed), and :func:`run_config` gives a run's full ``config.yml``, which the runner
writes into the run directory before the child process trains it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from urbandrive.config import ConfigError, TypedConfig, load_yaml_config, make_config, overlay
from urbandrive.hyperparams import DEFAULT_PROFILE, check_profile
from urbandrive.results import results_path
from urbandrive.towns import procedural_seeds, town_paths

if TYPE_CHECKING:
    from urbandrive.agents.run_config import RunConfig

PIXEL_COST = 20.0  # a pixel episode's wall time over a latent one's (results/bench/agents.json)

@dataclass(eq=False)
class StudyConfig(TypedConfig):
    """A study YAML over these defaults (read like the YAML's mapping, too)."""

    out: str = "runs/study"  # run directories with checkpoints (git-ignored)
    results: str = "results/study"  # archived raw files and the report (committed)
    frames: int = 10000  # VAE training frames, split evenly over the training towns
    vae_time_limit: float = 600.0  # [s]
    vae_epochs: int = 30
    vae_options: dict[str, Any] = field(default_factory=dict)  # train.py vae options (e.g.
    #   {lr: 1e-3, warmup: 100, epochs: 15, stop_recon_r2: 0.8}); when given, they replace
    #   vae_time_limit and vae_epochs, so the VAE does not depend on wall time
    vae: str | None = None  # a VAE checkpoint every latent run uses as it is (e.g. the
    #   town encoder, runs/town_encoder/town.pt from studies/town_encoder.sh); None: the
    #   study collects frames and trains its own
    episodes: int = 100  # training episodes per run
    checkpoint_every: int = 10  # [episodes]
    eval_episodes: int = 20
    eval_seed: int = 1000
    eval_nets: list[str] = field(default_factory=list)  # towns no agent trains on, for the
    #   generalisation matrix; a town (here and in runs) may be procedural_A-B, the
    #   procedural towns of seeds A to B: a pool to train on, each of its towns to
    #   evaluate on
    eval_groups: dict[str, list[str]] = field(default_factory=dict)  # name -> towns:
    #   held-out groups, reported by urbandrive/study/groups.py; their towns are added to
    #   eval_nets
    validation_nets: list[str] = field(default_factory=list)  # towns for choosing the final
    #   arm and the run to ship, never held out or trained on: train.py study --validate
    #   (urbandrive/study/validation.py)
    validation_episodes: int = 10  # per validation town and run
    jobs: int = 2  # runs at once, one torch thread each
    env: dict[str, Any] = field(default_factory=dict)  # env overrides for every run (e.g.
    #   latent extras)
    agents: dict[str, dict[str, Any]] = field(default_factory=dict)  # name -> {algo, obs,
    #   profile, hyperparams: [key=value, ...], env: {...}}; an agent's env overrides go
    #   over the study's (lists are replaced)
    runs: list[dict[str, Any]] = field(default_factory=list)  # [{towns: [...], agents:
    #   [...], seeds: [...]}, ...]
    baseline: str | None = None  # the agent every other one is compared with
    reuse: dict[str, Any] = field(default_factory=dict)  # agent -> another study YAML
    #   whose archive holds the same runs: copied instead of trained, when the configs
    #   match (urbandrive/study/reuse.py)


STUDY_DEFAULTS: dict[str, Any] = StudyConfig().to_dict()  # every key, with its default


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


REUSE_KEYS = {"study", "accept_metrics_versions"}  # the keys of one reuse entry


def load_study(path: str | Path) -> StudyConfig:
    """The study config over the defaults of :class:`StudyConfig`, checked."""
    study = StudyConfig().update(load_yaml_config(path), str(path))  # unknown keys
    study.results = str(results_path(study.results))  # an old docs/results/ path
    if not isinstance(study["eval_groups"], dict) or not all(
            isinstance(v, list) for v in study["eval_groups"].values()):
        raise ConfigError(f"{path}: eval_groups maps a group's name to a list of towns")
    study.eval_nets = list(dict.fromkeys([*study.eval_nets, *(
        town for towns in study.eval_groups.values() for town in towns)]))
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
    from urbandrive.vae.train import VAETrainConfig

    check_reuse(study, path)

    unknown = set(study["vae_options"]) - set(VAETrainConfig.__dataclass_fields__)
    if unknown:
        raise ConfigError(f"{path}: vae_options {sorted(unknown)} are no train.py vae options;"
                          f" they are {', '.join(VAETrainConfig.__dataclass_fields__)}")
    for town in [t for g in study["runs"] for t in g["towns"]] + list(study["eval_nets"]) + \
            list(study["validation_nets"]):
        try:
            procedural_seeds(town)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None
    return study


def check_reuse(study: dict[str, Any], path: str | Path) -> None:
    """``reuse`` maps agents of this study to existing study YAMLs; each entry becomes
    {study, accept_metrics_versions}."""
    reuse = study["reuse"]
    if not isinstance(reuse, dict):
        raise ConfigError(f"{path}: reuse maps an agent to the study YAML whose archive"
                          " holds its runs, e.g. 'reuse: {ddpg_pixels: studies/paper.yml}'")
    unknown = set(reuse) - set(study["agents"])
    if unknown:
        raise ConfigError(f"{path}: reuse names agents {sorted(unknown)} that the study does"
                          f" not define; it has {sorted(study['agents'])}")
    for agent, entry in list(reuse.items()):
        entry = {"study": entry} if isinstance(entry, str) else entry
        versions = entry.get("accept_metrics_versions", []) if isinstance(entry, dict) else 0
        if not isinstance(entry, dict) or set(entry) - REUSE_KEYS or "study" not in entry \
                or not isinstance(versions, list) or not all(isinstance(v, int) for v in versions):
            raise ConfigError(f"{path}: reuse: {agent}: give a study YAML, or {{study: PATH,"
                              " accept_metrics_versions: [N, ...]}")
        if not Path(entry["study"]).is_file():
            raise ConfigError(f"{path}: reuse: {agent}: no study file {entry['study']}")
        if Path(entry["study"]).resolve() == Path(path).resolve():
            raise ConfigError(f"{path}: reuse: {agent} names this study itself")
        reuse[agent] = {"study": entry["study"], "accept_metrics_versions": versions}


def procedural_range(town: str) -> tuple[int, int] | None:
    """``"procedural_0-15"`` -> (0, 15), ``"procedural_7"`` -> (7, 7); None for a town
    name or path (:func:`urbandrive.towns.procedural_seeds`)."""
    return procedural_seeds(town)


def town_net(town: str) -> str | dict[str, Any]:
    """A study town as the env's ``net``: a name or path, or a procedural pool."""
    seeds = procedural_range(town)
    return {"procedural": {"seeds": list(seeds)}} if seeds else town


def expand_towns(towns: list[str]) -> list[str]:
    """Towns to evaluate on, each ``procedural_A-B`` replaced by its towns' net files
    (built and cached on first use), in order, without repeats."""
    return town_paths(towns)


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


def run_config(study: StudyConfig, spec: RunSpec, vae: Path) -> RunConfig:
    """The full ``config.yml`` of ``spec``'s run, as ``train.py agent`` would write it."""
    from urbandrive.agents.train import agent_config, run_draft

    draft = run_draft(spec.algo, spec.obs, town_net(spec.town), spec.seed, study["episodes"],
                      env=agent_env(study, spec.agent),
                      checkpoint_every=study["checkpoint_every"], profile=spec.profile)
    return agent_config(draft, list(spec.hyperparams),
                        str(vae) if spec.obs == "latent" else None)
