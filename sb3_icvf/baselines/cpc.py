"""Contrastive RL / CPC (Oord et al. 2018; Eysenbach et al. 2022): InfoNCE between a state and its future.

Critic ``f(s, s_f) = phi(s)^T psi(s_f)``, ``s_f`` a future frame of the same episode at a geometric offset
(``p = 1 - gamma``), truncated at the episode end; the other rows' futures are the negatives, and the loss
is the cross-entropy of the logits matrix against the identity (optionally with a small penalty on
``mean(logsumexp(logits)^2)``). phi and psi share the encoder; phi(s) is handed on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import gymnasium as gym
import numpy as np
import torch as th
import torch.nn.functional as F

from sb3_icvf.baselines.base import BaselineConfig, BaselinePretrainer, RepresentationNetwork
from sb3_icvf.nets.ensemble import EnsembleMLP
from sb3_icvf.pretrain.base import Batch


@dataclass
class CPCConfig(BaselineConfig):
    """Contrastive RL's settings: the future's discount and the logsumexp penalty."""

    METHOD: ClassVar[str] = "cpc"

    gamma: float = 0.99  # future offset ~ Geometric(1 - gamma)
    logsumexp_penalty: float = 0.0  # weight of mean(logsumexp(logits)^2); 0 = off

    def validate(self) -> None:
        self.check_range("gamma", self.gamma, 0.0, 1.0)
        if self.logsumexp_penalty < 0:
            raise ValueError(f"logsumexp_penalty must be >= 0, got {self.logsumexp_penalty}")


class CPCNetwork(RepresentationNetwork):
    """Encoder, phi (states) and psi (futures), psi a second MLP on the shared encoder."""

    def __init__(self, config: CPCConfig, observation_space: gym.spaces.Box) -> None:
        super().__init__(config, observation_space)
        self.psi = EnsembleMLP(self.encoder_dim, config.hidden_dims, 1, config.final_activation)

    def logits(self, obs: th.Tensor) -> th.Tensor:
        """``phi(s) psi(s_f)^T`` from rows ``[s; s_f]``, ``(B, B)`` (one encoder pass)."""
        b = obs.shape[0] // 2
        enc = self.encoder(obs)
        return self.phi.forward_member(enc[:b], 0) @ self.psi.forward_member(enc[b:], 0).T


def build_cpc_network(config: CPCConfig, observation_space: gym.spaces.Box) -> CPCNetwork:
    """The contrastive critic's network."""
    return CPCNetwork(config, observation_space)


class CPC(BaselinePretrainer):
    """Contrastive RL on passive data (rows ``[s; s_f]``)."""

    METHOD = "cpc"
    CONFIG_CLASS = CPCConfig
    BUILDER = staticmethod(build_cpc_network)

    def _draw_chunk(self, chunk: int, n: int) -> tuple[np.ndarray, np.ndarray, None]:
        """``s`` uniform over transitions, ``s_f = s + Geometric(1 - gamma)``, clipped to the episode's end."""
        rng = self._rng(chunk)
        final = self._require_dataset().episode_last
        s = self._starts(rng, n)
        future = np.minimum(s + rng.geometric(1.0 - self.config.gamma, size=n), final[s])
        return np.stack([s, future]), np.zeros((0, n), dtype=np.float32), None

    def loss(self, batch: Batch) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """InfoNCE: cross-entropy of ``phi psi^T`` against the identity (plus the optional penalty)."""
        obs, _ = batch
        logits = self.network.logits(obs)
        labels = th.arange(logits.shape[0], device=logits.device)
        loss = F.cross_entropy(logits, labels)
        if self.config.logsumexp_penalty > 0:
            loss = loss + self.config.logsumexp_penalty * th.logsumexp(logits, 1).square().mean()
        info = {
            "accuracy": (logits.detach().argmax(1) == labels).float().mean(),
            "logits_mean": logits.detach().mean(),
        }
        return loss, info


__all__ = ["CPC", "CPCConfig", "CPCNetwork", "build_cpc_network"]
