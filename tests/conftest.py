"""Shared fixtures: the tiny town and a factory that closes every env it makes."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import pytest

import urbandrive  # noqa: F401  (registers the Gymnasium ids)
from urbandrive.console import setup_logging
from urbandrive.envs.lane_follow import LaneFollowEnv

# The library's messages as the CLIs show them (progress on stdout, warnings on stderr),
# also for the library called in-process, where the tests read them with capsys.
setup_logging()

# Town rasters cached by the tests (and their child processes) go to a scratch folder,
# removed when the test run ends (the rasters of a run take about 650 MB).
if "URBANDRIVE_CACHE_DIR" not in os.environ:
    _scratch_cache = tempfile.mkdtemp(prefix="urbandrive-test-cache-")
    os.environ["URBANDRIVE_CACHE_DIR"] = _scratch_cache
    _owner = os.getpid()  # forked workers inherit the hook; only this process cleans up
    atexit.register(lambda: os.getpid() == _owner and shutil.rmtree(_scratch_cache, True))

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


@pytest.fixture(scope="session")
def dataset(tmp_path_factory):
    """300 camera frames from the tiny town, collected by the CLI."""
    from urbandrive.cli.train import main as train_main

    out = tmp_path_factory.mktemp("data") / "frames_tiny.npz"
    assert train_main(["collect", "--net", str(TINY_NET), "--frames", "300", "--seed", "3",
                       "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="session")
def checkpoint(dataset, tmp_path_factory):
    """A VAE trained for one epoch on ``dataset`` by the CLI."""
    from urbandrive.cli.train import main as train_main

    out = tmp_path_factory.mktemp("models") / "vae_tiny.pt"
    assert train_main(["vae", "--data", str(dataset), "--out", str(out), "--epochs", "1",
                       "--batch-size", "50"]) == 0
    return out
