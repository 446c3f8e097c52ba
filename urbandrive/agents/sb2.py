"""The original Stable Baselines' (TF1) DDPG networks, rebuilt on SB3.

The paper trained with Stable Baselines 2, whose ``ddpg/policies.py`` differs from SB3's
``TD3Policy`` in three places. Each is a switch of :class:`SB2DDPGPolicy`, used by the
``sb2`` hyperparameter profile (``hyperparams/profiles/sb2.yml``):

- ``net_arch``: SB2's ``MlpPolicy`` has two hidden layers of 64 units (SB3: 400-300);
- ``output_init``: the actor's and critic's output layers start uniform in
  +-``output_init`` with a zero bias (SB2: 3e-3), so the untrained actor outputs about 0;
  ``None`` keeps PyTorch's default initialisation, as SB3 does;
- ``critic_action_layer``: the critic takes the action after this many hidden layers
  (SB2: 1, after the first); 0 concatenates it with the input, as SB3 does.
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.td3.policies import Actor, TD3Policy
from torch import nn

from urbandrive.errors import ConfigError


class LateActionCritic(ContinuousCritic):
    """Q(s, a) with the action joined after ``action_layer`` hidden layers of the state."""

    def __init__(self, *args, action_layer: int = 1, output_init: float | None = None,
                 **kwargs) -> None:
        super().__init__(*args, **kwargs)
        net_arch: list[int] = kwargs["net_arch"]
        if not 0 <= action_layer <= len(net_arch):
            raise ConfigError(f"critic_action_layer must be in [0, {len(net_arch)}] for"
                              f" net_arch {net_arch}, got {action_layer}")
        self.action_layer = action_layer
        features_dim: int = kwargs["features_dim"]
        activation = kwargs.get("activation_fn", nn.ReLU)
        action_dim = get_action_dim(self.action_space)
        self.state_networks: list[nn.Module] = []
        self.q_networks = []
        for idx in range(self.n_critics):
            head = create_mlp(features_dim, -1, net_arch[:action_layer], activation)
            state_net = nn.Sequential(*head)  # empty (identity) when action_layer is 0
            joined = net_arch[action_layer - 1] if action_layer else features_dim
            q_net = nn.Sequential(*create_mlp(joined + action_dim, 1, net_arch[action_layer:],
                                              activation))
            if output_init is not None:
                uniform_output(q_net, output_init)
            self.add_module(f"qs{idx}", state_net)
            self.add_module(f"qf{idx}", q_net)  # replaces the base class's critic
            self.state_networks.append(state_net)
            self.q_networks.append(q_net)

    def _q_values(self, features: th.Tensor, actions: th.Tensor, count: int):
        return tuple(q(th.cat([s(features), actions], dim=1))
                     for s, q in zip(self.state_networks[:count], self.q_networks[:count],
                                     strict=True))

    def forward(self, obs: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, ...]:
        with th.set_grad_enabled(not self.share_features_extractor):
            features = self.extract_features(obs, self.features_extractor)
        return self._q_values(features, actions, self.n_critics)

    def q1_forward(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        with th.no_grad():
            features = self.extract_features(obs, self.features_extractor)
        return self._q_values(features, actions, 1)[0]


def uniform_output(network: nn.Sequential, bound: float) -> None:
    """The last linear layer of ``network``: weights uniform in +-``bound``, bias 0."""
    last = [m for m in network if isinstance(m, nn.Linear)][-1]
    nn.init.uniform_(last.weight, -bound, bound)
    nn.init.zeros_(last.bias)


class SB2DDPGPolicy(TD3Policy):
    """TD3Policy with SB2 DDPG's output initialisation and late-action critic.

    :param output_init: bound of the uniform output-layer init; None: PyTorch's default
    :param critic_action_layer: hidden layers of the state before the action joins (0: at
        the input)
    """

    def __init__(self, *args, output_init: float | None = 3e-3, critic_action_layer: int = 1,
                 **kwargs) -> None:
        self.output_init = output_init
        self.critic_action_layer = critic_action_layer
        super().__init__(*args, **kwargs)

    def make_actor(self, features_extractor=None) -> Actor:
        actor = super().make_actor(features_extractor)
        if self.output_init is not None:
            uniform_output(actor.mu, self.output_init)
        return actor

    def make_critic(self, features_extractor=None) -> ContinuousCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return LateActionCritic(action_layer=self.critic_action_layer,
                                output_init=self.output_init, **critic_kwargs).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(output_init=self.output_init, critic_action_layer=self.critic_action_layer)
        return data
