"""Deprecated: ``[s, phi(s)]`` is ``PretrainedFeaturesExtractor(..., include_state=True)`` now.

The old names still work (models saved with them load) and warn with the new spelling.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym

from sb3_icvf._deprecation import deprecated_names
from sb3_icvf.extractor import PretrainedFeaturesExtractor, pretrained_policy_kwargs


class _StateAndPretrainedExtractor(PretrainedFeaturesExtractor):
    """``PretrainedFeaturesExtractor`` with ``include_state=True`` (what models saved under the old name load)."""

    def __init__(self, observation_space: gym.spaces.Box, checkpoint: str | os.PathLike, **kwargs: Any) -> None:
        kwargs.pop("include_state", None)
        super().__init__(observation_space, checkpoint, include_state=True, **kwargs)


def _state_and_pretrained_policy_kwargs(checkpoint: str | os.PathLike, **kwargs: Any) -> dict[str, Any]:
    """``pretrained_policy_kwargs(checkpoint, include_state=True, ...)``."""
    return pretrained_policy_kwargs(checkpoint, include_state=True, **kwargs)


_DEPRECATED = {
    "StateAndPretrainedExtractor": (_StateAndPretrainedExtractor,
                                    "sb3_icvf.PretrainedFeaturesExtractor(..., include_state=True)"),
    "state_and_pretrained_policy_kwargs": (_state_and_pretrained_policy_kwargs,
                                           "sb3_icvf.pretrained_policy_kwargs(..., include_state=True)"),
}


__getattr__ = deprecated_names("sb3_icvf.extractor_concat", _DEPRECATED)


__all__: list[str] = []  # only deprecated names are left here, reached through __getattr__
