"""What one SAC gradient step costs on the latent task, and what the alternatives cost.

    python benchmarks/grad_step_bench.py --out results/bench/grad_step.json \\
        --sbx-python /tmp/sbxenv/bin/python

The models are built on a stub env with the latent task's spaces (a 64-d VAE latent +
speed + last action = 67 float32 values; a 2-d action in [-1, 1]) and the settings of
``urbandrive/hyperparams/sac.yml`` ('latent'); the replay buffer holds ``--fill`` random
transitions. Each row times ``model.train(gradient_steps, batch_size)`` after a warm-up
and reports the median ms per gradient step over ``--repeats`` calls, with the process's
CPU time / wall time and ``os.getloadavg()`` before each timed call.

Rows: SB3 SAC with 256-256 nets at 1 and 2 torch threads, with 128-128 and 64-64 nets,
with fused Adam, and with ``torch.compile`` (in a subprocess with an empty inductor
cache, so its compile time is a cold one). Then a breakdown of SB3's step (the loop of
``SAC.train`` re-implemented with ``perf_counter`` between its pieces) and a
``torch.profiler`` summary. With ``--sbx-python`` (a venv with ``sbx-rl``, the JAX port
by SB3's authors, e.g. ``python3 -m venv /tmp/sbxenv && /tmp/sbxenv/bin/pip install
torch==2.13.0 sbx-rl``) this file runs itself under that interpreter for the SBX rows,
once with XLA's defaults and once with its CPU thread pool limited to one thread.

This file imports only the standard library, numpy and gymnasium at module level, so
that it runs under the SBX interpreter, where urbandrive is not installed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

LATENT_DIM = 64  # VAETrainConfig.latent_dim, the studies' VAE
EXTRAS = ("speed", "action")  # studies/paper.yml latent_extras: 1 + 2 values
OBS_DIM = LATENT_DIM + 1 + 2  # LatentObservation.space()
ACT_DIM = 2  # LaneFollowEnv.action_space: steer, throttle in [-1, 1]
HYPERPARAMS = Path(__file__).resolve().parents[1] / "urbandrive" / "hyperparams" / "sac.yml"
SINGLE_THREAD_XLA = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
SECTIONS = ("sample", "actor_forward", "ent_coef_update", "td_target", "critic_forward_loss",
            "critic_backward", "critic_optimizer", "actor_loss_forward", "actor_backward",
            "actor_optimizer", "polyak")
GROUPS = {"replay_sampling": ("sample",),
          "critic_update": ("td_target", "critic_forward_loss", "critic_backward",
                            "critic_optimizer"),
          "actor_update": ("actor_forward", "actor_loss_forward", "actor_backward",
                           "actor_optimizer"),
          "ent_coef_update": ("ent_coef_update",),
          "target_polyak_update": ("polyak",)}
Spec = dict[str, Any]


# --- shared by both interpreters -------------------------------------------------------

class StubEnv(gym.Env):
    """The latent task's spaces and nothing else: enough to construct a model."""

    observation_space = gym.spaces.Box(-1000.0, 1000.0, (OBS_DIM,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        return np.zeros(OBS_DIM, np.float32), {}

    def step(self, action: np.ndarray):
        return np.zeros(OBS_DIM, np.float32), 0.0, False, False, {}


def algo_kwargs(spec: Spec, net_arch: list[int], **policy_kwargs: Any) -> dict[str, Any]:
    """SAC's constructor arguments from the 'latent' hyperparameters."""
    hp = spec["hyperparams"]
    return {"learning_rate": hp["learning_rate"], "buffer_size": hp["buffer_size"],
            "batch_size": hp["batch_size"], "gamma": hp["gamma"],
            "learning_starts": hp["learning_starts"], "train_freq": tuple(hp["train_freq"]),
            "gradient_steps": hp["gradient_steps"], "device": "cpu", "seed": 0,
            "policy_kwargs": {"net_arch": net_arch, **policy_kwargs}}


def prepare(model: Any, fill: int) -> Any:
    """Give ``model`` a silent logger and ``fill`` random transitions."""
    from stable_baselines3.common.logger import configure

    model.set_logger(configure(None, []))
    rng = np.random.default_rng(0)
    for _ in range(fill):
        model.replay_buffer.add(
            rng.normal(size=(1, OBS_DIM)).astype(np.float32),
            rng.normal(size=(1, OBS_DIM)).astype(np.float32),
            rng.uniform(-1, 1, (1, ACT_DIM)).astype(np.float32),
            rng.normal(size=1).astype(np.float32), np.array([rng.random() < 0.01]), [{}])
    return model


def time_call(call: Any, steps: int) -> dict[str, Any]:
    """Time ``call()`` (``steps`` gradient steps): ms per step, CPU/wall, load before."""
    load = [round(x, 2) for x in os.getloadavg()]
    wall, cpu = time.perf_counter(), time.process_time()
    call()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {"ms_per_step": 1000 * wall / steps, "cpu_per_wall": cpu / wall,
            "loadavg_before": load}


def summarize(samples: list[dict[str, Any]], **meta: Any) -> dict[str, Any]:
    """One row: the median of the repeats and every repeat's figures."""
    return {**meta, "ms_per_step": round(statistics.median(s["ms_per_step"] for s in samples), 3),
            "ms_per_step_repeats": [round(s["ms_per_step"], 3) for s in samples],
            "cpu_per_wall_repeats": [round(s["cpu_per_wall"], 2) for s in samples],
            "loadavg_before_repeats": [s["loadavg_before"] for s in samples]}


def versions(names: tuple[str, ...]) -> dict[str, str]:
    found = {"python": platform.python_version()}
    for name in names:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "not installed"
    return found


# --- SBX (runs under the SBX interpreter) ----------------------------------------------

def sbx_rows(spec: Spec) -> dict[str, Any]:
    """SBX SAC rows, round-robin over ``spec["archs"]``; the first train call compiles."""
    from sbx import SAC

    steps, batch = spec["steps"], spec["hyperparams"]["batch_size"]
    models, first = {}, {}
    for arch in spec["archs"]:
        model = prepare(SAC("MlpPolicy", StubEnv(), **algo_kwargs(spec, arch)), spec["fill"])
        start = time.perf_counter()
        model.train(gradient_steps=steps, batch_size=batch)  # jit: gradient_steps is static
        first[str(arch)] = time.perf_counter() - start
        models[str(arch)] = model
    samples: dict[str, list] = {key: [] for key in models}
    for _ in range(spec["repeats"]):
        for key, model in models.items():
            samples[key].append(time_call(
                lambda m=model: m.train(gradient_steps=steps, batch_size=batch), steps))
    import jax

    rows = [summarize(samples[str(arch)], name=f"sbx_{spec['label']}_{arch[0]}x{len(arch)}",
                      framework="sbx", net_arch=arch, threads=spec["threads"],
                      steps_per_call=steps,
                      xla_flags=os.environ.get("XLA_FLAGS", ""),
                      first_call_s=round(first[str(arch)], 2))
            for arch in spec["archs"]]
    return {"rows": rows, "jax_devices": [str(d) for d in jax.devices()],
            "versions": versions(("sbx-rl", "jax", "jaxlib", "flax", "optax",
                                  "stable_baselines3", "torch", "gymnasium", "numpy"))}


# --- SB3 (runs in the project's venv) --------------------------------------------------

def sb3_model(spec: Spec, net_arch: list[int], **policy_kwargs: Any) -> Any:
    from stable_baselines3 import SAC

    kwargs = algo_kwargs(spec, net_arch, **policy_kwargs)
    return prepare(SAC("MlpPolicy", StubEnv(), **kwargs), spec["fill"])


def sb3_train(model: Any, threads: int, steps: int, batch: int) -> None:
    import torch

    torch.set_num_threads(threads)
    model.train(gradient_steps=steps, batch_size=batch)


def sb3_rows(spec: Spec) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The plain SB3 rows, round-robin so that a load change hits every row alike; then
    the breakdown on the 256-256 model."""
    steps, batch = spec["steps"], spec["hyperparams"]["batch_size"]
    configs = [("sb3_256x2_t1", [256, 256], 1, {}), ("sb3_256x2_t2", [256, 256], 2, {}),
               ("sb3_128x2_t1", [128, 128], 1, {}), ("sb3_64x2_t1", [64, 64], 1, {}),
               ("sb3_256x2_t1_fused_adam", [256, 256], 1,
                {"optimizer_kwargs": {"fused": True}})]
    # 2 threads next to a busy core can be several times slower: a third of the steps keeps the
    # run short, and ms per step is still comparable
    row_steps = {name: steps // 3 if threads == 2 else steps for name, _, threads, _ in configs}
    models = {}
    for name, arch, threads, extra in configs:
        models[name] = sb3_model(spec, arch, **extra)
        sb3_train(models[name], threads, spec["warmup"], batch)
    samples: dict[str, list] = {name: [] for name in models}
    for _ in range(spec["repeats"]):
        for name, _arch, threads, _extra in configs:
            samples[name].append(time_call(
                lambda m=models[name], t=threads, n=row_steps[name]: sb3_train(m, t, n, batch),
                row_steps[name]))
    rows = [summarize(samples[name], name=name, framework="sb3", net_arch=arch,
                      threads=threads, steps_per_call=row_steps[name],
                      **({"policy_kwargs": extra} if extra else {}))
            for name, arch, threads, extra in configs]
    return rows, breakdown(models["sb3_256x2_t1"], spec)


def timed_step(model: Any, batch: int, totals: dict[str, float]) -> None:
    """One step of SB3 ``SAC.train`` (2.x, auto entropy coefficient, no SDE), its pieces
    timed into ``totals``. Same operations in the same order, ``.item()`` calls included."""
    import torch as th
    import torch.nn.functional as F
    from stable_baselines3.common.utils import polyak_update

    marks = [time.perf_counter()]
    data = model.replay_buffer.sample(batch, env=model._vec_normalize_env)
    marks.append(time.perf_counter())
    actions_pi, log_prob = model.actor.action_log_prob(data.observations)
    log_prob = log_prob.reshape(-1, 1)
    marks.append(time.perf_counter())
    ent_coef = th.exp(model.log_ent_coef.detach())
    ent_loss = -(model.log_ent_coef * (log_prob + model.target_entropy).detach()).mean()
    ent_loss.item()
    ent_coef.item()
    model.ent_coef_optimizer.zero_grad()
    ent_loss.backward()
    model.ent_coef_optimizer.step()
    marks.append(time.perf_counter())
    with th.no_grad():
        next_actions, next_log_prob = model.actor.action_log_prob(data.next_observations)
        next_q = th.cat(model.critic_target(data.next_observations, next_actions), dim=1)
        next_q, _ = th.min(next_q, dim=1, keepdim=True)
        next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
        target_q = data.rewards + (1 - data.dones) * model.gamma * next_q
    marks.append(time.perf_counter())
    current_q = model.critic(data.observations, data.actions)
    critic_loss = 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)
    critic_loss.item()
    marks.append(time.perf_counter())
    model.critic.optimizer.zero_grad()
    critic_loss.backward()
    marks.append(time.perf_counter())
    model.critic.optimizer.step()
    marks.append(time.perf_counter())
    q_pi = th.cat(model.critic(data.observations, actions_pi), dim=1)
    min_q_pi, _ = th.min(q_pi, dim=1, keepdim=True)
    actor_loss = (ent_coef * log_prob - min_q_pi).mean()
    actor_loss.item()
    marks.append(time.perf_counter())
    model.actor.optimizer.zero_grad()
    actor_loss.backward()  # through the critic too: SB3 leaves its grads on
    marks.append(time.perf_counter())
    model.actor.optimizer.step()
    marks.append(time.perf_counter())
    polyak_update(model.critic.parameters(), model.critic_target.parameters(), model.tau)
    polyak_update(model.batch_norm_stats, model.batch_norm_stats_target, 1.0)
    marks.append(time.perf_counter())
    for name, start, end in zip(SECTIONS, marks[:-1], marks[1:], strict=True):
        totals[name] += end - start


def breakdown(model: Any, spec: Spec) -> dict[str, Any]:
    """Per-piece ms per step (median over repeats), each repeat next to a plain
    ``model.train`` of the same length on the same model, and a profiler summary."""
    import torch

    torch.set_num_threads(1)
    steps, batch = spec["steps"], spec["hyperparams"]["batch_size"]
    model.policy.set_training_mode(True)
    per_repeat, reference, loads = [], [], []
    for _ in range(spec["repeats"]):
        reference.append(time_call(lambda: sb3_train(model, 1, steps, batch), steps))
        loads.append([round(x, 2) for x in os.getloadavg()])
        totals = dict.fromkeys(SECTIONS, 0.0)
        for _ in range(steps):
            timed_step(model, batch, totals)
        per_repeat.append({k: 1000 * v / steps for k, v in totals.items()})
    sections = {k: round(statistics.median(r[k] for r in per_repeat), 3) for k in SECTIONS}
    return {"model": "sb3_256x2_t1", "threads": 1,
            "method": "SAC.train's loop body re-implemented with time.perf_counter() between"
                      " its pieces (same ops, same order, .item() calls included); median"
                      " over repeats of the per-piece mean over the repeat's steps",
            "sections_ms_per_step": sections,
            "groups_ms_per_step": {g: round(sum(sections[k] for k in keys), 3)
                                   for g, keys in GROUPS.items()},
            "sum_ms_per_step": round(sum(sections.values()), 3),
            "sum_ms_per_step_repeats": [round(sum(r.values()), 3) for r in per_repeat],
            "reference_train": summarize(reference, name="sb3_256x2_t1 (same model)"),
            "loadavg_before_breakdown_repeats": loads,
            "profiler": profile_summary(model, spec)}


def profile_summary(model: Any, spec: Spec, steps: int = 100, top: int = 12) -> dict:
    """torch.profiler over ``steps`` steps of ``model.train``: the ops with most self
    CPU time, and how much of the (profiled, so slower) wall time is inside any op."""
    from torch.profiler import ProfilerActivity, profile

    batch = spec["hyperparams"]["batch_size"]
    load = [round(x, 2) for x in os.getloadavg()]
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        start = time.perf_counter()
        sb3_train(model, 1, steps, batch)
        wall = time.perf_counter() - start
    events = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    in_ops = sum(e.self_cpu_time_total for e in events) / 1000 / steps  # us -> ms
    return {"steps": steps, "loadavg_before": load,
            "wall_ms_per_step_under_profiler": round(1000 * wall / steps, 3),
            "self_cpu_ms_per_step_in_ops": round(in_ops, 3),
            "top_ops": [{"op": e.key, "calls_per_step": round(e.count / steps, 1),
                         "self_cpu_ms_per_step": round(e.self_cpu_time_total / 1000 / steps, 3)}
                        for e in events[:top]]}


def compile_row(spec: Spec) -> dict[str, Any]:
    """SB3 256-256 at 1 thread with the actor's ``action_log_prob`` and both critics'
    ``forward`` wrapped in ``torch.compile``, next to the same model uncompiled."""
    import torch
    from torch._dynamo.utils import counters

    torch.set_num_threads(1)
    steps, batch = spec["steps"], spec["hyperparams"]["batch_size"]
    eager = sb3_model(spec, [256, 256])
    compiled = sb3_model(spec, [256, 256])
    sb3_train(eager, 1, spec["warmup"], batch)
    compiled.actor.action_log_prob = torch.compile(compiled.actor.action_log_prob)
    compiled.critic.forward = torch.compile(compiled.critic.forward)
    compiled.critic_target.forward = torch.compile(compiled.critic_target.forward)
    start = time.perf_counter()
    sb3_train(compiled, 1, 10, batch)
    compile_s = time.perf_counter() - start
    sb3_train(compiled, 1, spec["warmup"], batch)
    samples: dict[str, list] = {"eager": [], "compiled": []}
    for _ in range(spec["repeats"]):
        for key, model in (("eager", eager), ("compiled", compiled)):
            samples[key].append(time_call(lambda m=model: sb3_train(m, 1, steps, batch), steps))
    return {"compiled": summarize(samples["compiled"], name="sb3_256x2_t1_torch_compile",
                                  framework="sb3", net_arch=[256, 256], threads=1,
                                  steps_per_call=steps, first_10_steps_s=round(compile_s, 1),
                                  compiled="actor.action_log_prob, critic.forward,"
                                           " critic_target.forward (mode default)",
                                  unique_graphs=counters["stats"]["unique_graphs"]),
            "eager_same_process": summarize(samples["eager"], name="sb3_256x2_t1 (same"
                                            " process as the compiled one)")}


def run_child(python: str, kind: str, spec: Spec, env: dict[str, str],
              timeout: float) -> dict[str, Any]:
    """Run this file under ``python`` with ``--child kind``; its last stdout line is the
    result. A failure or a timeout becomes ``{"error": ...}``."""
    command = [python, "-I", str(Path(__file__).resolve()), "--child", kind,
               "--spec", json.dumps(spec)]
    start = time.perf_counter()
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                              env={**os.environ, **env}, check=False)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout:.0f} s"}
    elapsed = round(time.perf_counter() - start, 1)
    lines = done.stdout.strip().splitlines()
    if done.returncode or not lines:
        return {"error": f"exit {done.returncode}: {done.stderr.strip()[-2000:]}",
                "process_s": elapsed}
    return {**json.loads(lines[-1]), "process_s": elapsed}


def sbx_results(python: str, spec: Spec) -> dict[str, Any]:
    """SBX with XLA's default threading, then with its CPU pool limited to one thread."""
    runs = [("default", "xla default", "", [[256, 256], [128, 128], [64, 64]]),
            ("t1", 1, SINGLE_THREAD_XLA, [[256, 256], [64, 64]])]
    results: dict[str, Any] = {"rows": []}
    for label, threads, flags, archs in runs:
        child = {**spec, "label": label, "threads": threads, "archs": archs}
        got = run_child(python, "sbx", child, {"XLA_FLAGS": flags}, timeout=240)
        if "error" in got:
            results.setdefault("errors", {})[label] = got["error"]
            continue
        results["rows"] += got["rows"]
        results["versions"], results["jax_devices"] = got["versions"], got["jax_devices"]
    return results


def load_hyperparams() -> dict[str, Any]:
    import yaml

    latent = yaml.safe_load(HYPERPARAMS.read_text())["latent"]
    keys = ("policy", "learning_rate", "buffer_size", "batch_size", "gamma", "train_freq",
            "gradient_steps", "learning_starts")
    return {k: latent[k] for k in keys}


def machine() -> dict[str, Any]:
    model = next((line.split(":", 1)[1].strip() for line in
                  Path("/proc/cpuinfo").read_text().splitlines()
                  if line.startswith("model name")), platform.processor())
    return {"cpus": os.cpu_count(), "cpu_model": model, "platform": platform.platform()}


def measure(spec: Spec, sbx_python: str | None) -> dict[str, Any]:
    started = time.perf_counter()
    rows, parts = sb3_rows(spec)
    with tempfile.TemporaryDirectory(prefix="inductor_") as cache:
        compiled = run_child(sys.executable, "compile", spec,
                             {"TORCHINDUCTOR_CACHE_DIR": cache}, timeout=300)
    if "compiled" in compiled:
        rows.append(compiled.pop("compiled"))
    sbx = sbx_results(sbx_python, spec) if sbx_python else {"skipped": "no --sbx-python"}
    rows += sbx.pop("rows", [])
    base = next(r["ms_per_step"] for r in rows if r["name"] == "sb3_256x2_t1")
    for row in rows:
        row["speedup_vs_sb3_256x2_t1"] = round(base / row["ms_per_step"], 2)
    return {"command": "python benchmarks/grad_step_bench.py " + " ".join(sys.argv[1:]),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "machine": machine(),
            "versions": versions(("stable_baselines3", "torch", "gymnasium", "numpy")),
            "settings": {**spec, "obs_dim": OBS_DIM, "act_dim": ACT_DIM,
                         "obs": f"{LATENT_DIM}-d latent + {' + '.join(EXTRAS)}"},
            "rows": rows, "breakdown": parts, "torch_compile": compiled, "sbx": sbx,
            "total_s": round(time.perf_counter() - started, 1)}


def child_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--child", choices=("sbx", "compile"), required=True)
    parser.add_argument("--spec", required=True)
    args = parser.parse_args(argv)
    spec = json.loads(args.spec)
    result = sbx_rows(spec) if args.child == "sbx" else compile_row(spec)
    print(json.dumps(result))
    return 0


def main(argv: list[str] | None = None) -> int:
    from urbandrive.cli import Parser, positive_int
    from urbandrive.io import atomic_write_text

    parser = Parser(prog="python benchmarks/grad_step_bench.py", description=__doc__,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", help="write the JSON here")
    parser.add_argument("--sbx-python", help="a Python with sbx-rl, for the SBX rows")
    parser.add_argument("--steps", type=positive_int, default=None,
                        help="gradient steps per timed call (default: sac.yml's 600)")
    parser.add_argument("--repeats", type=positive_int, default=3)
    parser.add_argument("--warmup", type=positive_int, default=100)
    parser.add_argument("--fill", type=positive_int, default=5000,
                        help="random transitions in the replay buffer")
    args = parser.parse_args(argv)
    hyperparams = load_hyperparams()
    spec = {"hyperparams": hyperparams, "steps": args.steps or hyperparams["gradient_steps"],
            "repeats": args.repeats, "warmup": args.warmup, "fill": args.fill}
    result = measure(spec, args.sbx_python)
    for row in result["rows"]:
        print(f"{row['name']:32s} {row['ms_per_step']:8.3f} ms/step"
              f"  x{row['speedup_vs_sb3_256x2_t1']}")
    print(json.dumps(result["breakdown"]["groups_ms_per_step"]))
    if args.out:
        atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    return 0


def entry() -> int:
    if "--child" in sys.argv:
        return child_main(sys.argv[1:])
    from urbandrive.cli import run_cli

    return run_cli(main)


if __name__ == "__main__":
    sys.exit(entry())
