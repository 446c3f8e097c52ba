"""Shared fixtures: the tiny town and a factory that closes every env it makes."""

from __future__ import annotations

from pathlib import Path

import pytest

import urbandrive  # noqa: F401  (registers the Gymnasium ids)
from urbandrive.envs.lane_follow import LaneFollowEnv

FIXTURES = Path(__file__).parent / "fixtures"
TINY_NET = FIXTURES / "tiny.net.xml"


@pytest.fixture
def make_env():
    """``make_env(**overrides)`` builds a LaneFollowEnv on the tiny town; all are closed."""
    made: list[LaneFollowEnv] = []

    def factory(**overrides) -> LaneFollowEnv:
        overrides.setdefault("net", str(TINY_NET))
        env = LaneFollowEnv(**overrides)
        made.append(env)
        return env

    yield factory
    for env in made:
        env.close()
