"""The agents' hyperparameters, shipped as package data.

``<algo>.yml`` holds the paper's settings keyed by observation mode (``latent``,
``camera``), over SB3's own defaults: the ``sb3`` profile. ``profiles/<name>.yml`` holds
a profile keyed by algorithm, laid over ``<algo>.yml`` for every observation mode.
"""

from __future__ import annotations

from importlib import resources
from typing import Any

from urbandrive.config import yaml_load

DEFAULT_PROFILE = "sb3"
_FILES = resources.files(__name__)


def profiles() -> list[str]:
    """The profiles that exist: ``sb3`` first, then those in ``profiles/``."""
    names = [p.name[:-4] for p in (_FILES / "profiles").iterdir() if p.name.endswith(".yml")]
    return [DEFAULT_PROFILE, *sorted(names)]


def check_profile(profile: str) -> str:
    if profile not in profiles():
        raise ValueError(f"unknown hyperparameter profile '{profile}'; the profiles are"
                         f" {', '.join(profiles())}")
    return profile


def algo_table(algo: str) -> dict[str, Any]:
    """``<algo>.yml``: observation mode -> hyperparameters."""
    return yaml_load((_FILES / f"{algo}.yml").read_text()) or {}


def profile_table(profile: str) -> dict[str, Any]:
    """``profiles/<profile>.yml``: algorithm -> hyperparameters (empty for ``sb3``)."""
    if check_profile(profile) == DEFAULT_PROFILE:
        return {}
    return yaml_load((_FILES / "profiles" / f"{profile}.yml").read_text()) or {}
