"""APV-like next-state prediction (Seo et al. 2022) with a latent stochastic model.

The ICVF paper's "next-state prediction using a latent stochastic model", as a small action-free
latent model: a Gaussian prior ``p(z' | phi(s))`` over the next step's latent, a posterior
``q(z' | phi(s'))``, and a decoder ``p(s' | z')`` (an MLP for vectors, transposed convolutions for
images). The loss is the ELBO: the Gaussian (unit variance) reconstruction of ``s'`` from a posterior
sample, plus ``KL(q || p)`` with DreamerV2's KL balancing (0.8 on the prior's side). phi(s) is handed on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import gymnasium as gym
import numpy as np
import torch as th
import torch.nn.functional as F
from stable_baselines3.common.preprocessing import is_image_space
from torch import nn

from sb3_icvf.baselines.base import BaselineConfig, BaselinePretrainer, RepresentationNetwork, mlp
from sb3_icvf.pretrain.base import Batch


@dataclass
class APVConfig(BaselineConfig):
    """The latent model's sizes and the ELBO's KL weight and balance."""

    METHOD: ClassVar[str] = "apv"

    latent_dim: int = 32  # size of the Gaussian latent z
    head_dims: tuple[int, ...] = (256,)  # hidden layers of the prior and posterior heads and the vector decoder
    decoder_channels: int = 32  # channels of the image decoder's transposed convolutions
    kl_weight: float = 1.0  # weight of the KL term of the ELBO
    kl_balance: float = 0.8  # share of the KL gradient that trains the prior (DreamerV2's balancing)
    min_std: float = 0.1  # floor of the Gaussians' standard deviations

    def validate(self) -> None:
        self.head_dims = tuple(int(h) for h in self.head_dims)
        if self.latent_dim < 1 or self.decoder_channels < 1 or any(h <= 0 for h in self.head_dims):
            raise ValueError("latent_dim, decoder_channels and head_dims must be positive")
        self.check_range("kl_balance", self.kl_balance, 0.0, 1.0, closed_high=True)
        if self.kl_weight < 0 or self.min_std <= 0:
            raise ValueError(f"kl_weight must be >= 0 and min_std > 0, got {self.kl_weight} and {self.min_std}")


class ImageDecoder(nn.Module):
    """Latent -> ``(C, H, W)`` image: a linear map to ``H/8 x W/8`` (rounded up), three x2 transposed
    convolutions, cropped to ``H x W``."""

    def __init__(self, latent_dim: int, shape: tuple[int, ...], channels: int) -> None:
        super().__init__()
        self.shape = tuple(int(s) for s in shape)
        c, h, w = self.shape
        self.h0, self.w0, self.channels = math.ceil(h / 8), math.ceil(w / 8), channels
        self.linear = nn.Linear(latent_dim, channels * self.h0 * self.w0)
        self.deconv = nn.Sequential(
            nn.ConvTranspose2d(channels, channels, 4, 2, 1), nn.ReLU(),
            nn.ConvTranspose2d(channels, channels, 4, 2, 1), nn.ReLU(),
            nn.ConvTranspose2d(channels, c, 4, 2, 1),
        )

    def forward(self, z: th.Tensor) -> th.Tensor:
        x = th.relu(self.linear(z)).view(-1, self.channels, self.h0, self.w0)
        return self.deconv(x)[:, :, : self.shape[1], : self.shape[2]]


class APVNetwork(RepresentationNetwork):
    """Encoder, phi, the prior and posterior heads (mean and pre-softplus std) and the decoder."""

    def __init__(self, config: APVConfig, observation_space: gym.spaces.Box) -> None:
        super().__init__(config, observation_space)
        d, latent = self.features_dim, config.latent_dim
        self.prior = mlp(d, config.head_dims, 2 * latent)
        self.posterior = mlp(d, config.head_dims, 2 * latent)
        self.min_std = config.min_std
        if is_image_space(observation_space, check_channels=False, normalized_image=False):
            self.decoder: nn.Module = ImageDecoder(latent, observation_space.shape, config.decoder_channels)
        else:
            self.decoder = nn.Sequential(
                mlp(latent, config.head_dims, int(np.prod(observation_space.shape))),
                nn.Unflatten(1, tuple(observation_space.shape)),
            )

    def gaussian(self, head: nn.Module, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Mean and standard deviation (softplus + ``min_std``) of a head's Gaussian."""
        mean, raw_std = head(features).chunk(2, dim=-1)
        return mean, F.softplus(raw_std) + self.min_std


def build_apv_network(config: APVConfig, observation_space: gym.spaces.Box) -> APVNetwork:
    """The latent next-state model."""
    return APVNetwork(config, observation_space)


def gaussian_kl(mean_q: th.Tensor, std_q: th.Tensor, mean_p: th.Tensor, std_p: th.Tensor) -> th.Tensor:
    """``KL(N(mean_q, std_q) || N(mean_p, std_p))`` summed over the last axis."""
    var_ratio = (std_q / std_p).square()
    t = ((mean_q - mean_p) / std_p).square()
    return 0.5 * (var_ratio + t - 1.0 - var_ratio.log()).sum(-1)


class APV(BaselinePretrainer):
    """Latent next-state prediction on passive data (rows ``[s; s']``)."""

    METHOD = "apv"
    CONFIG_CLASS = APVConfig
    BUILDER = staticmethod(build_apv_network)

    def _draw_chunk(self, chunk: int, n: int) -> tuple[np.ndarray, np.ndarray, None]:
        """Uniform transitions ``(s, s')``."""
        s = self._starts(self._rng(chunk), n)
        return np.stack([s, s + 1]), np.zeros((0, n), dtype=np.float32), None

    def loss(self, batch: Batch) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """The ELBO: reconstruction of ``s'`` from ``z' ~ q(. | phi(s'))`` plus the balanced KL to ``p(. | phi(s))``."""
        obs, _ = batch
        net = self.network
        b = obs.shape[0] // 2
        ph = net.embed(obs)
        mean_p, std_p = net.gaussian(net.prior, ph[:b])
        mean_q, std_q = net.gaussian(net.posterior, ph[b:])
        z = mean_q + std_q * th.randn_like(std_q)
        target = obs[b:]
        reconstruction = 0.5 * (net.decoder(z) - target).square().flatten(1).sum(1).mean()
        balance = self.config.kl_balance
        kl_prior = gaussian_kl(mean_q.detach(), std_q.detach(), mean_p, std_p).mean()  # trains the prior
        kl_post = gaussian_kl(mean_q, std_q, mean_p.detach(), std_p.detach()).mean()  # trains the posterior
        kl = balance * kl_prior + (1.0 - balance) * kl_post
        loss = reconstruction + self.config.kl_weight * kl
        return loss, {"reconstruction": reconstruction.detach(), "kl": kl_prior.detach()}


__all__ = ["APV", "APVConfig", "APVNetwork", "build_apv_network", "gaussian_kl"]
