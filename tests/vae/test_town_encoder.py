"""The town encoder (vae.model.TownTargets): the paper's VAE with class, depth and
affordance heads, trained on a real semantic dataset at a tiny budget, and shipped VAEs
by name (``--vae town``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from urbandrive.affordances import AFFORDANCES
from urbandrive.errors import CheckpointError, InputNotFoundError
from urbandrive.render.semantic import CLASSES
from urbandrive.vae import model as vae_model
from urbandrive.vae.data import collect_frames
from urbandrive.vae.model import FrozenEncoder, frames_to_tensor, load_vae, save_vae
from urbandrive.vae.train import VAETrainConfig, _Targets, train_vae

TOWN = VAETrainConfig(epochs=3, lr=1e-3, class_weight=0.1, depth_weight=10.0,
                      affordance_weight=100.0, seed=0)


@pytest.fixture(scope="module")
def semantic_frames():
    passes: dict = {}
    frames, _labels, _masks, meta = collect_frames(["lights"], 400, seed=5, progress=False,
                                                   semantic=passes)
    return frames, passes, meta


def _target_loss(model, frames, passes) -> float:
    targets = _Targets(passes, TOWN, np.arange(len(frames)))
    index = np.arange(len(frames))
    with torch.no_grad():
        mu, _ = model.encode(frames_to_tensor(frames))
        _rgb, classes, depth = model.decode_all(mu)
        return float(targets(index).loss(model, mu, classes, depth))


def test_a_town_encoder_learns_its_targets_and_keeps_the_papers_encoder(tmp_path,
                                                                       semantic_frames):
    frames, passes, meta = semantic_frames
    torch.manual_seed(0)
    untrained = vae_model.VAE(64, 64, 64, 0.5, classes=len(CLASSES), depth=True,
                              affordances=len(AFFORDANCES))
    model, history = train_vae(frames, TOWN, progress=False, semantic=passes)
    assert model.classes == len(CLASSES) and model.depth
    assert model.affordances == len(AFFORDANCES)
    assert _target_loss(model, frames, passes) < 0.7 * _target_loss(untrained, frames, passes)
    path = save_vae(tmp_path / "town.pt", model, meta["camera"])
    loaded, _ = load_vae(path)
    encoder, plain = FrozenEncoder(loaded), vae_model.VAE()  # the same encoder's shapes
    assert [p.shape for p in loaded.encoder.parameters()] == \
        [p.shape for p in plain.encoder.parameters()]
    np.testing.assert_allclose(encoder(frames[:4]), FrozenEncoder(model)(frames[:4]),
                               rtol=1e-5, atol=1e-5)
    assert len(history) == 3


def test_a_town_encoder_needs_a_semantic_dataset(semantic_frames):
    frames, _passes, _meta = semantic_frames
    with pytest.raises(CheckpointError, match="--semantic"):
        train_vae(frames, TOWN, progress=False)


def test_a_shipped_vae_is_found_by_name(tmp_path, monkeypatch, semantic_frames):
    frames, _passes, meta = semantic_frames
    monkeypatch.setattr(vae_model, "SHIPPED_VAES", tmp_path)
    save_vae(tmp_path / "mytown.pt", vae_model.VAE(), meta["camera"])
    model, found = load_vae("mytown")
    assert found["camera"] == meta["camera"] and model.latent_dim == 64
    with pytest.raises(InputNotFoundError, match="mytown"):
        load_vae("nosuchtown")


def test_the_town_encoder_ships_as_vae_town():
    """`--vae town` is the shipped town encoder: the paper's encoder with its heads, for
    the default camera."""
    from urbandrive.config import make_config

    model, meta = load_vae("town")
    assert model.latent_dim == 64 and model.classes > 0 and model.depth  # 13: no walkers yet
    assert meta["camera"] == make_config()["observation"]["camera"]
    frame = np.zeros((1, 64, 64, 3), np.uint8)
    assert FrozenEncoder(model)(frame).shape == (1, 64)
