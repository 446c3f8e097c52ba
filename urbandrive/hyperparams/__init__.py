"""The agents' hyperparameters, shipped as package data.

``<algo>.yml`` holds the paper's settings keyed by observation mode (``latent``,
``camera``), over SB3's own defaults: the ``sb3`` profile. ``profiles/<name>.yml`` holds
a profile keyed by algorithm, laid over ``<algo>.yml`` for every observation mode. A
profile may also be a YAML file of the same form, given by its path (``NAME.yml``), such
as the ``best.yml`` a sweep writes (``train.py tune``).
"""

from __future__ import annotations

from importlib import resources
from typing import Any

from urbandrive.config import yaml_load
from urbandrive.errors import ConfigError
from urbandrive.results import results_path

DEFAULT_PROFILE = "sb3"
_FILES = resources.files(__name__)


def profiles() -> list[str]:
    """The profiles that exist: ``sb3`` first, then those in ``profiles/``."""
    names = [p.name[:-4] for p in (_FILES / "profiles").iterdir() if p.name.endswith(".yml")]
    return [DEFAULT_PROFILE, *sorted(names)]


def is_profile_file(profile: str) -> bool:
    """A profile given as a YAML file's path (e.g. a sweep's ``best.yml``)."""
    return profile.endswith((".yml", ".yaml"))


def check_profile(profile: str) -> str:
    """``profile`` if it is a profile name or an existing profile file; ValueError naming
    the profiles that exist otherwise."""
    if is_profile_file(profile):
        if not results_path(profile).is_file():
            raise ConfigError(f"the hyperparameter profile file {profile} does not exist")
        return profile
    if profile not in profiles():
        raise ConfigError(f"unknown hyperparameter profile '{profile}'; the profiles are"
                          f" {', '.join(profiles())}, or a profile file (NAME.yml)")
    return profile


def algo_table(algo: str) -> dict[str, Any]:
    """``<algo>.yml``: observation mode -> hyperparameters."""
    return yaml_load((_FILES / f"{algo}.yml").read_text()) or {}


def profile_table(profile: str) -> dict[str, Any]:
    """``profiles/<profile>.yml``: algorithm -> hyperparameters (empty for ``sb3``)."""
    if check_profile(profile) == DEFAULT_PROFILE:
        return {}
    if is_profile_file(profile):
        table = yaml_load(results_path(profile).read_text()) or {}
        if not isinstance(table, dict) or not all(isinstance(v, dict) for v in table.values()):
            raise ConfigError(f"the profile file {profile} must map algorithms (sac, ppo,"
                              " ddpg) to hyperparameters")
        return table
    return yaml_load((_FILES / "profiles" / f"{profile}.yml").read_text()) or {}
