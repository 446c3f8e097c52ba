"""``python train.py [COMMAND] [options]`` (also ``urbandrive train``): train urbandrive
models. With no command, the pipeline on one town (urbandrive/pipeline.py,
its settings in urbandrive/profiles/pipeline.yml). The parsers only: every command calls
the library."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import fields
from pathlib import Path

from urbandrive.agents.competence import CompetenceSettings
from urbandrive.agents.factory import ALGOS, BACKENDS, OBS_MODES
from urbandrive.agents.imitation import HAZARD_NAMES
from urbandrive.agents.run import RunDir
from urbandrive.agents.run_config import DEFAULT_EPISODES, RunConfig
from urbandrive.agents.train import (
    agent_config,
    fine_tune_config,
    run_draft,
    train_agent,
    with_online_vae,
)
from urbandrive.agents.vec import VECTORIZERS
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
    overlay,
    parse_key_values,
    traffic_section,
)
from urbandrive.errors import ConfigError
from urbandrive.hyperparams import DEFAULT_PROFILE
from urbandrive.pipeline import (
    PipelineSettings,
    collect,
    competence_stop,
    pipeline_profile,
    run_pipeline,
    train_vae_file,
)
from urbandrive.towns import town_paths
from urbandrive.vae.data import driver_options
from urbandrive.vae.online import OnlineVAESettings
from urbandrive.vae.train import VAETrainConfig


def _parser(command: str, help_text: str) -> argparse.ArgumentParser:
    return Parser(prog=f"train.py {command}", description=help_text)


def pipeline_parser() -> argparse.ArgumentParser:
    """``train.py pipeline`` (and ``train.py`` alone): every default is the pipeline's
    profile's (urbandrive/profiles/pipeline.yml)."""
    job = pipeline_profile()
    vae = job.vae
    parser = _parser("pipeline", COMMANDS["pipeline"].help)
    parser.add_argument("--net", default=job.net, help="bundled town name or net path")
    parser.add_argument("--frames", type=positive_int, default=job.frames)
    parser.add_argument("--seed", type=any_int, default=job.seed)
    parser.add_argument("--data-dir", default=job.data_dir, help="where frames go")
    parser.add_argument("--model-dir", default=job.model_dir, help="where the VAE goes")
    parser.add_argument("--vae-stop-recon-r2", type=open_fraction,
                        default=vae["stop_recon_r2"],
                        help="stop VAE training after the first epoch whose reconstructions"
                             " explain this share of the validation frames' pixel variance"
                             f" (default {vae['stop_recon_r2']}) ...")
    parser.add_argument("--vae-stop-probe-r2", type=open_fraction,
                        default=vae["stop_probe_r2"],
                        help="... and whose latent predicts the lateral offset of held-out"
                             " episodes with a linear probe at this R^2 (default"
                             f" {vae['stop_probe_r2']})")
    parser.add_argument("--vae-lr", type=positive_float, default=vae["lr"],
                        help=f"VAE learning rate (default {vae['lr']}; the paper's"
                             " is 1e-4)")
    parser.add_argument("--vae-epochs", type=positive_int, default=vae["epochs"],
                        help=f"most VAE epochs (default {vae['epochs']})")
    parser.add_argument("--vae-time-limit", type=positive_float, default=vae["time_limit"],
                        help="[s] also stop VAE training after the epoch that passes this"
                             " (off by default: a time limit makes the VAE depend on the"
                             " machine's speed)")
    parser.add_argument("--vae-traffic-weight", type=non_negative_float,
                        default=vae["traffic_weight"],
                        help="extra loss weight of the pixels other vehicles and signals drew"
                             f" (default {vae['traffic_weight']}, the paper's plain loss)")
    parser.add_argument("--run-dir", default=job.run_dir, help="where the agent's run goes")
    parser.add_argument("--episodes", type=positive_int, default=job.episodes,
                        help="a fixed SAC training budget in episodes (no stop on"
                             " competence)")
    parser.add_argument("--max-episodes", type=positive_int, default=job.max_episodes,
                        help="the SAC budget when it stops on competence (default"
                             f" {job.max_episodes})")
    _competence_options(parser, job.stop_at_success, job.competence_episodes)
    parser.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE",
                        help="override the SAC settings (urbandrive/hyperparams/sac.yml and"
                             " the profile's)")
    _backend_option(parser, job.backend)
    parser.add_argument("--eval-episodes", type=positive_int, default=job.eval_episodes)
    _demonstrations_option(parser, job.demonstrations)
    parser.add_argument("--config", help="YAML file of env overrides for every step (frames,"
                        " training, evaluation), e.g. traffic; its name joins the frames', VAE's"
                        " and run's names")
    parser.add_argument("--fresh", action="store_true", help="redo every step")
    return parser


def pipeline_settings(args: argparse.Namespace) -> PipelineSettings:
    """The pipeline's settings: the profile's, with the options over them."""
    vae = {key: getattr(args, f"vae_{key}") for key in
           ("lr", "epochs", "stop_recon_r2", "stop_probe_r2", "time_limit", "traffic_weight")}
    return pipeline_profile().update({
        "net": args.net, "frames": args.frames, "seed": args.seed, "data_dir": args.data_dir,
        "model_dir": args.model_dir, "run_dir": args.run_dir, "vae": vae,
        "episodes": args.episodes, "max_episodes": args.max_episodes,
        "stop_at_success": args.stop_at_success,
        "competence_episodes": args.competence_episodes, "hyperparams": args.hyperparams,
        "backend": args.backend, "eval_episodes": args.eval_episodes,
        "demonstrations": args.demonstrations, "config": args.config, "fresh": args.fresh})


def _demonstrations_option(parser: argparse.ArgumentParser, default: int) -> None:
    parser.add_argument("--demonstrations", type=non_negative_int, default=default,
                        metavar="STEPS",
                        help="steps of the noisy scripted driver put in the replay buffer"
                             f" before learning (SAC, DDPG; default {default}, none)")


def _backend_option(parser: argparse.ArgumentParser, default: str) -> None:
    parser.add_argument("--backend", choices=BACKENDS, default=default,
                        help="sb3: Stable-Baselines3 (PyTorch, the default); sbx: its JAX"
                             " port, optional (pip install 'urbandrive[sbx]'), see"
                             " docs/bench/grad_step.md")


def _competence_options(parser: argparse.ArgumentParser, default: float | None,
                        episodes: int) -> None:
    """The stop on competence (agents/competence.py)."""
    on = f"default {default}" if default else "off by default"
    parser.add_argument("--stop-at-success", type=unit_fraction, default=default,
                        metavar="RATE", help="stop training at the first snapshot (every 5"
                        " episodes, from episode 10) whose periodic evaluation, run in a second"
                        f" process, succeeds at least this often (0-1, {on}; 1.0: every"
                        " episode); the snapshot that passed is the agent kept")
    parser.add_argument("--competence-episodes", type=positive_int, default=episodes,
                        help=f"deterministic episodes per periodic evaluation (default"
                             f" {episodes})")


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
    parser.add_argument("--semantic", action="store_true",
                        help="also record each frame's semantic pass (classes, depth) and"
                             " affordances (urbandrive/render/semantic.py)")
    parser.add_argument("--stride", type=positive_int, default=1, metavar="K",
                        help="record one frame every K steps (default 1), so a town's few"
                             " frames spread over a longer drive")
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
        elif field.name.endswith("_weight"):
            kind = non_negative_float
        parser.add_argument(flag, type=VAE_OPTION_TYPES.get(kind, kind), default=value,
                            help=f"(default {value})")
    return parser


def agent_parser() -> argparse.ArgumentParser:
    parser = _parser("agent", COMMANDS["agent"].help)
    parser.add_argument("--algo", choices=list(ALGOS), default=RunConfig.default("algo"))
    parser.add_argument("--obs", choices=list(OBS_MODES), default=RunConfig.default("obs"),
                        help="latent: frozen VAE; camera: the raw-pixel baseline")
    parser.add_argument("--net", default="grid", help="bundled town name or net path")
    parser.add_argument("--procedural", nargs=2, type=any_int, metavar=("FIRST", "LAST"),
                        help="train on the pool of procedural towns of these seeds instead"
                             " of --net (a town drawn at every reset)")
    parser.add_argument("--vae", help="VAE checkpoint (for --obs latent), or the name of one"
                        " shipped in urbandrive/pretrained/vaes/")
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--episodes", type=non_negative_int,
                        help=f"training budget in episodes (default {DEFAULT_EPISODES}; 0"
                             " with --imitate: the imitated agent alone)")
    budget.add_argument("--steps", type=positive_int, help="training budget in env steps")
    parser.add_argument("--seed", type=any_int, default=RunConfig.default("seed"))
    parser.add_argument("--n-envs", type=positive_int, default=RunConfig.default("n_envs"),
                        help="envs, one worker process each when more than 1")
    parser.add_argument("--vectorizer", choices=VECTORIZERS, default=VECTORIZERS[0],
                        help="for --n-envs above 1: shm (workers on shared memory, a latent"
                             " encoded in batches; the default) or subproc (SB3's"
                             " SubprocVecEnv)")
    _competence_options(parser, None, CompetenceSettings.episodes)
    _backend_option(parser, RunConfig.default("backend"))
    parser.add_argument("--profile", default=DEFAULT_PROFILE,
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
    parser.add_argument("--online-vae-steps", type=positive_int,
                        default=OnlineVAESettings.steps,
                        help="VAE Adam steps after each rollout (default 50)")
    parser.add_argument("--traffic", type=traffic_arg, metavar="N",
                        help="background SUMO vehicles: a number, 'auto' for the town's"
                             " default density, or a level (empty, regular, dense); default 0")
    _demonstrations_option(parser, 0)
    parser.add_argument("--imitate", type=positive_int, metavar="ITERATIONS",
                        help="first learn from the scripted driver by DAgger, this many"
                             " iterations (SAC; urbandrive/agents/imitation.py)")
    parser.add_argument("--imitate-steps", type=positive_int, default=10_000, metavar="STEPS",
                        help="env steps per DAgger iteration (default 10,000)")
    parser.add_argument("--imitate-episode-steps", type=positive_int, metavar="STEPS",
                        help="end each DAgger collection episode after STEPS steps, so that"
                             " an iteration visits more towns of a pool (default: the env's"
                             " own end)")
    parser.add_argument("--imitate-epochs", type=positive_int, metavar="N",
                        help="passes over all labels after each DAgger iteration (default"
                             " 10)")
    parser.add_argument("--imitate-noise", type=float, default=0.0, metavar="STD",
                        help="std of Gaussian steering noise on the expert's driven actions,"
                             " its labels kept clean (DART); default 0")
    parser.add_argument("--imitate-input-noise", type=float, default=0.0, metavar="STD",
                        help="a privileged student (--obs kinematics, the standardise"
                             " extractor) acts and is fitted with Gaussian noise of STD (its"
                             " standardised units) on the inputs a camera must perceive;"
                             " default 0")
    parser.add_argument("--imitate-hazard-weight", type=float, default=1.0, metavar="W",
                        help="loss weight of the DAgger steps with a hazard ahead (see"
                             " --imitate-hazards); default 1")
    parser.add_argument("--imitate-hazards", nargs="+", choices=list(HAZARD_NAMES),
                        metavar="HAZARD",
                        help="what --imitate-hazard-weight weighs: signal, yield, crossing,"
                             " follow, closing (default: signal yield crossing)")
    parser.add_argument("--imitate-turns", choices=["random", "prefer_straight"],
                        default="random",
                        help="the expert's junction moves: random (as the env's), or"
                             " straight, else right, else left")
    parser.add_argument("--imitate-policy", metavar="RUN",
                        help="with --imitate and --obs camera: keep the policy of RUN (a"
                             " privileged student: --obs kinematics, the standardise"
                             " features extractor) and learn to perceive its inputs from"
                             " the camera (urbandrive.agents.perception)")
    parser.add_argument("--imitate-action-weight", type=float, default=0.0, metavar="W",
                        help="with --imitate-policy: also fit the actions, weighing their"
                             " squared error W beside the perception's (the kept policy is"
                             " fine-tuned too); default 0")
    parser.add_argument("--imitate-expert", nargs="+", default=[], metavar="KEY=VALUE",
                        help="DriverOptions overrides for the expert, e.g. stop_margin=2.0"
                             " stop_approach=1.0 (its labels at red lights)")
    parser.add_argument("--checkpoint-every", type=positive_int,
                        default=RunConfig.default("checkpoint_every"),
                        help="[episodes]")
    parser.add_argument("--out", help="run directory (pipelines/<algo>_<obs>_<net>_s<seed>)")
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
    return town_paths([{"procedural": {"seeds": list(seeds)}}])  # an empty range is named


def main(argv: list[str] | None = None) -> int:
    return dispatch("train.py", COMMANDS, argv, default="pipeline", description=__doc__)


def pipeline_main(argv: list[str]) -> int:
    run_pipeline(pipeline_settings(pipeline_parser().parse_args(argv)),
                 ["python", "train.py", *sys.argv[1:]])
    return 0


def collect_main(argv: list[str]) -> int:
    args = collect_parser().parse_args(argv)
    nets = list(dict.fromkeys(args.net + [net for seeds in args.procedural
                                          for net in procedural_nets(seeds)]))
    if not nets:
        raise ConfigError("collect needs --net NET (repeatable) or --procedural FIRST LAST")
    collect(nets, args.frames, args.seed, Path(args.out),
            load_yaml_config(args.config) if args.config else None,
            driver_options(args.driver), semantic=args.semantic, stride=args.stride)
    return 0


def vae_main(argv: list[str]) -> int:
    args = vae_parser().parse_args(argv)
    config = VAETrainConfig(**{f.name: getattr(args, f.name) for f in fields(VAETrainConfig)})
    train_vae_file(args.data, Path(args.out), config)
    return 0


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
    "pipeline": Subcommand("the pipeline on one town: frames, VAE, SAC on the latent,"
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
    argv = sys.argv[1:] if argv is None else argv
    if args.resume:
        run = RunDir(args.resume)
        run.load_config()  # a clear error if it is not a run
    else:
        config = _agent_run_config(args, argv)
        name = Path(args.net).name.split(".")[0] if not args.procedural else \
            "procedural_{}-{}".format(*args.procedural)
        run = RunDir(args.out or f"runs/{config.algo}_{config.obs}_{name}_s{args.seed}")
        competence = competence_stop(args.stop_at_success, args.episodes,
                                     args.competence_episodes)
        if competence is not None:
            config.competence = competence.as_config()
        if args.online_vae:
            config = with_online_vae(config, run, args.online_vae, args.online_vae_steps)
        run.create(config, ["python", "train.py", "agent", *argv])
    start = time.perf_counter()
    state = train_agent(run)
    print(f"trained {state['episodes']} episodes, {state['timesteps']} steps in"
          f" {time.perf_counter() - start:.0f} s; run directory {run.path}")
    return 0


def _agent_run_config(args: argparse.Namespace, argv: list[str]) -> RunConfig:
    """The new run's config from ``train.py agent``'s options."""
    episodes = args.episodes if args.episodes is not None or args.steps else DEFAULT_EPISODES
    flags: dict = {}
    if args.traffic is not None:
        flags["traffic"] = traffic_section(args.traffic)
    if args.latent_extras:
        flags["observation"] = {"latent_extras": args.latent_extras}
    overrides = overlay(load_yaml_config(args.config) if args.config else {}, flags,
                        strict=False)
    net = args.net
    if "net" in overrides and "--net" not in {a.split("=")[0] for a in argv}:
        net = overrides.pop("net")  # the config file's town(s), unless --net names them
    if args.procedural:
        if args.net != "grid":
            raise ConfigError("give --net NET or --procedural FIRST LAST, not both")
        net = {"procedural": {"seeds": list(args.procedural)}}
    common = {"env": overrides, "steps": args.steps, "n_envs": args.n_envs,
              "checkpoint_every": args.checkpoint_every, "vectorizer": args.vectorizer}
    if args.init_from:
        given = {a.split("=")[0] for a in argv}
        asked = {key: getattr(args, key) for key in ("algo", "obs") if f"--{key}" in given}
        draft = run_draft(args.algo, args.obs, net, args.seed, episodes, **common)
        return fine_tune_config(args.init_from, draft, args.hyperparams, args.vae, asked)
    imitation = {"iterations": args.imitate, "steps": args.imitate_steps,
                 **({"expert_turns": args.imitate_turns}
                    if args.imitate_turns != "random" else {}),
                 **({"steer_noise": args.imitate_noise} if args.imitate_noise else {}),
                 **({"input_noise": args.imitate_input_noise}
                    if args.imitate_input_noise else {}),
                 **({"epochs": args.imitate_epochs} if args.imitate_epochs else {}),
                 **({"episode_steps": args.imitate_episode_steps}
                    if args.imitate_episode_steps else {}),
                 **({"hazard_weight": args.imitate_hazard_weight}
                    if args.imitate_hazard_weight != 1.0 else {}),
                 **({"hazards": args.imitate_hazards} if args.imitate_hazards else {}),
                 **({"policy_from": args.imitate_policy} if args.imitate_policy else {}),
                 **({"action_weight": args.imitate_action_weight}
                    if args.imitate_action_weight else {}),
                 **({"expert": parse_key_values(args.imitate_expert, "--imitate-expert")}
                    if args.imitate_expert else {}),
                 } if args.imitate else None
    if args.imitate_policy and not args.imitate:
        raise ConfigError("--imitate-policy needs --imitate ITERATIONS")
    draft = run_draft(args.algo, args.obs, net, args.seed, episodes, **common,
                      profile=args.profile, backend=args.backend, imitation=imitation,
                      demonstrations={"steps": args.demonstrations}
                      if args.demonstrations else None)
    return agent_config(draft, args.hyperparams, args.vae)


if __name__ == "__main__":
    sys.exit(run_cli(main))
