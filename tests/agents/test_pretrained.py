"""Starting from a trained agent: train.py agent --init-from (a run directory or a shipped
agent) and evaluate.py --pretrained."""

import json

import pytest
import torch
import yaml
from stable_baselines3.common.save_util import load_from_zip_file

from tests.conftest import TINY_NET
from urbandrive.agents.run import RunDir
from urbandrive.cli import run_cli
from urbandrive.cli.evaluate import main as evaluate_main
from urbandrive.cli.train import main as train_main
from urbandrive.pretrained import pretrained_folder, pretrained_names, pretrained_run

FAST = ["gradient_steps=4", "learning_starts=16", "buffer_size=500", "batch_size=16"]


@pytest.fixture(scope="module")
def source_run(tmp_path_factory, checkpoint):
    """A SAC + VAE run on the tiny town, trained with a few gradient steps."""
    out = tmp_path_factory.mktemp("source") / "sac"
    assert train_main(["agent", "--net", str(TINY_NET), "--vae", str(checkpoint), "--steps",
                       "64", "--latent-extras", "speed", "--out", str(out),
                       "--hyperparams", *FAST]) == 0
    return out


def _policy(zip_path):
    return load_from_zip_file(zip_path, device="cpu", load_data=False)[1]["policy"]


def test_fine_tuning_starts_from_the_agents_weights(tmp_path, source_run):
    short = tmp_path / "short.yml"
    short.write_text("termination: {max_episode_steps: 8}\n")
    out = tmp_path / "tuned"
    # fewer steps than learning_starts: no update, so the saved weights are the start's
    assert train_main(["agent", "--init-from", str(source_run), "--net", str(TINY_NET),
                       "--episodes", "1", "--config", str(short), "--out", str(out),
                       "--hyperparams", "learning_starts=1000"]) == 0
    config = RunDir(out).load_config()
    assert config["algo"] == "sac" and config["env"]["observation"]["latent_extras"] == ["speed"]
    assert config["hyperparams"]["gradient_steps"] == 4  # the source's hyperparameters
    assert config["hyperparams"]["learning_starts"] == 1000  # with --hyperparams over them
    assert config["init_from"]["model"] == str((source_run / "final.zip").resolve())
    start, tuned = _policy(source_run / "final.zip"), _policy(out / "final.zip")
    name = "actor.latent_pi.0.weight"
    assert torch.equal(start[name], tuned[name])
    assert not torch.equal(start[name], torch.zeros_like(start[name]))


@pytest.mark.parametrize(("flags", "named"), [
    (["--latent-extras", "speed", "action"], "observation.latent_extras"),
    (["--algo", "ddpg"], "the agent is algo sac"),
    (["--obs", "camera"], "the agent is obs latent"),
])
def test_an_observation_the_agent_cannot_take_is_refused(tmp_path, source_run, capsys, flags,
                                                          named):
    code = run_cli(train_main, ["agent", "--init-from", str(source_run), "--net",
                                str(TINY_NET), "--episodes", "1", "--out",
                                str(tmp_path / "x"), *flags])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and named in err, err
    assert not (tmp_path / "x").exists()


def test_an_unknown_pretrained_name_lists_the_names(capsys):
    assert run_cli(evaluate_main, ["--pretrained", "nobody", "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "unknown pretrained agent 'nobody'" in err and len(err.splitlines()) == 1
    for name in pretrained_names():
        assert name in err
    assert run_cli(train_main, ["agent", "--init-from", "nobody", "--episodes", "1"]) == 2
    assert "neither a pretrained agent" in capsys.readouterr().err


def test_the_shipped_generalist_drives_a_bundled_town(tmp_path):
    assert "generalist" in pretrained_names()
    out = tmp_path / "eval.json"
    assert evaluate_main(["--pretrained", "generalist", "--net", "grid", "--episodes", "1",
                          "--seed", "1000", "--out", str(out)]) == 0
    (per_net,) = json.loads(out.read_text()).values()
    (summary,) = (r["summary"] for r in per_net.values())
    assert summary["episodes"] == 1 and summary["total_km"] > 0


def test_fine_tuning_starts_from_the_shipped_weights(tmp_path):
    short = tmp_path / "short.yml"
    short.write_text("termination: {max_episode_steps: 8}\n")
    out = tmp_path / "tuned"
    assert train_main(["agent", "--init-from", "generalist", "--net", "grid", "--episodes",
                       "1", "--config", str(short), "--out", str(out), "--hyperparams",
                       "learning_starts=1000"]) == 0
    shipped = _policy(pretrained_folder("generalist") / "agent.zip")
    name = "actor.latent_pi.0.weight"
    assert torch.equal(shipped[name], _policy(out / "final.zip")[name])


def test_the_generalist_refuses_an_observation_it_cannot_take(tmp_path, capsys):
    code = run_cli(train_main, ["agent", "--init-from", "generalist", "--net", "grid",
                                "--episodes", "1", "--latent-extras", "speed", "--out",
                                str(tmp_path / "x")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "latent_extras" in err, err
    assert not (tmp_path / "x").exists()


def test_the_shipped_traffic_student_drives_a_net_it_never_saw_in_traffic(tmp_path):
    """--pretrained traffic: a privileged student (no VAE) that plans a route on any net;
    here arterial, in regular traffic with its pedestrians."""
    assert "traffic" in pretrained_names()
    folder = pretrained_folder("traffic")
    assert not (folder / "vae.pt").exists() and (folder / "card.md").is_file()
    out = tmp_path / "eval.json"
    assert evaluate_main(["--pretrained", "traffic", "--net", "arterial", "--traffic",
                          "regular", "--episodes", "1", "--seed", "1000",
                          "--out", str(out)]) == 0
    (per_net,) = json.loads(out.read_text()).values()
    (summary,) = (r["summary"] for r in per_net.values())
    assert summary["episodes"] == 1 and summary["total_km"] > 0.1
    # it ships with its emergency-brake shield, which evaluating it applies
    assert yaml.safe_load((pretrained_run("traffic") / "config.yml").read_text())[
        "shield"] == "brake_hold"
