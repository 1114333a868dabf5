"""Observation encoders shared by every head of a value network: MLP (flatten), Nature CNN, IMPALA, the
Nature convolutions of the authors' JAX release's Atari encoder ("nature_release"), and keypoints by spatial
softmax ("spatial_softmax"). :class:`EncoderFeaturesExtractor` hands any of them to an SB3 policy.

Encoders take SB3-preprocessed observations (images already divided by 255) and return a flat
feature vector; the MLP heads of the ICVF sit on top of them.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, NatureCNN
from torch import nn

ENCODERS = ("mlp", "nature", "impala", "nature_release", "spatial_softmax")
RELEASE_PADDINGS = ("valid", "same")

#: (out_channels, kernel, stride) of the three Nature DQN convolutions (Mnih et al. 2015)
_NATURE_CONVS = ((32, 8, 4), (64, 4, 2), (64, 3, 1))
#: std of a standard normal truncated to [-2, 2]: JAX's lecun_normal divides by it so the variance is 1/fan_in
_TRUNCATED_NORMAL_STD = 0.87962566103423978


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


def lecun_normal_(weight: th.Tensor) -> th.Tensor:
    """JAX's ``lecun_normal`` in place: a normal truncated at two std, scaled so the variance is ``1 / fan_in``."""
    fan_in = weight[0].numel()  # in_channels * kh * kw for a conv kernel (in_features for a linear one)
    std = (1.0 / fan_in) ** 0.5 / _TRUNCATED_NORMAL_STD
    return nn.init.trunc_normal_(weight, std=std, a=-2.0 * std, b=2.0 * std)


def _same_padding(size: int, kernel: int, stride: int) -> tuple[int, int]:
    """(before, after) padding of XLA's "SAME" (output ``ceil(size / stride)``; the odd pixel goes after)."""
    total = max((-(-size // stride) - 1) * stride + kernel - size, 0)
    return total // 2, total - total // 2


class NatureReleaseEncoder(nn.Module):
    """The ICVF release's Atari encoder: the three Nature DQN convolutions with a ReLU after each, flattened
    straight into the heads (no Linear), kernels lecun-normal and biases zero (flax's ``nn.Conv`` defaults).

    Input is the float batch SB3 preprocessing gives (uint8 / 255), as every encoder here takes; a uint8 batch
    is divided by 255 first, as the release's encoder does itself, so both give the same features.

    :param in_shape: ``(C, H, W)`` of the observations.
    :param padding: ``"valid"`` (no padding; 3136 features at 84x84, the PyTorch Nature CNN's trunk) or
        ``"same"`` (flax's default, which the release's ``nn.Conv`` calls use: 64x11x11 = 7744 at 84x84).
    """

    def __init__(self, in_shape: tuple[int, int, int], padding: str = "valid") -> None:
        super().__init__()
        if padding not in RELEASE_PADDINGS:
            raise ValueError(f"unknown padding {padding!r} for encoder 'nature_release'; valid: {RELEASE_PADDINGS}")
        c, h, w = (int(n) for n in in_shape)
        layers: list[nn.Module] = []
        for out, kernel, stride in _NATURE_CONVS:
            if padding == "same":
                (top, bottom), (left, right) = _same_padding(h, kernel, stride), _same_padding(w, kernel, stride)
                if top or bottom or left or right:
                    layers.append(nn.ZeroPad2d((left, right, top, bottom)))
                h, w = h + top + bottom, w + left + right
            if h < kernel or w < kernel:
                raise ValueError(
                    f"encoder 'nature_release' needs frames of at least 36x36 pixels (its three convolutions, "
                    f"8x8 stride 4, 4x4 stride 2 and 3x3 stride 1, leave nothing of a smaller one), got "
                    f"{in_shape[1]}x{in_shape[2]}"
                )
            conv = nn.Conv2d(c, out, kernel, stride=stride)
            lecun_normal_(conv.weight)
            nn.init.zeros_(conv.bias)
            layers += [conv, nn.ReLU()]
            c, h, w = out, (h - kernel) // stride + 1, (w - kernel) // stride + 1
        self.convs = nn.Sequential(*layers)
        self.flatten = nn.Flatten()
        self.features_dim = c * h * w

    def forward(self, x: th.Tensor) -> th.Tensor:
        if x.dtype == th.uint8:
            x = x.float() / 255.0
        return self.flatten(self.convs(x))


class SpatialSoftmaxEncoder(nn.Module):
    """Keypoints: three convolutions (5x5 stride 2, 3x3 stride 2, 3x3 stride 1; ReLU), a 1x1 convolution to
    ``keypoints`` maps, and each map's softmax-weighted mean position, (x, y) in [-1, 1] (Levine et al. 2016,
    robomimic's image encoder head). The features are coordinates, so they move smoothly with what each map
    tracks, wherever in the frame it is: the inductive bias for policies that must read positions and headings.

    :param in_channels: channels of the observations.
    :param channels: output channels of the three convolutions.
    :param keypoints: keypoint maps K (2K features).
    """

    def __init__(self, in_channels: int, channels: tuple[int, int, int] = (16, 32, 32), keypoints: int = 16) -> None:
        super().__init__()
        if len(channels) != 3 or int(keypoints) <= 0:
            raise ValueError(f"spatial_softmax takes three conv channels and keypoints > 0, got {channels}, {keypoints}")
        c1, c2, c3 = (int(c) for c in channels)
        self.convs = nn.Sequential(
            nn.Conv2d(in_channels, c1, 5, stride=2, padding=2), nn.ReLU(),
            nn.Conv2d(c1, c2, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(c2, c3, 3, stride=1, padding=1), nn.ReLU(),
            nn.Conv2d(c3, int(keypoints), 1),
        )
        #: log of the softmax's inverse temperature, learned (robomimic's ``learnable_temperature``)
        self.log_beta = nn.Parameter(th.zeros(()))

    def forward(self, x: th.Tensor) -> th.Tensor:
        maps = self.convs(x)
        b, k, h, w = maps.shape
        weights = th.softmax(maps.reshape(b, k, h * w) * self.log_beta.exp(), dim=-1).reshape(b, k, h, w)
        ys = th.linspace(-1.0, 1.0, h, device=x.device, dtype=maps.dtype)
        xs = th.linspace(-1.0, 1.0, w, device=x.device, dtype=maps.dtype)
        ex = (weights.sum(2) * xs).sum(-1)  # (B, K): the expected column of each map
        ey = (weights.sum(3) * ys).sum(-1)
        return th.cat([ex, ey], dim=1)


class EncoderFeaturesExtractor(BaseFeaturesExtractor):
    """An SB3 features extractor made of one of :data:`ENCODERS` (``encoder``, with ``encoder_kwargs``), untrained,
    e.g. ``policy_kwargs={"features_extractor_class": EncoderFeaturesExtractor, "features_extractor_kwargs":
    {"encoder": "spatial_softmax"}}``: the architecture a pretrained phi of that encoder has, from scratch."""

    def __init__(self, observation_space: gym.spaces.Box, encoder: str = "nature", **encoder_kwargs) -> None:
        module, dim = build_encoder(encoder, observation_space, **encoder_kwargs)
        super().__init__(observation_space, dim)
        self.encoder = module

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.encoder(observations)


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
    elif name == "nature_release":
        module = NatureReleaseEncoder(observation_space.shape, **kwargs)
    elif name == "spatial_softmax":
        module = SpatialSoftmaxEncoder(observation_space.shape[0], **kwargs)
    else:
        module = ImpalaEncoder(observation_space.shape[0], **kwargs)
    # channels-last weights make the convolutions run in NHWC, about twice as fast on CPU
    module = module.to(memory_format=th.channels_last)
    with th.no_grad():
        dim = module(th.zeros((1, *observation_space.shape))).shape[1]
    return module, int(dim)


__all__ = [
    "ENCODERS",
    "EncoderFeaturesExtractor",
    "RELEASE_PADDINGS",
    "ImpalaEncoder",
    "NatureReleaseEncoder",
    "SpatialSoftmaxEncoder",
    "build_encoder",
    "lecun_normal_",
]
