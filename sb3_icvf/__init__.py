"""sb3-icvf: intention-conditioned value functions (ICVF) for Stable-Baselines3.

Pre-train phi(s) on passive (action- and reward-free) data, then hand it to any SB3 learner as
its features extractor, or to the offline learners IQL, CQLSAC and CQLQRDQN.
"""

from sb3_icvf.algos import CQLQRDQN, CQLSAC, IQL
from sb3_icvf.baselines import METHODS, PAPER_ALPHA, load_pretrainer, make_pretrainer, paper_alpha
from sb3_icvf.data import GoalSampler, OfflineDataset, PassiveDataset
from sb3_icvf.errors import CorruptFileError
from sb3_icvf.extractor import (
    ICVFFeaturesExtractor,
    PretrainedFeaturesExtractor,
    icvf_policy_kwargs,
    pretrained_policy_kwargs,
)
from sb3_icvf.icvf import ICVF, PRESETS, ICVFConfig

__version__ = "0.1.0"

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
    "ICVFFeaturesExtractor",
    "OfflineDataset",
    "PassiveDataset",
    "PretrainedFeaturesExtractor",
    "__version__",
    "icvf_policy_kwargs",
    "load_pretrainer",
    "make_pretrainer",
    "paper_alpha",
    "pretrained_policy_kwargs",
]
