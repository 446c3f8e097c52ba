"""Throughput: env steps/s per observation type and town, with a cost breakdown, and the
camera, scale, encoder and agent tables (``urbandrive bench``, :mod:`urbandrive.cli.bench`).

Single process (torch may use both cores for the latent encoder). Actions come from
the noise-free scripted driver, whose own cost is excluded; only ``env.step`` is
timed. The breakdown times the three parts of a step: SUMO (moveToXY +
simulationStep + read-back), checks (off-road, wrong-way, stuck, collision) and the
observation (render). The rest is the env's own Python (reward terms, info). This is
a benchmark, not a test: nothing asserts.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from urbandrive.drivers import ScriptedDriver
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.envs.timing import STEP_PARTS

PARTS = STEP_PARTS  # what env.time_parts() measures
CAMERA_SIZES = ((64, 64), (80, 160), (160, 320))  # (height, width) [px]


def timed_steps(env: LaneFollowEnv, driver: ScriptedDriver, steps: int) -> tuple[float, int]:
    """Drive ``steps`` steps with ``driver`` (resetting at each episode's end); returns the
    seconds spent in ``env.step`` and the number of resets."""
    stepping, resets = 0.0, 0
    for _ in range(steps):
        action = driver.act()
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        stepping += time.perf_counter() - start
        if terminated or truncated:
            env.reset()
            driver.reset()
            resets += 1
    return stepping, resets


def bench_one(net: str, observation: str, steps: int, vae: str | None = None,
              traffic: int = 0, camera: tuple[int, int] = (64, 64)) -> dict:
    """Steps/s and per-part microseconds for one (town, observation, traffic) case;
    ``camera`` is (height, width) [px]."""
    env = LaneFollowEnv(net=net, traffic={"vehicles": traffic},
                        observation={"type": observation, "vae": vae,
                                     "camera": {"height": camera[0], "width": camera[1]}})
    try:
        env.reset(seed=0)
        driver = ScriptedDriver(env, np.random.default_rng(0))
        driver.reset()
        for _ in range(50):  # warm-up: raster build, caches
            env.step(driver.act())
        env.reset(seed=1)
        driver.reset()
        seconds = env.time_parts()
        stepping, resets = timed_steps(env, driver, steps)
    finally:
        env.close()
    per_step = {part: seconds[part] / steps * 1e6 for part in PARTS}  # [us]
    total_us = stepping / steps * 1e6
    observe_during_step = per_step["observe"] * steps / (steps + resets)
    return {"net": net, "observation": observation, "traffic": traffic, "steps": steps,
            "camera": f"{camera[0]}x{camera[1]}",
            "steps_per_s": steps / stepping, "step_us": total_us,
            "sumo_us": per_step["sumo"], "checks_us": per_step["checks"],
            "observe_us": observe_during_step,
            "other_us": total_us - per_step["sumo"] - per_step["checks"] - observe_during_step,
            "resets": resets}


def bare_limit(net: str, steps: int, traffic: int, camera: tuple[int, int]) -> float:
    """Steps/s of the least a camera step must do: one SUMO step with the ego moved
    (moveToXY + simulationStep + read-back) and one warpPerspective of the frame's size
    from the town raster."""
    env = LaneFollowEnv(net=net, traffic={"vehicles": traffic},
                        observation={"type": "camera",
                                     "camera": {"height": camera[0], "width": camera[1]}})
    try:
        env.reset(seed=1)
        raster = env.town_raster().image
        elapsed, done = 0.0, 0
        while done < steps:  # a fresh spawn every 200 steps: a parked ego would be
            env.reset()      # teleported by SUMO's jam rule
            ego = env.ego
            homography = env.observation_type.camera.homography(ego.x, ego.y, ego.yaw)
            start = time.perf_counter()
            for _ in range(min(200, steps - done)):
                env.sim.move_ego(ego)
                cv2.warpPerspective(raster, homography, (camera[1], camera[0]),
                                    flags=cv2.INTER_LINEAR)
            elapsed += time.perf_counter() - start
            done += min(200, steps - done)
        return steps / elapsed
    finally:
        env.close()


def large_net(folder: Path, km: int = 3) -> Path:
    """A ``km`` x ``km`` city grid of 200 m blocks (3 km: 16 x 16 junctions, 960 edges),
    made with netgenerate."""
    from urbandrive.nets import sumo_tool

    out = folder / f"city_{km}km.net.xml"
    if not out.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        junctions = int(round(km * 1000 / 200)) + 1
        subprocess.run([sumo_tool("netgenerate"), "--grid", "--grid.number", str(junctions),
                        "--grid.length", "200", "--default.lanenumber", "1",
                        "--default.junctions.radius", "8", "--no-turnarounds", "true",
                        "-o", str(out)], check=True, capture_output=True)
    return out


def camera_rows(nets: list[str], steps: int) -> list[dict]:
    """The camera table: 3 frame sizes x towns x 0 / 50 vehicles, beside the bare limit."""
    rows = []
    for net in nets:
        for camera in CAMERA_SIZES:
            for traffic in (0, 50):
                row = bench_one(net, "camera", steps, None, traffic, camera)
                row["bare_steps_per_s"] = bare_limit(net, steps, traffic, camera)
                row["share_of_bare"] = row["steps_per_s"] / row["bare_steps_per_s"]
                rows.append(row)
                print(f"{Path(net).name:18s} {row['camera']:8s} {traffic:3d}"
                      f" {row['steps_per_s']:7.0f} steps/s, bare {row['bare_steps_per_s']:7.0f}"
                      f" ({row['share_of_bare'] * 100:.0f} %)", flush=True)
    return rows


_SCALE_PROBE = """
import json, sys, time
from pathlib import Path
t0 = time.perf_counter()
from urbandrive.render import cache
from urbandrive.sim.network import load_network
network = load_network(sys.argv[1])
t1 = time.perf_counter()
raster = cache.town_raster(network, 6.0)
t2 = time.perf_counter()
from urbandrive.envs.lane_follow import LaneFollowEnv
from urbandrive.envs.timing import STEP_PARTS
env = LaneFollowEnv(net=sys.argv[1], observation="camera", traffic={"vehicles": 50})
env.reset(seed=0)
t3 = time.perf_counter()
for _ in range(1000):
    env.step([0.0, 0.4])
t4 = time.perf_counter()
status = dict(line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines())
print(json.dumps({"net_load_s": t1 - t0, "raster_s": t2 - t1, "env_start_s": t3 - t2,
                  "first_step_s": t3 - t0, "steps_per_s": 1000 / (t4 - t3),
                  "raster_mb": raster.image.nbytes / 1e6, "edges": len(network.edge_lanes),
                  "tiled": type(raster).__name__ == "TiledRaster",
                  "tiles_painted": getattr(raster, "tiles_painted", 0),
                  "window_moves": getattr(raster, "moves", 0),
                  "mapped": hasattr(raster.image, "filename"),
                  "peak_rss_mb": int(status["VmHWM"].split()[0]) / 1024,
                  "end_rss_anon_mb": int(status["RssAnon"].split()[0]) / 1024,
                  "end_rss_file_mb": int(status["RssFile"].split()[0]) / 1024}))
"""


_SUMO_PROBE = """
import json, sys, time
from pathlib import Path
from urbandrive.sim.network import resolve_net_path
from urbandrive.sim.sumo import SumoSim
t0 = time.perf_counter()
sim = SumoSim(resolve_net_path(sys.argv[1]), 0.1)
sim.start(0)
t1 = time.perf_counter()
status = dict(line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines())
print(json.dumps({"start": "SUMO alone (its own start of the net)", "sumo_start_s": t1 - t0,
                  "peak_rss_mb": int(status["VmHWM"].split()[0]) / 1024}))
"""


def sumo_alone(net: Path | str) -> dict:
    """SUMO's own share: a fresh process that only starts SUMO on ``net``."""
    out = subprocess.run([sys.executable, "-c", _SUMO_PROBE, str(net)], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def scale_rows(net: Path | str) -> list[dict]:
    """Fresh processes on ``net`` with an empty raster cache: the first builds and
    caches the raster (or, for a tiled town, the tiles it needs), the second maps it,
    the third too after the cache's files are dropped from the OS's page cache (a cold
    disk, as in a later session); each then runs 1,000 camera steps with 50 vehicles;
    then the same on ``grid`` for reference. Times and peak memory of each."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="urbandrive-scale-") as folder:
        env = {**os.environ, "URBANDRIVE_CACHE_DIR": folder}
        for start in ("first (build)", "second (cached)", "third (cached, cold disk)"):
            if start.startswith("third"):
                drop_from_page_cache(Path(folder))
            out = subprocess.run([sys.executable, "-c", _SCALE_PROBE, str(net)], env=env,
                                 check=True, capture_output=True, text=True).stdout
            rows.append({"start": start, **json.loads(out.strip().splitlines()[-1])})
            print(rows[-1], flush=True)
        out = subprocess.run([sys.executable, "-c", _SCALE_PROBE, "grid"], env=env,
                             check=True, capture_output=True, text=True).stdout
        rows.append({"start": "grid, for reference", **json.loads(out.strip().splitlines()[-1])})
        print(rows[-1], flush=True)
    return rows


def drop_from_page_cache(folder: Path) -> None:
    """Ask the OS to forget the cached pages of every file under ``folder`` (written
    back first), so the next reads come from the disk."""
    os.sync()
    for path in folder.rglob("*"):
        if path.is_file():
            handle = os.open(path, os.O_RDONLY)
            try:
                os.posix_fadvise(handle, 0, 0, os.POSIX_FADV_DONTNEED)
            finally:
                os.close(handle)


def encoder_rows(vae: str, frames: int = 2000, rounds: int = 10) -> list[dict]:
    """Microseconds per single-frame encode: the latent observation's path (native
    convolutions, oneDNN off) against the traced oneDNN module, interleaved in rounds
    so both see the same machine; one torch thread."""
    import torch

    from urbandrive.vae.model import FrozenEncoder, load_vae

    torch.set_num_threads(1)
    model, _ = load_vae(vae)
    encoder = FrozenEncoder(model)
    x = torch.rand(1, 3, model.height, model.width)
    paths = {"single-frame path": encoder.forward_single,
             "traced oneDNN module": encoder.forward_batch}
    seconds = dict.fromkeys(paths, 0.0)
    with torch.inference_mode():
        for forward in paths.values():
            forward(x)  # warm-up
        for _ in range(rounds):
            for name, forward in paths.items():
                start = time.perf_counter()
                for _ in range(frames // rounds):
                    forward(x)
                seconds[name] += time.perf_counter() - start
    rows = [{"encoder": name, "frame": f"{model.height}x{model.width}",
             "us_per_frame": total / frames * 1e6} for name, total in seconds.items()]
    for row in rows:
        print(row, flush=True)
    return rows


AGENTS = (("ddpg", "camera"), ("ddpg", "latent"), ("sac", "latent"), ("ppo", "latent"))


def agent_rows(vae: str | None, repeats: int = 5, block: int = 10) -> list[dict]:
    """Seconds per gradient step of each study agent with the paper's hyperparameters on
    ``grid`` (latent agents see speed and last action, as in studies/paper.yml). The
    replay buffer holds real transitions; off-policy rows time ``model.train`` on it,
    PPO times one update of its 256-step rollout (10 epochs x 4 minibatches). The
    median of ``repeats`` blocks, in wall and CPU seconds; one torch thread."""
    import torch

    from urbandrive.agents.factory import build_model, load_hyperparams
    from urbandrive.agents.vec import make_vec_env

    torch.set_num_threads(1)
    rows = []
    for algo, obs in AGENTS:
        if obs == "latent" and not vae:
            continue
        observation = {"type": obs} if obs == "camera" else \
            {"type": obs, "vae": vae, "latent_extras": ["speed", "action"]}
        vec = make_vec_env({"net": "grid", "observation": observation}, 1, seed=0)
        params = load_hyperparams(algo, obs)
        if algo != "ppo":
            params = {**params, "learning_starts": 10**9, "train_freq": 1}  # collect only
        model = build_model(algo, params, vec, seed=0)
        model.learn(total_timesteps=params.get("n_steps", 1000))
        if algo == "ppo":
            updates = params["n_epochs"] * (params["n_steps"] // params["batch_size"])
            update = model.train
        else:
            updates = block
            update = lambda m=model, b=params["batch_size"]: m.train(block, b)  # noqa: E731
        update()  # warm-up
        wall, cpu = [], []
        for _ in range(repeats):
            w, c = time.perf_counter(), time.process_time()
            update()
            wall.append((time.perf_counter() - w) / updates)
            cpu.append((time.process_time() - c) / updates)
        rows.append({"algo": algo, "obs": obs, "batch_size": params["batch_size"],
                     # a round: after each episode (DDPG, SAC), per 256-step rollout (PPO)
                     "gradient_steps_per_round": params.get("gradient_steps", updates),
                     "s_per_gradient_step": float(np.median(wall)),
                     "cpu_s_per_gradient_step": float(np.median(cpu))})
        print(rows[-1], flush=True)
        vec.close()
    return rows


def cnn_layout_rows(rounds: int = 5, block: int = 10) -> list[dict]:
    """Seconds per gradient step of the pixel DDPG (profiles sb3 and sb2) with the CNN in
    channels-last memory and in PyTorch's default NCHW layout, on the same 1,000 real
    ``grid`` transitions; the four models take turns, ``rounds`` blocks of ``block``
    steps each, and each row is the median block; one torch thread."""
    import torch

    from urbandrive.agents.factory import build_model, load_hyperparams
    from urbandrive.agents.vec import make_vec_env

    torch.set_num_threads(1)
    models, vecs = {}, []
    for profile in ("sb3", "sb2"):
        for channels_last in (True, False):
            vec = make_vec_env({"net": "grid", "observation": {"type": "camera"}}, 1, seed=0)
            params = load_hyperparams("ddpg", "camera", profile=profile)
            params = {**params, "learning_starts": 10**9, "train_freq": 1}  # collect only
            extractor = {"features_dim": 64, "channels_last": channels_last}
            params["policy_kwargs"] = {**params["policy_kwargs"],
                                       "features_extractor_kwargs": extractor}
            model = build_model("ddpg", params, vec, seed=0)
            model.learn(total_timesteps=1000)
            model.train(2, params["batch_size"])  # warm-up
            models[(profile, channels_last)] = (model, params["batch_size"])
            vecs.append(vec)
    seconds: dict[tuple, list[float]] = {key: [] for key in models}
    for _ in range(rounds):
        for key, (model, batch) in models.items():
            start = time.perf_counter()
            model.train(block, batch)
            seconds[key].append((time.perf_counter() - start) / block)
    rows = [{"profile": profile, "layout": "channels-last" if last else "NCHW",
             "s_per_gradient_step": float(np.median(seconds[(profile, last)])),
             "blocks": seconds[(profile, last)]} for profile, last in models]
    for row in rows:
        print(row, flush=True)
    for vec in vecs:
        vec.close()
    return rows


def camera_table(rows: list[dict]) -> str:
    lines = ["| town | camera | vehicles | steps/s | bare limit [steps/s] | share of bare |",
             "|---|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {Path(r['net']).name.split('.')[0]} | {r['camera']} | {r['traffic']} |"
                     f" {r['steps_per_s']:.0f} | {r['bare_steps_per_s']:.0f} |"
                     f" {r['share_of_bare'] * 100:.0f} % |")
    return "\n".join(lines)


def scale_table(rows: list[dict]) -> str:
    """The scale table of docs/camera.md: one line per start, ``grid``'s last."""
    lines = ["| start | net load [s] | raster plan [s] | env start [s] | first step after [s]"
             " | peak RSS [MB] | camera steps/s | x grid's | tiles painted | window moves |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    grid = rows[-1]["steps_per_s"]
    for r in rows:
        if "net_load_s" not in r:
            continue
        lines.append(f"| {r['start']} | {r['net_load_s']:.1f} | {r['raster_s']:.1f} |"
                     f" {r['env_start_s']:.1f} | {r['first_step_s']:.1f} |"
                     f" {r['peak_rss_mb']:,.0f} | {r['steps_per_s']:.0f} |"
                     f" {r['steps_per_s'] / grid:.2f} | {r['tiles_painted']} |"
                     f" {r['window_moves']} |")
    return "\n".join(lines)


def markdown_table(rows: list[dict]) -> str:
    """The README's table: steps/s and the per-step cost breakdown [us]."""
    lines = ["| town | observation | vehicles | steps/s | step [us] | SUMO [us] | checks [us] |"
             " observation [us] | other [us] |", "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['net']} | {r['observation']} | {r.get('traffic', 0)} |"
                     f" {r['steps_per_s']:.0f} |"
                     f" {r['step_us']:.0f} | {r['sumo_us']:.0f} | {r['checks_us']:.0f} |"
                     f" {r['observe_us']:.0f} | {r['other_us']:.0f} |")
    return "\n".join(lines)


def machine_summary() -> dict[str, object]:
    """The machine a result was measured on, and its load when it started."""
    return {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
            "python": sys.version.split()[0], "load_average_1min": os.getloadavg()[0]}


TABLES = {"cameras": camera_table, "scale": scale_table}  # a results file's kind -> its table


def results_table(results: dict) -> str:
    """A results file (``urbandrive bench --out``) as markdown, by its ``kind``."""
    return TABLES.get(results.get("kind"), markdown_table)(results["rows"])
