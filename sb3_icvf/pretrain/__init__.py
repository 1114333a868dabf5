"""Pre-training on passive data in parts: a method supplies its config, network builder, ``_draw_chunk`` and ``loss``.

- :mod:`~sb3_icvf.pretrain.base`: :class:`Pretrainer` (its docstring says how to add a method), the thin loop;
- :mod:`~sb3_icvf.pretrain.config`: :class:`PretrainConfig`, the config mixin, and config resolution;
- :mod:`~sb3_icvf.pretrain.sampling`: :class:`StepSampler`, batches as a pure function of the step;
- :mod:`~sb3_icvf.pretrain.checkpointing`: atomic checkpoints and exact resume;
- :mod:`~sb3_icvf.pretrain.reporting`: SB3's logger, callbacks and progress bar;
- :class:`sb3_icvf.distributed.DataParallel`: the one distributed mechanism (DDP around the method's loss).

The methods themselves are :class:`sb3_icvf.icvf.ICVF` and those of :mod:`sb3_icvf.baselines`, registered
by name in :mod:`sb3_icvf.methods`.
"""

from sb3_icvf.pretrain.base import Batch, Pretrainer, find_cxx_compiler
from sb3_icvf.pretrain.checkpointing import check_method
from sb3_icvf.pretrain.config import (
    MIXED_PRECISION,
    PretrainConfig,
    check_mixed_precision,
    coerce_config_numbers,
)
from sb3_icvf.pretrain.sampling import StepSampler, batch_to_device

__all__ = [
    "MIXED_PRECISION",
    "Batch",
    "PretrainConfig",
    "Pretrainer",
    "StepSampler",
    "batch_to_device",
    "check_method",
    "check_mixed_precision",
    "coerce_config_numbers",
    "find_cxx_compiler",
]
