"""Train (or resume) an SB3 agent into a run directory."""

from __future__ import annotations

import json
import signal
from pathlib import Path
from typing import Any

from urbandrive.agents import WorkerDiedError
from urbandrive.agents.callbacks import TrainingMonitor
from urbandrive.agents.factory import check_algo, load_hyperparams, merge_hyperparams
from urbandrive.agents.run import RunDir
from urbandrive.agents.run_config import Budget, RunConfig
from urbandrive.agents.vec import VECTORIZERS, make_vec_env
from urbandrive.config import make_config, overlay, parse_key_values
from urbandrive.envs.town_pool import is_pool, pool_towns
from urbandrive.errors import CheckpointError, ConfigError, InputNotFoundError, RunDirError
from urbandrive.io import atomic_write_text, file_sha256
from urbandrive.sim.network import load_network


def agent_config(draft: RunConfig, hyperparams: list[str] | None = None,
                 vae: str | None = None) -> RunConfig:
    """The run ``draft`` describes, checked and completed: its env overrides (``net``
    set) checked, the hyperparameters of its algorithm, observation and profile with the
    ``key=value`` overrides ``hyperparams`` over them, and for a latent run ``vae`` (the
    checkpoint's path) and its hash. ``draft.demonstrations``: steps of the scripted
    driver put in the replay buffer before learning (agents.demos; off-policy algorithms,
    one env, one town). ``draft.imitation``: DAgger from the scripted driver before
    learning (agents.imitation; SAC, one env; a budget of 0 episodes keeps the imitated
    agent as it is)."""
    algo, obs, net, n_envs = draft.algo, draft.obs, draft.env.get("net"), draft.n_envs
    episodes, steps = draft.budget.episodes, draft.budget.steps
    check_algo(algo, draft.backend)
    if draft.demonstrations and (algo not in ("sac", "ddpg") or n_envs != 1 or is_pool(net)):
        raise ConfigError("--demonstrations needs an off-policy algorithm (sac, ddpg), one env"
                          " (--n-envs 1) and one town")
    if draft.imitation is not None:
        from urbandrive.agents.imitation import ImitationSettings

        ImitationSettings.from_config(draft.imitation)  # a bad setting now, by name
        if algo != "sac" or n_envs != 1 or draft.backend != "sb3":
            raise ConfigError("--imitate needs --algo sac, --n-envs 1 and the sb3 backend")
    if (episodes is None) == (steps is None):
        raise ConfigError("give the budget as --episodes N or as --steps N (one of them)")
    if (episodes == 0 or steps == 0) and draft.imitation is None:
        raise ConfigError("a budget of 0 episodes or steps trains nothing; it is for"
                          " --imitate runs (the imitated agent alone)")
    if obs == "latent" and not vae:
        raise ConfigError("--obs latent needs --vae PATH (a checkpoint from 'train.py vae')")
    observation: dict[str, Any] = {"type": obs}
    if obs == "latent":
        from urbandrive.vae.model import vae_path

        found = vae_path(vae)  # a path, or a shipped VAE's name
        observation["vae"] = str(found.resolve()) if found.exists() else vae
    env = overlay(draft.env, {"observation": observation}, strict=False)
    make_config(env)  # validate before anything is written
    if is_pool(net):  # an empty pool or a bad range now; each town when it is drawn
        pool_towns(net)
    else:
        load_network(net)  # a clear error now for a path that is no usable SUMO net
    params = load_hyperparams(algo, obs, hyperparams, draft.hyperparam_profile)
    imitation = draft.imitation
    if imitation is not None and imitation.get("policy_from") \
            and not imitation.get("policy_sha256"):
        imitation, params = _perceive_config(imitation, params, env)
    if n_envs > 1 and _episodic(params):
        raise ConfigError(f"{algo} trains between episodes (train_freq in episodes), which SB3"
                          " supports with one env only; use --n-envs 1 or set"
                          " --hyperparams train_freq=[N,step]")
    vectorizer = draft.vectorizer or VECTORIZERS[0]
    if vectorizer not in VECTORIZERS:
        raise ConfigError(f"unknown vectorizer '{vectorizer}'; choose one of"
                          f" {', '.join(VECTORIZERS)}")
    config = RunConfig.from_dict({**draft, "imitation": imitation,
                                   "profile": draft.hyperparam_profile,
                                   "vectorizer": vectorizer if n_envs > 1 else None,
                                   "hyperparams": params, "env": env})
    if obs == "latent":
        config.vae_sha256 = _sha256(observation["vae"])
        from urbandrive.vae.model import load_vae

        load_vae(observation["vae"])  # a clear error now for a file that is no VAE
    return config


def _perceive_config(imitation: dict[str, Any], params: dict[str, Any],
                     env: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """A camera student keeping a privileged student's policy (agents.perception): the
    imitation settings with that model's path, hash and inputs, and the hyperparameters
    with the perceive features extractor."""
    from urbandrive.agents.perception import policy_source

    resolved = make_config(env)
    observation = resolved["observation"]
    if observation["type"] != "camera" or not observation["latent_extras"]:
        raise ConfigError("--imitate-policy needs --obs camera with latent_extras (e.g."
                          " speed, action, command, route_points)")
    source = policy_source(imitation["policy_from"])
    if source["route_points"] != resolved["route"]["points"]:
        raise ConfigError(f"--imitate-policy: the privileged run has {source['route_points']}"
                          f" route points, this run {resolved['route']['points']}; make"
                          " route.points equal")
    imitation = {**imitation, "policy_from": source["model"],
                 "policy_sha256": source["sha256"], "privileged": source["privileged"]}
    kwargs = {"visible": list(observation["latent_extras"]),
              "privileged": source["privileged"], "route_points": source["route_points"]}
    policy_kwargs = {**(params.get("policy_kwargs") or {}), "features_extractor": "perceive",
                     "features_extractor_kwargs": kwargs}
    return imitation, {**params, "policy_kwargs": policy_kwargs}


def run_draft(algo: str, obs: str, net: str | dict, seed: int, episodes: int | None,
              **settings: Any) -> RunConfig:
    """A :class:`RunConfig` to complete with :func:`agent_config`: ``net`` over the env
    overrides ``settings["env"]``, the other ``settings`` as its fields."""
    env = overlay(settings.pop("env", None) or {}, {"net": net}, strict=False)
    budget = Budget(episodes, settings.pop("steps", None))
    return RunConfig(algo=algo, obs=obs, seed=seed, budget=budget, env=env, **settings)


def with_online_vae(config: RunConfig, run: RunDir, init: str, steps: int) -> RunConfig:
    """The online-VAE ablation: point the run at its own VAE file (written now, from the
    config's VAE) and record the ablation's settings. ``init``: scratch | pretrained."""
    from dataclasses import asdict

    from urbandrive.vae.online import OnlineVAESettings, start_online_vae

    if config.obs != "latent" or config.n_envs != 1:
        raise ConfigError("--online-vae needs --obs latent and --n-envs 1")
    if (run.path / "config.yml").exists():
        raise RunDirError(f"{run.path} already holds a run; resume it with --resume")
    settings = OnlineVAESettings(init=init, steps=steps)
    run.check_writable()
    base = config.vae
    path = start_online_vae(base, run.path, settings, config.seed)
    config = RunConfig.from_dict(config.to_dict())
    config.update({"online_vae": asdict(settings), "vae_base": str(base),
                   "vae_base_sha256": config.vae_sha256, "vae_sha256": None})
    config.env["observation"]["vae"] = str(path.resolve())
    return config


def _demonstrate(run: RunDir, model, vec, config: RunConfig) -> None:
    """Fill the replay buffer with the scripted driver's steps; ``demonstrations.json``
    says what they were."""
    from urbandrive.agents.demos import fill_with_demonstrations

    report = fill_with_demonstrations(model, vec.envs[0].unwrapped,
                                      int(config.demonstrations["steps"]), config.seed)
    atomic_write_text(run.path / "demonstrations.json", json.dumps(report, indent=2) + "\n")


def _imitate(run: RunDir, model, vec, config: RunConfig) -> float:
    """DAgger from the scripted driver (agents.imitation), resumed from ``imitation/``;
    its wall time [s]."""
    from urbandrive.agents.imitation import ImitationSettings, imitate

    row = imitate(model, vec.envs[0], ImitationSettings.from_config(config.imitation),
                  config.seed, run.path / "imitation")
    return float(row["wall_time"])


def _episodic(params: dict[str, Any]) -> bool:
    freq = params.get("train_freq")
    return isinstance(freq, (list, tuple)) and len(freq) == 2 and freq[1] == "episode"


def _sha256(path: str) -> str:
    file = Path(path)
    if not file.is_file():
        raise InputNotFoundError(f"VAE checkpoint not found: {path}. Train one with"
                                 " 'python train.py vae --data FRAMES.npz --out PATH'.")
    return file_sha256(file)


def train_agent(run: RunDir, progress: bool = True) -> dict[str, Any]:
    """Train the run described by ``run/config.yml`` from scratch or from its latest
    checkpoint. Returns the final ``state.json`` content."""
    from urbandrive.agents.factory import build_model

    config = run.load_config()
    state = run.state()
    if state is not None and state.get("finished"):
        _complete_final(run, state)
        return state
    cls = check_algo(config.algo, config.backend)
    if config.obs == "latent" and not config.online_vae and \
            _sha256(config.vae) != config.vae_sha256:
        raise CheckpointError(f"the VAE {config.vae} changed since the run started; restore"
                              " it or start a new run")
    done = state["episodes"] if state else 0
    if state is not None and config.online_vae:
        _restore_online_vae(run, state)
    vec = make_vec_env(config.env, config.n_envs, config.seed + 7919 * done,
                       config.vectorizer or "subproc")
    try:
        if state is None:
            model = build_model(config.algo, config.hyperparams, vec, config.seed,
                                str(run.path / "tb"), config.backend)
            if config.init_from:
                load_initial_weights(model, config.init_from)
            if config.demonstrations:
                _demonstrate(run, model, vec, config)
            if config.imitation is not None:
                if config.imitation.get("policy_from"):
                    from urbandrive.agents.perception import load_policy

                    load_policy(model, {"model": config.imitation["policy_from"],
                                        "sha256": config.imitation["policy_sha256"]})
                wall = _imitate(run, model, vec, config)
                if not _remaining_steps(config, model):  # the imitated agent alone
                    state = run.save_checkpoint(model, 0, wall, True)
                    run.save_final(model)
                    return state
        else:
            model = _restore(cls, run, state, vec, config.seed + done)
        monitor = TrainingMonitor(run, config.budget.episodes, config.checkpoint_every,
                                  start_episode=done,
                                  start_wall=state["wall_time"] if state else 0.0,
                                  start_train=_last_train_time(run),
                                  progress=progress)
        monitor.lost_before = int(state.get("lost_episodes", 0)) if state else 0
        # the VAE trains before the monitor stamps the rollout's end: its time is not
        # counted as the agent's gradient time
        competence = _competence(config, monitor)
        callbacks = _online_vae(run, config, done) + [monitor] + competence
        try:
            model.learn(total_timesteps=_remaining_steps(config, model), callback=callbacks,
                        reset_num_timesteps=state is None, tb_log_name="tb")
        except (EOFError, BrokenPipeError, ConnectionResetError):  # a worker's pipe closed
            monitor.close()
            for callback in competence:
                callback.close()
            run.save_checkpoint(model, monitor.episodes, monitor.wall_time, False,
                                monitor.total_lost)
            message = _dead_worker_message(vec, run, config, monitor.episodes)
            raise WorkerDiedError(message) from None
        finished = monitor.stop_signal is None
        state = run.save_checkpoint(model, monitor.episodes, monitor.wall_time, finished,
                                    monitor.total_lost)
        if competence:
            state = _record_competence(run, state, competence[0])
        if finished and not state.get("competent_at"):
            run.save_final(model)
        elif not finished:
            raise KeyboardInterrupt(signal.Signals(monitor.stop_signal).name)
        return state
    finally:
        _close_quietly(vec)


OBSERVATION_KEYS = ("type", "latent_extras", "camera", "birdseye")  # what shapes the input


def observation_mismatch(source: dict[str, Any], config: dict[str, Any]) -> str | None:
    """What in ``config``'s observation differs from the one ``source``'s agent was trained
    on (camera, extras, VAE, raster resolution), in words; None if nothing does."""
    have, want = config["env"]["observation"], source["env"]["observation"]
    for key in OBSERVATION_KEYS:
        if have.get(key) != want.get(key):
            return f"the agent takes observation.{key} {want.get(key)}, this run gives" \
                   f" {have.get(key)}"
    if want.get("vae") and _sha256(have["vae"]) != _sha256(want["vae"]):
        return f"the agent's VAE is {want['vae']}, this run's {have['vae']} differs"
    ours = config["env"].get("render", {}).get("px_per_m")
    theirs = source["env"].get("render", {}).get("px_per_m")
    if ours != theirs:
        return f"the agent's camera saw the town at {theirs} px/m, this run at {ours}"
    return None


def fine_tune_config(source: str, draft: RunConfig, hyperparams: list[str] | None = None,
                     vae: str | None = None, asked: dict[str, str] | None = None
                     ) -> RunConfig:
    """A new run's config that starts from the agent ``source`` (a pretrained agent's name
    or a run directory): its algorithm, backend, profile, observation (VAE unless ``vae``
    is given, extras, camera) and hyperparameters (``hyperparams`` over them), on
    ``draft``'s net, env, seed, budget and envs. ``asked``: the algo and obs the user
    asked for; one that contradicts the agent, or an observation it cannot take, is
    refused by name."""
    from urbandrive.pretrained import resolve_source

    start = RunDir(resolve_source(source))
    src = start.load_config()
    for key, value in (asked or {}).items():
        if value != src[key]:
            raise ConfigError(f"--init-from {source}: the agent is {key} {src[key]}, not"
                              f" {value}; drop --{key}")
    observation = src.env["observation"]
    extras = {"observation": {"latent_extras": observation.get("latent_extras", [])}}
    draft = RunConfig.from_dict({**draft, "algo": src.algo, "obs": src.obs,
                                 "profile": src.hyperparam_profile, "backend": src.backend,
                                 "env": overlay(extras, draft.env, strict=False)})
    config = agent_config(draft, [], vae or observation.get("vae"))
    mismatch = observation_mismatch(src, config)
    if mismatch:
        raise ConfigError(f"--init-from {source}: {mismatch}; the agent cannot take"
                          " this observation (drop the override, or train from scratch)")
    load_hyperparams(src.algo, src.obs, hyperparams)  # bad keys, numbers: named
    config.hyperparams = merge_hyperparams(
        src.hyperparams, parse_key_values(hyperparams or [], "--hyperparams"))
    config.init_from = init_from(source, start.model_path())
    return config


def init_from(source: str, model: Path) -> dict[str, Any]:
    """``config["init_from"]``: where the starting weights come from, and their hash."""
    return {"source": source, "model": str(Path(model).resolve()),
            "sha256": file_sha256(model)}


def load_initial_weights(model, spec: dict[str, Any]) -> None:
    """Put the weights of ``spec["model"]`` (a model zip) into a new ``model``: policy and
    optimiser states with torch's weights_only (nothing unpickled), and SAC's entropy
    coefficient. ValueError if the file changed or does not fit."""
    import torch
    from stable_baselines3.common.save_util import load_from_zip_file

    path = Path(spec["model"])
    if not path.is_file() or file_sha256(path) != spec["sha256"]:
        raise CheckpointError(f"the starting weights {path} are missing or changed since the run"
                              " was created; start a new run")
    try:
        _, params, variables = load_from_zip_file(path, device="cpu", load_data=False)
        model.set_parameters(params, exact_match=True, device="cpu")
    except (RuntimeError, KeyError, ValueError) as exc:
        raise CheckpointError(f"the weights in {path} do not fit this agent: {exc}") from None
    if variables and "log_ent_coef" in variables and getattr(model, "log_ent_coef", None) \
            is not None:
        with torch.no_grad():
            model.log_ent_coef.copy_(variables["log_ent_coef"])


def _competence(config: RunConfig, monitor: TrainingMonitor) -> list:
    """The competence stop's callback, for runs configured with ``competence``."""
    if not config.competence:
        return []
    from urbandrive.agents.competence import CompetenceSettings, CompetenceStop

    return [CompetenceStop(monitor, config, CompetenceSettings.from_config(
        config.competence))]


def _complete_final(run: RunDir, state: dict[str, Any]) -> None:
    """A run stopped between its finishing checkpoint and ``final.zip`` (a signal in that
    moment) gets ``final.zip`` from that checkpoint: the same model."""
    from urbandrive.io import atomic_write

    final = run.path / "final.zip"
    if not final.is_file():
        with atomic_write(final) as handle:
            handle.write((run.path / state["checkpoint"]).read_bytes())


def _record_competence(run: RunDir, state: dict[str, Any], stop) -> dict[str, Any]:
    """Write the periodic evaluations to ``competence.json``; when a snapshot passed, it
    becomes ``final.zip`` and ``state.json`` names its episode as ``competent_at``."""
    import json

    from urbandrive.io import atomic_write, atomic_write_text

    passed = stop.passed
    atomic_write_text(run.path / "competence.json", json.dumps(
        {"settings": stop.settings.as_config(), "evaluations": stop.results,
         "competent_at": passed[0] if passed else None}, indent=2))
    if passed is None:
        return state
    with atomic_write(run.path / "final.zip") as handle:
        handle.write(passed[1])
    state = {**state, "competent_at": passed[0], "finished": True}
    atomic_write_text(run.path / "state.json", json.dumps(state, indent=2))
    return state


def _dead_worker_message(vec, run: RunDir, config: RunConfig, episodes: int) -> str:
    processes = getattr(vec, "processes", [])
    dead = [f"worker {i} (pid {p.pid}, exit code {p.exitcode})"
            for i, p in enumerate(processes) if not p.is_alive()] or ["a worker"]
    env = config.env
    return (f"{', '.join(dead)} of the SubprocVecEnv died while training {run.path}"
            f" (env: net {env['net']}, observation {env['observation']['type']}). A"
            f" checkpoint at episode {episodes} was written; continue with: python train.py"
            f" agent --resume {run.path}")


def _close_quietly(vec) -> None:
    """Close the envs; with a dead worker, take the others down without waiting on it."""
    try:
        vec.close()
    except (EOFError, BrokenPipeError, ConnectionResetError, OSError):
        for process in getattr(vec, "processes", []):
            if process.is_alive():
                process.terminate()


def _restore(cls, run: RunDir, state: dict[str, Any], vec, seed: int):
    model = cls.load(run.path / state["checkpoint"], env=vec, tensorboard_log=str(run.path /
                                                                                   "tb"))
    if state.get("replay_buffer"):
        model.load_replay_buffer(run.path / state["replay_buffer"])
    model.set_random_seed(seed)
    run.keep_episodes(state["episodes"])
    return model


def _remaining_steps(config: RunConfig, model) -> int:
    budget = config.budget
    if budget.steps is not None:
        return max(int(budget.steps) - int(model.num_timesteps), 0)
    if not budget.episodes:
        return 0
    max_steps = make_config(config.env)["termination"]["max_episode_steps"]
    return int(budget.episodes) * max_steps * config.n_envs + 1  # the callback stops



def _last_train_time(run: RunDir) -> float:
    """[s] gradient-update time recorded up to the last kept episode."""
    rows = run.episodes()
    return float(rows[-1]["train_time"]) if rows else 0.0


def _online_vae(run: RunDir, config: RunConfig, done: int) -> list:
    """The online-VAE ablation's callback, for runs configured with ``online_vae``."""
    if not config.online_vae:
        return []
    from urbandrive.vae.online import ONLINE_VAE_FILE, OnlineVAECallback, OnlineVAESettings

    settings = OnlineVAESettings.from_config(config.online_vae)
    return [OnlineVAECallback(run.path / ONLINE_VAE_FILE, settings, config.seed + done,
                              run)]


def _restore_online_vae(run: RunDir, state: dict[str, Any]) -> None:
    """Put back the VAE saved with the checkpoint being resumed."""
    import shutil

    from urbandrive.vae.online import ONLINE_VAE_FILE

    saved = run.path / state["checkpoint"].replace(".zip", ".vae.pt")
    if saved.is_file():
        shutil.copyfile(saved, run.path / (ONLINE_VAE_FILE + ".partial"))
        (run.path / (ONLINE_VAE_FILE + ".partial")).replace(run.path / ONLINE_VAE_FILE)
