"""The camera student that keeps a privileged student's policy and learns to perceive
its inputs (urbandrive.agents.perception), trained by real DAgger on a real SUMO net."""

import numpy as np
import pytest
import torch

from tests.conftest import TINY_NET
from urbandrive.agents.run import RunDir
from urbandrive.cli.main import run_cli
from urbandrive.cli.train import main as train_main

PRIVILEGED = "route: {enabled: true}\nobservation: {latent_extras: [command, route_points," \
    " route_path, affordances]}\n"
CAMERA = "route: {enabled: true, point_noise: 2.0}\nobservation: {latent_extras: [speed," \
    " action, command, route_points]}\n"


@pytest.fixture(scope="module")
def teacher(tmp_path_factory):
    """A privileged student (kinematics, standardised inputs), 1 short DAgger iteration."""
    folder = tmp_path_factory.mktemp("teacher")
    config = folder / "privileged.yml"
    config.write_text(PRIVILEGED)
    out = folder / "run"
    assert train_main(["agent", "--algo", "sac", "--obs", "kinematics", "--net",
                       str(TINY_NET), "--imitate", "1", "--imitate-steps", "150",
                       "--episodes", "0", "--hyperparams",
                       "policy_kwargs={features_extractor: standardise}",
                       "--config", str(config), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def student(tmp_path_factory, teacher):
    """A camera student of ``teacher``, 2 short DAgger iterations (its run directory)."""
    code, out = _student(tmp_path_factory.mktemp("student"), teacher)
    assert code == 0
    return out


def _student(tmp_path, teacher, *flags: str):
    config = tmp_path / "camera.yml"
    config.write_text(CAMERA)
    out = tmp_path / "student"
    code = train_main(["agent", "--algo", "sac", "--obs", "camera", "--net", str(TINY_NET),
                       "--imitate", "2", "--imitate-steps", "100", "--imitate-epochs", "2",
                       "--episodes", "0", "--hyperparams", "buffer_size=1000",
                       "--config", str(config), "--imitate-policy", str(teacher),
                       "--out", str(out), *flags])
    return code, out


def test_the_camera_student_keeps_the_privileged_policy_and_learns_its_inputs(student,
                                                                             teacher):
    from urbandrive.agents.evaluation import evaluate_run, load_agent

    out = student
    saved = torch.load(next((out / "imitation").glob("*.pt")), weights_only=True)
    images, extras, targets = (saved["observations"]["image"],
                               saved["observations"]["extras"], saved["targets"])
    assert images.shape == (200, 64, 64, 3) and extras.shape == (200, 1 + 2 + 4 + 6)
    # the privileged vector: speed, pose, command, route points, route path, affordances
    assert targets.shape == (200, 1 + 3 + 4 + 6 + 10 + 12)
    assert torch.allclose(targets[:, 0], extras[:, 0])  # the same speed, recorded alike
    assert torch.equal(targets[:, 4:8], extras[:, 3:7])  # the same command

    student, _ = load_agent(RunDir(out))
    privileged, _ = load_agent(RunDir(teacher))
    extractor = student.actor.features_extractor
    for name in ("mean", "std"):
        assert torch.equal(getattr(extractor.standardise, name),
                           getattr(privileged.actor.features_extractor, name))
    for key, value in privileged.actor.state_dict().items():
        if not key.startswith("features_extractor."):
            assert torch.equal(student.actor.state_dict()[key], value), key
    # perceiving the privileged inputs exactly, the student acts as the privileged one
    inputs = {"image": images[:8].permute(0, 3, 1, 2).float() / 255, "extras": extras[:8]}
    with torch.no_grad():
        features = extractor(inputs)
        copied = features[:, extractor.copied]
        exact = extractor.standardise(targets[:8])
        assert torch.allclose(copied, exact[:, extractor.copied], atol=1e-5)
        features[:, extractor.predicted] = exact[:, extractor.predicted]
        student_action = student.actor.mu(student.actor.latent_pi(features))
        teacher_action = privileged.actor.mu(privileged.actor.latent_pi(
            privileged.actor.features_extractor(targets[:8])))
    assert torch.allclose(student_action, teacher_action, atol=1e-5)
    records = evaluate_run(out, None, episodes=1, seed=0)
    assert len(records) == 1 and records[0].length > 0


def test_perception_training_lowers_its_error(student):
    from stable_baselines3.common.preprocessing import preprocess_obs

    from urbandrive.agents.evaluation import load_agent
    from urbandrive.agents.imitation import ImitationSettings, _fit_perception, _model_input

    out = student
    saved = torch.load(next((out / "imitation").glob("*.pt")), weights_only=True)
    observations = {key: value.numpy() for key, value in saved["observations"].items()}
    targets = saved["targets"].numpy()
    model, _ = load_agent(RunDir(out))
    extractor = model.actor.features_extractor

    def error() -> float:
        with torch.no_grad():
            inputs = preprocess_obs(_model_input(observations), model.actor.observation_space)
            wanted = extractor.targets(torch.as_tensor(targets))
            return float((extractor.perceive(inputs) - wanted).square().mean())

    before = error()
    settings = ImitationSettings(epochs=20, batch_size=50, policy_from="x", privileged=("x",))
    head = {k: v.clone() for k, v in model.actor.state_dict().items()
            if not k.startswith("features_extractor.")}
    _fit_perception(model, observations, targets, saved["labels"].numpy(),
                    np.ones(len(targets), np.float32), settings, np.random.default_rng(0))
    assert error() < 0.5 * before
    for key, value in head.items():  # the kept policy stays as it was
        assert torch.equal(model.actor.state_dict()[key], value), key


def test_an_action_weight_fine_tunes_the_kept_policy_on_the_perceived_inputs(tmp_path,
                                                                              teacher):
    from urbandrive.agents.evaluation import load_agent
    from urbandrive.agents.imitation import ImitationSettings, _fit_perception, _model_input

    code, out = _student(tmp_path, teacher, "--imitate-action-weight", "10")
    assert code == 0
    assert RunDir(out).load_config().imitation["action_weight"] == 10.0
    saved = torch.load(next((out / "imitation").glob("*.pt")), weights_only=True)
    observations = {key: value.numpy() for key, value in saved["observations"].items()}
    labels = saved["labels"].numpy()
    model, _ = load_agent(RunDir(out))

    def action_error() -> float:
        with torch.no_grad():
            acted = model.actor(_model_input(observations), deterministic=True)
            return float((acted - torch.as_tensor(labels).clamp(-0.99, 0.99)).square().mean())

    mu = model.actor.mu.weight.clone()
    before = action_error()
    settings = ImitationSettings(epochs=20, batch_size=50, policy_from="x", privileged=("x",),
                                 action_weight=10.0)
    _fit_perception(model, observations, saved["targets"].numpy(), labels,
                    np.ones(len(labels), np.float32), settings, np.random.default_rng(0))
    assert action_error() < 0.7 * before
    assert not torch.equal(model.actor.mu.weight, mu)


def test_a_run_that_cannot_lend_its_policy_is_refused_by_name(tmp_path, teacher, capsys):
    config = tmp_path / "camera.yml"
    config.write_text(CAMERA)
    base = ["agent", "--algo", "sac", "--net", str(TINY_NET), "--imitate", "1",
            "--episodes", "0", "--config", str(config), "--out", str(tmp_path / "out")]
    missing = run_cli(train_main, [*base, "--obs", "camera", "--imitate-policy",
                                   str(tmp_path / "nowhere")])
    assert missing != 0 and "no finished run there" in capsys.readouterr().err
    not_camera = run_cli(train_main, [*base, "--obs", "kinematics", "--imitate-policy",
                                      str(teacher)])
    assert not_camera != 0 and "needs --obs camera" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
