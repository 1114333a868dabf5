"""Observation encoders shared by every head of a value network: MLP (flatten), Nature CNN, IMPALA.

Encoders take SB3-preprocessed observations (images already divided by 255) and return a flat
feature vector; the MLP heads of the ICVF sit on top of them.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.torch_layers import NatureCNN
from torch import nn

ENCODERS = ("mlp", "nature", "impala")


class _ResidualBlock(nn.Module):
    """IMPALA residual block: two ReLU-conv3x3 layers with a skip connection."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv0 = nn.Conv2d(channels, channels, 3, padding=1)
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1)

    def forward(self, x: th.Tensor) -> th.Tensor:
        return x + self.conv1(th.relu(self.conv0(th.relu(x))))


class ImpalaEncoder(nn.Module):
    """IMPALA CNN (Espeholt et al. 2018) as in the ICVF release: stacks of (16, 32, 32) channels,
    each a 3x3 conv, a 3x3 max-pool of stride 2 and two residual blocks; ReLU, then flatten."""

    def __init__(self, in_channels: int, stack_sizes: tuple[int, ...] = (16, 32, 32)) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c = in_channels
        for out in stack_sizes:
            layers += [
                nn.Conv2d(c, out, 3, padding=1),
                nn.MaxPool2d(3, stride=2, padding=1),
                _ResidualBlock(out),
                _ResidualBlock(out),
            ]
            c = out
        self.stacks = nn.Sequential(*layers)
        self.flatten = nn.Flatten()

    def forward(self, x: th.Tensor) -> th.Tensor:
        return self.flatten(th.relu(self.stacks(x)))


def build_encoder(name: str, observation_space: gym.spaces.Box, **kwargs) -> tuple[nn.Module, int]:
    """Build encoder ``name`` for ``observation_space``; returns the module and its output size."""
    if name not in ENCODERS:
        raise ValueError(f"unknown encoder {name!r}; valid encoders: {ENCODERS}")
    if name == "mlp":
        if kwargs:
            raise ValueError(f"the mlp encoder takes no encoder_kwargs, got {sorted(kwargs)}")
        return nn.Flatten(), int(np.prod(observation_space.shape))
    if not is_image_space(observation_space, check_channels=False):
        raise ValueError(
            f"encoder {name!r} needs channel-first uint8 image observations, got {observation_space}"
        )
    if name == "nature":
        module: nn.Module = NatureCNN(observation_space, **kwargs)
    else:
        module = ImpalaEncoder(observation_space.shape[0], **kwargs)
    # channels-last weights make the convolutions run in NHWC, about twice as fast on CPU
    module = module.to(memory_format=th.channels_last)
    with th.no_grad():
        dim = module(th.zeros((1, *observation_space.shape))).shape[1]
    return module, int(dim)
