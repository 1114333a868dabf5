"""``PretrainedFeaturesExtractor`` (alias ``ICVFFeaturesExtractor``): a pretrained phi(s) as a drop-in SB3
``features_extractor_class``, for a checkpoint of any method (the ICVF or one of :mod:`sb3_icvf.baselines`).

    model = PPO("MlpPolicy", env, policy_kwargs=icvf_policy_kwargs("icvf.pt", freeze=True))

SB3 preprocesses observations (images / 255) before the extractor, exactly as the pretrainer
does, so phi sees the same input in both places. :func:`icvf_policy_kwargs` reads the checkpoint's
architecture spec up front and puts it in ``features_extractor_kwargs``, so ``model.save()`` stores
it and ``Algo.load()`` rebuilds the extractor (weights from the zip) even after the checkpoint file
is gone. The hand-written form ``dict(features_extractor_class=ICVFFeaturesExtractor,
features_extractor_kwargs=dict(checkpoint="icvf.pt"))`` works too, but its zip names only the file,
so loading it needs the checkpoint.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sb3_icvf.baselines import METHODS
from sb3_icvf.checkpoint import check_space_compatible, dict_to_space, load_checkpoint
from sb3_icvf.icvf import ICVFConfig, build_network

# method name in a checkpoint -> (config class, network builder); every registered pretrainer is here
NETWORK_BUILDERS: dict[str, tuple[type, Any]] = {"icvf": (ICVFConfig, build_network)}
NETWORK_BUILDERS.update({name: (cls.CONFIG_CLASS, cls.BUILDER) for name, cls in METHODS.items() if name != "icvf"})


def _spec_from_checkpoint(ckpt: dict[str, Any]) -> dict[str, Any]:
    """The architecture part of a checkpoint: what rebuilding its network needs, without the weights."""
    return {
        "method": ckpt["method"],
        "config": ckpt["config"],
        "observation_space": ckpt["observation_space"],
        "features_dim": int(ckpt["features_dim"]),
    }


class PretrainedFeaturesExtractor(BaseFeaturesExtractor):
    """phi(s) of a pretrained checkpoint of any method (the encoder and phi MLP of one ensemble member).

    :param observation_space: the policy's observation space; must match the checkpoint's.
    :param checkpoint: path of a checkpoint written by ``ICVF.save`` or a baseline method's ``save``.
    :param freeze: keep the representation fixed (no gradients) or finetune it with the policy.
    :param member: which ensemble member's phi to use.
    :param spec: the checkpoint's architecture, recorded by :func:`icvf_policy_kwargs`; lets
        ``Algo.load`` rebuild the extractor when the checkpoint file no longer exists (the zip holds
        the weights). Without it the checkpoint file must exist.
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
            try:
                ckpt = load_checkpoint(path)
            except FileNotFoundError as exc:
                raise FileNotFoundError(
                    f"{exc}; the policy's features_extractor_kwargs record no architecture 'spec' to rebuild it "
                    "from (a model built with policy_kwargs=icvf_policy_kwargs(checkpoint) loads without the file)"
                ) from exc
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
        self.phi = getattr(network, "phi", None)  # None: a method whose representation is its encoder
        self.member = member
        self.freeze = freeze
        self.checkpoint_path = str(checkpoint)
        self.spec = spec
        if freeze:
            self.requires_grad_(False)

    def apply(self, fn: Any) -> PretrainedFeaturesExtractor:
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


#: the name this extractor had when it loaded ICVF checkpoints only (saved models and old code keep working)
ICVFFeaturesExtractor = PretrainedFeaturesExtractor


def icvf_extractor_kwargs(checkpoint: str | os.PathLike, *, freeze: bool = True, member: int = 0) -> dict[str, Any]:
    """``features_extractor_kwargs`` for :class:`PretrainedFeaturesExtractor` with the checkpoint's architecture
    recorded now, so a saved model rebuilds the extractor from its zip alone."""
    return {
        "checkpoint": str(checkpoint),
        "freeze": bool(freeze),
        "member": int(member),
        "spec": _spec_from_checkpoint(load_checkpoint(checkpoint)),
    }


def icvf_policy_kwargs(
    checkpoint: str | os.PathLike, *, freeze: bool = True, member: int = 0, **policy_kwargs: Any
) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` using phi(s) of ``checkpoint`` (plus any other ``policy_kwargs``), its spec
    recorded up front so ``Algo.load`` works after the checkpoint file is deleted."""
    taken = sorted({"features_extractor_class", "features_extractor_kwargs"} & set(policy_kwargs))
    if taken:
        raise TypeError(f"icvf_policy_kwargs sets {taken} itself; pass freeze= / member= instead")
    return {
        **policy_kwargs,
        "features_extractor_class": PretrainedFeaturesExtractor,
        "features_extractor_kwargs": icvf_extractor_kwargs(checkpoint, freeze=freeze, member=member),
    }


#: the same for any method's checkpoint (the ICVF's or a baseline's): the names say what they take
pretrained_policy_kwargs = icvf_policy_kwargs
pretrained_extractor_kwargs = icvf_extractor_kwargs
