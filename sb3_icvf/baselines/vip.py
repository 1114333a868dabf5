"""VIP (Ma et al. 2022, Value-Implicit Pre-Training): a goal-conditioned value as a distance in phi-space.

``V(s; g) = -||phi(s) - phi(g)||``; from a trajectory segment (``s0`` its first frame, ``g`` its last,
``(s, s')`` a consecutive pair inside it, ``r = 0`` if ``s`` is ``g`` else ``-1``) the loss is the dual
``(1 - gamma) E[-V(s0; g)] + log E[exp(-(r + gamma V(s'; g) - V(s; g)))]`` (the log-mean-exp over the batch;
the sign inside the exponential is that of VIP's public code),
plus VIP's small L1/L2 penalty on phi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import gymnasium as gym
import numpy as np
import torch as th

from sb3_icvf.baselines.base import BaselineConfig, BaselinePretrainer, RepresentationNetwork
from sb3_icvf.pretrain.base import Batch


@dataclass
class VIPConfig(BaselineConfig):
    """VIP's settings (gamma and the penalties of the public code)."""

    METHOD: ClassVar[str] = "vip"

    gamma: float = 0.98
    l1_weight: float = 1e-5  # L1 norm of phi, as the public code
    l2_weight: float = 1e-5  # L2 norm of phi

    def validate(self) -> None:
        self.check_range("gamma", self.gamma, 0.0, 1.0)
        if self.l1_weight < 0 or self.l2_weight < 0:
            raise ValueError("l1_weight and l2_weight must be >= 0")


def build_vip_network(config: VIPConfig, observation_space: gym.spaces.Box) -> RepresentationNetwork:
    """VIP's network: the encoder and phi (no heads)."""
    return RepresentationNetwork(config, observation_space)


def _value(x: th.Tensor, g: th.Tensor) -> th.Tensor:
    """``-||x - g||``, with a zero (not NaN) gradient where ``x == g``."""
    return -th.sqrt((x - g).square().sum(-1) + 1e-12)


class VIP(BaselinePretrainer):
    """VIP on passive data (rows ``[s0; s; s'; g]`` of one segment per sample, float ``r``)."""

    METHOD = "vip"
    CONFIG_CLASS = VIPConfig
    BUILDER = staticmethod(build_vip_network)

    def _draw_chunk(self, chunk: int, n: int) -> tuple[np.ndarray, np.ndarray, None]:
        """A segment per sample: start uniform over transitions, end uniform after it, ``s`` uniform inside."""
        rng = self._rng(chunk)
        final = self._require_dataset().episode_last
        start = self._starts(rng, n)
        end = start + 1 + np.floor(rng.random(n) * (final[start] - start)).astype(np.int64)
        s = start + np.floor(rng.random(n) * (end - start + 1)).astype(np.int64)
        s_next = np.minimum(s + 1, end)
        reward = (s == end).astype(np.float32) - 1.0
        return np.stack([start, s, s_next, end]), reward[None], None

    def loss(self, batch: Batch) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """VIP's dual objective on ``([s0; s; s'; g], r)``."""
        obs, floats = batch
        b = obs.shape[0] // 4
        e = self.network.embed(obs)
        e0, es, es1, eg = e[:b], e[b : 2 * b], e[2 * b : 3 * b], e[3 * b :]
        gamma = self.config.gamma
        v0, vs, vs1 = _value(e0, eg), _value(es, eg), _value(es1, eg)
        # exp(-(r + gamma V(s') - V(s))) as VIP's public code (and its paper's eq. with r = -1: exp(S(s) + 1 - gamma
        # S(s'))); with the opposite sign a collapsed phi (V = 0 everywhere) would be the minimiser
        log_mean_exp = th.logsumexp(-(floats[0] + gamma * vs1 - vs), 0) - math.log(b)
        value_loss = (1.0 - gamma) * (-v0).mean() + log_mean_exp
        penalty = self.config.l1_weight * e.abs().sum(-1).mean() + self.config.l2_weight * e.norm(dim=-1).mean()
        info = {"v0": v0.detach().mean(), "value_loss": value_loss.detach()}
        return value_loss + penalty, info


__all__ = ["VIP", "VIPConfig", "build_vip_network"]
