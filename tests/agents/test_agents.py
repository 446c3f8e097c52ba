"""train.py agent / evaluate.py on runs: every algo x observation on tiny budgets,
resume after SIGTERM and after kill -9, evaluation, curves, and bad input."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import TINY_NET
from urbandrive.agents.run import CSV_FIELDS, RunDir
from urbandrive.cli import run_cli
from urbandrive.cli.evaluate import main as evaluate_main
from urbandrive.cli.train import main as train_main

ROOT = Path(__file__).resolve().parents[2]
TINY_BUDGET = {
    "sac": ["gradient_steps=4", "learning_starts=16", "buffer_size=500", "batch_size=16"],
    "ddpg": ["gradient_steps=4", "learning_starts=16", "buffer_size=500", "batch_size=16"],
    "ppo": ["n_steps=32", "batch_size=16", "n_epochs=1"],
}


def _train(tmp_path, algo, obs, checkpoint, *extra):
    out = tmp_path / f"{algo}_{obs}"
    args = ["agent", "--algo", algo, "--obs", obs, "--net", str(TINY_NET), "--steps", "64",
            "--out", str(out), "--hyperparams", *TINY_BUDGET[algo], *extra]
    if obs == "latent":
        args += ["--vae", str(checkpoint)]
    assert train_main(args) == 0
    return out


@pytest.mark.parametrize("algo", ["sac", "ppo", "ddpg"])
@pytest.mark.parametrize("obs", ["latent", "camera"])
def test_smoke_every_algo_and_observation(tmp_path, checkpoint, algo, obs):
    out = _train(tmp_path, algo, obs, checkpoint)
    run = RunDir(out)
    for name in ("config.yml", "command.txt", "versions.json", "final.zip", "state.json"):
        assert (out / name).is_file(), name
    # the command that made the run, runnable again as it stands (train.py's default
    # command is the pipeline, so "agent" is part of it)
    assert (out / "command.txt").read_text().startswith("python train.py agent --")
    assert run.state()["timesteps"] >= 64 and run.state()["finished"]
    config = run.load_config()
    assert config["algo"] == algo and config["obs"] == obs
    assert (out / "tb").is_dir()
    if algo != "ppo":
        assert run.state()["replay_buffer"] and (out / run.state()["replay_buffer"]).is_file()
    for row in run.episodes():
        assert set(row) == set(CSV_FIELDS)
    from urbandrive.agents.evaluation import evaluate_run

    records = evaluate_run(out, None, 1, 0)  # loads without unpickling any field
    assert len(records) == 1
    _assert_fast_policy_is_predict(run)


def _assert_fast_policy_is_predict(run: RunDir) -> None:
    """The evaluation's policy gives model.predict's deterministic actions exactly."""
    import numpy as np

    from urbandrive.agents.evaluation import deterministic_policy, load_agent
    from urbandrive.envs.town_pool import make_lane_follow

    env = make_lane_follow(run.load_config()["env"])
    try:
        model, _ = load_agent(run, env)
        act = deterministic_policy(model)
        obs, _ = env.reset(seed=0)
        for _ in range(10):
            action = act(obs)
            assert np.array_equal(action, model.predict(obs, deterministic=True)[0])
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                obs, _ = env.reset()
    finally:
        env.close()


def test_a_model_zip_with_an_unknown_pickle_is_refused_unless_trusted(tmp_path, checkpoint,
                                                                      capsys):
    import zipfile

    out = _train(tmp_path, "ppo", "latent", checkpoint)
    model = RunDir(out).model_path()
    with zipfile.ZipFile(model) as archive:
        files = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(files["data"])
    data["payload"] = {":type:": "<class 'object'>", ":serialized:": "gAROLg=="}  # pickle
    files["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(model, "w") as archive:
        for name, content in files.items():
            archive.writestr(name, content)
    assert run_cli(evaluate_main, [str(out), "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert "pickled fields urbandrive cannot rebuild (payload)" in err
    assert "--trust-pickles" in err
    assert run_cli(evaluate_main, [str(out), "--episodes", "1", "--trust-pickles"]) == 0


def test_pixel_baseline_uses_the_paper_cnn(tmp_path, checkpoint):
    import torch
    from stable_baselines3 import DDPG

    out = _train(tmp_path, "ddpg", "camera", checkpoint)
    model = DDPG.load(out / "final.zip", device="cpu")
    extractor = model.actor.features_extractor
    assert type(extractor).__name__ == "PaperCNN"
    convs = [m for m in extractor.cnn if m.__class__.__name__ == "Conv2d"]
    assert [c.out_channels for c in convs] == [32, 64, 128, 256]
    assert extractor.features_dim == 64
    assert extractor.memory_format is torch.channels_last


def test_paper_cnn_channels_last_matches_the_default_layout():
    """Channels-last frames give what NCHW frames do through the same weights, and the
    convolutions run in that layout."""
    import torch
    from gymnasium import spaces

    from urbandrive.agents.features import PaperCNN

    torch.manual_seed(0)
    space = spaces.Box(0.0, 1.0, (3, 64, 64))
    extractor = PaperCNN(space)
    reference = PaperCNN(space, channels_last=False)
    reference.load_state_dict(extractor.state_dict())
    frames = torch.rand(5, 3, 64, 64)
    assert torch.allclose(extractor(frames), reference(frames), atol=1e-5)
    with torch.no_grad():
        first = extractor.cnn[0](frames.contiguous(memory_format=torch.channels_last))
    assert first.is_contiguous(memory_format=torch.channels_last)


def _start(args):
    return subprocess.Popen([sys.executable, "train.py", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_checkpoint(run: RunDir, proc, timeout=120):
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if run.state() is not None:
            return
        time.sleep(0.2)
    raise AssertionError(f"no checkpoint appeared: {proc.communicate()[1][-2000:]}")


@pytest.mark.parametrize("stop", [pytest.param(signal.SIGTERM, marks=pytest.mark.slow),
                                  signal.SIGKILL])  # SIGTERM: slow, the gentler case
def test_interrupted_run_resumes_to_its_budget(tmp_path, checkpoint, stop):
    out = tmp_path / "run"
    args = ["agent", "--algo", "sac", "--obs", "latent", "--vae", str(checkpoint), "--net",
            str(TINY_NET), "--episodes", "12", "--checkpoint-every", "2", "--out", str(out),
            "--hyperparams", *TINY_BUDGET["sac"], "--config", str(_short_episodes(tmp_path))]
    run = RunDir(out)
    proc = _start(args)
    _wait_for_checkpoint(run, proc)
    proc.send_signal(stop)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0
    if stop == signal.SIGTERM:
        assert "checkpoint is written" in err and not run.state()["finished"]
    interrupted_at = run.state()["episodes"]
    assert interrupted_at < 12
    assert train_main(["agent", "--resume", str(out)]) == 0
    rows = run.episodes()
    assert [int(r["episode"]) for r in rows] == list(range(1, 13))
    assert run.state()["finished"] and run.state()["episodes"] == 12
    timesteps = [int(r["timesteps"]) for r in rows]
    assert timesteps == sorted(timesteps)


def test_a_run_stopped_before_its_final_zip_gets_it_on_resume(tmp_path, checkpoint):
    """A signal between the finishing checkpoint and final.zip: resuming writes final.zip
    from that checkpoint, so a study archives a run with its model."""
    out = _train(tmp_path, "sac", "latent", checkpoint, "--checkpoint-every", "1")
    run = RunDir(out)
    expected = (out / run.state()["checkpoint"]).read_bytes()
    (out / "final.zip").unlink()
    assert train_main(["agent", "--resume", str(out)]) == 0
    assert (out / "final.zip").read_bytes() == expected


def _short_episodes(tmp_path):
    path = tmp_path / "short.yml"
    path.write_text("termination: {max_episode_steps: 40}\n")
    return path


def test_evaluate_a_saved_run_and_plot_curves(tmp_path, checkpoint):
    out = _train(tmp_path, "sac", "latent", checkpoint, "--checkpoint-every", "1")
    report = tmp_path / "eval.json"
    video = tmp_path / "drive.mp4"
    assert evaluate_main([str(out), "--episodes", "2", "--out", str(report),
                          "--video", str(video)]) == 0
    summary = json.loads(report.read_text())[str(out)][str(TINY_NET)]["summary"]
    assert summary["episodes"] == 2 and 0.0 <= summary["success_rate"] <= 1.0
    assert video.stat().st_size > 1000
    png = tmp_path / "curves.png"
    assert evaluate_main(["curves", str(out), "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_batch_matrix_of_runs_and_nets(tmp_path, checkpoint):
    out = _train(tmp_path, "ppo", "latent", checkpoint)
    matrix = tmp_path / "matrix.csv"
    assert evaluate_main([str(out), "--net", str(TINY_NET), "--net", "grid", "--episodes", "1",
                          "--csv", str(matrix), "--jobs", "2"]) == 0
    lines = matrix.read_text().splitlines()
    assert lines[0].startswith("run,net,episodes,success_rate") and len(lines) == 3


def test_help_of_every_subcommand(capsys):
    """``--help`` of both scripts as a user runs them, then of every subcommand in this
    process (the same parsers, without a fresh interpreter's start-up for each)."""
    for script in ("train.py", "evaluate.py"):
        result = subprocess.run([sys.executable, script, "--help"], cwd=ROOT,
                                capture_output=True, text=True, timeout=120)
        assert result.returncode == 0 and "usage:" in result.stdout
    for main, commands in ((train_main, [["pipeline"], ["collect"], ["vae"], ["agent"],
                                         ["study"], ["tune"]]),
                           (evaluate_main, [["curves"]])):
        for command in commands:
            with pytest.raises(SystemExit) as exit_:
                main([*command, "--help"])
            assert exit_.value.code == 0 and "usage:" in capsys.readouterr().out, command


def _error(capsys, main, args):
    code = run_cli(main, args)
    err = capsys.readouterr().err
    assert code == 2, err
    return err


def test_bad_agent_inputs(tmp_path, capsys, checkpoint):
    with pytest.raises(SystemExit) as exit_info:  # argparse rejects an unknown algo
        train_main(["agent", "--algo", "a3c"])
    assert exit_info.value.code == 2
    assert "invalid choice: 'a3c'" in capsys.readouterr().err
    err = _error(capsys, train_main, ["agent", "--obs", "latent", "--vae",
                                      str(tmp_path / "none.pt"), "--out", str(tmp_path / "r")])
    assert "VAE checkpoint not found" in err
    err = _error(capsys, train_main, ["agent", "--obs", "latent", "--out", str(tmp_path / "r")])
    assert "needs --vae" in err
    err = _error(capsys, train_main, ["agent", "--obs", "latent", "--vae", str(checkpoint),
                                      "--net", str(TINY_NET), "--out", str(tmp_path / "r2"),
                                      "--steps", "10", "--config", str(_wide_camera(tmp_path))])
    assert "trained on camera" in err and "differ in width" in err
    empty = tmp_path / "empty_run"
    empty.mkdir()
    assert "not a run directory" in _error(capsys, evaluate_main, [str(empty)])
    err = _error(capsys, train_main, ["agent", "--steps", "10", "--hyperparams", "lr",
                                      "--vae", str(checkpoint), "--out", str(tmp_path / "r3")])
    assert "key=value" in err


def _wide_camera(tmp_path):
    path = tmp_path / "wide.yml"
    path.write_text("observation: {camera: {width: 96}}\n")
    return path


def test_run_without_model(tmp_path, capsys, checkpoint):
    run = RunDir(tmp_path / "fresh")
    run.create({"algo": "sac", "obs": "latent", "env": {"net": "grid"}}, ["train.py"])
    assert "has no model yet" in _error(capsys, evaluate_main, [str(run.path)])


def test_pipeline_end_to_end_on_a_tiny_budget(tmp_path, capsys):
    args = ["pipeline", "--net", str(TINY_NET), "--frames", "400", "--vae-epochs", "1",
            "--episodes", "2", "--eval-episodes", "1", "--data-dir", str(tmp_path / "d"),
            "--model-dir", str(tmp_path / "m"), "--run-dir", str(tmp_path / "r")]
    assert train_main(args) == 0
    out = capsys.readouterr().out
    assert "SAC + VAE" in out and "success rate" in out
    run = RunDir(tmp_path / "r" / "sac_latent_tiny_s0")
    assert (run.path / "eval.json").is_file() and run.state()["episodes"] == 2
    hyper = run.load_config()["hyperparams"]  # the pipeline's SAC (README "Pipeline")
    assert hyper["gradient_steps"] == 300 and hyper["policy_kwargs"]["optimizer_kwargs"] == {
        "fused": True}
    assert train_main(args) == 0  # a second call reuses frames, VAE and the finished run
    assert "reusing frames" in capsys.readouterr().out
    traffic = tmp_path / "traffic.yml"
    traffic.write_text("traffic: {mix: [0, 20]}\nreward: {weights: {collision: -50}}\n")
    assert train_main([*args, "--config", str(traffic)]) == 0  # its own frames, VAE and run
    assert "reusing" not in capsys.readouterr().out
    config = RunDir(tmp_path / "r" / "sac_latent_tiny_traffic_s0").load_config()
    assert config["env"]["traffic"]["mix"] == [0, 20]
    assert config["env"]["observation"]["latent_extras"] == ["speed", "action"]
    assert (tmp_path / "d" / "frames_tiny_traffic.npz").is_file()


def test_hyperparams_are_the_papers_and_overrides_are_literal():
    from urbandrive.agents.factory import load_hyperparams, sb3_kwargs

    sac = load_hyperparams("sac", "latent")
    assert (sac["buffer_size"], sac["gradient_steps"], sac["batch_size"]) == (30000, 600, 64)
    assert sac["learning_rate"] == 3e-4 and sac["train_freq"] == [1, "episode"]
    ddpg = load_hyperparams("ddpg", "camera")
    assert ddpg["action_noise"] == {"type": "ornstein_uhlenbeck", "theta": 0.15, "sigma": 0.2}
    assert (ddpg["buffer_size"], ddpg["gradient_steps"], ddpg["tau"]) == (10000, 300, 0.005)
    ppo = load_hyperparams("ppo", "latent")
    assert (ppo["n_steps"], ppo["batch_size"], ppo["n_epochs"]) == (256, 64, 10)
    assert ppo["learning_rate"] == 3e-3 and ppo["ent_coef"] == 0.0
    custom = load_hyperparams("sac", "latent", ["gamma=0.95", "train_freq=[4, step]",
                                                "policy=__import__('os')"])
    assert custom["gamma"] == 0.95 and custom["policy"] == "__import__('os')"
    kwargs = sb3_kwargs(custom, 2)
    assert kwargs["train_freq"] == (4, "step")
    noise = sb3_kwargs(ddpg, 2)["action_noise"]
    assert type(noise).__name__ == "OrnsteinUhlenbeckActionNoise"


def test_online_vae_ablation_trains_the_runs_own_vae(tmp_path, checkpoint):
    from urbandrive.agents.evaluation import evaluate_run
    from urbandrive.io import file_sha256

    out = tmp_path / "online"
    args = ["agent", "--algo", "sac", "--obs", "latent", "--vae", str(checkpoint), "--net",
            str(TINY_NET), "--episodes", "3", "--out", str(out), "--online-vae", "scratch",
            "--online-vae-steps", "2", "--checkpoint-every", "1", "--hyperparams",
            *TINY_BUDGET["sac"], "--config", str(_short_episodes(tmp_path))]
    before = file_sha256(checkpoint)
    assert train_main(args) == 0
    vae = out / "online_vae.pt"
    config = RunDir(out).load_config()
    assert config["env"]["observation"]["vae"] == str(vae.resolve())
    assert config["online_vae"]["init"] == "scratch" and config["vae_base_sha256"] == before
    assert file_sha256(checkpoint) == before  # the base VAE is never touched
    assert file_sha256(vae) != before  # trained between episodes, and written back
    assert len(evaluate_run(out, None, 1, 0)) == 1  # evaluation uses the run's own VAE
    code = run_cli(train_main, ["agent", "--obs", "camera", "--online-vae", "scratch",
                                "--out", str(tmp_path / "x"), "--net", str(TINY_NET)])
    assert code == 2


def test_episode_log_begun_by_an_older_version_keeps_its_columns(tmp_path):
    """A run resumed after an upgrade (a column gone, another new) appends rows under
    the file's own header, and trimming it to the checkpoint keeps that header."""
    run = RunDir(tmp_path / "old")
    old_fields = [name for name in CSV_FIELDS if name != "road_covered"] + ["retired"]
    run.csv_path.parent.mkdir(parents=True)
    run.csv_path.write_text(",".join(old_fields) + "\n")
    row = {name: i for i, name in enumerate(CSV_FIELDS)}
    run.append_episode(row)
    lines = run.csv_path.read_text().splitlines()
    assert lines[0] == ",".join(old_fields)
    assert lines[1].split(",") == [str(row.get(name, "")) for name in old_fields]
    assert run.episodes()[0]["road_covered"] == ""
    run.append_episode(row)
    run.keep_episodes(1)
    lines = run.csv_path.read_text().splitlines()
    assert lines[0] == ",".join(old_fields) and len(lines) == 2
    assert (run.path / "episodes.discarded.csv").read_text().count("\n") == 1
    fresh = RunDir(tmp_path / "new")
    fresh.path.mkdir()
    fresh.append_episode(row)
    assert fresh.csv_path.read_text().splitlines()[0] == ",".join(CSV_FIELDS)


def test_ddpg_actor_learning_rate_is_its_own(tmp_path, checkpoint):
    """actor_learning_rate sets the actor's optimiser only, and survives save and load."""
    from urbandrive.agents.factory import SplitRateDDPG, build_model, load_hyperparams
    from urbandrive.agents.vec import make_vec_env

    env = make_vec_env({"net": str(TINY_NET), "observation": {
        "type": "latent", "vae": str(checkpoint)}}, 1, 0)
    try:
        params = load_hyperparams("ddpg", "latent", ["actor_learning_rate=0.0001",
                                                     "learning_starts=5", "gradient_steps=2"])
        model = build_model("ddpg", params, env, seed=0)
        assert isinstance(model, SplitRateDDPG)
        model.learn(total_timesteps=30)
        assert [g["lr"] for g in model.actor.optimizer.param_groups] == [1e-4]
        assert [g["lr"] for g in model.critic.optimizer.param_groups] == [1e-3]
        model.save(tmp_path / "m.zip")
        loaded = SplitRateDDPG.load(tmp_path / "m.zip", env=env)
        assert loaded.actor_learning_rate == 1e-4
    finally:
        env.close()


def test_training_stops_at_the_first_competent_snapshot_and_keeps_it(tmp_path, checkpoint):
    """The periodic evaluation runs in its own process; the snapshot that passed is
    final.zip, whatever training did after it. One-second episodes with no distance to
    cover succeed unless they end in an infraction."""
    config = tmp_path / "easy.yml"
    config.write_text("termination: {max_episode_steps: 10}\nsuccess: {min_road_covered: 0}\n")
    out = tmp_path / "competent"
    assert train_main(["agent", "--net", str(TINY_NET), "--vae", str(checkpoint), "--config",
                       str(config), "--stop-at-success", "0.5", "--competence-episodes", "2",
                       "--out", str(out), "--hyperparams", *TINY_BUDGET["sac"]]) == 0
    run = RunDir(out)
    report = json.loads((out / "competence.json").read_text())
    assert report["settings"]["threshold"] == 0.5 and report["evaluations"]
    first = report["evaluations"][0]
    assert first["episodes"] == 2 and first["episode"] == report["settings"]["start_after"]
    passed = [e for e in report["evaluations"] if e["successes"] >= 1]
    assert report["competent_at"] == passed[0]["episode"] == run.state()["competent_at"]
    assert run.state()["finished"] and (out / "final.zip").is_file()
    from stable_baselines3 import SAC

    kept = SAC.load(out / "final.zip", device="cpu")
    assert kept.num_timesteps < run.state()["timesteps"] or \
        run.state()["episodes"] == report["competent_at"]
    _a_worker_whose_trainer_has_gone_ends_cleanly(run.load_config(), out / "final.zip")


def _a_worker_whose_trainer_has_gone_ends_cleanly(run_config, saved):
    """A snapshot still being evaluated when training stopped: the worker's answer
    finds the pipe closed, and it exits without a traceback (exit code 0)."""
    import multiprocessing

    from urbandrive.agents.competence import _worker

    context = multiprocessing.get_context("forkserver")
    conn, child = context.Pipe()
    worker = context.Process(target=_worker, daemon=True, args=(
        child, run_config, {"episodes": 1, "seed": 2000}))
    worker.start()
    child.close()
    conn.send((1, saved.read_bytes()))
    conn.close()
    worker.join(timeout=120)
    assert worker.exitcode == 0


def test_a_fixed_budget_wins_over_the_stop_on_competence(tmp_path, checkpoint, capsys):
    out = tmp_path / "fixed"
    assert train_main(["agent", "--net", str(TINY_NET), "--vae", str(checkpoint),
                       "--episodes", "1", "--stop-at-success", "0.9", "--out", str(out),
                       "--hyperparams", *TINY_BUDGET["sac"]]) == 0
    assert "a fixed budget, no stop on competence" in capsys.readouterr().out
    assert "competence" not in RunDir(out).load_config()


def test_the_optional_sbx_backend_trains_and_needs_trust_to_evaluate(tmp_path, checkpoint,
                                                                     capsys):
    pytest.importorskip("sbx")
    out = _train(tmp_path, "sac", "latent", checkpoint, "--backend", "sbx")
    assert RunDir(out).load_config()["backend"] == "sbx"
    assert "--trust-pickles" in _error(capsys, evaluate_main, [str(out), "--episodes", "1"])
    assert evaluate_main([str(out), "--episodes", "1", "--trust-pickles"]) == 0


def test_demonstrations_fill_the_replay_buffer_before_learning(tmp_path, checkpoint, capsys):
    """The scripted driver's steps are in the buffer, stored as SB3 stores its own (scaled
    actions, rewards, ends), and are not training episodes; a bad combination is refused."""
    from urbandrive.agents.demos import fill_with_demonstrations
    from urbandrive.agents.factory import build_model, load_hyperparams
    from urbandrive.agents.vec import make_vec_env

    env = make_vec_env({"net": str(TINY_NET), "observation": {
        "type": "latent", "vae": str(checkpoint), "latent_extras": ["speed", "action"]}}, 1, 0)
    try:
        model = build_model("sac", load_hyperparams("sac", "latent", TINY_BUDGET["sac"]),
                            env, seed=0)
        report = fill_with_demonstrations(model, env.envs[0].unwrapped, 120, seed=0)
        buffer = model.replay_buffer
        assert buffer.size() == 120 and report["steps"] == 120
        actions = buffer.actions[:120, 0]
        assert (abs(actions) <= 1).all() and actions[:, 1].mean() > 0  # it drives forward
        assert buffer.rewards[:120].sum() > 0  # progress along the lane pays
        # the extras are the driver's own: the last action rides in the next observation
        assert abs(buffer.next_observations[5, 0, -2:] - actions[5]).max() < 1e-5
    finally:
        env.close()
    out = _train(tmp_path, "sac", "latent", checkpoint, "--demonstrations", "50")
    assert json.loads((out / "demonstrations.json").read_text())["steps"] == 50
    assert RunDir(out).load_config()["demonstrations"] == {"steps": 50}
    code = run_cli(train_main, ["agent", "--algo", "ppo", "--net", str(TINY_NET), "--steps",
                                "64", "--vae", str(checkpoint), "--demonstrations", "50",
                                "--out", str(tmp_path / "ppo")])
    assert code == 2 and "off-policy" in capsys.readouterr().err
