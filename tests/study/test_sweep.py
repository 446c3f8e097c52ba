"""Sweeps with Ray Tune (urbandrive/study/sweep.py): the search space's paths, and a tiny
sweep end to end whose best settings train.py agent reads back."""

import csv
import json

import pytest
import yaml

from tests.conftest import TINY_NET

pytest.importorskip("ray")
pytest.importorskip("optuna")

from urbandrive.agents.factory import load_hyperparams  # noqa: E402
from urbandrive.cli.train import main as train_main  # noqa: E402
from urbandrive.study.sweep import load_sweep, trial_settings  # noqa: E402

SPACE = {
    "hyperparams.learning_rate": {"type": "loguniform", "low": 1e-4, "high": 1e-2},
    "hyperparams.action_noise.theta": {"type": "uniform", "low": 1.0, "high": 10.0},
    "hyperparams.policy_kwargs.net_arch": {"type": "choice", "values": [[64, 64], [32, 32]]},
    "env.ego.max_steer_change": {"type": "uniform", "low": 0.1, "high": 1.0},
}


def _sweep(tmp_path, checkpoint, **changes):
    config = {"out": str(tmp_path / "runs"), "results": str(tmp_path / "results"),
              "agent": {"algo": "ddpg", "obs": "latent", "profile": "sb2",
                        "hyperparams": ["gradient_steps=5", "buffer_size=500"]},
              "net": str(TINY_NET), "vae": str(checkpoint),
              "env": {"termination": {"max_episode_steps": 40},
                      "observation": {"latent_extras": ["speed"]}},
              "episodes": 4, "n_trials": 3, "grace_period": 2, "reduction_factor": 2,
              "checkpoint_every": 2, "space": SPACE, **changes}
    path = tmp_path / "sweep.yml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_sampled_values_go_to_their_dotted_paths(tmp_path, checkpoint):
    sweep = load_sweep(_sweep(tmp_path, checkpoint))
    settings = trial_settings(sweep, {"hyperparams.action_noise.theta": 3.0,
                                      "hyperparams.policy_kwargs.net_arch": 1,
                                      "env.ego.max_steer_change": 0.5})
    noise = settings["hyperparams"]["action_noise"]
    assert noise == {"type": "ornstein_uhlenbeck", "theta": 3.0, "sigma": 0.2}  # sigma kept
    assert settings["hyperparams"]["policy_kwargs"] == {  # the profile's other keys stay
        "net_arch": [32, 32], "output_init": 3e-3, "critic_action_layer": 1}
    assert settings["env"]["ego"] == {"max_steer_change": 0.5}
    assert settings["env"]["termination"] == {"max_episode_steps": 40}


@pytest.mark.slow  # Ray Tune: about 1 min
def test_a_tiny_sweep_writes_its_table_and_a_profile_agent_reads(tmp_path, checkpoint):
    path = _sweep(tmp_path, checkpoint)
    assert train_main(["tune", "--config", str(path)]) == 0
    results = tmp_path / "results"
    trials = list(csv.DictReader((results / "trials.csv").open()))
    assert len(trials) == 3
    assert {t["status"] for t in trials} <= {"done", "stopped"}
    assert any(t["status"] == "done" and t["episodes"] == "4" for t in trials)
    for trial in trials:  # every episode a trial trained is in its raw file, in order
        rows = list(csv.DictReader((results / "raw" / trial["trial"] / "episodes.csv").open()))
        assert [int(r["episode"]) for r in rows] == list(range(1, int(trial["episodes"]) + 1))
    assert (results / "curves.png").stat().st_size > 1000
    assert "| trial | status |" in (results / "table.md").read_text()
    best = yaml.safe_load((results / "best.yml").read_text())["ddpg"]
    chosen = next(t for t in trials if t["trial"] in (results / "best.yml").read_text())
    assert best["learning_rate"] == pytest.approx(float(chosen["hyperparams.learning_rate"]))
    assert best["policy_kwargs"]["net_arch"] == json.loads(
        chosen["hyperparams.policy_kwargs.net_arch"])
    params = load_hyperparams("ddpg", "latent", [], str(results / "best.yml"))
    assert params["learning_rate"] == best["learning_rate"]
    assert params["policy"] == "sb2_ddpg" and params["learning_starts"] == 0  # the profile's
    env = yaml.safe_load((results / "best_env.yml").read_text())
    assert env["ego"]["max_steer_change"] == pytest.approx(
        float(chosen["env.ego.max_steer_change"]))
    # the same command again: the sweep is complete, so it only rewrites its outputs
    assert train_main(["tune", "--config", str(path)]) == 0
    assert len(list(csv.DictReader((results / "trials.csv").open()))) == 3


def test_a_profile_file_that_does_not_exist_is_named(tmp_path):
    with pytest.raises(ValueError, match="missing.yml does not exist"):
        load_hyperparams("ddpg", "latent", [], str(tmp_path / "missing.yml"))
