"""DAgger from the scripted driver (urbandrive/agents/imitation.py), on real SUMO, the
real renderer and VAE, and real torch updates at a tiny budget."""

import csv
import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import yaml

from tests.conftest import TINY_NET
from urbandrive.agents.imitation import ImitationSettings, imitate
from urbandrive.agents.run import RunDir
from urbandrive.cli.main import run_cli
from urbandrive.cli.train import main as train_main

TINY = ImitationSettings(iterations=2, steps=150, epochs=2, batch_size=64)


def _model_and_env(checkpoint, net=str(TINY_NET)):
    from urbandrive.agents.factory import build_model, load_hyperparams
    from urbandrive.agents.vec import make_vec_env

    env = make_vec_env({"net": net, "observation": {
        "type": "latent", "vae": str(checkpoint), "latent_extras": ["speed", "action"]}}, 1, 0)
    return build_model("sac", load_hyperparams("sac", "latent", []), env, seed=0), env


def _actor(model) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in model.actor.state_dict().items()}


def test_dagger_teaches_the_actor_the_experts_actions_and_resumes_exactly(tmp_path,
                                                                         checkpoint):
    """The labels are the expert's actions, the actor moves towards them, and a run
    stopped after its first iteration resumes to the same weights as one that was not."""
    model, env = _model_and_env(checkpoint)
    try:
        before = _actor(model)
        row = imitate(model, env.envs[0], TINY, seed=0, folder=tmp_path / "full" / "imitation")
        full = _actor(model)
        saved = torch.load(next((tmp_path / "full" / "imitation").glob("*.pt")),
                           weights_only=True)
    finally:
        env.close()
    assert row["iteration"] == 1 and row["samples"] == 300
    assert any(not torch.equal(before[k], full[k]) for k in before)
    labels = saved["labels"].numpy()
    assert labels.shape == (300, 2) and (np.abs(labels) <= 1).all()
    assert labels[:150, 1].mean() > 0  # the expert drives forward
    with torch.no_grad():  # the fit brings the actor closer to the labels than it started
        model.actor.load_state_dict(before)
        start = torch.nn.functional.mse_loss(model.actor(saved["observations"], True),
                                             saved["labels"])
        model.actor.load_state_dict(full)
        end = torch.nn.functional.mse_loss(model.actor(saved["observations"], True),
                                           saved["labels"])
    assert end < start
    rows = list(csv.DictReader((tmp_path / "full" / "imitation.csv").open()))
    assert [r["expert_share"] for r in rows] == ["1.0", "0.5"]

    folder = tmp_path / "resumed" / "imitation"
    first, env = _model_and_env(checkpoint)
    try:
        imitate(first, env.envs[0], ImitationSettings(**{**TINY.__dict__, "iterations": 1}),
                seed=0, folder=folder)
    finally:
        env.close()
    second, env = _model_and_env(checkpoint)
    try:
        imitate(second, env.envs[0], TINY, seed=0, folder=folder)  # from iteration 1
    finally:
        env.close()
    resumed = _actor(second)
    assert all(torch.equal(resumed[k], full[k]) for k in full)


def test_an_imitate_run_of_zero_episodes_is_the_imitated_agent(tmp_path, checkpoint,
                                                              capsys):
    out = tmp_path / "dagger"
    assert train_main(["agent", "--algo", "sac", "--obs", "latent", "--net", str(TINY_NET),
                       "--vae", str(checkpoint), "--latent-extras", "speed", "action",
                       "--imitate", "1", "--imitate-steps", "100", "--episodes", "0",
                       "--out", str(out)]) == 0
    run = RunDir(out)
    assert run.state()["finished"] and (out / "final.zip").is_file()
    assert run.load_config()["imitation"] == {"iterations": 1, "steps": 100}
    for argv, words in [
            (["--algo", "ddpg", "--imitate", "1", "--episodes", "0"], "--imitate needs"),
            (["--algo", "sac", "--episodes", "0"], "for --imitate runs")]:
        code = run_cli(train_main, ["agent", "--obs", "latent", "--net", str(TINY_NET),
                                    "--vae", str(checkpoint), *argv,
                                    "--out", str(tmp_path / "bad")])
        error = capsys.readouterr().err
        assert code == 2 and words in error and "Traceback" not in error
        assert not (tmp_path / "bad" / "config.yml").exists()


def test_bad_imitation_settings_are_named():
    with pytest.raises(ValueError, match="expert_decay"):
        ImitationSettings(expert_decay=1.5)
    with pytest.raises(ValueError, match="unknown keys"):
        ImitationSettings.from_config({"iterations": 2, "beta": 0.5})


def _trajectory(make_env, turns: str, rng_seed: int, steps: int = 400) -> np.ndarray:
    from urbandrive.drivers import DriverOptions, ScriptedDriver

    env = make_env(net="grid")
    try:
        env.reset(seed=3)
        driver = ScriptedDriver(env, np.random.default_rng(rng_seed), DriverOptions(turns=turns))
        driver.reset()
        points = []
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(driver.act())
            points.append((env.ego.x, env.ego.y))
            if terminated or truncated:
                break
        return np.array(points)
    finally:
        env.close()


def test_an_expert_preferring_straight_turns_the_same_way_whatever_its_random_state(make_env):
    """prefer_straight makes the expert's junction moves a function of the road, not of
    its generator, so a student can learn them; random moves differ between generators."""
    first, second = (_trajectory(make_env, "prefer_straight", s) for s in (0, 1))
    assert first.shape == second.shape and np.allclose(first, second)
    assert any(not np.array_equal(_trajectory(make_env, "random", 0), _trajectory(make_env,
               "random", s)) for s in (1, 2, 3))
    with pytest.raises(ValueError, match="expert_turns"):
        ImitationSettings(expert_turns="sideways")


def test_the_expert_takes_driver_option_overrides_and_names_a_bad_one():
    """imitation.expert (--imitate-expert KEY=VALUE) reaches the expert's DriverOptions."""
    settings = ImitationSettings(expert_turns="prefer_straight",
                                 expert={"stop_margin": 2.0, "stop_approach": 1.0})
    options = settings.expert_options()
    assert (options.stop_margin, options.stop_approach, options.turns) == (
        2.0, 1.0, "prefer_straight")
    assert options.target_speed == ImitationSettings().expert_options().target_speed
    with pytest.raises(ValueError, match="stop_brake"):
        ImitationSettings(expert={"stop_brake": 1.0})
    with pytest.raises(ValueError, match="expert_turns"):
        ImitationSettings(expert={"turns": "random"})
    with pytest.raises(ValueError, match="stop_margin"):
        ImitationSettings(expert={"stop_margin": -2.0})


def _train_student(tmp_path, obs: str, config_text: str, steps: int, *flags: str):
    """A one-iteration DAgger run on grid with the env config ``config_text``: its run
    directory and its saved iteration."""
    config = tmp_path / f"{obs}.yml"
    config.write_text(config_text)
    out = tmp_path / f"{obs}_student"
    assert train_main(["agent", "--algo", "sac", "--obs", obs, "--net", "grid",
                       "--imitate", "1", "--imitate-steps", str(steps), "--episodes", "0",
                       *flags, "--config", str(config), "--out", str(out)]) == 0
    return out, torch.load(next((out / "imitation").glob("*.pt")), weights_only=True)


def test_a_privileged_student_sees_the_kinematics_and_the_route(tmp_path):
    """The diagnostic student of distillation: --obs kinematics with the route's extras,
    taught by DAgger; its observation is the lane pose, speed, curvature and route."""
    out, saved = _train_student(tmp_path, "kinematics", "route: {enabled: true}\n"
                                "observation: {latent_extras: [command, route_points]}\n", 300,
                                "--imitate-expert", "stop_margin=2.0")
    config = yaml.safe_load((out / "config.yml").read_text())
    assert config["imitation"]["expert"] == {"stop_margin": 2.0}
    assert saved["observations"].shape == (300, 4 + 4 + 6)  # kinematics, command, 3 points
    command = saved["observations"][:, 4:8]
    assert torch.all(command.sum(1) == 1)  # one-hot
    assert (out / "final.zip").is_file()


def test_dart_noise_moves_the_driven_car_but_keeps_the_labels_clean(tmp_path):
    """--imitate-noise: the expert's driven steering carries noise (the car wanders off
    the centre line), its labels are the clean expert's (they steer back)."""
    from urbandrive.agents.imitation import _drive
    from urbandrive.envs.lane_follow import LaneFollowEnv

    offsets = {}
    for noise in (0.0, 0.3):
        env = LaneFollowEnv(net="grid", observation="kinematics")
        try:
            settings = ImitationSettings(iterations=1, steps=300, steer_noise=noise)
            # share 1.0: the expert drives every step, so no student is asked; actions
            # in [-1, 1] are their own scaled labels
            model = SimpleNamespace(policy=SimpleNamespace(scale_action=lambda a: a))
            observations, labels, _, _, _ = _drive(model, env, settings, 1.0,
                                                   np.random.default_rng(0), 5)
        finally:
            env.close()
        offsets[noise] = np.abs(observations[:, 1]).mean()  # [m] lateral offset
        # the clean expert's labels steer towards the centre line: against the offset
        wide = np.abs(observations[:, 1]) > 0.3
        if noise:
            assert wide.any()
            assert np.corrcoef(observations[wide, 1], labels[wide, 0])[0, 1] > 0.3
    assert offsets[0.3] > 2 * offsets[0.0]
    with pytest.raises(ValueError, match="steer_noise"):
        ImitationSettings(steer_noise=2.0)


def test_episode_steps_ends_each_collection_episode_early():
    """episode_steps: an iteration's drive is cut into episodes of that many steps (the
    clean expert on grid ends none of them itself), each from a fresh reset."""
    from urbandrive.agents.imitation import _drive
    from urbandrive.envs.lane_follow import LaneFollowEnv

    env = LaneFollowEnv(net="grid", observation="kinematics")
    try:
        settings = ImitationSettings(iterations=1, steps=200, episode_steps=50)
        model = SimpleNamespace(policy=SimpleNamespace(scale_action=lambda a: a))
        observations, *_, stats = _drive(model, env, settings, 1.0,
                                         np.random.default_rng(0), 5)
        assert env.steps == 0  # the last episode's end reset the env
    finally:
        env.close()
    assert stats["episodes"] == 4 and stats["successes"] == 0 and stats["towns"] == 1
    speeds = observations[:, 0]  # [m/s] each episode starts from a standstill again
    assert all(speeds[start] < speeds[start + 40] for start in (0, 50, 100, 150))
    with pytest.raises(ValueError, match="episode_steps"):
        ImitationSettings(episode_steps=0)


def test_hazard_weight_weighs_the_steps_where_the_expert_must_stop_ahead():
    """hazard_weight: the steps before a red light (the expert's stop ahead) weigh W,
    the others 1; on them the expert's labels brake more."""
    from urbandrive.agents.imitation import _drive
    from urbandrive.envs.lane_follow import LaneFollowEnv

    env = LaneFollowEnv(net="lights", observation="kinematics")
    try:
        settings = ImitationSettings(iterations=1, steps=800, hazard_weight=5.0)
        model = SimpleNamespace(policy=SimpleNamespace(scale_action=lambda a: a))
        _, labels, weights, _, _ = _drive(model, env, settings, 1.0, np.random.default_rng(0), 7)
    finally:
        env.close()
    assert set(np.unique(weights)) == {1.0, 5.0}
    hazard = weights == 5.0
    assert labels[hazard, 1].mean() < labels[~hazard, 1].mean() - 0.1  # throttle: brakes
    with pytest.raises(ValueError, match="hazard_weight"):
        ImitationSettings(hazard_weight=0.5)
    with pytest.raises(ValueError, match="hazards are some of"):
        ImitationSettings.from_config({"hazards": ["potholes"]})
    assert ImitationSettings.from_config({"hazards": ["follow"]}).hazards == ("follow",)
    from urbandrive.agents.imitation import _hazard_ahead

    limits = {"signal": math.inf, "yield": math.inf, "crossing": math.inf, "follow": 9.0}
    assert _hazard_ahead(limits, ("follow",), 7.0)  # a vehicle within 40 m of the path
    assert not _hazard_ahead(limits, ("closing",), 7.0)  # ... whose limit does not bind
    assert _hazard_ahead({**limits, "follow": 5.0}, ("closing",), 7.0)  # it binds
    assert not _hazard_ahead(limits, ("signal", "yield", "crossing"), 7.0)


def test_a_camera_student_with_the_route_trains_by_dagger_and_evaluates(tmp_path):
    """--obs camera with extras: a Dict observation (the frame, the speed and the route),
    SB3's MultiInputPolicy with the paper's CNN beside the extras, taught by DAgger
    (frames kept as uint8) and evaluated like any run."""
    from urbandrive.agents.evaluation import evaluate_run

    out, saved = _train_student(tmp_path, "camera", "route: {enabled: true, point_noise: 2.0}\n"
                                "observation: {latent_extras: [speed, command, route_points]}\n",
                                120, "--hyperparams", "buffer_size=1000")
    assert saved["observations"]["image"].shape == (120, 64, 64, 3)
    assert saved["observations"]["image"].dtype == torch.uint8
    assert saved["observations"]["extras"].shape == (120, 1 + 4 + 6)
    records = evaluate_run(out, "grid", episodes=1, seed=0)
    assert len(records) == 1 and records[0].length > 0


def test_a_standardised_student_takes_its_input_statistics_from_the_experts_first_data(
        tmp_path):
    """With the ``standardise`` extractor, DAgger fixes the inputs' mean and std from
    iteration 0's expert data; they are saved with the agent and evaluation uses them."""
    from urbandrive.agents.evaluation import evaluate_run, load_agent

    out = tmp_path / "standardised"
    assert train_main(["agent", "--algo", "sac", "--obs", "kinematics", "--net",
                       str(TINY_NET), "--imitate", "2", "--imitate-steps", "120",
                       "--episodes", "0", "--hyperparams",
                       "policy_kwargs={features_extractor: standardise}",
                       "--out", str(out)]) == 0
    saved = torch.load(next((out / "imitation").glob("*.pt")), weights_only=True)
    first = saved["observations"][:120]
    model, _ = load_agent(RunDir(out))
    extractor = model.actor.features_extractor
    assert bool(extractor.fitted)
    assert torch.allclose(extractor.mean, first.mean(dim=0), atol=1e-5)
    assert torch.allclose(extractor.std, first.std(dim=0).clamp_min(extractor.MIN_STD),
                          atol=1e-5)
    critic = model.critic.features_extractor
    assert critic is not extractor and torch.equal(critic.mean, extractor.mean)
    records = evaluate_run(out, None, episodes=1, seed=0)
    assert len(records) == 1 and records[0].length > 0


def test_input_noise_trains_a_standardised_student_on_noisy_perceived_inputs(tmp_path):
    """--imitate-input-noise: the noise goes on the blocks a camera must perceive (the
    lane pose and the affordances here; not the speed, the command or the route points),
    on the standardised features the actor reads; with std 0 it is the actor's own
    deterministic action. A policy or an observation that cannot take it is named."""
    from urbandrive.agents.evaluation import load_agent
    from urbandrive.agents.imitation import InputNoise, _deterministic_action, _input_noise
    from urbandrive.envs.lane_follow import LaneFollowEnv

    env_config = {"route": {"enabled": True},
                  "observation": {"type": "kinematics",
                                  "latent_extras": ["command", "route_points", "affordances"]}}
    out, saved = _train_student(
        tmp_path, "kinematics", yaml.safe_dump({k: v for k, v in env_config.items()}), 200,
        "--imitate-input-noise", "0.5", "--hyperparams",
        "policy_kwargs={features_extractor: standardise}")
    assert yaml.safe_load((out / "config.yml").read_text())["imitation"]["input_noise"] == 0.5
    model, _ = load_agent(RunDir(out))
    env = LaneFollowEnv({"net": "grid", **env_config})
    try:
        noise = _input_noise(model, env, ImitationSettings(input_noise=0.5))
        with pytest.raises(ValueError, match="route_path"):
            _input_noise(model, env, ImitationSettings(input_noise=0.5,
                                                       noisy_inputs=("route_path",)))
    finally:
        env.close()
    command, points = 4, 6  # one-hot command, 3 junction exits (x, y)
    affordances = saved["observations"].shape[1] - 4 - command - points
    assert noise.indices == (1, 2, 3, *range(4 + command + points, 4 + command + points
                                             + affordances))
    inputs = saved["observations"][:64].float()
    with torch.no_grad():
        clean = model.actor(inputs, deterministic=True)
        same = _deterministic_action(model.actor, inputs, InputNoise(noise.indices, 0.0),
                                     np.random.default_rng(0))
        noisy = _deterministic_action(model.actor, inputs, noise, np.random.default_rng(0))
    assert torch.allclose(clean, same, atol=1e-6)
    assert (noisy - clean).abs().mean() > 1e-3
    with pytest.raises(ValueError, match="privileged student"):
        ImitationSettings(input_noise=0.1, policy_from="runs/x/final.zip")
    with pytest.raises(ValueError, match="input_noise"):
        ImitationSettings(input_noise=-1.0)
