"""The pixel baseline's feature extractor: the VAE encoder's four conv layers and a
64-unit dense layer (like the VAE's latent layer), trained end to end by the agent.

The frames go into the convolutions in channels-last memory, so oneDNN's CPU kernels run
in that layout (the weights stay in PyTorch's default one, which SB3's orthogonal
initialisation needs): a pixel DDPG gradient step takes less time that way than in
NCHW (results/bench/cnn_layouts.json); the outputs are the same to float rounding."""

from __future__ import annotations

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
