"""``StateAndPretrainedExtractor``: the raw (flat) observation beside a pretrained phi(s), ``[s, phi(s)]``.

A learner whose heads read phi(s) alone can lose what the raw state carries exactly (a heading the actor needs
to a hundredth of a radian, say); with ``[s, phi(s)]`` the heads keep the state and gain the representation.
For flat (State) observations only; images have no compact raw form to append.

    model = IQL("MlpPolicy", env, dataset=data,
                policy_kwargs=state_and_pretrained_policy_kwargs("icvf.pt", share_features_extractor=True))
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

from sb3_icvf.extractor import PretrainedFeaturesExtractor, icvf_extractor_kwargs


class StateAndPretrainedExtractor(PretrainedFeaturesExtractor):
    """``[flatten(s), phi(s)]``: the observation, then the checkpoint's representation (frozen or finetuned).

    Takes :class:`PretrainedFeaturesExtractor`'s arguments; the observation space must be a flat ``Box``.
    """

    def __init__(self, observation_space: gym.spaces.Box, checkpoint: str | os.PathLike, **kwargs: Any) -> None:
        if not isinstance(observation_space, gym.spaces.Box) or len(observation_space.shape) != 1:
            raise ValueError(
                "StateAndPretrainedExtractor needs a flat Box observation space (a State observation), got "
                f"{observation_space}; for images use PretrainedFeaturesExtractor"
            )
        super().__init__(observation_space, checkpoint, **kwargs)
        self.phi_dim = self._features_dim
        self._features_dim = int(np.prod(observation_space.shape)) + self.phi_dim

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return th.cat([observations.flatten(1).float(), super().forward(observations)], dim=1)


def state_and_pretrained_policy_kwargs(
    checkpoint: str | os.PathLike, *, freeze: bool = True, member: int = 0, **policy_kwargs: Any
) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` whose extractor is ``[s, phi(s)]`` of ``checkpoint`` (architecture recorded, so
    ``Algo.load`` works without the checkpoint file), plus any other ``policy_kwargs``."""
    taken = sorted({"features_extractor_class", "features_extractor_kwargs"} & set(policy_kwargs))
    if taken:
        raise TypeError(f"state_and_pretrained_policy_kwargs sets {taken} itself; pass freeze= / member= instead")
    return {
        **policy_kwargs,
        "features_extractor_class": StateAndPretrainedExtractor,
        "features_extractor_kwargs": icvf_extractor_kwargs(checkpoint, freeze=freeze, member=member),
    }


__all__ = ["StateAndPretrainedExtractor", "state_and_pretrained_policy_kwargs"]
