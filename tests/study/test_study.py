"""The study runner end to end on a toy config, and the report against hand-made CSVs."""

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from tests.conftest import TINY_NET
from urbandrive.agents.run import CSV_FIELDS
from urbandrive.config import ConfigError
from urbandrive.metrics import METRICS_VERSION, SAME_WITHOUT_DEAD_ENDS
from urbandrive.study.report import gradient_steps, write_report
from urbandrive.study.runner import Study
from urbandrive.study.spec import expand_towns, load_study, run_config, run_specs
from urbandrive.study.stats import mean_ci

FAST = ["gradient_steps=5", "learning_starts=10", "buffer_size=500"]


def _toy_study(tmp_path, episodes=2):
    config = {
        "out": str(tmp_path / "runs"), "results": str(tmp_path / "results"),
        "frames": 200, "vae_time_limit": 20, "vae_epochs": 1, "episodes": episodes,
        "eval_episodes": 1, "jobs": 2,
        "env": {"termination": {"max_episode_steps": 40},
                "observation": {"latent_extras": ["speed"]}},
        "baseline": "ddpg_pixels",
        "agents": {"ddpg_pixels": {"algo": "ddpg", "obs": "camera", "hyperparams": FAST},
                   "sac_vae": {"algo": "sac", "obs": "latent", "hyperparams": FAST}},
        "runs": [{"towns": [str(TINY_NET)], "agents": ["ddpg_pixels", "sac_vae"],
                  "seeds": [0]}],
    }
    path = tmp_path / "toy.yml"
    path.write_text(yaml.safe_dump(config))
    return path


def _study_process(path):
    return subprocess.Popen([sys.executable, "train.py", "study", "--config", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_toy_study_runs_resumes_and_reports(tmp_path):
    path = _toy_study(tmp_path, episodes=6)
    study = load_study(path)
    names = [spec.name for spec in run_specs(study)]
    assert names[0].startswith("ddpg_pixels")  # the slow pixel run starts first
    process = _study_process(path)
    csvs = [tmp_path / "runs" / name / "episodes.csv" for name in names]
    deadline = time.time() + 240
    while not all(p.is_file() for p in csvs) and time.time() < deadline:
        time.sleep(0.5)
    process.send_signal(signal.SIGTERM)  # interrupt both runs mid-training
    output, _ = process.communicate(timeout=120)
    assert process.returncode == 130, output
    pixels, latent = Study(path).status()  # config order
    assert pixels["status"] == "started" and 0 < pixels["episodes"] < 6  # stopped mid-way
    assert pixels["budget"] == 6 and not (tmp_path / "results" / "raw" / names[0]).exists()
    # the fast latent run is stopped mid-way too, unless the machine let it finish its
    # training (then its evaluation, or the step that marks it trained, is what the
    # signal stopped) or also its evaluation
    assert (latent["status"] == "started" and 0 < latent["episodes"] <= 6) or \
        latent["status"] in ("trained", "archived"), latent
    process = _study_process(path)  # the same command resumes and finishes
    output, _ = process.communicate(timeout=400)
    assert process.returncode == 0, output
    for name in names:
        raw = tmp_path / "results" / "raw" / name
        rows = list(csv.DictReader((raw / "episodes.csv").open()))
        assert [int(r["episode"]) for r in rows] == list(range(1, 7))
        assert (raw / "eval.json").is_file()
    summary = json.loads((tmp_path / "results" / "summary.json").read_text())
    assert {row["agent"] for row in summary["agents"]} == {"ddpg_pixels", "sac_vae"}
    table = (tmp_path / "results" / "table.md").read_text()
    assert table.count("| ddpg_pixels | tiny |") == 3  # training, evaluation, per seed
    assert "| sac_vae | tiny | " in table.split("seeds at 80 % or more |")[1]
    assert "| agent | trained on | tiny |" in table
    assert (tmp_path / "results" / "curves_tiny.png").stat().st_size > 1000
    process = _study_process(path)  # nothing left to do: every run is archived
    output, _ = process.communicate(timeout=120)
    assert process.returncode == 0 and "2 runs archived, 0 to do" in output
    status = subprocess.run([sys.executable, "train.py", "study", "--config", str(path),
                             "--status"], capture_output=True, text=True, timeout=120)
    assert status.returncode == 0 and status.stdout.count(" archived ") == 2
    assert status.stdout.strip().endswith("2 archived, 0 trained, 0 started, 0 to do")
    # a metrics change: the latent run's archived evaluation is stale, so --reevaluate
    # evaluates it again from its model, and only it
    stale = tmp_path / "results" / "raw" / names[1] / "eval.json"
    report = json.loads(stale.read_text())
    for per_net in report.values():
        for result in per_net.values():
            result["summary"]["metrics_version"] = 1
    stale.write_text(json.dumps(report))
    again = subprocess.run([sys.executable, "train.py", "study", "--config", str(path),
                            "--reevaluate"], capture_output=True, text=True, timeout=240)
    assert again.returncode == 0, again.stdout + again.stderr
    assert "1 runs to evaluate again" in again.stdout and f"eval   {names[1]}" in again.stdout
    fresh = json.loads(stale.read_text())
    assert [r["summary"]["metrics_version"] for p in fresh.values() for r in p.values()] \
        == [METRICS_VERSION]


def _write_run(raw, name, algo, obs, returns, distances, wall, train):
    folder = raw / name
    folder.mkdir(parents=True)
    hyper = {"gradient_steps": 10, "learning_starts": 0, "train_freq": [1, "episode"]} \
        if algo != "ppo" else \
        {"n_steps": 100, "n_epochs": 2, "batch_size": 50}
    (folder / "config.yml").write_text(yaml.safe_dump(
        {"algo": algo, "obs": obs, "seed": 0, "n_envs": 1, "hyperparams": hyper,
         "env": {"net": "grid"}}))
    with (folder / "episodes.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, CSV_FIELDS)
        writer.writeheader()
        for i, (ret, dist) in enumerate(zip(returns, distances, strict=True)):
            writer.writerow({"episode": i + 1, "timesteps": 100 * (i + 1), "return": ret,
                             "length": 100, "distance": dist, "mean_speed": 5.0,
                             "reason": "off_road", "lateral_rmse": 0.3, "success": False,
                             "wall_time": wall * (i + 1), "train_time": train * (i + 1)})


def test_report_recomputes_the_table_from_hand_made_csvs(tmp_path):
    study = {"agents": {"pix": {"algo": "ddpg", "obs": "camera"},
                        "sac": {"algo": "sac", "obs": "latent"},
                        "sac_online": {"algo": "sac", "obs": "latent"}},  # its own line
             "runs": [{"towns": ["grid"], "agents": ["pix", "sac"], "seeds": [0, 1]},
                      {"towns": ["grid"], "agents": ["sac_online"], "seeds": [0]}],
             "baseline": "pix"}
    raw = tmp_path / "raw"
    # pix s0 circles: 400 m on the odometer at a return of 30 is no 300 m drive
    _write_run(raw, "pix_grid_s0", "ddpg", "camera", [10, 20, 30], [50, 100, 400], 2.0, 1.0)
    _write_run(raw, "pix_grid_s1", "ddpg", "camera", [30, 310, 50], [50, 310, 150], 2.0, 1.0)
    _write_run(raw, "sac_grid_s0", "sac", "latent", [300, 100, 110], [300, 400, 500], 1.0, 0.5)
    _write_run(raw, "sac_grid_s1", "sac", "latent", [60, 60, 330], [100, 100, 320], 1.0, 0.5)
    _write_run(raw, "sac_online_grid_s0", "sac", "latent", [1, 2, 3], [5, 5, 5], 1.0, 0.5)
    table = write_report(tmp_path, study)
    rows = {r["agent"]: r for r in json.loads((tmp_path / "summary.json").read_text())
            ["agents"]}
    assert rows["pix"]["mean_return"] == pytest.approx(75.0)  # mean of 20 and 130
    assert rows["sac"]["mean_return"] == pytest.approx(160.0)  # mean of 170 and 150
    assert rows["sac"]["multiple_of_baseline"] == pytest.approx(160.0 / 75.0)
    assert rows["sac"]["paper_multiple"] == 4.92
    assert rows["pix"]["first_300m_episode"] == [None, 2]
    assert rows["sac"]["first_300m_episode"] == [1, 3]
    assert rows["pix"]["time_to_300m_s_per_seed"] == [None, 4.0]  # wall time at episode 2
    assert rows["sac"]["time_to_300m_s_per_seed"] == [1.0, 3.0]
    assert rows["pix"]["seconds_per_episode"] == pytest.approx(2.0)
    # 2 trainings of 10 gradient steps (none after the last episode) in 3 s of training
    assert rows["pix"]["seconds_per_gradient_step"] == pytest.approx(3.0 / 20)
    assert rows["pix"]["mean_return_ci95"] == pytest.approx(12.71 * 55.0)  # t * s / sqrt(n)
    assert "| sac | grid | 2 | 160 ± 127 | 2.13 | 4.92 | 1, 3 |" in table
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["curves"] == {"grid": {"pix": 2, "sac": 2, "sac_online": 1}}  # by agent


def test_gradient_steps_of_ppo():
    rows = [{"timesteps": "512", "length": "100"}]
    assert gradient_steps({"n_steps": 256, "n_epochs": 10, "batch_size": 64}, rows, 1) == 80


def test_mean_ci_of_one_value_has_no_interval():
    mean, half = mean_ci([3.0])
    assert mean == 3.0 and half != half


def test_study_config_errors(tmp_path):
    bad = tmp_path / "bad.yml"
    bad.write_text(yaml.safe_dump({"agents": {"a": {"algo": "sac"}}, "runs": [
        {"towns": ["grid"], "agents": ["a"], "seeds": [0]}]}))
    with pytest.raises(ConfigError, match="needs 'algo' and 'obs'"):
        load_study(bad)
    bad.write_text(yaml.safe_dump({"agnets": {}}))
    with pytest.raises(ConfigError, match="Did you mean 'agents'"):
        load_study(bad)
    bad.write_text(yaml.safe_dump({"agents": {"a": {"algo": "sac", "obs": "latent", "env": {
        "observation": {"latent_extra": []}}}}, "runs": [
        {"towns": ["grid"], "agents": ["a"], "seeds": [0]}]}))
    with pytest.raises(ConfigError, match="agent 'a': unknown config key"
                                          " 'observation.latent_extra'"):
        load_study(bad)


def test_an_agents_own_env_goes_over_the_studys(tmp_path, checkpoint):
    """The runner writes each run's full config.yml; an agent's env goes over the study's."""
    config = yaml.safe_load(_toy_study(tmp_path).read_text())
    config["agents"]["sac_scaled"] = {"algo": "sac", "obs": "latent", "env": {
        "observation": {"latent_extras": ["speed_fraction"]}}}
    config["runs"][0]["agents"].append("sac_scaled")
    path = tmp_path / "own_env.yml"
    path.write_text(yaml.safe_dump(config))
    study = load_study(path)
    envs = {spec.agent: run_config(study, spec, checkpoint)["env"]
            for spec in run_specs(study)}
    assert envs["sac_vae"]["termination"] == config["env"]["termination"]
    assert envs["sac_vae"]["observation"]["latent_extras"] == ["speed"]
    assert envs["sac_scaled"]["termination"] == config["env"]["termination"]
    assert envs["sac_scaled"]["observation"]["latent_extras"] == ["speed_fraction"]
    assert envs["sac_scaled"]["observation"]["vae"] == str(Path(checkpoint).resolve())


def test_gradient_steps_follow_train_freq():
    rows = [{"timesteps": str(100 * (i + 1)), "length": "100"} for i in range(10)]
    per_step = {"gradient_steps": 1, "learning_starts": 100, "train_freq": [4, "step"]}
    assert gradient_steps(per_step, rows, 1) == (1000 - 100) // 4
    every_2 = {"gradient_steps": 50, "learning_starts": 0, "train_freq": [2, "episode"]}
    assert gradient_steps(every_2, rows, 1) == 50 * (9 // 2)


def test_runs_with_most_work_left_go_first(tmp_path):
    """Pixel runs weigh more than latent ones; a checkpointed run has less left."""
    config = yaml.safe_load(_toy_study(tmp_path).read_text())
    config["episodes"] = 100
    config["runs"] = [{"towns": [str(TINY_NET)], "agents": ["sac_vae", "ddpg_pixels"],
                       "seeds": [0, 1]}]
    path = tmp_path / "order.yml"
    path.write_text(yaml.safe_dump(config))
    study = Study(path)
    half_done = tmp_path / "runs" / "ddpg_pixels_tiny_s0"
    half_done.mkdir(parents=True)
    (half_done / "state.json").write_text(json.dumps({"episodes": 60}))
    assert [s.name for s in study.pending()] == ["ddpg_pixels_tiny_s1", "ddpg_pixels_tiny_s0",
                                       "sac_vae_tiny_s0", "sac_vae_tiny_s1"]
    subset = Study(path, agents=["ddpg_pixels"], seeds=[0])  # a second process's share
    assert [s.name for s in subset.pending()] == ["ddpg_pixels_tiny_s0"]
    assert [row["run"] for row in subset.status()] == ["ddpg_pixels_tiny_s0"]
    with pytest.raises(ConfigError, match="--seeds: \\[7\\] are not seeds"):
        Study(path, seeds=[7])


def test_a_run_held_by_another_study_process_is_skipped(tmp_path):
    """Two study processes never train one run at once: the run's lock is per process."""
    from urbandrive.study.runner import run_lock

    lock = tmp_path / "locks" / "a.lock"
    holder = subprocess.Popen([sys.executable, "-c",
                               "import sys, time\n"
                               "from pathlib import Path\n"
                               "from urbandrive.study.runner import run_lock\n"
                               f"with run_lock(Path({str(lock)!r})) as held:\n"
                               "    print(held, flush=True)\n"
                               "    time.sleep(30)\n"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "True"
        with run_lock(lock) as held:
            assert not held
    finally:
        holder.kill()
        holder.wait()
    with run_lock(lock) as held:  # released when the holder died
        assert held


@pytest.mark.slow  # a whole study on procedural towns: about 2 min
def test_a_study_trains_on_a_procedural_pool_and_reports_held_out_groups(tmp_path, capsys,
                                                                       checkpoint):
    """procedural_A-B is a pool to train on and a set of towns to evaluate on; the group
    report gives success per group against the number of training towns."""
    config = yaml.safe_load(_toy_study(tmp_path).read_text())
    config.update(agents={"sac_vae": config["agents"]["sac_vae"]}, baseline=None, jobs=1,
                  eval_groups={"procedural": ["procedural_2-3"], "tiny": [str(TINY_NET)]},
                  vae_options={"epochs": 1, "lr": 1e-3},
                  validation_nets=["procedural_4-4"], validation_episodes=1,
                  runs=[{"towns": ["procedural_0-1", str(TINY_NET)], "agents": ["sac_vae"],
                         "seeds": [0]}])
    path = tmp_path / "pool.yml"
    path.write_text(yaml.safe_dump(config))
    study = load_study(path)
    assert study["eval_nets"] == ["procedural_2-3", str(TINY_NET)]
    pool = next(s for s in run_specs(study) if s.town == "procedural_0-1")
    assert run_config(study, pool, checkpoint)["env"]["net"] == \
        {"procedural": {"seeds": [0, 1]}}
    assert Study(path).run() == 0
    logs = tmp_path / "runs" / "logs"
    spec = yaml.safe_load((logs / "vae.yml").read_text())  # the VAE child's settings
    assert spec["options"] == {"epochs": 1, "lr": 1e-3}  # no time limit beside them
    assert "(1 epochs)" in (logs / "vae.log").read_text()
    results = tmp_path / "results"
    matrix = list(csv.DictReader((results / "matrix.csv").open()))
    towns = {(row["run"].split("_")[2], row["town"]) for row in matrix}
    assert towns == {("procedural", "procedural_2"), ("procedural", "procedural_3"),
                     ("procedural", "tiny"), ("tiny", "procedural_2"),
                     ("tiny", "procedural_3"), ("tiny", "tiny")}  # a pool: not its own towns
    groups = json.loads((results / "groups.json").read_text())
    assert [(g["towns"], g["training"]) for g in groups] == [(1, str(TINY_NET)),
                                                             (2, "procedural_0-1")]
    for group in groups:
        assert group["groups"]["procedural"]["towns_evaluated"] == 2
        assert 0.0 <= group["groups"]["all held-out"]["success"] <= 1.0
    assert "| sac_vae | 2 (procedural_0-1) | 1 |" in (results / "groups.md").read_text()
    assert (results / "generalisation.png").stat().st_size > 1000
    assert "matrix.csv" in (results / "table.md").read_text()

    # the scripted driver on the same towns is a reference row (studies/generalist_scripted.sh)
    from urbandrive.cli.evaluate import main as evaluate
    from urbandrive.study.groups import write_group_report

    reference = results / "references" / "scripted" / "eval.json"
    nets = [arg for net in expand_towns(study["eval_nets"]) for arg in ("--net", net)]
    assert evaluate(["--driver", "scripted", *nets, "--episodes", "1", "--out",
                     str(reference)]) == 0
    text = write_group_report(results, study)
    scripted = json.loads((results / "groups.json").read_text())[-1]
    assert scripted["training"] == "outside the study" and scripted["towns"] is None
    assert scripted["groups"]["procedural"]["towns_evaluated"] == 2
    worst = scripted["groups"]["all held-out"]["worst_town"]
    assert worst["town"] in {"procedural_2", "procedural_3", "tiny"}
    assert worst["success"] <= scripted["groups"]["all held-out"]["success"]
    assert "| scripted | outside the study | 1 |" in text and "The worst town of each group" in text
    assert {row["run"] for row in csv.DictReader((results / "matrix.csv").open())} >= \
        {"scripted"}

    # choices are made on the validation towns, which the study never evaluates on
    assert "procedural_4" not in {row["town"] for row in matrix}
    assert Study(path).validate() == 0
    validation = json.loads((results / "validation.json").read_text())
    assert validation["chosen_run"] in {s.name for s in run_specs(study)}
    assert {arm["towns"] for arm in validation["arms"]} == {1, 2}
    outside = results / "validation" / "outside" / "scripted" / "s0.json"  # an outside arm
    assert evaluate(["--driver", "scripted", "--net", str(expand_towns(["procedural_4-4"])[0]),
                     "--episodes", "1", "--out", str(outside)]) == 0
    from urbandrive.study.validation import write_validation_report

    validation = write_validation_report(results, study)
    assert [(a["agent"], a["training"], a["runs"]) for a in validation["arms"]][-1] == \
        ("scripted", "outside the study", ["s0"])
    assert validation["chosen_run_dir"] in {"scripted"} | {
        f"{study['out']}/{s.name}" for s in run_specs(study)}
    assert "Chosen arm" in (results / "validation.md").read_text()
    assert Study(path).validate() == 0  # resumed: nothing left to evaluate

    # an archived run whose model left the out folder is named, not called untrained
    spec = run_specs(study)[0]
    (Path(study["out"]) / spec.name / "final.zip").unlink()
    (results / "validation" / f"{spec.name}.json").unlink()
    capsys.readouterr()
    assert Study(path).validate() == 0
    assert f"skip   {spec.name}: archived, but its model is not in" in capsys.readouterr().err


def test_a_validation_town_that_is_also_held_out_is_refused(tmp_path):
    from urbandrive.study.validation import check_validation_nets

    config = yaml.safe_load(_toy_study(tmp_path).read_text())
    config.update(eval_nets=[str(TINY_NET)], validation_nets=[str(TINY_NET)])
    path = tmp_path / "overlap.yml"
    path.write_text(yaml.safe_dump(config))
    with pytest.raises(ValueError, match="also held out"):
        check_validation_nets(load_study(path))
    with pytest.raises(ConfigError, match="also held out"):
        Study(path).validate()


def test_a_bad_procedural_range_in_a_study_is_named(tmp_path):
    config = yaml.safe_load(_toy_study(tmp_path).read_text())
    config["eval_nets"] = ["procedural_5-2"]
    path = tmp_path / "bad_range.yml"
    path.write_text(yaml.safe_dump(config))
    with pytest.raises(ConfigError, match="procedural_5-2"):
        load_study(path)


def test_agents_that_differ_in_profile_stand_side_by_side(tmp_path):
    study = {"agents": {"sac": {"algo": "sac", "obs": "latent"},
                        "sac_sb2": {"algo": "sac", "obs": "latent", "profile": "sb2"}},
             "runs": [{"towns": ["grid"], "agents": ["sac", "sac_sb2"], "seeds": [0]}]}
    raw = tmp_path / "raw"
    _write_run(raw, "sac_grid_s0", "sac", "latent", [300, 100, 110], [300, 400, 500], 1.0, 0.5)
    _write_run(raw, "sac_sb2_grid_s0", "sac", "latent", [1, 2, 3], [5, 5, 5], 1.0, 0.5)
    write_report(tmp_path, study)
    lines = (tmp_path / "profiles.md").read_text().splitlines()
    assert lines[0].startswith("| algorithm | observation | town | sb3: mean return |")
    assert "sb2: mean return" in lines[0]
    assert lines[2].startswith("| sac | latent | grid | 170 | - | 2 | - |")  # no evaluations
    assert len(lines) == 3
    one_profile = {**study, "agents": {"sac": study["agents"]["sac"]},
                   "runs": [{"towns": ["grid"], "agents": ["sac"], "seeds": [0]}]}
    (tmp_path / "profiles.md").unlink()
    write_report(tmp_path, one_profile)
    assert not (tmp_path / "profiles.md").exists()


def _pixel_study(tmp_path, name, **changes):
    config = yaml.safe_load(_toy_study(tmp_path).read_text())
    config.update(out=str(tmp_path / name / "runs"), results=str(tmp_path / name / "results"),
                  agents={"ddpg_pixels": config["agents"]["ddpg_pixels"]},
                  runs=[{"towns": [str(TINY_NET)], "agents": ["ddpg_pixels"], "seeds": [0]}])
    config.update(changes)
    path = tmp_path / f"{name}.yml"
    path.write_text(yaml.safe_dump(config))
    return path


def _archive_by_hand(study_path, run):
    """An archived run of ``study_path`` as the runner leaves one, written by hand (the
    reuse checks read files only): its config.yml without a profile, as archives from
    before profiles have, and an evaluation on its town."""
    study = load_study(study_path)
    spec = next(s for s in run_specs(study) if s.name == run)
    raw = Path(study["results"]) / "raw" / run
    _write_run(raw.parent, run, "ddpg", "camera", [1.0, 2.0], [1.0, 2.0], 1.0, 0.5)
    config = run_config(study, spec, Path(study["out"]) / "vae.pt").to_dict()
    del config["profile"]
    (raw / "config.yml").write_text(yaml.safe_dump(config))
    summary = {"metrics_version": METRICS_VERSION, "episodes": study["eval_episodes"],
               "success_rate": 0.0, "infractions_per_km": {"off_road": 500.0}}
    (raw / "eval.json").write_text(json.dumps(
        {str(raw): {str(TINY_NET): {"summary": summary, "episodes": []}}}))
    (raw / "versions.json").write_text(json.dumps({"urbandrive": "0.1.0"}))
    return raw


def test_a_study_reuses_the_same_run_from_another_studys_archive(tmp_path, capsys):
    from urbandrive.cli import run_cli
    from urbandrive.cli.train import main as train_main

    source = _pixel_study(tmp_path, "source")
    run = "ddpg_pixels_tiny_s0"
    source_raw = _archive_by_hand(source, run)
    reuser = _pixel_study(tmp_path, "reuser", reuse={"ddpg_pixels": str(source)})
    assert run_cli(train_main, ["study", "--config", str(reuser)]) == 0
    assert f"reused {run} from {source}" in capsys.readouterr().out
    raw = tmp_path / "reuser" / "results" / "raw" / run
    assert (raw / "episodes.csv").read_text() == (source_raw / "episodes.csv").read_text()
    assert json.loads((raw / "reused.json").read_text()) == {
        "study": str(source), "raw": str(source_raw), "urbandrive": "0.1.0",
        "metrics_versions": [METRICS_VERSION]}
    assert not (tmp_path / "reuser" / "runs" / run).exists()  # nothing trained here
    (status,) = Study(reuser).status()  # read from the archive
    assert status["status"] == "archived" and status["episodes"] == 2
    table = (tmp_path / "reuser" / "results" / "table.md").read_text()
    assert "Reused, not trained here" in table
    assert f"{run} from {source} (trained with urbandrive 0.1.0)" in table
    summary = json.loads((tmp_path / "reuser" / "results" / "summary.json").read_text())
    assert list(summary["reused"]) == [run]
    # a run that would not be the same is refused by name, and nothing is copied
    agent = yaml.safe_load(reuser.read_text())["agents"]["ddpg_pixels"]
    for name, changes, named in [
            ("other_hyperparams", {"agents": {"ddpg_pixels": {
                **agent, "hyperparams": [*FAST[:-1], "buffer_size=400"]}}},
             "hyperparams.buffer_size"),
            ("other_profile", {"agents": {"ddpg_pixels": {**agent, "profile": "sb2"}}},
             "profile"),
            ("other_episodes", {"episodes": 3}, "budget.episodes"),
            ("other_eval", {"eval_episodes": 2}, "eval_episodes"),
            ("more_towns", {"eval_nets": ["grid"]}, "lacks 1 episodes on grid")]:
        path = _pixel_study(tmp_path, name, reuse={"ddpg_pixels": str(source)}, **changes)
        assert run_cli(train_main, ["study", "--config", str(path)]) == 2, name
        err = capsys.readouterr().err
        assert f"reuse: {run} from {source}" in err and named in err, err
        assert not (tmp_path / name / "results" / "raw" / run).exists()
    # an evaluation with older metrics: refused, unless the entry accepts that version
    # (one that agrees with today's on every town without dead ends would be current)
    old = min(SAME_WITHOUT_DEAD_ENDS) - 1
    evaluation = source_raw / "eval.json"
    evaluation.write_text(evaluation.read_text().replace(
        f'"metrics_version": {METRICS_VERSION}', f'"metrics_version": {old}'))
    stale = _pixel_study(tmp_path, "stale", reuse={"ddpg_pixels": str(source)})
    assert run_cli(train_main, ["study", "--config", str(stale)]) == 2
    assert f"metrics version {old}, not the current" in capsys.readouterr().err
    accepting = _pixel_study(tmp_path, "accepting", reuse={"ddpg_pixels": {
        "study": str(source), "accept_metrics_versions": [old]}})
    assert run_cli(train_main, ["study", "--config", str(accepting)]) == 0
    table = (tmp_path / "accepting" / "results" / "table.md").read_text()
    assert f"evaluated with metrics version {old})" in table
    evaluation.unlink()  # the source run is not archived (yet)
    assert run_cli(train_main, ["study", "--config", str(_pixel_study(
        tmp_path, "unarchived", reuse={"ddpg_pixels": str(source)}))]) == 2
    assert "holds no archived run" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="does not define"):
        load_study(_pixel_study(tmp_path, "bad", reuse={"sac_vae": str(source)}))
    with pytest.raises(ConfigError, match="no study file"):
        load_study(_pixel_study(tmp_path, "bad", reuse={"ddpg_pixels": "nowhere.yml"}))
    with pytest.raises(ConfigError, match="accept_metrics_versions"):
        load_study(_pixel_study(tmp_path, "bad", reuse={"ddpg_pixels": {"from": "x.yml"}}))


def test_a_study_can_use_a_given_vae_and_names_one_that_is_missing(tmp_path, checkpoint):
    """``vae:`` in a study: every latent run uses that checkpoint as it is (no frames, no
    VAE training); a missing one stops the study with the file named."""
    from urbandrive.errors import InputNotFoundError

    config = yaml.safe_load(_toy_study(tmp_path).read_text())
    config["vae"] = str(checkpoint)
    path = tmp_path / "given_vae.yml"
    path.write_text(yaml.safe_dump(config))
    study = Study(path)
    assert study.vae_path() == Path(checkpoint)
    latent = next(s for s in run_specs(load_study(path)) if s.obs == "latent")
    assert run_config(load_study(path), latent, study.vae_path())["env"]["observation"][
        "vae"] == str(Path(checkpoint).resolve())
    config["vae"] = "town"  # a shipped VAE, by name
    path.write_text(yaml.safe_dump(config))
    assert Study(path).vae_path().is_file()
    config["vae"] = str(tmp_path / "nowhere.pt")
    path.write_text(yaml.safe_dump(config))
    with pytest.raises(InputNotFoundError, match="nowhere.pt"):
        Study(path).run()
    assert not (tmp_path / "runs" / "frames.npz").exists()
