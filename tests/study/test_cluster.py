"""The study on Ray (urbandrive/study/cluster.py): a toy study on a multi-node cluster on
this machine, one node removed while it trains a run, and Ctrl-C of the driver."""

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
from tests.study.test_study import _toy_study as study_toy

ray = pytest.importorskip("ray")
from ray.cluster_utils import Cluster  # noqa: E402

from urbandrive.study.remote import read_snapshot, write_snapshot  # noqa: E402

# about half a second of gradient steps per 40-step episode: time to remove a node mid-run
FAST = ["gradient_steps=100", "learning_starts=10", "buffer_size=500"]
EPISODES = 20


def _toy_study(tmp_path: Path) -> Path:
    """The study tests' toy study, with its latent agent only, checkpointed every episode."""
    config = yaml.safe_load(study_toy(tmp_path, episodes=EPISODES).read_text())
    config.update(checkpoint_every=1, baseline=None,
                  agents={"sac_vae": {"algo": "sac", "obs": "latent", "hyperparams": FAST}},
                  runs=[{"towns": [str(TINY_NET)], "agents": ["sac_vae"], "seeds": [0]}])
    path = tmp_path / "cluster_toy.yml"
    path.write_text(yaml.safe_dump(config))
    return path


def _driver(path: Path, *ray_args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "train.py", "study", "--config", str(path),
                             "--ray", *ray_args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _wait_for_checkpoint(state: Path, episodes: int, driver: subprocess.Popen,
                         timeout: float = 300) -> dict:
    """The driver's copy of the run's state.json once it has ``episodes`` or more."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        assert driver.poll() is None, driver.communicate()[0]
        if state.is_file():
            current = json.loads(state.read_text())
            if current["episodes"] >= episodes:
                return current
        time.sleep(0.2)
    driver.kill()
    raise AssertionError(f"no checkpoint with {episodes} episodes in {timeout} s")


def _archived_episodes(tmp_path: Path) -> list[int]:
    raw = tmp_path / "results" / "raw" / f"sac_vae_{TINY_NET.name.split('.')[0]}_s0"
    assert (raw / "eval.json").is_file()
    return [int(row["episode"]) for row in csv.DictReader((raw / "episodes.csv").open())]


@pytest.mark.slow  # a Ray cluster: about 2 min
def test_a_run_survives_the_loss_of_its_node(tmp_path):
    path = _toy_study(tmp_path)
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0,
                                                            "include_dashboard": False})
    try:
        first = cluster.add_node(num_cpus=1)  # the only node with a CPU: the run goes here
        cluster.wait_for_nodes()
        driver = _driver(path, cluster.address)
        run = tmp_path / "runs" / f"sac_vae_{TINY_NET.name.split('.')[0]}_s0"
        before = _wait_for_checkpoint(run / "state.json", 2, driver)
        assert before["episodes"] < EPISODES
        second = cluster.add_node(num_cpus=1)
        cluster.remove_node(first, allow_graceful=False)  # the node dies mid-run
        output, _ = driver.communicate(timeout=400)
        assert driver.returncode == 0, output
        assert _archived_episodes(tmp_path) == list(range(1, EPISODES + 1))  # each once
        log = (tmp_path / "runs" / "logs" / f"{run.name}.log").read_text()
        assert f"# node {second.node_id}" in log  # finished on the node that replaced it
        assert (run / "final.zip").is_file()  # the model is on the driver's machine
    finally:
        cluster.shutdown()


@pytest.mark.slow  # a Ray cluster: about 2 min
def test_ctrl_c_of_the_driver_checkpoints_and_the_same_command_resumes(tmp_path):
    path = _toy_study(tmp_path)
    run = tmp_path / "runs" / f"sac_vae_{TINY_NET.name.split('.')[0]}_s0"
    driver = _driver(path)  # a Ray of its own on this machine
    _wait_for_checkpoint(run / "state.json", 1, driver)
    driver.send_signal(signal.SIGINT)
    output, _ = driver.communicate(timeout=180)
    assert driver.returncode == 130, output
    stopped = json.loads((run / "state.json").read_text())
    assert 1 <= stopped["episodes"] < EPISODES and not stopped["finished"]
    assert not (tmp_path / "results" / "raw" / run.name).exists()
    again = _driver(path)
    output, _ = again.communicate(timeout=400)
    assert again.returncode == 0, output
    assert _archived_episodes(tmp_path) == list(range(1, EPISODES + 1))


def test_a_snapshot_names_only_complete_checkpoints(tmp_path):
    """read_snapshot takes state.json's checkpoint and nothing older; write_snapshot
    keeps that checkpoint and the newest older one, and drops any newer leftover."""
    source = tmp_path / "source"
    (source / "checkpoints").mkdir(parents=True)
    for stem in ("ep_000001", "ep_000002"):
        (source / "checkpoints" / f"{stem}.zip").write_bytes(stem.encode())
    (source / "checkpoints" / "ep_000002.replay.pkl").write_bytes(b"buffer")
    (source / "episodes.csv").write_text("episode\n1\n2\n")
    (source / "state.json").write_text(json.dumps({"episodes": 2,
                                                   "checkpoint": "checkpoints/ep_000002.zip"}))
    snapshot = read_snapshot(source)
    assert sorted(snapshot) == ["checkpoints/ep_000002.replay.pkl", "checkpoints/ep_000002.zip",
                                "episodes.csv", "state.json"]
    target = tmp_path / "target"
    for episode in (1, 3, 4):  # older stems already there
        (target / "checkpoints").mkdir(parents=True, exist_ok=True)
        (target / "checkpoints" / f"ep_{episode:06d}.zip").write_bytes(b"old")
    write_snapshot(target, snapshot)
    assert sorted(p.name for p in (target / "checkpoints").iterdir()) == \
        ["ep_000001.zip", "ep_000002.replay.pkl", "ep_000002.zip"]
    assert json.loads((target / "state.json").read_text())["episodes"] == 2
    (source / "state.json").write_text(json.dumps({"episodes": 3,
                                                   "checkpoint": "checkpoints/ep_000003.zip"}))
    assert read_snapshot(source) is None  # names a file not written: not a checkpoint yet


@pytest.mark.slow  # a Ray cluster: about 2 min
def test_the_same_toy_study_gives_the_same_results_locally_and_on_ray(tmp_path):
    """2 agents x 2 seeds, the same frames and VAE: every archived episode row (but the
    clock columns) and every evaluation summary are the same under both runners."""
    from benchmarks.ray_overhead import compare  # outside the package, from the repo root

    result = compare(tmp_path, episodes=2, steps=60, net=str(TINY_NET))
    assert len(result["runs"]) == 4
    assert result["identical"], result
    assert result["ray_start_s"] < 10.0


def _free_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _ray(args: list[str], home: Path, **env: str) -> subprocess.CompletedProcess:
    """The ``ray`` command as on another machine: its own HOME (so its own ~/.ray)."""
    import os

    ray_cli = Path(sys.executable).with_name("ray")
    return subprocess.run([str(ray_cli), *args], env={**os.environ, "HOME": str(home), **env},
                          capture_output=True, text=True, timeout=180)


@pytest.mark.slow  # ray start of a head and a worker, and a study on them: about 1.5 min
def test_the_token_steps_of_docs_cluster_start_a_cluster_with_ray_start(tmp_path):
    """docs/cluster.md: the head generates the token, the worker and the driver get a
    copy; a driver without it gets one line naming the fix."""
    head_home, worker_home, driver_home = (tmp_path / n for n in ("head", "worker", "driver"))
    for home in (head_home, worker_home, driver_home):
        home.mkdir()
    port = _free_port()
    address = f"127.0.0.1:{port}"
    refused = _ray(["start", "--head", "--num-cpus", "0", "--port", str(port),
                    "--disable-usage-stats"], head_home)
    assert "no authentication token was found" in refused.stdout + refused.stderr
    assert _ray(["get-auth-token", "--generate"], head_home).returncode == 0
    token = head_home / ".ray" / "auth_token"
    try:
        head = _ray(["start", "--head", "--num-cpus", "0", "--port", str(port),
                     "--disable-usage-stats"], head_home)
        assert head.returncode == 0, head.stdout + head.stderr
        worker = _ray(["start", "--address", address, "--num-cpus", "1",
                       "--disable-usage-stats"], worker_home, RAY_AUTH_TOKEN=token.read_text())
        assert worker.returncode == 0, worker.stdout + worker.stderr
        import os

        study = _toy_study(tmp_path)
        base = {**os.environ, "HOME": str(driver_home)}
        without = subprocess.run([sys.executable, "train.py", "study", "--config", str(study),
                                  "--ray", address], env=base, capture_output=True, text=True,
                                 timeout=180)
        assert without.returncode == 2 and "RAY_AUTH_TOKEN_PATH" in without.stderr
        assert without.stderr.count("\n") == 1, without.stderr
        with_token = subprocess.run([sys.executable, "train.py", "study", "--config",
                                     str(study), "--ray", address],
                                    env={**base, "RAY_AUTH_TOKEN_PATH": str(token)},
                                    capture_output=True, text=True, timeout=600)
        assert with_token.returncode == 0, with_token.stdout + with_token.stderr
        assert _archived_episodes(tmp_path) == list(range(1, EPISODES + 1))
    finally:
        _ray(["stop", "--force"], head_home)
