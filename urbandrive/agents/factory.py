"""Build SB3 agents from the package's ``hyperparams/<algo>.yml`` (keyed by observation
mode), an optional profile (``hyperparams/profiles/<name>.yml``, keyed by algorithm) and
literal ``key=value`` overrides. The vec envs they train on come from
:mod:`urbandrive.agents.vec`."""

from __future__ import annotations

import copy
import inspect
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import DDPG, PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.vec_env import VecEnv

from urbandrive.agents.features import PaperCNN, PaperCNNWithExtras, Standardised
from urbandrive.agents.perception import Perceived
from urbandrive.agents.sb2 import SB2DDPGPolicy
from urbandrive.config import ConfigError, overlay, parse_key_values
from urbandrive.hyperparams import DEFAULT_PROFILE, algo_table, profile_table


class SplitRateDDPG(DDPG):
    """SB3's DDPG with an optional ``actor_learning_rate``. SB3 trains actor and critic
    at one ``learning_rate`` (1e-3); the original Stable Baselines DDPG, which the paper
    used, defaults to 1e-4 for the actor and 1e-3 for the critic."""

    def __init__(self, *args, actor_learning_rate: float | None = None, **kwargs) -> None:
        self.actor_learning_rate = actor_learning_rate
        super().__init__(*args, **kwargs)

    def _update_learning_rate(self, optimizers) -> None:
        super()._update_learning_rate(optimizers)
        if self.actor_learning_rate is not None:
            for group in self.actor.optimizer.param_groups:
                group["lr"] = self.actor_learning_rate

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """As SB3's, but only once the buffer holds a batch (as the original Stable
        Baselines DDPG did; matters with ``learning_starts`` below ``batch_size``)."""
        if self.replay_buffer.size() >= batch_size:
            super().train(gradient_steps, batch_size)


ALGOS: dict[str, type[BaseAlgorithm]] = {"sac": SAC, "ppo": PPO, "ddpg": SplitRateDDPG}
OBS_MODES = ("latent", "camera", "kinematics")
# the hyperparameter table of each observation mode: kinematics (the privileged lane pose,
# a diagnostic student's input) is a small vector, as the latent
HYPERPARAM_MODES = {"latent": "latent", "camera": "camera", "kinematics": "latent"}
FEATURE_EXTRACTORS = {"paper_cnn": PaperCNN, "standardise": Standardised}
VECTOR_ONLY = {"standardise"}  # extractors of a vector observation (no Dict)
# a camera observation with extras is a Dict ({"image", "extras"}): its policy and image
# features are these
DICT_POLICY = "MultiInputPolicy"
DICT_EXTRACTORS = {"paper_cnn": PaperCNNWithExtras, "perceive": Perceived}
DICT_ONLY = {"perceive"}  # extractors of a camera observation with extras only
POLICIES = {"sb2_ddpg": SB2DDPGPolicy}  # policy names beyond SB3's own (MlpPolicy, ...)


BACKENDS = ("sb3", "sbx")  # sbx: the SB3 authors' JAX port (pip install 'urbandrive[sbx]')


def check_algo(algo: str, backend: str = "sb3") -> type[BaseAlgorithm]:
    """The algorithm class of ``algo`` in ``backend``."""
    if algo not in ALGOS:
        raise ConfigError(f"unknown algo '{algo}'; choose one of {', '.join(ALGOS)}")
    if backend == "sb3":
        return ALGOS[algo]
    if backend != "sbx":
        raise ConfigError(f"unknown backend '{backend}'; choose one of {', '.join(BACKENDS)}")
    try:
        import sbx
    except ImportError:
        raise ConfigError("the sbx backend needs the optional JAX packages: pip install"
                          " 'urbandrive[sbx]' (or pip install sbx-rl)") from None
    return {"sac": sbx.SAC, "ddpg": sbx.DDPG, "ppo": sbx.PPO}[algo]


def load_hyperparams(algo: str, obs_mode: str, overrides: list[str] | None = None,
                     profile: str = DEFAULT_PROFILE) -> dict[str, Any]:
    """The paper's settings for ``algo`` on ``obs_mode``, under ``profile``, with
    ``key=value`` overrides (values parsed literally by :func:`yaml_load`, never
    evaluated). A profile or override key that ``algo`` does not take is refused."""
    check_algo(algo)
    if obs_mode not in OBS_MODES:
        raise ConfigError(f"unknown observation mode '{obs_mode}'; choose one of"
                          f" {', '.join(OBS_MODES)}")
    given = parse_key_values(overrides or [], "--hyperparams")
    _check_keys(algo, given, "--hyperparams")
    _check_numbers(given, "--hyperparams")
    return merge_hyperparams(algo_table(algo).get(HYPERPARAM_MODES[obs_mode], {}),
                             profile_layer(algo, profile),
                             given)


TAGGED = ("action_noise",)  # hyperparameters whose mapping its "type" chooses


def merge_hyperparams(*layers: dict[str, Any]) -> dict[str, Any]:
    """Hyperparameter layers merged by :func:`overlay`: a mapping (``policy_kwargs``) key by
    key, so an override keeps the keys it does not name (the camera agent's
    ``features_extractor``); an ``action_noise`` of another type replaces the one below."""
    return overlay(*layers, strict=False, tagged=TAGGED)


def profile_layer(algo: str, profile: str) -> dict[str, Any]:
    """What ``profile`` sets for ``algo`` (empty for the default profile)."""
    layer = profile_table(profile).get(algo) or {}
    _check_keys(algo, layer, f"profile '{profile}'")
    return layer


NUMBERS = ("learning_rate", "actor_learning_rate", "gamma", "tau", "buffer_size", "batch_size",
           "learning_starts", "gradient_steps", "n_steps", "n_epochs", "gae_lambda",
           "clip_range", "vf_coef", "max_grad_norm", "target_update_interval")


def _check_numbers(params: dict[str, Any], source: str) -> None:
    """Refuse, by name, a value that must be a number and is not (``lr=abc``)."""
    for key in NUMBERS:
        value = params.get(key)
        if key in params and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise ConfigError(f"{source}: {key} must be a number, got {value!r}")


def _check_keys(algo: str, params: dict[str, Any], source: str) -> None:
    """Refuse, by name, a hyperparameter that ``algo``'s constructor does not take."""
    cls = check_algo(algo)
    taken: set[str] = set()
    for klass in cls.__mro__:  # down to the first constructor without **kwargs
        if "__init__" not in vars(klass):
            continue
        signature = inspect.signature(klass.__init__).parameters.values()
        taken |= {p.name for p in signature if p.kind is p.KEYWORD_ONLY
                  or p.kind is p.POSITIONAL_OR_KEYWORD}
        if not any(p.kind is p.VAR_KEYWORD for p in signature):
            break
    unknown = sorted(set(params) - taken)
    if unknown:
        raise ConfigError(f"{source}: {', '.join(unknown)} is not a hyperparameter of {algo}"
                          f" ({cls.__name__})")


def build_model(algo: str, params: dict[str, Any], env: VecEnv, seed: int,
                tensorboard_log: str | None = None, backend: str = "sb3") -> BaseAlgorithm:
    """Construct the agent; unknown hyperparameter names are reported by name."""
    cls = check_algo(algo, backend)
    kwargs = sb3_kwargs(params, env.action_space.shape[0],
                        isinstance(env.observation_space, gym.spaces.Dict))
    if backend != "sb3" and not isinstance(kwargs.get("policy", "MlpPolicy"), str):
        raise ConfigError(f"the {backend} backend takes SB3's policy names only, not"
                          f" urbandrive's {kwargs['policy'].__name__} (the sb2 profile's DDPG)")
    try:
        return cls(env=env, seed=seed, tensorboard_log=tensorboard_log, verbose=0, **kwargs)
    except (TypeError, AssertionError, ValueError) as exc:  # SB3 asserts on some values
        raise ConfigError(f"bad hyperparameter for {algo}: {exc or type(exc).__name__}; check"
                          " --hyperparams and the profile") from None


def sb3_kwargs(params: dict[str, Any], action_dim: int, dict_obs: bool = False
               ) -> dict[str, Any]:
    """YAML-friendly hyperparameters -> SB3 constructor arguments; ``dict_obs``: for a
    camera observation with extras (SB3's MultiInputPolicy, the image's extractor with
    the extras beside it)."""
    kwargs = copy.deepcopy(params)
    if dict_obs and kwargs.get("policy") == "CnnPolicy":
        kwargs["policy"] = DICT_POLICY
    if kwargs.get("policy") in POLICIES:
        kwargs["policy"] = POLICIES[kwargs["policy"]]
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    if "action_noise" in kwargs:
        kwargs["action_noise"] = make_action_noise(kwargs["action_noise"], action_dim)
    policy_kwargs = kwargs.get("policy_kwargs") or {}
    name = policy_kwargs.pop("features_extractor", None)
    if name is not None:
        known = {**FEATURE_EXTRACTORS, **DICT_EXTRACTORS}
        if name not in known:
            raise ConfigError(f"unknown features_extractor '{name}'; choose one of"
                              f" {', '.join(known)}")
        if name in DICT_ONLY:
            if not dict_obs or "features_extractor_kwargs" not in policy_kwargs:
                raise ConfigError(f"features_extractor '{name}' is the camera student's of"
                                  " train.py agent --obs camera --imitate-policy RUN, which"
                                  " sets it up")
            policy_kwargs["features_extractor_class"] = DICT_EXTRACTORS[name]
        elif name in VECTOR_ONLY:
            if dict_obs:
                raise ConfigError(f"features_extractor '{name}' is for a vector observation"
                                  " (kinematics, latent), not a camera with extras")
            policy_kwargs["features_extractor_class"] = FEATURE_EXTRACTORS[name]
        else:
            policy_kwargs["features_extractor_class"] = (DICT_EXTRACTORS if dict_obs
                                                         else FEATURE_EXTRACTORS)[name]
            policy_kwargs.setdefault("features_extractor_kwargs", {"features_dim": 64})
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    return kwargs


def make_action_noise(spec: dict[str, Any] | None, action_dim: int):
    """``{type: ornstein_uhlenbeck | normal, sigma, theta, dt}`` -> an SB3 action noise.

    SB3's Ornstein-Uhlenbeck process decays by ``theta * dt`` per env step (defaults 0.15
    and 1e-2: a correlation time of about 667 steps, nearly a random walk over an
    episode); ``theta: 10`` with ``dt: 0.01`` makes it 10 steps (1 s at 0.1 s steps)."""
    if not spec:
        return None
    zeros, ones = np.zeros(action_dim), np.ones(action_dim)
    kind = spec.get("type")
    if kind == "ornstein_uhlenbeck":
        return OrnsteinUhlenbeckActionNoise(zeros, spec["sigma"] * ones,
                                            theta=spec.get("theta", 0.15),
                                            dt=spec.get("dt", 1e-2))
    if kind == "normal":
        return NormalActionNoise(zeros, spec["sigma"] * ones)
    raise ConfigError(f"unknown action_noise type '{kind}'; use ornstein_uhlenbeck or normal")
