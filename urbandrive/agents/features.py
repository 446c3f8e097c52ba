"""Feature extractors by name (``policy_kwargs: {features_extractor: NAME}``):
``paper_cnn``, the pixel baseline's (the VAE encoder's four conv layers and a 64-unit
dense layer, like the VAE's latent layer, trained end to end by the agent), and
``standardise``, a vector observation standardised by fixed statistics.

The frames go into the convolutions in channels-last memory, so oneDNN's CPU kernels run
in that layout (the weights stay in PyTorch's default one, which SB3's orthogonal
initialisation needs): a pixel DDPG gradient step takes less time that way than in
NCHW (results/bench/cnn_layouts.json); the outputs are the same to float rounding."""

from __future__ import annotations

import math

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from urbandrive.vae.model import CHANNELS, KERNEL, STRIDE, conv_sizes


class PaperCNN(BaseFeaturesExtractor):
    """Channel-first image (SB3 transposes and scales it) -> 64 features.

    :param channels_last: feed the convolutions channels-last frames (False: NCHW)
    """

    def __init__(self, observation_space: spaces.Box, features_dim: int = 64,
                 channels_last: bool = True) -> None:
        super().__init__(observation_space, features_dim)
        self.memory_format = torch.channels_last if channels_last else torch.contiguous_format
        channels, height, width = observation_space.shape
        layers, previous = [], channels
        for out in CHANNELS:
            layers += [nn.Conv2d(previous, out, KERNEL, stride=STRIDE), nn.ReLU()]
            previous = out
        self.cnn = nn.Sequential(*layers, nn.Flatten())
        self.pad = (conv_sizes(height)[0] - height, conv_sizes(width)[0] - width)
        flat = CHANNELS[-1] * conv_sizes(height)[-1] * conv_sizes(width)[-1]
        self.linear = nn.Sequential(nn.Linear(flat, features_dim), nn.ReLU())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        if any(self.pad):
            observations = nn.functional.pad(observations, (0, self.pad[1], 0, self.pad[0]),
                                             mode="replicate")
        observations = observations.contiguous(memory_format=self.memory_format)
        return self.linear(self.cnn(observations))


class PaperCNNWithExtras(BaseFeaturesExtractor):
    """A camera observation with extras (``{"image", "extras"}``: the frame, and e.g.
    the speed and the route): :class:`PaperCNN` on the image, its 64 features followed
    by the extras as they are."""

    def __init__(self, observation_space: spaces.Dict, features_dim: int = 64,
                 channels_last: bool = True) -> None:
        extras = int(observation_space["extras"].shape[0])
        super().__init__(observation_space, features_dim + extras)
        self.image = PaperCNN(observation_space["image"], features_dim, channels_last)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        return torch.cat([self.image(observations["image"]), observations["extras"]], dim=1)


class Standardised(BaseFeaturesExtractor):
    """A vector observation standardised input by input, ``(obs - mean) / std`` clipped
    to +-CLIP, for an MLP policy. The statistics are buffers, saved with the weights:
    the identity until :meth:`fit` sets them once from data (DAgger does, from its first
    iteration's expert data), then fixed, so later training sees the same inputs.
    Features: as many as the observation has (``features_dim`` is ignored)."""

    MIN_STD = 0.1  # an input (nearly) constant in the data is scaled at most 10 times
    CLIP = 10.0

    def __init__(self, observation_space: spaces.Box, features_dim: int | None = None):
        size = int(math.prod(observation_space.shape))
        super().__init__(observation_space, size)
        self.register_buffer("mean", torch.zeros(size))
        self.register_buffer("std", torch.ones(size))
        self.register_buffer("fitted", torch.zeros((), dtype=torch.bool))

    def fit(self, observations: torch.Tensor) -> None:
        """Set the statistics from ``observations`` (N, *shape)."""
        flat = observations.reshape(len(observations), -1).float()
        self.mean.copy_(flat.mean(dim=0))
        self.std.copy_(flat.std(dim=0).clamp_min(self.MIN_STD))
        self.fitted.fill_(True)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        flat = observations.reshape(len(observations), -1)
        return ((flat - self.mean) / self.std).clamp(-self.CLIP, self.CLIP)
