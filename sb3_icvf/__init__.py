"""sb3-icvf: intention-conditioned value functions (ICVF) for Stable-Baselines3.

Pre-train phi(s) on passive (action- and reward-free) data, then hand it to any SB3 learner as
its features extractor, or to the offline learners IQL, CQLSAC and CQLQRDQN.
"""

from typing import Any

from sb3_icvf._deprecation import deprecated_names
from sb3_icvf.algos import CQLQRDQN, CQLSAC, IQL
from sb3_icvf.data import GoalSampler, OfflineDataset, PassiveDataset
from sb3_icvf.errors import CorruptFileError
from sb3_icvf.extractor import PretrainedFeaturesExtractor, pretrained_policy_kwargs
from sb3_icvf.icvf import ICVF, PRESETS, ICVFConfig
from sb3_icvf.methods import METHODS, PAPER_ALPHA, load_pretrainer, make_pretrainer, paper_alpha

__version__ = "0.1.0"

# the old names of package-level exports -> (the object, its new spelling)
_DEPRECATED: dict[str, tuple[Any, str]] = {
    "ICVFFeaturesExtractor": (PretrainedFeaturesExtractor, "sb3_icvf.PretrainedFeaturesExtractor"),
    "icvf_policy_kwargs": (pretrained_policy_kwargs, "sb3_icvf.pretrained_policy_kwargs"),
}


__getattr__ = deprecated_names("sb3_icvf", _DEPRECATED)


__all__ = [
    "CQLQRDQN",
    "CQLSAC",
    "CorruptFileError",
    "ICVF",
    "IQL",
    "METHODS",
    "PAPER_ALPHA",
    "PRESETS",
    "GoalSampler",
    "ICVFConfig",
    "OfflineDataset",
    "PassiveDataset",
    "PretrainedFeaturesExtractor",
    "__version__",
    "load_pretrainer",
    "make_pretrainer",
    "paper_alpha",
    "pretrained_policy_kwargs",
]
