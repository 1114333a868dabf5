"""``ICVFFeaturesExtractor``: a pretrained phi(s) as a drop-in SB3 ``features_extractor_class``.

    policy_kwargs = dict(features_extractor_class=ICVFFeaturesExtractor,
                         features_extractor_kwargs=dict(checkpoint="icvf.pt", freeze=True))

SB3 preprocesses observations (images / 255) before the extractor, exactly as the pretrainer
does, so phi sees the same input in both places. The architecture spec is copied into the
policy's ``features_extractor_kwargs``, so ``model.save()`` stores it and ``Algo.load()`` rebuilds
the extractor (weights from the zip) even after the checkpoint file is gone.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3.common.policies import BaseModel
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sb3_icvf.checkpoint import check_space_compatible, dict_to_space, load_checkpoint
from sb3_icvf.icvf import ICVFConfig, build_network
from sb3_icvf.nets.icvf_heads import MultilinearICVF

# method name in a checkpoint -> (config class, network builder); baselines register here too
NETWORK_BUILDERS: dict[str, tuple[type, Any]] = {"icvf": (ICVFConfig, build_network)}


def _spec_from_checkpoint(ckpt: dict[str, Any]) -> dict[str, Any]:
    return {
        "method": ckpt["method"],
        "config": ckpt["config"],
        "observation_space": ckpt["observation_space"],
        "features_dim": int(ckpt["features_dim"]),
    }


def _publish_spec(checkpoint: str, spec: dict[str, Any]) -> None:
    """Store ``spec`` in the calling policy's ``features_extractor_kwargs`` (the dict SB3 saves)."""
    frame = sys._getframe(1)
    for _ in range(8):
        frame = frame.f_back
        if frame is None:
            return
        owner = frame.f_locals.get("self")
        if isinstance(owner, BaseModel):
            kwargs = getattr(owner, "features_extractor_kwargs", None)
            if isinstance(kwargs, dict) and str(kwargs.get("checkpoint")) == checkpoint:
                kwargs["spec"] = spec
            return


class ICVFFeaturesExtractor(BaseFeaturesExtractor):
    """phi(s) of a pretrained checkpoint (the encoder and phi MLP of one ensemble member).

    :param observation_space: the policy's observation space; must match the checkpoint's.
    :param checkpoint: path of a checkpoint written by ``ICVF.save`` (or a baseline method).
    :param freeze: keep the representation fixed (no gradients) or finetune it with the policy.
    :param member: which ensemble member's phi to use.
    :param spec: architecture recorded by a previous construction; lets ``Algo.load`` rebuild
        the extractor when the checkpoint file no longer exists (the zip holds the weights).
    """

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        checkpoint: str | os.PathLike,
        freeze: bool = True,
        member: int = 0,
        spec: dict[str, Any] | None = None,
    ) -> None:
        path = Path(checkpoint)
        ckpt = None
        if path.exists() or spec is None:
            ckpt = load_checkpoint(path)
            spec = _spec_from_checkpoint(ckpt)
        method = spec["method"]
        if method not in NETWORK_BUILDERS:
            raise ValueError(f"checkpoint method {method!r} has no network builder; known: {sorted(NETWORK_BUILDERS)}")
        trained_space = dict_to_space(spec["observation_space"])
        check_space_compatible(trained_space, observation_space, f"checkpoint {path}")
        config_cls, builder = NETWORK_BUILDERS[method]
        network = builder(config_cls.from_dict(spec["config"]), trained_space)
        if not 0 <= member < network.ensemble_size:
            raise ValueError(f"member must lie in [0, {network.ensemble_size}), got {member}")
        if ckpt is not None:
            network.load_state_dict(ckpt["network"])
        super().__init__(observation_space, features_dim=int(network.features_dim))
        self.encoder = network.encoder
        self.phi = network.phi if isinstance(network, MultilinearICVF) else None
        self.member = member
        self.freeze = freeze
        self.checkpoint_path = str(checkpoint)
        if freeze:
            self.requires_grad_(False)
        _publish_spec(str(checkpoint), spec)

    def apply(self, fn: Any) -> ICVFFeaturesExtractor:
        """``nn.Module.apply``, except SB3's orthogonal re-initialisation (``init_weights``).

        PPO/A2C policies (``ortho_init=True``, the default) call
        ``features_extractor.apply(partial(init_weights, gain))``, which re-initialises every
        ``nn.Linear``/``nn.Conv2d`` and would silently erase a pretrained CNN encoder.
        """
        if getattr(getattr(fn, "func", fn), "__name__", None) == "init_weights":
            return self
        return super().apply(fn)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        x = self.encoder(observations)
        return x if self.phi is None else self.phi.forward_member(x, self.member)
