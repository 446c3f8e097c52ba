"""Typed configs: every archived run's config.yml, the one overlay, strict updates, and the
parsers' defaults taken from the types."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from urbandrive.agents.factory import load_hyperparams, sb3_kwargs
from urbandrive.agents.features import PaperCNN, Standardised
from urbandrive.agents.run_config import RunConfig
from urbandrive.config import ConfigError, overlay
from urbandrive.study.spec import StudyConfig, load_study, run_specs
from urbandrive.study.sweep import SweepConfig

ROOT = Path(__file__).resolve().parents[2]
ARCHIVES = ("docs/results", "results")  # raw results, before and after their move


def archived_configs() -> list[Path]:
    """Every run's config.yml in the committed archives (and the shipped agents')."""
    found = [path for folder in ARCHIVES for path in (ROOT / folder).rglob("config.yml")
             if "raw" in path.parts]
    return sorted(found) + sorted((ROOT / "urbandrive" / "pretrained").glob("*/config.yml"))


def test_every_archived_run_config_loads_and_writes_back_the_same_file():
    paths = archived_configs()
    assert len(paths) > 100
    for path in paths:
        data = yaml.safe_load(path.read_text())
        config = RunConfig.load(path)
        assert config.to_dict() == data, path
        assert list(config) == list(data), path  # the same keys, in the same order
        assert yaml.safe_load(config.dump()) == data, path


def test_a_run_config_reads_as_a_mapping_and_by_attribute():
    config = RunConfig.from_dict({"algo": "ddpg", "obs": "camera", "seed": 3,
                                  "budget": {"episodes": 5, "steps": None}, "n_envs": 1,
                                  "checkpoint_every": 10, "hyperparams": {}, "env": {}})
    assert config["algo"] == config.algo == "ddpg" and config.budget.episodes == 5
    assert config.get("backend", "sb3") == config.backend == "sb3"
    assert "backend" not in config and "profile" not in config  # absent stays absent
    assert config.hyperparam_profile == "sb3"  # a run from before profiles


def test_an_unknown_key_is_named_with_the_known_ones():
    with pytest.raises(ConfigError, match=r"unknown config key 'sead'.*Did you mean 'seed'"
                                          r".*checkpoint_every"):
        RunConfig.from_dict({"algo": "sac", "sead": 1})
    with pytest.raises(ConfigError, match="lacks"):
        RunConfig.from_dict({"algo": "sac"})
    with pytest.raises(ConfigError, match="unknown config key 'agnets'.*'agents'"):
        StudyConfig().update({"agnets": {}}, "study.yml")


def test_update_merges_mappings_key_by_key_and_replaces_lists():
    study = StudyConfig().update({"env": {"observation": {"latent_extras": ["speed"]}}})
    study.update({"env": {"traffic": {"vehicles": 3}}, "eval_nets": ["grid"]})
    study.update({"eval_nets": ["organic"]})
    assert study.env == {"observation": {"latent_extras": ["speed"]},
                         "traffic": {"vehicles": 3}}
    assert study["eval_nets"] == ["organic"]
    assert SweepConfig().update({"space": {"env.x": {}}})["net"] == "grid"


def test_hyperparams_policy_kwargs_keep_the_camera_agents_extractor():
    """``--hyperparams policy_kwargs={...}`` on a camera agent merges into the profile's
    policy_kwargs: the paper_cnn extractor stays, the given keys apply."""
    for algo in ("sac", "ppo", "ddpg"):
        params = load_hyperparams(algo, "camera", ["policy_kwargs={net_arch: [32, 32]}"])
        assert params["policy_kwargs"] == {"features_extractor": "paper_cnn",
                                           "net_arch": [32, 32]}, algo
        kwargs = sb3_kwargs(params, action_dim=2)["policy_kwargs"]
        assert kwargs["features_extractor_class"] is PaperCNN
        assert kwargs["net_arch"] == [32, 32]


def test_the_standardise_extractor_is_for_vector_observations_only():
    params = load_hyperparams("sac", "kinematics",
                              ["policy_kwargs={features_extractor: standardise}"])
    kwargs = sb3_kwargs(params, action_dim=2)["policy_kwargs"]
    assert kwargs["features_extractor_class"] is Standardised
    assert "features_extractor_kwargs" not in kwargs
    with pytest.raises(ConfigError, match="vector observation"):
        sb3_kwargs(params, action_dim=2, dict_obs=True)


def test_an_action_noise_of_another_type_replaces_the_one_below():
    params = load_hyperparams("ddpg", "latent", ["action_noise={type: normal, sigma: 0.1}"])
    assert params["action_noise"] == {"type": "normal", "sigma": 0.1}
    params = load_hyperparams("ddpg", "latent", ["action_noise={sigma: 0.5}"])
    assert params["action_noise"] == {"type": "ornstein_uhlenbeck", "theta": 0.15,
                                      "sigma": 0.5}
    assert overlay({"a": {"type": "x", "k": 1}}, {"a": {"type": "y"}}, strict=False,
                   tagged=("a",)) == {"a": {"type": "y"}}


def test_the_archived_study_runs_have_the_hyperparameters_the_merge_gives_today():
    """The one overlay changed no archived run: each study's agents still get the
    hyperparameters their archived config.yml holds."""
    checked = 0
    for path in sorted((ROOT / "studies").glob("*.yml")):
        if "agents" not in yaml.safe_load(path.read_text()):
            continue  # an env overrides file, not a study
        study = load_study(path)
        for spec in run_specs(study):
            raw = ROOT / study.results / "raw" / spec.name / "config.yml"
            if not raw.is_file():
                continue
            archived = RunConfig.load(raw).hyperparams
            assert load_hyperparams(spec.algo, spec.obs, list(spec.hyperparams),
                                    spec.profile) == archived, raw
            checked += 1
    assert checked > 100


def test_the_pipelines_defaults_are_its_profiles():
    from urbandrive.cli.train import pipeline_parser, pipeline_settings
    from urbandrive.pipeline import pipeline_profile

    settings = pipeline_settings(pipeline_parser().parse_args([]))
    assert settings.to_dict() == pipeline_profile().to_dict()
    assert settings.vae_config.lr == 1e-3 and settings.vae_config.stop_probe_r2 == 0.8
    assert settings.env == {"observation": {"latent_extras": ["speed", "action"]}}


def test_the_agent_parsers_defaults_are_the_run_configs():
    from urbandrive.cli.train import agent_parser

    args = agent_parser().parse_args([])
    for key in ("algo", "obs", "seed", "n_envs", "checkpoint_every", "backend"):
        assert getattr(args, key) == RunConfig.default(key), key


def test_the_child_entry_point_refuses_bad_usage_in_one_line(tmp_path):
    done = subprocess.run([sys.executable, "-m", "urbandrive.study.child", "train",
                           str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 2 and "not a run directory" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    done = subprocess.run([sys.executable, "-m", "urbandrive.study.child", "fly"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "usage" in done.stderr
