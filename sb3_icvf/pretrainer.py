"""The trainer every representation method shares, re-exported from :mod:`sb3_icvf.pretrain` (its parts).

``from sb3_icvf.pretrainer import Pretrainer, Batch, ...`` keeps working; new code imports from
:mod:`sb3_icvf.pretrain`.
"""

from __future__ import annotations

from sb3_icvf.pretrain.base import Batch, Pretrainer, find_cxx_compiler
from sb3_icvf.pretrain.checkpointing import check_method
from sb3_icvf.pretrain.config import MIXED_PRECISION, check_mixed_precision, coerce_config_numbers
from sb3_icvf.pretrain.reporting import StepProgressBar as _StepProgressBar  # noqa: F401  (the former private name)
from sb3_icvf.pretrain.sampling import batch_to_device

__all__ = [
    "MIXED_PRECISION",
    "Batch",
    "Pretrainer",
    "batch_to_device",
    "check_method",
    "check_mixed_precision",
    "coerce_config_numbers",
    "find_cxx_compiler",
]
