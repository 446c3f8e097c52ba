"""The CLIs as a user runs them: one readable line and a non-zero exit for bad input."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import FIXTURES, TINY_NET

ROOT = Path(__file__).resolve().parents[2]


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("net, message", [
    ("nowhere.net.xml", "SUMO network not found"),
    (str(FIXTURES / "not_a_net.xml"), "is not a SUMO network"),
    (str(FIXTURES / "sidewalk_only.net.xml"), "no lane that vClass 'passenger' may use"),
])
def test_bad_net_gives_one_line_and_exit_2(net, message, capsys, tmp_path):
    """What train.py and evaluate.py do, in this process (run_cli is their whole
    ``__main__``; tests/cli/test_cli_errors.py runs the scripts themselves)."""
    from urbandrive.cli import run_cli
    from urbandrive.cli.evaluate import main as evaluate_main
    from urbandrive.cli.train import main as train_main

    for main, args in ((train_main, ["collect", "--frames", "5", "--out",
                                     str(tmp_path / "x.npz")]),
                       (evaluate_main, ["--driver", "scripted", "--episodes", "1"])):
        assert run_cli(main, [*args, "--net", net]) == 2
        err = capsys.readouterr().err
        errors = [line for line in err.splitlines() if line.startswith("error:")]
        assert len(errors) == 1 and message in errors[0], err
        assert "Traceback" not in err
        assert not (tmp_path / "x.npz").exists()


def test_unknown_config_key_in_yaml(tmp_path):
    config = tmp_path / "env.yml"
    config.write_text("observation:\n  camra: {width: 32}\n")
    result = run("evaluate.py", "--driver", "scripted", "--net", str(TINY_NET), "--episodes",
                 "1", "--config", str(config))
    assert result.returncode == 2 and "unknown config key 'observation.camra'" in result.stderr


def test_unknown_collection_driver_key(tmp_path):
    result = run("train.py", "collect", "--net", str(TINY_NET), "--out", str(tmp_path / "f.npz"),
                 "--driver", "steer_nois=0.1")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "'steer_nois=0.1'" in result.stderr and "steer_noise" in result.stderr
    assert not list(tmp_path.iterdir())  # refused before anything was written


def test_missing_dataset_for_vae(tmp_path):
    result = run("train.py", "vae", "--data", str(tmp_path / "none.npz"), "--out",
                 str(tmp_path / "v.pt"))
    assert result.returncode == 2 and "frame dataset not found" in result.stderr


def test_evaluate_scripted_writes_eval_json(tmp_path):
    out = tmp_path / "eval.json"
    result = run("evaluate.py", "--driver", "scripted", "--net", str(TINY_NET), "--episodes",
                 "2", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "success rate" in result.stdout
    summary = json.loads(out.read_text())["scripted"][str(TINY_NET)]["summary"]
    assert summary["episodes"] == 2 and summary["total_km"] > 0
    assert set(summary["infractions_per_km"]) >= {"off_road", "wrong_way", "collision", "stuck"}


@pytest.mark.parametrize("level", ["empty", "regular", "dense"])
def test_every_traffic_option_takes_the_levels_by_name(level, tmp_path):
    """`--traffic dense` means the benchmark's dense level, on evaluate.py and train.py."""
    from urbandrive.cli import traffic_arg
    from urbandrive.cli.evaluate import build_parser
    from urbandrive.cli.evaluate import main as evaluate_main
    from urbandrive.config import TRAFFIC_LEVELS, traffic_level

    assert traffic_arg(level) == traffic_level(level)
    assert build_parser().parse_args(["--traffic", level]).traffic["density"] == \
        TRAFFIC_LEVELS[level]
    out = tmp_path / "eval.json"
    assert evaluate_main(["--driver", "scripted", "--net", "grid", "--traffic", level,
                          "--episodes", "1", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["scripted"]["grid"]["summary"]["episodes"] == 1


def test_an_agent_config_file_names_the_towns_unless_net_does(tmp_path):
    """train.py agent --config FILE takes FILE's net (a town, or a procedural pool with
    its ranges); --net, when given, wins."""
    import yaml

    from urbandrive.cli.train import _agent_run_config, agent_parser

    config = tmp_path / "env.yml"
    config.write_text(yaml.safe_dump({"net": str(TINY_NET)}))
    for extra, expected in (([], str(TINY_NET)), (["--net", "grid"], "grid")):
        argv = ["--algo", "sac", "--obs", "kinematics", "--config", str(config),
                "--out", str(tmp_path / "run"), *extra]
        args = agent_parser().parse_args(argv)
        assert _agent_run_config(args, argv).env["net"] == expected
