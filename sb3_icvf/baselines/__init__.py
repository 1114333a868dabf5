"""The paper's comparison methods (VIP, CPC, CURL, APV) as pretrainers with the ICVF's interface.

Each trains on a :class:`PassiveDataset` through the ICVF's trainer loop and writes checkpoints the
features extractor loads. The registry of all methods (``METHODS``, ``make_pretrainer``,
``load_pretrainer``, ``paper_alpha``, ...) lives in :mod:`sb3_icvf.methods`; its names are re-exported
here too, so ``from sb3_icvf.baselines import make_pretrainer`` keeps working.
"""

from __future__ import annotations

from typing import Any

from sb3_icvf.baselines.apv import APV, APVConfig
from sb3_icvf.baselines.base import BaselineConfig, BaselinePretrainer
from sb3_icvf.baselines.cpc import CPC, CPCConfig
from sb3_icvf.baselines.curl import CURL, CURLConfig
from sb3_icvf.baselines.vip import VIP, VIPConfig

# sb3_icvf.methods imports this package's classes, so its names are looked up on use (no import cycle), and
# always read from sb3_icvf.methods (one definition: patching it there is seen here)
_REGISTRY = frozenset({"DOMAINS", "METHODS", "PAPER_ALPHA", "load_pretrainer", "make_pretrainer", "method_class",
                       "paper_alpha"})


def __getattr__(name: str) -> Any:
    """The registry names of :mod:`sb3_icvf.methods`, re-exported (not deprecated)."""
    if name in _REGISTRY:
        from sb3_icvf import methods

        return getattr(methods, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """The module's names plus the re-exported registry, for ``dir()`` and completion."""
    return sorted(set(globals()) | _REGISTRY)


__all__ = [
    "APV",
    "CPC",
    "CURL",
    "DOMAINS",
    "METHODS",
    "PAPER_ALPHA",
    "VIP",
    "APVConfig",
    "BaselineConfig",
    "BaselinePretrainer",
    "CPCConfig",
    "CURLConfig",
    "VIPConfig",
    "load_pretrainer",
    "make_pretrainer",
    "method_class",
    "paper_alpha",
]
