"""Hyperparameter profiles: the sb2 profile's switches (layer sizes, output init, the
late-action critic), its training end to end, and bad profile input."""

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.utils import ConstantSchedule

from tests.conftest import TINY_NET
from urbandrive.agents.factory import build_model, load_hyperparams, sb3_kwargs
from urbandrive.agents.sb2 import LateActionCritic, SB2DDPGPolicy
from urbandrive.agents.vec import make_vec_env
from urbandrive.config import ConfigError
from urbandrive.hyperparams import profiles

LATENT = spaces.Box(-10.0, 10.0, (66,), np.float32)
ACTION = spaces.Box(-1.0, 1.0, (2,), np.float32)


def _policy(**kwargs) -> SB2DDPGPolicy:
    th.manual_seed(0)
    return SB2DDPGPolicy(LATENT, ACTION, ConstantSchedule(1e-3), n_critics=1, **kwargs)


def _linear_sizes(module: th.nn.Module) -> list[tuple[int, int]]:
    return [(m.in_features, m.out_features) for m in module.modules()
            if isinstance(m, th.nn.Linear)]


def test_profiles_listed_and_sb2_differs_only_where_documented():
    assert profiles()[:1] == ["sb3"] and "sb2" in profiles()
    sb3 = load_hyperparams("ddpg", "latent")
    sb2 = load_hyperparams("ddpg", "latent", profile="sb2")
    changed = {k for k in sb2 if sb2.get(k) != sb3.get(k)}
    assert changed == {"policy", "policy_kwargs", "learning_rate", "actor_learning_rate",
                       "learning_starts"}
    for key in ("tau", "batch_size", "buffer_size", "gamma", "action_noise"):  # the paper's
        assert sb2[key] == sb3[key]
    camera = load_hyperparams("ddpg", "camera", profile="sb2")["policy_kwargs"]
    assert camera["features_extractor"] == "paper_cnn" and camera["net_arch"] == [64, 64]
    assert load_hyperparams("sac", "latent", profile="sb2")["policy_kwargs"] == {
        "net_arch": [64, 64]}
    assert load_hyperparams("ppo", "latent", profile="sb2") == load_hyperparams("ppo", "latent")


def test_sb2_layer_sizes_and_late_action_critic():
    policy = _policy(net_arch=[64, 64])
    assert _linear_sizes(policy.actor) == [(66, 64), (64, 64), (64, 2)]
    critic = policy.critic
    assert isinstance(critic, LateActionCritic)
    # the state goes through the first layer alone; the action joins its 64 outputs
    assert _linear_sizes(critic.state_networks[0]) == [(66, 64)]
    assert _linear_sizes(critic.q_networks[0]) == [(64 + 2, 64), (64, 1)]
    early = _policy(net_arch=[64, 64], critic_action_layer=0).critic
    assert _linear_sizes(early.q_networks[0]) == [(66 + 2, 64), (64, 64), (64, 1)]
    with pytest.raises(ValueError, match="critic_action_layer"):
        _policy(net_arch=[64, 64], critic_action_layer=3)


def test_sb2_critic_uses_the_action_after_the_first_layer():
    critic = _policy(net_arch=[64, 64]).critic
    obs = th.randn(5, 66)
    actions = th.rand(5, 2) * 2 - 1
    hidden = critic.state_networks[0](obs)
    expected = critic.q_networks[0](th.cat([hidden, actions], dim=1))
    assert th.allclose(critic(obs, actions)[0], expected)
    assert th.allclose(critic.q1_forward(obs, actions), expected)
    assert not th.allclose(critic(obs, -actions)[0], expected)  # the action matters


def test_sb2_output_init_starts_near_zero():
    obs = th.randn(256, 66)  # latents: means of about unit scale
    sb2 = _policy(net_arch=[64, 64], output_init=3e-3)
    with th.no_grad():
        assert sb2.actor(obs).abs().max() < 0.01
        assert sb2.critic(obs, th.rand(256, 2))[0].abs().max() < 0.05
    last = [m for m in sb2.actor.mu if isinstance(m, th.nn.Linear)][-1]
    assert last.weight.abs().max() <= 3e-3 and not last.bias.any()
    default = _policy(net_arch=[64, 64], output_init=None)
    with th.no_grad():
        assert default.actor(obs).abs().max() > 0.05  # PyTorch's init, as SB3 leaves it


def test_sb2_ddpg_trains_saves_and_loads(tmp_path, checkpoint):
    env = make_vec_env({"net": str(TINY_NET), "observation": {
        "type": "latent", "vae": str(checkpoint)}}, 1, 0)
    try:
        params = load_hyperparams("ddpg", "latent", ["gradient_steps=2", "batch_size=8"],
                                  profile="sb2")
        model = build_model("ddpg", params, env, seed=0)
        assert isinstance(model.policy, SB2DDPGPolicy)
        before = model.policy.actor.mu[0].weight.detach().clone()
        model.learn(total_timesteps=40)
        assert not th.equal(before, model.policy.actor.mu[0].weight)  # it trained
        assert [g["lr"] for g in model.actor.optimizer.param_groups] == [1e-4]
        assert [g["lr"] for g in model.critic.optimizer.param_groups] == [1e-3]
        model.save(tmp_path / "m.zip")
        loaded = type(model).load(tmp_path / "m.zip", env=env)
        assert loaded.policy.critic_action_layer == 1 and loaded.policy.output_init == 3e-3
        obs = env.reset()
        assert np.allclose(loaded.predict(obs, deterministic=True)[0],
                           model.predict(obs, deterministic=True)[0])
    finally:
        env.close()


def test_bad_profile_input_is_named():
    with pytest.raises(ValueError, match="unknown hyperparameter profile 'sb1'.*sb3, sb2"):
        load_hyperparams("ddpg", "latent", profile="sb1")
    with pytest.raises(ConfigError, match="actor_learning_rate is not a hyperparameter of sac"):
        load_hyperparams("sac", "latent", ["actor_learning_rate=1e-4"])
    with pytest.raises(ConfigError, match="policy_delay is not a hyperparameter of ddpg"):
        load_hyperparams("ddpg", "latent", ["policy_delay=2"])


def test_learning_rates_written_as_everyone_writes_them_reach_sb3_as_floats():
    params = load_hyperparams("sac", "latent", ["learning_rate=1e-3", "tau=3e-4"])
    assert params["learning_rate"] == 1e-3 and isinstance(params["learning_rate"], float)
    assert sb3_kwargs(params, 2)["tau"] == pytest.approx(3e-4)


def test_a_study_agent_takes_a_profile(tmp_path):
    import yaml

    from urbandrive.study.spec import load_study, run_specs

    config = {"agents": {"a": {"algo": "ddpg", "obs": "latent", "profile": "sb2"}},
              "runs": [{"towns": ["grid"], "agents": ["a"], "seeds": [0]}]}
    path = tmp_path / "s.yml"
    path.write_text(yaml.safe_dump(config))
    assert [s.profile for s in run_specs(load_study(path))] == ["sb2"]
    config["agents"]["a"]["profile"] = "sb1"
    path.write_text(yaml.safe_dump(config))
    with pytest.raises(ConfigError, match="agent 'a': unknown hyperparameter profile 'sb1'"):
        load_study(path)


def test_a_learning_rate_written_1e_3_reaches_the_sb3_model_as_a_float(checkpoint):
    env = make_vec_env({"net": str(TINY_NET), "observation": {
        "type": "latent", "vae": str(checkpoint)}}, 1, 0)
    try:
        params = load_hyperparams("sac", "latent", ["learning_rate=1e-3", "tau=3e-4"])
        model = build_model("sac", params, env, seed=0)
        assert model.learning_rate == 0.001 and model.tau == pytest.approx(3e-4)
        assert [g["lr"] for g in model.actor.optimizer.param_groups] == [0.001]
    finally:
        env.close()
