"""CURL (Srinivas et al. 2020): contrast two augmentations of a frame, keys from a momentum encoder.

Query ``q = phi(aug1(s))``, key ``k = phi_key(aug2(s))`` with ``phi_key`` a Polyak copy (tau 0.05, as
CURL's code) of encoder and phi without gradient; bilinear logits ``q W k^T`` (W learned) minus the row
max, cross-entropy against the identity. Images are augmented by a random crop of the edge-padded
frame (CURL's shift), state vectors by small Gaussian noise (the usual stand-in).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import gymnasium as gym
import numpy as np
import torch as th
import torch.nn.functional as F
from stable_baselines3.common.preprocessing import is_image_space
from torch import nn

from sb3_icvf.baselines.base import BaselineConfig, BaselinePretrainer, RepresentationNetwork
from sb3_icvf.data.augment import ImageAugmentation
from sb3_icvf.pretrain.base import Batch


@dataclass
class CURLConfig(BaselineConfig):
    """CURL's settings: the key encoder's Polyak rate and the two augmentations."""

    METHOD: ClassVar[str] = "curl"

    tau: float = 0.05  # Polyak rate of the momentum key encoder, every step
    crop_pad: int = 4  # images: pad by this many pixels and crop back (a shift of up to 2 * pad)
    noise_std: float = 0.1  # state vectors: std of the Gaussian noise of each view

    def validate(self) -> None:
        self.check_range("tau", self.tau, 0.0, 1.0, closed_high=True)
        if self.crop_pad < 0 or self.noise_std < 0:
            raise ValueError(f"crop_pad and noise_std must be >= 0, got {self.crop_pad} and {self.noise_std}")


class CURLNetwork(RepresentationNetwork):
    """Encoder, phi and the bilinear matrix W (CURL initialises it uniform in [0, 1))."""

    def __init__(self, config: CURLConfig, observation_space: gym.spaces.Box) -> None:
        super().__init__(config, observation_space)
        self.W = nn.Parameter(th.rand(self.features_dim, self.features_dim))


def build_curl_network(config: CURLConfig, observation_space: gym.spaces.Box) -> CURLNetwork:
    """CURL's network (its momentum key encoder is the pretrainer's target copy)."""
    return CURLNetwork(config, observation_space)


class CURL(BaselinePretrainer):
    """CURL on passive frames: a batch is ``[aug1(s); aug2(s)]``, both views drawn from ``(seed, step)``."""

    METHOD = "curl"
    CONFIG_CLASS = CURLConfig
    BUILDER = staticmethod(build_curl_network)
    USES_TARGET = True  # the momentum key encoder

    def _draw_chunk(self, chunk: int, n: int) -> tuple[np.ndarray, np.ndarray, None]:
        """``s`` uniform over the rows that start a transition."""
        return self._starts(self._rng(chunk), n)[None], np.zeros((0, n), dtype=np.float32), None

    def _views(self, obs: th.Tensor, step: int) -> th.Tensor:
        """Two augmented views of a preprocessed batch, ``[aug1(s); aug2(s)]``, seeded by ``(seed, step)``."""
        views = []
        image = is_image_space(self.observation_space, check_channels=False, normalized_image=False)
        crop = ImageAugmentation(pad=self.config.crop_pad)
        for view in (1, 2):
            generator = self._generator(step, view)
            if image:
                views.append(crop(obs, generator))
            else:
                noise = th.randn(obs.shape, generator=generator, device=obs.device, dtype=obs.dtype)
                views.append(obs + self.config.noise_std * noise)
        return th.cat(views)

    def sample_batch(self, step: int | None = None) -> Batch:
        """The step's frames as two augmented views (preprocessed; ``config.augmentation`` comes on top)."""
        step = self.num_timesteps if step is None else step
        obs, floats = super().sample_batch(step)
        return self._views(obs, step), floats

    def loss(self, batch: Batch) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """Bilinear InfoNCE between queries of view 1 and momentum keys of view 2."""
        obs, _ = batch
        b = obs.shape[0] // 2
        q = self.network.embed(obs[:b])
        with th.no_grad():
            k = self.target_network.embed(obs[b:])
        logits = q @ self.network.W @ k.T
        logits = logits - logits.max(1, keepdim=True).values
        labels = th.arange(b, device=obs.device)
        loss = F.cross_entropy(logits, labels)
        return loss, {"accuracy": (logits.detach().argmax(1) == labels).float().mean()}


__all__ = ["CURL", "CURLConfig", "CURLNetwork", "build_curl_network"]
