"""``python train.py [COMMAND] [options]`` (also ``urbandrive train``): train urbandrive
models. With no command, the pipeline: the main job on one town."""

from __future__ import annotations

import argparse
import json
import os
import queue
import shutil
import sys
import time
from dataclasses import fields, replace
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from urbandrive.agents.factory import BACKENDS
from urbandrive.agents.run import RunDir
from urbandrive.agents.train import agent_config, train_agent, with_online_vae
from urbandrive.agents.vec import VECTORIZERS, worker_process_setup
from urbandrive.cli import (
    Parser,
    Subcommand,
    any_int,
    dispatch,
    non_negative_float,
    non_negative_int,
    open_fraction,
    positive_float,
    positive_int,
    run_cli,
    traffic_arg,
    unit_fraction,
)
from urbandrive.config import (
    LATENT_EXTRAS,
    load_yaml_config,
    make_config,
    overlay,
    parse_key_values,
    traffic_section,
)
from urbandrive.drivers import DriverOptions
from urbandrive.errors import ConfigError
from urbandrive.io import atomic_write_text
from urbandrive.metrics import format_summary, summarize
from urbandrive.vae.data import (
    COLLECT_DRIVER,
    collect_frames,
    driver_options,
    load_datasets,
    load_labels,
    load_traffic_masks,
    save_frames,
)
from urbandrive.vae.train import VAETrainConfig, save_outputs, train_vae


def _parser(command: str, help_text: str) -> argparse.ArgumentParser:
    return Parser(prog=f"train.py {command}", description=help_text)


def pipeline_parser() -> argparse.ArgumentParser:
    parser = _parser("pipeline", COMMANDS["pipeline"].help)
    parser.add_argument("--net", default="grid", help="bundled town name or net path")
    parser.add_argument("--frames", type=positive_int, default=10000)
    parser.add_argument("--seed", type=any_int, default=0)
    parser.add_argument("--data-dir", default="data", help="where frames go")
    parser.add_argument("--model-dir", default="models", help="where the VAE goes")
    parser.add_argument("--vae-stop-recon-r2", type=open_fraction,
                        default=PIPELINE_VAE.stop_recon_r2,
                        help="stop VAE training after the first epoch whose reconstructions"
                             " explain this share of the validation frames' pixel variance"
                             f" (default {PIPELINE_VAE.stop_recon_r2}) ...")
    parser.add_argument("--vae-stop-probe-r2", type=open_fraction,
                        default=PIPELINE_VAE.stop_probe_r2,
                        help="... and whose latent predicts the lateral offset of held-out"
                             " episodes with a linear probe at this R^2 (default"
                             f" {PIPELINE_VAE.stop_probe_r2})")
    parser.add_argument("--vae-lr", type=positive_float, default=PIPELINE_VAE.lr,
                        help=f"VAE learning rate (default {PIPELINE_VAE.lr}; the paper's"
                             " is 1e-4)")
    parser.add_argument("--vae-epochs", type=positive_int, default=PIPELINE_VAE.epochs,
                        help=f"most VAE epochs (default {PIPELINE_VAE.epochs})")
    parser.add_argument("--vae-time-limit", type=positive_float,
                        help="[s] also stop VAE training after the epoch that passes this"
                             " (off by default: a time limit makes the VAE depend on the"
                             " machine's speed)")
    parser.add_argument("--vae-traffic-weight", type=non_negative_float, default=0.0,
                        help="extra loss weight of the pixels other vehicles and signals drew"
                             " (default 0, the paper's plain loss)")
    parser.add_argument("--run-dir", default="runs", help="where the agent's run goes")
    parser.add_argument("--episodes", type=positive_int,
                        help="a fixed SAC training budget in episodes (no stop on"
                             " competence)")
    parser.add_argument("--max-episodes", type=positive_int, default=100,
                        help="the SAC budget when it stops on competence (default 100)")
    _competence_options(parser, default=1.0)
    parser.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE",
                        help="override the SAC settings (urbandrive/hyperparams/sac.yml)")
    _backend_option(parser)
    parser.add_argument("--eval-episodes", type=positive_int, default=20)
    _demonstrations_option(parser)
    parser.add_argument("--config", help="YAML file of env overrides for every step (frames,"
                        " training, evaluation), e.g. traffic; its name joins the frames', VAE's"
                        " and run's names")
    parser.add_argument("--fresh", action="store_true", help="redo every step")
    return parser


def _demonstrations_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--demonstrations", type=non_negative_int, default=0,
                        metavar="STEPS",
                        help="steps of the noisy scripted driver put in the replay buffer"
                             " before learning (SAC, DDPG; default 0, none)")


def _backend_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", choices=BACKENDS, default="sb3",
                        help="sb3: Stable-Baselines3 (PyTorch, the default); sbx: its JAX"
                             " port, optional (pip install 'urbandrive[sbx]'), see"
                             " docs/bench/grad_step.md")


def _competence_options(parser: argparse.ArgumentParser, default: float | None) -> None:
    """The stop on competence (agents/competence.py)."""
    on = f"default {default}" if default else "off by default"
    parser.add_argument("--stop-at-success", type=unit_fraction, default=default,
                        metavar="RATE", help="stop training at the first snapshot (every 5"
                        " episodes, from episode 10) whose periodic evaluation, run in a second"
                        f" process, succeeds at least this often (0-1, {on}; 1.0: every"
                        " episode); the snapshot that passed is the agent kept")
    parser.add_argument("--competence-episodes", type=positive_int, default=10,
                        help="deterministic episodes per periodic evaluation (default 10)")


def collect_parser() -> argparse.ArgumentParser:
    parser = _parser("collect", COMMANDS["collect"].help)
    parser.add_argument("--net", action="append", default=[],
                        help="bundled town name or net path; repeat for several")
    parser.add_argument("--procedural", nargs=2, type=any_int, metavar=("FIRST", "LAST"),
                        action="append", default=[],
                        help="also the procedural towns of these seeds (built and cached);"
                             " repeat for several ranges")
    parser.add_argument("--frames", type=positive_int, default=10000)
    parser.add_argument("--seed", type=any_int, default=0)
    parser.add_argument("--out", required=True, help="output .npz path")
    parser.add_argument("--config", help="YAML file of env overrides (e.g. camera size)")
    parser.add_argument("--driver", nargs="+", default=[], metavar="KEY=VALUE",
                        help="collection driver overrides, e.g. steer_noise=0.06"
                             " drift_rate=0.3 (see DriverOptions)")
    return parser


VAE_OPTION_TYPES = {int: positive_int, float: positive_float}


def vae_parser() -> argparse.ArgumentParser:
    parser = _parser("vae", COMMANDS["vae"].help)
    parser.add_argument("--data", nargs="+", required=True, help="frame datasets (.npz)")
    parser.add_argument("--out", required=True, help="checkpoint path (.pt)")
    defaults = VAETrainConfig()
    for field in fields(VAETrainConfig):
        flag = "--" + field.name.replace("_", "-")
        value = getattr(defaults, field.name)
        kind = positive_float if field.name == "time_limit" else type(value)
        if field.name.startswith("stop_") or field.name == "min_recon_r2":
            kind = open_fraction
        if field.name == "seed":
            kind = any_int
        elif field.name == "warmup":
            kind = non_negative_int
        elif field.name == "traffic_weight":
            kind = non_negative_float
        parser.add_argument(flag, type=VAE_OPTION_TYPES.get(kind, kind), default=value,
                            help=f"(default {value})")
    return parser


def agent_parser() -> argparse.ArgumentParser:
    parser = _parser("agent", COMMANDS["agent"].help)
    parser.add_argument("--algo", choices=["sac", "ppo", "ddpg"], default="sac")
    parser.add_argument("--obs", choices=["latent", "camera"], default="latent",
                        help="latent: frozen VAE; camera: the raw-pixel baseline")
    parser.add_argument("--net", default="grid", help="bundled town name or net path")
    parser.add_argument("--procedural", nargs=2, type=any_int, metavar=("FIRST", "LAST"),
                        help="train on the pool of procedural towns of these seeds instead"
                             " of --net (a town drawn at every reset)")
    parser.add_argument("--vae", help="VAE checkpoint (for --obs latent)")
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--episodes", type=non_negative_int,
                        help="training budget in episodes (default 100; 0 with --imitate:"
                             " the imitated agent alone)")
    budget.add_argument("--steps", type=positive_int, help="training budget in env steps")
    parser.add_argument("--seed", type=any_int, default=0)
    parser.add_argument("--n-envs", type=positive_int, default=1,
                        help="envs, one worker process each when more than 1")
    parser.add_argument("--vectorizer", choices=VECTORIZERS, default="shm",
                        help="for --n-envs above 1: shm (workers on shared memory, a latent"
                             " encoded in batches; the default) or subproc (SB3's"
                             " SubprocVecEnv)")
    _competence_options(parser, default=None)
    _backend_option(parser)
    parser.add_argument("--profile", default="sb3",
                        help="hyperparameter profile: sb3 (the paper's values over SB3's"
                             " defaults), sb2 (over the original Stable Baselines' defaults,"
                             " as the paper ran), or a profile file such as a sweep's best.yml")
    parser.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE",
                        help="override urbandrive/hyperparams/<algo>.yml (values parsed as"
                             " YAML, 1e-3 a number)")
    parser.add_argument("--latent-extras", nargs="*", choices=LATENT_EXTRAS, default=[],
                        help="append these to the latent (the paper uses none)")
    parser.add_argument("--config", help="YAML file of env overrides")
    parser.add_argument("--online-vae", choices=["scratch", "pretrained"],
                        help="the paper's ablation: train the run's own copy of --vae between"
                             " episodes on the agent's frames, from new weights (scratch) or"
                             " from --vae's (pretrained)")
    parser.add_argument("--online-vae-steps", type=positive_int, default=50,
                        help="VAE Adam steps after each rollout (default 50)")
    parser.add_argument("--traffic", type=traffic_arg, metavar="N",
                        help="background SUMO vehicles: a number, 'auto' for the town's"
                             " default density, or a level (empty, regular, dense); default 0")
    _demonstrations_option(parser)
    parser.add_argument("--imitate", type=positive_int, metavar="ITERATIONS",
                        help="first learn from the scripted driver by DAgger, this many"
                             " iterations (SAC; urbandrive/agents/imitation.py)")
    parser.add_argument("--imitate-steps", type=positive_int, default=10_000, metavar="STEPS",
                        help="env steps per DAgger iteration (default 10,000)")
    parser.add_argument("--imitate-turns", choices=["random", "prefer_straight"],
                        default="random",
                        help="the expert's junction moves: random (as the env's), or"
                             " straight, else right, else left")
    parser.add_argument("--checkpoint-every", type=positive_int, default=10,
                        help="[episodes]")
    parser.add_argument("--out", help="run directory (default runs/<algo>_<obs>_<net>_s<seed>)")
    parser.add_argument("--resume", metavar="RUN",
                        help="continue a run from its last checkpoint")
    parser.add_argument("--init-from", metavar="AGENT",
                        help="start from a trained agent's weights: a pretrained agent's name"
                             " (e.g. generalist) or a run directory; its algorithm,"
                             " observation, VAE and hyperparameters are taken over (fine-tune"
                             " it on --net)")
    return parser


def study_parser() -> argparse.ArgumentParser:
    parser = _parser("study", COMMANDS["study"].help)
    parser.add_argument("--config", required=True, help="study YAML, e.g. studies/paper.yml")
    parser.add_argument("--jobs", type=positive_int,
                        help="runs at once (default: the study's 'jobs')")
    parser.add_argument("--agents", nargs="+", metavar="AGENT",
                        help="run only these agents of the study (e.g. the fast ones first)")
    parser.add_argument("--seeds", nargs="+", type=any_int, metavar="SEED",
                        help="run only these seeds (two study processes may split the runs"
                             " between them by agent and seed)")
    parser.add_argument("--status", action="store_true",
                        help="print where every run stands and exit (safe while it runs)")
    parser.add_argument("--report", action="store_true",
                        help="only rewrite the report from the archived raw files")
    parser.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                        help="run the study's runs as tasks on a Ray cluster: 'auto', an"
                             " address (host:port), or nothing for a Ray on this machine"
                             " (pip install 'urbandrive[ray]'; see urbandrive/study/"
                             "cluster.py); --jobs then caps the runs in flight")
    parser.add_argument("--reevaluate", action="store_true",
                        help="evaluate archived runs again from their models in the study's"
                             " out folder where their eval.json predates the current"
                             " metrics, then rewrite the report")
    parser.add_argument("--validate", action="store_true",
                        help="evaluate the trained runs on the study's validation_nets and"
                             " choose the arm and run to ship (validation.md; see"
                             " urbandrive/study/validation.py)")
    return parser


def tune_parser() -> argparse.ArgumentParser:
    parser = _parser("tune", COMMANDS["tune"].help)
    parser.add_argument("--config", required=True,
                        help="sweep YAML, e.g. sweeps/ddpg_vae_grid.yml (see"
                             " urbandrive/study/sweep.py)")
    parser.add_argument("--ray", metavar="ADDRESS",
                        help="a Ray cluster whose nodes share the sweep's 'out' path (default:"
                             " a Ray on this machine)")
    return parser


def procedural_nets(seeds: list[int] | None) -> list[str]:
    """The net paths of the procedural towns of seeds ``[first, last]`` (built, cached)."""
    if not seeds:
        return []
    from urbandrive.envs.town_pool import pool_towns
    from urbandrive.netgen import generate_town

    pool_towns({"procedural": {"seeds": list(seeds)}})  # an empty range is named
    return [str(generate_town(seed)) for seed in range(seeds[0], seeds[1] + 1)]


def main(argv: list[str] | None = None) -> int:
    return dispatch("train.py", COMMANDS, argv, default="pipeline", description=__doc__)


def pipeline_main(argv: list[str]) -> int:
    return _pipeline(pipeline_parser().parse_args(argv))


def collect_main(argv: list[str]) -> int:
    args = collect_parser().parse_args(argv)
    nets = list(dict.fromkeys(args.net + [net for seeds in args.procedural
                                          for net in procedural_nets(seeds)]))
    if not nets:
        raise ConfigError("collect needs --net NET (repeatable) or --procedural FIRST LAST")
    return _collect(nets, args.frames, args.seed, Path(args.out),
                    load_yaml_config(args.config) if args.config else None,
                    driver_options(args.driver))


def vae_main(argv: list[str]) -> int:
    args = vae_parser().parse_args(argv)
    config = VAETrainConfig(**{f.name: getattr(args, f.name) for f in fields(VAETrainConfig)})
    return _train_vae(args.data, Path(args.out), config)


def agent_main(argv: list[str]) -> int:
    return _agent(agent_parser().parse_args(argv), argv)


def study_main(argv: list[str]) -> int:
    from urbandrive.study.report import write_report
    from urbandrive.study.runner import Study, format_status
    from urbandrive.study.spec import load_study

    args = study_parser().parse_args(argv)
    if args.report:
        study = load_study(args.config)
        print(write_report(Path(study["results"]), study))
        return 0
    if args.ray is not None and not (args.status or args.reevaluate or args.validate):
        from urbandrive.study.cluster import RayStudy, import_ray

        import_ray()  # one line on how to install it, before anything is written
        return RayStudy(args.config, args.ray or None, args.jobs, args.agents,
                        args.seeds).run()
    runner = Study(args.config, args.jobs, args.agents, args.seeds)
    if args.status:
        print(format_status(runner.status()))
        return 0
    if args.validate:
        return runner.validate()
    return runner.reevaluate() if args.reevaluate else runner.run()


def tune_main(argv: list[str]) -> int:
    from urbandrive.study.sweep import run_sweep

    args = tune_parser().parse_args(argv)
    return run_sweep(args.config, args.ray)


COMMANDS = {
    "pipeline": Subcommand("the main job on one town: frames, VAE, SAC on the latent,"
                           " evaluation (reuses finished steps; --fresh redoes them)",
                           pipeline_main),
    "collect": Subcommand("record front-camera frames with the noisy scripted driver",
                          collect_main),
    "vae": Subcommand("train the VAE offline on collected frames", vae_main),
    "agent": Subcommand("train SAC / PPO / DDPG on the latent or on pixels (resumable)",
                        agent_main),
    "study": Subcommand("run (or resume) a whole study of runs, then report", study_main),
    "tune": Subcommand("a hyperparameter sweep with Ray Tune (Optuna, ASHA), resumable",
                       tune_main),
}


def _agent(args: argparse.Namespace, argv: list[str] | None) -> int:
    if args.resume:
        run = RunDir(args.resume)
        run.load_config()  # a clear error if it is not a run
    else:
        episodes = args.episodes if args.episodes is not None or args.steps else 100
        flags: dict = {}
        if args.traffic is not None:
            flags["traffic"] = traffic_section(args.traffic)
        if args.latent_extras:
            flags["observation"] = {"latent_extras": args.latent_extras}
        overrides = overlay(load_yaml_config(args.config) if args.config else {}, flags,
                            strict=False)
        net = args.net
        if args.procedural:
            if args.net != "grid":
                raise ConfigError("give --net NET or --procedural FIRST LAST, not both")
            net = {"procedural": {"seeds": list(args.procedural)}}
        if args.init_from:
            config = fine_tune_config(args, argv if argv is not None else sys.argv[1:], net,
                                      episodes, overrides)
        else:
            config = agent_config(args.algo, args.obs, net, args.vae, args.seed, episodes,
                                  args.steps, args.n_envs, args.hyperparams, overrides,
                                  args.checkpoint_every, args.profile, args.backend,
                                  args.vectorizer, args.demonstrations,
                                  {"iterations": args.imitate, "steps": args.imitate_steps,
                                   **({"expert_turns": args.imitate_turns}
                                      if args.imitate_turns != "random" else {})}
                                  if args.imitate else None)
        name = Path(args.net).name.split(".")[0] if not args.procedural else \
            "procedural_{}-{}".format(*args.procedural)
        run = RunDir(args.out or f"runs/{config['algo']}_{config['obs']}_{name}_s{args.seed}")
        competence = _competence_settings(args)
        if competence is not None:
            config["competence"] = competence.as_config()
        if args.online_vae:
            config = with_online_vae(config, run, args.online_vae, args.online_vae_steps)
        run.create(config, ["python", "train.py", *(sys.argv[1:] if argv is None else argv)])
    start = time.perf_counter()
    state = train_agent(run)
    print(f"trained {state['episodes']} episodes, {state['timesteps']} steps in"
          f" {time.perf_counter() - start:.0f} s; run directory {run.path}")
    return 0


def fine_tune_config(args: argparse.Namespace, argv: list[str], net, episodes: int | None,
                     overrides: dict) -> dict:
    """A new run's config that starts from ``--init-from``'s agent: its algorithm,
    observation (VAE, extras, camera) and hyperparameters (``--hyperparams`` over them), on
    this run's net and budget. A flag that contradicts the agent is refused by name."""
    from urbandrive.agents.factory import load_hyperparams
    from urbandrive.agents.train import init_from, observation_mismatch
    from urbandrive.pretrained import resolve_source

    source = resolve_source(args.init_from)
    start = RunDir(source)
    src = start.load_config()
    given = {a.split("=")[0] for a in argv}
    for flag, key in (("--algo", "algo"), ("--obs", "obs")):
        if flag in given and getattr(args, key) != src[key]:
            raise ConfigError(f"--init-from {args.init_from}: the agent is {key}"
                              f" {src[key]}, not {getattr(args, key)}; drop {flag}")
    observation = src["env"]["observation"]
    extras = overlay({"observation": {"latent_extras": observation.get("latent_extras", [])}},
                     overrides, strict=False)
    config = agent_config(src["algo"], src["obs"], net, args.vae or observation.get("vae"),
                          args.seed, episodes, args.steps, args.n_envs, [], extras,
                          args.checkpoint_every, src.get("profile", "sb3"),
                          src.get("backend", "sb3"), args.vectorizer)
    mismatch = observation_mismatch(src, config)
    if mismatch:
        raise ConfigError(f"--init-from {args.init_from}: {mismatch}; the agent cannot take"
                          " this observation (drop the override, or train from scratch)")
    load_hyperparams(src["algo"], src["obs"], args.hyperparams)  # bad keys, numbers: named
    config["hyperparams"] = {**src["hyperparams"],
                             **parse_key_values(args.hyperparams, "--hyperparams")}
    config["init_from"] = init_from(args.init_from, start.model_path())
    return config


def _train_vae(data_paths: list[str], out: Path, config: VAETrainConfig) -> int:
    frames, camera, datasets = load_datasets(data_paths)
    labels = np.concatenate([load_labels(path) for path in data_paths]) \
        if config.stop_probe_r2 is not None else None
    start = time.perf_counter()
    masks = np.concatenate([load_traffic_masks(path) for path in data_paths]) \
        if config.traffic_weight else None
    model, history = train_vae(frames, config, labels=labels, traffic_masks=masks)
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
    data, labels, masks, meta = collect_frames(nets, frames, seed, overrides, driver=driver)
    path = save_frames(out, data, labels, meta, masks)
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


# The pipeline's SAC: the paper's settings with 300 gradient steps after every episode
# instead of 600 (the slow seed 0 became competent at episode 20 instead of 100;
# results/bench/pipeline_utd300.md), and, on SB3, PyTorch's fused Adam (the same update in
# fewer ops; a gradient step 1.44x cheaper, docs/bench/grad_step.md)
PIPELINE_SAC = ["gradient_steps=300"]
PIPELINE_SB3 = ["policy_kwargs={optimizer_kwargs: {fused: true}}"]

# The pipeline's VAE: ten times the paper's learning rate, stopped by the probe (not by
# wall time, so a seed gives the same VAE on any machine); see README "Default run".
PIPELINE_VAE = VAETrainConfig(lr=1e-3, warmup=100, epochs=15, stop_recon_r2=0.8,
                              stop_probe_r2=0.8)


def _pipeline(args: argparse.Namespace) -> int:
    """Frames -> VAE -> SAC on the latent -> evaluation, reusing finished steps."""
    start, times = time.perf_counter(), {}
    name = Path(args.net).name.split(".")[0]
    overrides = load_yaml_config(args.config) if args.config else {}
    make_config(overrides)  # a bad key or value now, before anything is written
    if args.config:  # frames, VAE and run of another env are other files
        name = f"{name}_{Path(args.config).name.split('.')[0]}"
    frames = Path(args.data_dir) / f"frames_{name}.npz"
    vae = Path(args.model_dir) / f"vae_{name}.pt"
    run = RunDir(Path(args.run_dir) / f"sac_latent_{name}_s{args.seed}")
    competence = _competence_settings(args)
    if args.fresh or not frames.is_file():
        _collect([args.net], args.frames, args.seed, frames, overrides or None)
    else:
        print(f"reusing frames {frames}")
    times["collect"] = _lap(start)
    if args.fresh or not vae.is_file():
        config = replace(PIPELINE_VAE, seed=args.seed, lr=args.vae_lr, epochs=args.vae_epochs,
                         stop_recon_r2=args.vae_stop_recon_r2,
                         stop_probe_r2=args.vae_stop_probe_r2, time_limit=args.vae_time_limit,
                         traffic_weight=args.vae_traffic_weight)
        _train_vae([str(frames)], vae, config)
    else:
        print(f"reusing VAE {vae}")
    times["vae"] = _lap(start, times)
    if args.fresh and run.path.exists():
        shutil.rmtree(run.path)
    if not (run.path / "config.yml").exists():
        config = agent_config("sac", "latent", args.net, str(vae), args.seed,
                              args.episodes or args.max_episodes, None, 1,
                              (PIPELINE_SB3 if args.backend == "sb3" else []) + PIPELINE_SAC
                              + args.hyperparams,
                              overlay(overrides, PIPELINE_ENV, strict=False), 10,
                              backend=args.backend, demonstrations=args.demonstrations)
        if competence is not None:
            config["competence"] = competence.as_config()
        run.create(config, ["python", "train.py", *sys.argv[1:]])
    state = train_agent(run)
    stopped = f", competent at episode {state['competent_at']} (the agent kept)" \
        if state.get("competent_at") else ""
    print(f"agent: {state['episodes']} episodes, {state['timesteps']} steps{stopped};"
          f" run {run.path}")
    times["agent"] = _lap(start, times)
    summary = summarize(_evaluate_in_parallel(run.path, args.eval_episodes))
    atomic_write_text(run.path / "eval.json", json.dumps(summary, indent=2))
    times["evaluate"] = _lap(start, times)
    print(f"== SAC + VAE on {args.net}, {args.eval_episodes} evaluation episodes\n"
          f"{format_summary(summary)}")
    steps = ", ".join(f"{step} {seconds:.0f} s" for step, seconds in times.items())
    print(f"\nframes {frames}\nVAE {vae}\nrun {run.path} (eval.json, episodes.csv, final.zip)"
          f"\ntotal {time.perf_counter() - start:.0f} s ({steps})")
    return 0


def _competence_settings(args: argparse.Namespace):
    """The stop on competence from the options, or None: off, or a fixed ``--episodes``
    budget (which wins, and says so)."""
    from urbandrive.agents.competence import CompetenceSettings

    if args.stop_at_success is None:
        return None
    if args.episodes is not None:
        print(f"--episodes {args.episodes}: a fixed budget, no stop on competence")
        return None
    settings = CompetenceSettings(threshold=args.stop_at_success,
                                  episodes=args.competence_episodes)
    settings.check()
    return settings


def _lap(start: float, times: dict[str, float] | None = None) -> float:
    """[s] since ``start`` less the steps already timed."""
    return time.perf_counter() - start - sum((times or {}).values())


def _evaluate_in_parallel(run: Path, episodes: int, seed: int = 1000) -> list:
    """Evaluation episodes seed..seed+episodes-1, split over two processes (one
    simulation each) when the machine has two cores; the records in episode order. The
    pipeline's own run, just written: its files are trusted."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import Manager, get_context

    from urbandrive.agents.evaluation import evaluate_run

    jobs = min(2, os.cpu_count() or 1, episodes)
    with tqdm(total=episodes, desc="evaluate", unit="ep", dynamic_ncols=True) as bar:
        if jobs == 1:
            return evaluate_run(run, None, episodes, seed, trust=True,
                                on_episode=lambda _record: bar.update(1))
        first = (episodes + 1) // 2
        context = get_context("forkserver")
        with Manager() as manager, ProcessPoolExecutor(jobs, mp_context=context) as pool:
            done = manager.Queue()
            halves = [pool.submit(_evaluate_part, run, count, start, done) for count, start
                      in ((first, seed), (episodes - first, seed + first))]
            received = 0
            while received < episodes:
                try:
                    received += done.get(timeout=0.5)
                    bar.update(1)
                except queue.Empty:
                    if all(half.done() for half in halves):
                        break  # a part failed: its error is raised below
            return [record for half in halves for record in half.result()]


def _evaluate_part(run: Path, episodes: int, seed: int, done) -> list:
    """One process's share of the evaluation; puts 1 on ``done`` per episode."""
    from urbandrive.agents.evaluation import evaluate_run

    worker_process_setup()
    return evaluate_run(run, None, episodes, seed, trust=True,
                        on_episode=lambda _record: done.put(1))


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
