"""Bad input to every CLI: one line on stderr naming the problem, exit code 2, no
traceback, nothing written. Table-driven, through the real entry points."""

import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import TINY_NET
from urbandrive.cli import run_cli
from urbandrive.cli.evaluate import main as evaluate_main
from urbandrive.cli.main import main as urbandrive_main
from urbandrive.cli.nets import main as nets_main
from urbandrive.cli.probe import main as probe_main
from urbandrive.cli.train import main as train_main
from urbandrive.errors import UrbandriveError

ROOT = Path(__file__).resolve().parents[2]
MAINS = {"train": train_main, "evaluate": evaluate_main, "urbandrive": urbandrive_main,
         "nets": nets_main, "probe": probe_main}


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory, dataset):
    folder = tmp_path_factory.mktemp("bad")
    truncated = folder / "truncated.npz"
    truncated.write_bytes(Path(dataset).read_bytes()[:5000])
    not_torch = folder / "not_a_vae.pt"
    not_torch.write_text("hello")
    not_net = folder / "not_a_net.net.xml"
    not_net.write_text("<html></html>")
    sweeps = {"sweep_key": "agent: {algo: sac, obs: camera}\nspace: {hyperparams.tau:"
                           " {type: uniform, low: 0.001, high: 0.1}}\nbogus: 1\n",
              "sweep_type": "agent: {algo: sac, obs: camera}\nspace: {hyperparams.tau:"
                            " {type: gaussian, low: 0.001, high: 0.1}}\n",
              "sweep_range": "agent: {algo: sac, obs: camera}\nspace: {hyperparams.tau:"
                             " {type: loguniform, low: 0.0, high: 0.1}}\n",
              "sweep_place": "agent: {algo: sac, obs: camera}\nspace: {tau:"
                             " {type: uniform, low: 0.001, high: 0.1}}\n",
              "sweep_vae": "agent: {algo: sac, obs: latent}\nspace: {hyperparams.tau:"
                           " {type: uniform, low: 0.001, high: 0.1}}\n",
              "sweep_param": "agent: {algo: sac, obs: camera}\nspace: {hyperparams.bogus_rate:"
                             " {type: uniform, low: 0.001, high: 0.1}}\n",
              "sweep_env": "agent: {algo: sac, obs: camera}\nspace: {env.ego.bogus_limit:"
                           " {type: uniform, low: 0.1, high: 1.0}}\n",
              "bad_mix": "traffic: {mix: [5, dense]}\n"}
    sweeps["study"] = (f"out: {folder / 'out' / 'runs'}\nresults: {folder / 'out' / 'results'}\n"
                       "agents: {a: {algo: sac, obs: camera}}\n"
                       "runs: [{towns: [grid], agents: [a], seeds: [0]}]\n")
    for name, text in sweeps.items():
        (folder / f"{name}.yml").write_text(text)
    return {"truncated": str(truncated), "not_torch": str(not_torch), "not_net": str(not_net),
            "out": str(folder / "out"),
            **{name: str(folder / f"{name}.yml") for name in sweeps}}


# (CLI, arguments, a word the one line must hold); {name} is a file from bad_files
CASES = [
    ("train", ["agent", "--episodes", "-3"], "--episodes"),
    ("train", ["agent", "--steps", "0"], "--steps"),
    ("train", ["pipeline", "--stop-at-success", "1.5"], "--stop-at-success"),
    ("train", ["agent", "--stop-at-success", "0"], "--stop-at-success"),
    ("train", ["pipeline", "--vae-stop-probe-r2", "-1"], "--vae-stop-probe-r2"),
    ("train", ["pipeline", "--config", "{bad_mix}", "--data-dir", "{out}/d", "--model-dir",
               "{out}/m", "--run-dir", "{out}/r"], "traffic.mix"),
    ("train", ["vae", "--data", "x.npz", "--out", "v.pt", "--stop-recon-r2", "1"],
     "--stop-recon-r2"),
    ("train", ["vae", "--data", "{truncated}", "--out", "{out}/v.pt"], "truncated.npz"),
    ("probe", ["--vae", "{not_torch}", "--data", "{truncated}"], "not_a_vae.pt"),
    ("train", ["agent", "--obs", "camera", "--net", str(TINY_NET), "--steps", "10",
               "--out", "{out}/lr", "--hyperparams", "learning_rate=abc"], "learning_rate"),
    ("train", ["agent", "--net", str(TINY_NET), "--vae", "{not_torch}", "--steps", "10",
               "--out", "{out}/vae"], "not a urbandrive VAE checkpoint"),
    ("train", ["agent", "--algo", "ddpg", "--obs", "camera", "--steps", "10", "--out",
               "{out}/pd", "--hyperparams", "policy_delay=2"], "policy_delay"),
    ("train", ["agent", "--obs", "camera", "--steps", "10", "--profile", "sb1",
               "--out", "{out}/p"], "sb2"),
    ("train", ["agent", "--obs", "camera", "--net", "{not_net}", "--steps", "10",
               "--out", "{out}/n"], "not_a_net"),
    ("train", ["study", "--config", "{out}/missing.yml"], "missing.yml"),
    ("train", ["study", "--config", "x.yml", "--jobs", "0"], "--jobs"),
    ("train", ["bogus"], "bogus"),
    ("train", ["tune", "--config", "{sweep_key}"], "bogus"),
    ("train", ["tune", "--config", "{sweep_type}"], "uniform, loguniform, int, choice"),
    ("train", ["tune", "--config", "{sweep_range}"], "low > 0"),
    ("train", ["tune", "--config", "{sweep_place}"], "hyperparams."),
    ("train", ["tune", "--config", "{sweep_vae}"], "vae: PATH"),
    ("train", ["tune", "--config", "{sweep_param}"], "bogus_rate"),
    ("train", ["tune", "--config", "{sweep_env}"], "bogus_limit"),
    ("train", ["study", "--config", "{study}", "--ray", "127.0.0.1:9"], "127.0.0.1:9"),
    ("train", ["tune", "--config", "{out}/missing.yml"], "missing.yml"),
    ("train", ["collect", "--net", "grid", "--frames", "-1", "--out", "{out}/f.npz"],
     "--frames"),
    ("evaluate", ["--driver", "scripted", "--jobs", "0"], "--jobs"),
    ("evaluate", ["--driver", "scripted", "--episodes", "0"], "--episodes"),
    ("evaluate", ["{out}/no_such_run"], "no_such_run"),
    ("evaluate", ["curves", "--out", "c.png"], "runs"),
    ("urbandrive", ["bogus"], "bogus"),
    ("urbandrive", [], "choose one of"),
    ("nets", ["check", "{not_net}"], "not_a_net"),
    ("nets", ["check", "{out}/missing.net.xml"], "missing.net.xml"),
]


@pytest.mark.parametrize(("cli", "args", "named"), CASES,
                         ids=[f"{c}-{' '.join(a)[:40]}" for c, a, _ in CASES])
def test_bad_input_is_one_line_and_exit_2(cli, args, named, bad_files, capsys):
    args = [a.format(**bad_files) for a in args]
    try:
        code = run_cli(MAINS[cli], args)
    except SystemExit as exc:  # argparse's own exit, one line through cli.Parser
        code = exc.code
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err and named in lines[0], err
    assert not Path(bad_files["out"]).exists() or not any(Path(bad_files["out"]).iterdir())


def test_the_scripts_exit_2_without_a_traceback(tmp_path):
    for script, args in (("train.py", ["agent", "--episodes", "-3"]),
                         ("evaluate.py", ["--driver", "scripted", "--jobs", "0"])):
        done = subprocess.run([sys.executable, str(ROOT / script), *args], cwd=tmp_path,
                              capture_output=True, text=True)
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_numbers_in_hyperparams_are_parsed_as_a_user_means_them(tmp_path):
    from urbandrive.agents.train import agent_config, run_draft

    config = agent_config(run_draft("sac", "camera", str(TINY_NET), 0, None, steps=10),
                          ["learning_rate=1e-3", "tau=3e-4"])
    assert config["hyperparams"]["learning_rate"] == 0.001
    assert isinstance(config["hyperparams"]["tau"], float)


def test_a_multi_net_evaluation_keeps_the_nets_that_worked(tmp_path, bad_files, capsys):
    import json

    out = tmp_path / "eval.json"
    code = run_cli(evaluate_main, ["--driver", "scripted", "--net", str(TINY_NET), "--net",
                                   bad_files["not_net"], "--episodes", "1", "--jobs", "1",
                                   "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert "failed: scripted on" in err and "not_a_net" in err
    report = json.loads(out.read_text())["scripted"]
    assert list(report) == [str(TINY_NET)]


def test_an_interrupted_evaluation_resumes_from_its_finished_pairs(tmp_path, bad_files,
                                                                   capsys):
    import json

    out = tmp_path / "eval.json"
    common = ["--driver", "scripted", "--episodes", "1", "--jobs", "1", "--out", str(out)]
    assert run_cli(evaluate_main, [*common, "--net", str(TINY_NET), "--net",
                                   bad_files["not_net"]]) == 1
    parts = list((tmp_path / "eval.json.parts").glob("*.json"))
    assert len(parts) == 1  # the pair that worked waits for a complete report
    kept = json.loads(parts[0].read_text())
    kept["records"][0]["episode_return"] = 12345.0  # marks the kept pair
    parts[0].write_text(json.dumps(kept))
    capsys.readouterr()
    assert run_cli(evaluate_main, [*common, "--net", str(TINY_NET)]) == 0
    report = json.loads(out.read_text())["scripted"][str(TINY_NET)]
    assert report["episodes"][0]["episode_return"] == 12345.0  # reused, not driven again
    assert not (tmp_path / "eval.json.parts").exists()  # gone once the report is whole
    assert run_cli(evaluate_main, [*common, "--net", str(TINY_NET), "--seed", "7"]) == 0
    again = json.loads(out.read_text())["scripted"][str(TINY_NET)]
    assert again["episodes"][0]["episode_return"] != 12345.0  # other settings: driven anew


def test_an_internal_bug_keeps_its_traceback(capsys):
    """A plain ValueError from inside the library is a bug, not bad input: run_cli lets it
    through (Python prints its traceback), it does not become one line."""
    from urbandrive.metrics import summarize

    def main(argv):
        summarize([])  # a library function called wrongly: ValueError("no episodes ...")
        return 0

    with pytest.raises(ValueError, match="no episodes") as raised:
        run_cli(main, [])
    assert not isinstance(raised.value, UrbandriveError)
    assert capsys.readouterr().err == ""


def test_every_error_class_is_under_the_base_and_keeps_its_builtin_base():
    import urbandrive.errors as errors
    from urbandrive.agents import WorkerDiedError
    from urbandrive.agents.vec import VecWorkerDiedError
    from urbandrive.config import ConfigError
    from urbandrive.netbuild.binaries import NetBuildError
    from urbandrive.sim.network import NetworkError
    from urbandrive.sim.sumo import SimError
    from urbandrive.vae.train import VAEQualityError

    builtin = {ConfigError: ValueError, NetworkError: ValueError, SimError: RuntimeError,
               VAEQualityError: ValueError, NetBuildError: RuntimeError,
               WorkerDiedError: RuntimeError, VecWorkerDiedError: EOFError}
    for cls, base in builtin.items():
        assert issubclass(cls, UrbandriveError) and issubclass(cls, base), cls
    classes = [v for v in vars(errors).values() if isinstance(v, type)
               and issubclass(v, Exception) and v.__module__ == errors.__name__]
    assert set(builtin) - {VecWorkerDiedError} <= set(classes)
    assert all(issubclass(cls, UrbandriveError) for cls in classes)


def test_the_cli_logs_the_librarys_progress_as_plain_lines(capsys):
    import logging

    def main(argv):
        logger = logging.getLogger("urbandrive.study.runner")
        logger.info("start  a_run")
        logger.debug("not shown")
        logger.warning("skip   b_run: not trained yet")
        return 0

    assert run_cli(main, []) == 0
    captured = capsys.readouterr()
    assert captured.out == "start  a_run\n"  # progress on stdout, as print had it
    assert captured.err == "skip   b_run: not trained yet\n"
