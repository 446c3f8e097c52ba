"""Frames -> VAE -> frozen latent observation, on tiny budgets with real SUMO and torch."""

import os
import warnings

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from tests.conftest import TINY_NET
from urbandrive.cli.train import main as train_main
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.vae.data import (
    collect_frames,
    load_frames,
    load_labels,
    load_traffic_masks,
    save_frames,
)
from urbandrive.vae.model import VAE, FrozenEncoder, load_vae, save_vae
from urbandrive.vae.probe import fit_ridge, predict_ridge, r_squared
from urbandrive.vae.train import (
    PLATEAU_R2,
    VAEQualityError,
    VAETrainConfig,
    evaluate_vae,
    train_vae,
)


def test_collected_dataset_format(dataset):
    frames, meta = load_frames(dataset)
    assert frames.shape == (300, 64, 64, 3) and frames.dtype == np.uint8
    assert meta["frames"] == 300 and meta["seed"] == 3
    assert meta["camera"]["width"] == 64 and len(meta["nets"][0]["sha256"]) == 64
    assert load_labels(dataset).shape == (300, 4)
    assert not [p for p in os.listdir(dataset.parent) if p.endswith(".tmp")]


def test_collection_is_reproducible_and_varied():
    first = collect_frames([str(TINY_NET)], 120, seed=9, progress=False)
    second = collect_frames([str(TINY_NET)], 120, seed=9, progress=False)
    assert np.array_equal(first[0], second[0])
    lateral = first[1][:, 0]
    assert lateral.std() > 0.05  # the noisy driver puts off-centre views in the data
    # with a stride, the same drive, one frame every 3 steps
    strided = collect_frames([str(TINY_NET)], 40, seed=9, progress=False, stride=3)
    assert np.array_equal(strided[0], first[0][::3]) and strided[3]["stride"] == 3
    assert np.array_equal(strided[1], first[1][::3])


@pytest.mark.parametrize("size", [(64, 64), (80, 160), (48, 72)])
def test_vae_any_camera_size(size):
    model = VAE(*size)
    x = torch.rand(2, 3, *size)
    reconstruction, mu, logvar = model(x)
    assert reconstruction.shape == x.shape and mu.shape == (2, 64)
    total, recon, kl = model.loss(x)
    assert total >= recon + 0.5 * 64 - 1e-4  # the KL term never counts below its tolerance


def test_training_reduces_validation_loss():
    frames, _, _, _ = collect_frames([str(TINY_NET)], 200, seed=1, progress=False)
    config = VAETrainConfig(epochs=3, batch_size=50, lr=1e-3, patience=5)
    torch.manual_seed(config.seed)
    untrained = VAE()
    before, _ = evaluate_vae(untrained, frames[:40])
    model, history = train_vae(frames, config, progress=False)
    assert len(history) == 3
    assert history[-1].val_loss < before


@pytest.mark.slow  # the default run stays under 10 min on 2 cores
def test_a_vae_on_the_mean_image_plateau_is_reported_or_refused(tmp_path, capsys):
    frames, _, _, _ = collect_frames([str(TINY_NET)], 200, seed=1, progress=False)
    config = VAETrainConfig(epochs=2, batch_size=50, lr=1e-3)  # too short to leave it
    model, history = train_vae(frames, config, progress=False)
    assert history[-1].recon_r2 < PLATEAU_R2
    assert "mean-image plateau" in capsys.readouterr().err
    with pytest.raises(VAEQualityError, match="min_recon_r2 0.5.*plateau.*--epochs"):
        train_vae(frames, VAETrainConfig(epochs=2, batch_size=50, lr=1e-3,
                                         min_recon_r2=0.5), progress=False)


def test_checkpoint_round_trip(checkpoint, dataset):
    model, meta = load_vae(checkpoint)
    frames, data_meta = load_frames(dataset)
    assert meta["camera"] == data_meta["camera"] and meta["kwargs"]["latent_dim"] == 64
    for suffix in (".recon.png", ".losses.png", ".history.csv"):
        assert checkpoint.with_suffix(suffix).is_file()
    resaved = checkpoint.parent / "copy.pt"
    save_vae(resaved, model, meta["camera"])
    again, _ = load_vae(resaved)
    encoder_a, encoder_b = FrozenEncoder(model), FrozenEncoder(again)
    assert np.allclose(encoder_a(frames[:4]), encoder_b(frames[:4]), atol=1e-6)
    eager, _ = model.encode(torch.from_numpy(frames[:4]).permute(0, 3, 1, 2).float() / 255)
    assert np.allclose(encoder_a(frames[:4]), eager.numpy(), atol=1e-4)


@pytest.mark.parametrize("size", [(64, 64), (80, 160), (40, 40)])
def test_single_frame_fast_path_matches_the_batched_encoder(size):
    torch.manual_seed(0)
    encoder = FrozenEncoder(VAE(*size))
    frames = np.random.default_rng(0).integers(0, 256, (3, *size, 3), dtype=np.uint8)
    one_by_one = np.stack([encoder(frame) for frame in frames])  # the env's step path
    assert one_by_one.shape == (3, 64) and one_by_one.dtype == np.float32
    assert np.allclose(one_by_one, encoder(frames), atol=1e-5)
    assert torch._C._get_mkldnn_enabled()  # the fast path restores oneDNN for the agent


def test_collection_driver_overrides(tmp_path):
    out = tmp_path / "frames.npz"
    assert train_main(["collect", "--net", str(TINY_NET), "--frames", "60", "--out", str(out),
                       "--driver", "steer_noise=0.1", "drift_offset=[0.2,0.4]"]) == 0
    driver = load_frames(out)[1]["driver"]
    assert driver["steer_noise"] == 0.1 and driver["drift_offset"] == [0.2, 0.4]


def test_latent_observation_passes_checks(checkpoint):
    for extras in ([], ["speed", "action"], ["speed_fraction", "action"]):
        env = LaneFollowEnv(net=str(TINY_NET), observation={
            "type": "latent", "vae": str(checkpoint), "latent_extras": extras})
        try:
            assert env.observation_space.shape == (64 + 3 * bool(extras),)
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                gym_check_env(env, skip_render_check=True)
                sb3_check_env(env, warn=True)
            obs, _ = env.reset(seed=0)
            obs2, *_ = env.step(np.array([0.1, 0.5], np.float32))
            if extras:
                assert obs2[-2:] == pytest.approx([0.1, 0.5])
                speed = env.unwrapped.ego.speed
                expected = speed / env.unwrapped.limits.max_speed \
                    if "speed_fraction" in extras else speed
                assert speed > 0 and obs2[-3] == pytest.approx(expected, rel=1e-6)
        finally:
            env.close()


def test_camera_mismatch_names_both_configs(checkpoint):
    with pytest.raises(ValueError, match=r"trained on camera .*'width': 64.*this env's camera"
                                         r" is .*'width': 96.*differ in width"):
        LaneFollowEnv(net=str(TINY_NET), observation={
            "type": "latent", "vae": str(checkpoint), "camera": {"width": 96}})


def test_not_a_checkpoint(dataset, tmp_path):
    with pytest.raises(ValueError, match="not a urbandrive VAE checkpoint"):
        load_vae(dataset)
    with pytest.raises(FileNotFoundError, match="VAE checkpoint not found"):
        load_vae(tmp_path / "missing.pt")


def test_checkpoint_with_code_is_refused(tmp_path):
    path = tmp_path / "evil.pt"

    class Payload:
        def __reduce__(self):
            return (os.system, ("echo pwned > " + str(tmp_path / "pwned"),))

    torch.save({"meta": Payload()}, path)
    with pytest.raises(ValueError, match="not a urbandrive VAE checkpoint"):
        load_vae(path)
    assert not (tmp_path / "pwned").exists()


def test_latent_without_vae_path():
    with pytest.raises(ValueError, match="needs observation.vae"):
        LaneFollowEnv(net=str(TINY_NET), observation="latent")


def test_datasets_with_different_cameras_refused(dataset, tmp_path, capsys):
    frames, labels, _, meta = collect_frames([str(TINY_NET)], 20, seed=0, progress=False,
                                          env_overrides={"observation": {"camera": {
                                              "width": 48, "height": 48}}})
    other = save_frames(tmp_path / "small.npz", frames, labels, meta)
    from urbandrive.cli import run_cli

    code = run_cli(train_main, ["vae", "--data", str(dataset), str(other),
                                "--out", str(tmp_path / "x.pt")])
    assert code == 2 and "train on datasets of one camera" in capsys.readouterr().err
    assert not (tmp_path / "x.pt").exists()


def test_ridge_probe_recovers_a_linear_signal():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, 16))
    y = np.stack([x[:, 0] * 2 - x[:, 3], np.sin(x[:, 5])], axis=1)
    model = fit_ridge(x[:300], y[:300], alpha=1e-3)
    scores = r_squared(y[300:], predict_ridge(model, x[300:]))
    assert scores[0] > 0.999 and 0.3 < scores[1] < 0.95  # linear part exact, sine partly


def test_probe_split_keeps_whole_blocks_apart():
    from urbandrive.vae.probe import BLOCK, split_by_episode

    train, test = split_by_episode(10 * BLOCK + 17, seed=3)
    assert len(np.intersect1d(train, test)) == 0 and len(train) + len(test) == 10 * BLOCK + 17
    assert not set(train // BLOCK) & set(test // BLOCK)  # no block on both sides
    assert len(set(test // BLOCK)) == 2  # 20 % of the 11 blocks


def test_probe_ridge_strength_is_chosen_by_block_cross_validation():
    from urbandrive.vae.probe import ALPHAS, choose_alpha

    rng = np.random.default_rng(1)
    x = rng.normal(size=(2000, 64))
    blocks = np.arange(2000) // 100
    clean = (x[:, :3] @ [1.0, -2.0, 0.5])[:, None]
    assert choose_alpha(x, clean, blocks) == ALPHAS[0]  # exact signal: no shrinkage
    few, noisy = x[:150], rng.normal(size=(150, 1)) * 5 + 0.05 * x[:150, :1]
    assert choose_alpha(few, noisy, np.arange(150) // 15) >= 10.0  # noise: shrink hard


@pytest.mark.slow
def test_latent_carries_the_road(tmp_path):
    """The README's probe claim on a fresh VAE: 10,000 frames, 5 minutes of training."""
    from urbandrive.vae.probe import probe

    data = tmp_path / "frames.npz"
    assert train_main(["collect", "--net", "grid", "--frames", "10000", "--out", str(data)]) == 0
    vae = tmp_path / "vae.pt"
    assert train_main(["vae", "--data", str(data), "--out", str(vae), "--time-limit",
                       "290"]) == 0
    scores = probe(str(vae), [str(data)])["results"][str(data)]
    assert scores["r2_lateral_offset"] >= 0.8
    assert scores["r2_heading_error"] >= 0.8


@pytest.mark.slow  # the default run stays under 10 min on 2 cores
def test_probe_stop_is_reproducible_and_records_the_probe(dataset):
    """The pipeline's VAE stops on the latent probe, not on wall time: the same seed gives
    the same weights, and each epoch's held-out R^2 is in the history."""
    frames, _ = load_frames(dataset)
    labels = load_labels(dataset)
    config = VAETrainConfig(epochs=2, batch_size=50, lr=1e-3, warmup=4, stop_recon_r2=0.99,
                            stop_probe_r2=0.99)
    first, history = train_vae(frames, config, progress=False, labels=labels)
    second, _ = train_vae(frames, config, progress=False, labels=labels)
    for a, b in zip(first.state_dict().values(), second.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    assert len(history) == 2  # R^2 0.99 is out of reach of two tiny epochs
    assert all(np.isfinite([h.recon_r2, h.r2_lateral_offset, h.r2_heading_error]).all()
               for h in history)
    with pytest.raises(ValueError, match="labels"):
        train_vae(frames, config, progress=False)


def test_traffic_weight_scales_the_masked_pixels_loss(dataset):
    """The traffic-weighted loss counts a masked pixel 1 + weight times, and training with
    it needs the dataset's masks; a dataset always records them (none drawn here)."""
    masks = load_traffic_masks(dataset)
    frames, _ = load_frames(dataset)
    assert masks.shape == frames.shape[:3] and not masks.any()  # the tiny town is empty
    torch.manual_seed(0)
    model = VAE()
    x = torch.rand(2, 3, 64, 64)
    weights = torch.ones(2, 1, 64, 64)
    weights[:, :, :8] = 11.0  # the top 8 rows as if a car were there, weight 10
    torch.manual_seed(1)
    _, plain, _ = model.loss(x)
    torch.manual_seed(1)
    _, weighted, _ = model.loss(x, weights)
    torch.manual_seed(1)
    reconstruction, _, _ = model(x)
    top = ((reconstruction - x) ** 2)[:, :, :8].sum(dim=(1, 2, 3)).mean()
    assert torch.isclose(weighted, plain + 10 * top, rtol=1e-4)
    config = VAETrainConfig(epochs=1, batch_size=50, traffic_weight=10.0)
    with pytest.raises(ValueError, match="traffic masks"):
        train_vae(frames, config, progress=False)
    with pytest.raises(ValueError, match="traffic_weight"):
        VAETrainConfig(traffic_weight=-1.0).check()
    masks[:, :8] = True
    _, history = train_vae(frames, config, progress=False, traffic_masks=masks)
    assert len(history) == 1 and np.isfinite(history[0].train_loss)
