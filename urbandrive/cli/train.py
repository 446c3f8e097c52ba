"""``python train.py [COMMAND]``: the urbandrive pipeline.

Commands:
  pipeline (default)  the main job on one town: collect frames, train the VAE, train
                      SAC on the latent for 100 episodes, evaluate it (each step reuses
                      its output if it is already there; --fresh redoes everything)
  collect             record front-camera frames with the noisy scripted driver
  vae                 train the VAE offline on collected frames
  agent               train SAC / PPO / DDPG on the latent or on pixels (resumable)
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from dataclasses import fields
from pathlib import Path

import cv2
import numpy as np

from urbandrive.agents.run import RunDir
from urbandrive.agents.train import agent_config, train_agent, with_online_vae
from urbandrive.cli import run_cli, traffic_arg
from urbandrive.config import LATENT_EXTRAS, load_yaml_config
from urbandrive.drivers import DriverOptions
from urbandrive.io import atomic_write_text
from urbandrive.metrics import format_summary, summarize
from urbandrive.vae.data import (
    COLLECT_DRIVER,
    collect_frames,
    driver_options,
    load_datasets,
    save_frames,
)
from urbandrive.vae.train import VAETrainConfig, save_outputs, train_vae


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="train.py", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command")
    pipeline = commands.add_parser("pipeline", help="the main job on one town (default)")
    pipeline.add_argument("--net", default="grid", help="bundled town name or net path")
    pipeline.add_argument("--frames", type=int, default=10000)
    pipeline.add_argument("--seed", type=int, default=0)
    pipeline.add_argument("--data-dir", default="data", help="where frames go")
    pipeline.add_argument("--model-dir", default="models", help="where the VAE goes")
    pipeline.add_argument("--vae-time-limit", type=float, default=300.0,
                          help="[s] stop VAE training after the epoch that passes this")
    pipeline.add_argument("--run-dir", default="runs", help="where the agent's run goes")
    pipeline.add_argument("--episodes", type=int, default=100, help="SAC training episodes")
    pipeline.add_argument("--eval-episodes", type=int, default=20)
    pipeline.add_argument("--fresh", action="store_true", help="redo every step")
    collect = commands.add_parser("collect", help="record camera frames")
    collect.add_argument("--net", action="append", required=True,
                         help="bundled town name or net path; repeat for several")
    collect.add_argument("--frames", type=int, default=10000)
    collect.add_argument("--seed", type=int, default=0)
    collect.add_argument("--out", required=True, help="output .npz path")
    collect.add_argument("--config", help="YAML file of env overrides (e.g. camera size)")
    collect.add_argument("--driver", nargs="+", default=[], metavar="KEY=VALUE",
                         help="collection driver overrides, e.g. steer_noise=0.06"
                              " drift_rate=0.3 (see DriverOptions)")
    vae = commands.add_parser("vae", help="train the VAE on collected frames")
    vae.add_argument("--data", nargs="+", required=True, help="frame datasets (.npz)")
    vae.add_argument("--out", required=True, help="checkpoint path (.pt)")
    defaults = VAETrainConfig()
    for field in fields(VAETrainConfig):
        flag = "--" + field.name.replace("_", "-")
        kind = float if field.name == "time_limit" else type(getattr(defaults, field.name))
        vae.add_argument(flag, type=kind, default=getattr(defaults, field.name),
                         help=f"(default {getattr(defaults, field.name)})")
    agent = commands.add_parser("agent", help="train an RL agent into a run directory")
    agent.add_argument("--algo", choices=["sac", "ppo", "ddpg"], default="sac")
    agent.add_argument("--obs", choices=["latent", "camera"], default="latent",
                       help="latent: frozen VAE; camera: the raw-pixel baseline")
    agent.add_argument("--net", default="grid", help="bundled town name or net path")
    agent.add_argument("--vae", help="VAE checkpoint (for --obs latent)")
    budget = agent.add_mutually_exclusive_group()
    budget.add_argument("--episodes", type=int, help="training budget in episodes (default 100)")
    budget.add_argument("--steps", type=int, help="training budget in env steps")
    agent.add_argument("--seed", type=int, default=0)
    agent.add_argument("--n-envs", type=int, default=1, help="SubprocVecEnv workers")
    agent.add_argument("--profile", default="sb3",
                       help="hyperparameter profile: sb3 (the paper's values over SB3's"
                            " defaults) or sb2 (over the original Stable Baselines' defaults,"
                            " as the paper ran)")
    agent.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE",
                       help="override urbandrive/hyperparams/<algo>.yml (values parsed as"
                            " YAML, 1e-3 a number)")
    agent.add_argument("--latent-extras", nargs="*", choices=LATENT_EXTRAS, default=[],
                       help="append these to the latent (the paper uses none)")
    agent.add_argument("--config", help="YAML file of env overrides")
    agent.add_argument("--online-vae", choices=["scratch", "pretrained"],
                       help="the paper's ablation: train the run's own copy of --vae between"
                            " episodes on the agent's frames, from new weights (scratch) or"
                            " from --vae's (pretrained)")
    agent.add_argument("--online-vae-steps", type=int, default=50,
                       help="VAE Adam steps after each rollout (default 50)")
    agent.add_argument("--traffic", type=traffic_arg, metavar="N",
                       help="background SUMO vehicles (a number, or 'auto' for the town's"
                            " default density); default 0")
    agent.add_argument("--checkpoint-every", type=int, default=10, help="[episodes]")
    agent.add_argument("--out", help="run directory (default runs/<algo>_<obs>_<net>_s<seed>)")
    agent.add_argument("--resume", metavar="RUN", help="continue a run from its last checkpoint")
    study = commands.add_parser("study", help="run (or resume) a whole study, then report")
    study.add_argument("--config", required=True, help="study YAML, e.g. studies/paper.yml")
    study.add_argument("--jobs", type=int, help="runs at once (default: the study's 'jobs')")
    study.add_argument("--agents", nargs="+", metavar="AGENT",
                       help="run only these agents of the study (e.g. the fast ones first)")
    study.add_argument("--seeds", nargs="+", type=int, metavar="SEED",
                       help="run only these seeds (two study processes may split the runs"
                            " between them by agent and seed)")
    study.add_argument("--status", action="store_true",
                       help="print where every run stands and exit (safe while it runs)")
    study.add_argument("--report", action="store_true",
                       help="only rewrite the report from the archived raw files")
    study.add_argument("--reevaluate", action="store_true",
                       help="evaluate archived runs again from their models in the study's"
                            " out folder where their eval.json predates the current"
                            " metrics, then rewrite the report")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command in (None, "pipeline"):
        if args.command is None:
            args = build_parser().parse_args(["pipeline", *(argv or [])])
        return _pipeline(args)
    if args.command == "agent":
        return _agent(args, argv)
    if args.command == "study":
        from urbandrive.study.report import write_report
        from urbandrive.study.runner import Study, format_status
        from urbandrive.study.spec import load_study

        if args.report:
            study = load_study(args.config)
            print(write_report(Path(study["results"]), study))
            return 0
        if args.status:
            print(format_status(Study(args.config, args.jobs, args.agents,
                                      args.seeds).status()))
            return 0
        study_runs = Study(args.config, args.jobs, args.agents, args.seeds)
        return study_runs.reevaluate() if args.reevaluate else study_runs.run()
    if args.command == "vae":
        config = VAETrainConfig(**{f.name: getattr(args, f.name) for f in fields(VAETrainConfig)})
        return _train_vae(args.data, Path(args.out), config)
    return _collect(args.net, args.frames, args.seed, Path(args.out),
                    load_yaml_config(args.config) if args.config else None,
                    driver_options(args.driver))


def _agent(args: argparse.Namespace, argv: list[str] | None) -> int:
    if args.resume:
        run = RunDir(args.resume)
        run.load_config()  # a clear error if it is not a run
    else:
        episodes = args.episodes if args.episodes is not None or args.steps else 100
        overrides = load_yaml_config(args.config) if args.config else {}
        if args.traffic is not None:
            overrides["traffic"] = {**overrides.get("traffic", {}), "vehicles": args.traffic}
        if args.latent_extras:
            overrides["observation"] = {**overrides.get("observation", {}),
                                        "latent_extras": args.latent_extras}
        config = agent_config(args.algo, args.obs, args.net, args.vae, args.seed, episodes,
                              args.steps, args.n_envs, args.hyperparams, overrides,
                              args.checkpoint_every, args.profile)
        name = Path(args.net).name.split(".")[0]
        run = RunDir(args.out or f"runs/{args.algo}_{args.obs}_{name}_s{args.seed}")
        if args.online_vae:
            config = with_online_vae(config, run, args.online_vae, args.online_vae_steps)
        run.create(config, ["python", "train.py", *(sys.argv[1:] if argv is None else argv)])
    start = time.perf_counter()
    state = train_agent(run)
    print(f"trained {state['episodes']} episodes, {state['timesteps']} steps in"
          f" {time.perf_counter() - start:.0f} s; run directory {run.path}")
    return 0


def _train_vae(data_paths: list[str], out: Path, config: VAETrainConfig) -> int:
    frames, camera, datasets = load_datasets(data_paths)
    start = time.perf_counter()
    model, history = train_vae(frames, config)
    elapsed = time.perf_counter() - start
    paths = save_outputs(out, model, camera, frames, history, config, datasets)
    best = min(history, key=lambda h: h.val_loss)
    print(f"trained on {len(frames)} frames in {elapsed:.0f} s ({len(history)} epochs);"
          f" best validation MSE {best.val_mse:.5f} at epoch {best.epoch}")
    for name, path in paths.items():
        print(f"  {name:10s} {path}")
    return 0


def _collect(nets: list[str], frames: int, seed: int, out: Path,
             overrides: dict | None = None, driver: DriverOptions = COLLECT_DRIVER) -> int:
    start = time.perf_counter()
    data, labels, meta = collect_frames(nets, frames, seed, overrides, driver=driver)
    path = save_frames(out, data, labels, meta)
    elapsed = time.perf_counter() - start
    preview = path.with_suffix(".preview.png")
    cv2.imwrite(str(preview), cv2.cvtColor(_contact_sheet(data), cv2.COLOR_RGB2BGR))
    print(f"wrote {len(data)} frames {data.shape[1:]} to {path} in {elapsed:.1f} s"
          f" ({len(data) / elapsed:.0f} frames/s); preview {preview}")
    return 0


# The default run gives the agent its speed and last action next to the latent: a single
# frame does not show the speed, and without it SAC drives too fast for v_target and
# crashes (0 % success after 100 episodes on grid; see README "Default run").
PIPELINE_ENV = {"observation": {"latent_extras": ["speed", "action"]}}


def _pipeline(args: argparse.Namespace) -> int:
    """Frames -> VAE -> SAC on the latent -> evaluation, reusing finished steps."""
    start = time.perf_counter()
    name = Path(args.net).name.split(".")[0]
    frames = Path(args.data_dir) / f"frames_{name}.npz"
    vae = Path(args.model_dir) / f"vae_{name}.pt"
    run = RunDir(Path(args.run_dir) / f"sac_latent_{name}_s{args.seed}")
    if args.fresh or not frames.is_file():
        _collect([args.net], args.frames, args.seed, frames)
    else:
        print(f"reusing frames {frames}")
    if args.fresh or not vae.is_file():
        config = VAETrainConfig(seed=args.seed, time_limit=args.vae_time_limit)
        _train_vae([str(frames)], vae, config)
    else:
        print(f"reusing VAE {vae}")
    if args.fresh and run.path.exists():
        shutil.rmtree(run.path)
    if not (run.path / "config.yml").exists():
        run.create(agent_config("sac", "latent", args.net, str(vae), args.seed, args.episodes,
                                None, 1, [], PIPELINE_ENV, 10),
                   ["python", "train.py", *sys.argv[1:]])
    state = train_agent(run)
    print(f"agent: {state['episodes']} episodes, {state['timesteps']} steps; run {run.path}")
    from urbandrive.agents.evaluation import evaluate_run

    summary = summarize(evaluate_run(run.path, None, args.eval_episodes, 1000))
    atomic_write_text(run.path / "eval.json", json.dumps(summary, indent=2))
    print(f"== SAC + VAE on {args.net}, {args.eval_episodes} evaluation episodes\n"
          f"{format_summary(summary)}")
    print(f"\nframes {frames}\nVAE {vae}\nrun {run.path} (eval.json, episodes.csv, final.zip)"
          f"\ntotal {time.perf_counter() - start:.0f} s")
    return 0


def _contact_sheet(frames: np.ndarray, columns: int = 8, rows: int = 4) -> np.ndarray:
    """A grid of evenly spaced frames, each shown at 2x."""
    picks = np.linspace(0, len(frames) - 1, min(columns * rows, len(frames))).astype(int)
    tiles = [cv2.resize(frames[i], None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
             for i in picks]
    tiles += [np.zeros_like(tiles[0])] * (columns * rows - len(tiles))
    return np.concatenate([np.concatenate(tiles[r * columns:(r + 1) * columns], axis=1)
                           for r in range(rows)], axis=0)


if __name__ == "__main__":
    sys.exit(run_cli(main))
