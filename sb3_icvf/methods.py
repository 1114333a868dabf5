"""The registry of every pre-training method (the ICVF and the comparison methods), by the name checkpoints record.

Every method (``"icvf"``, ``"vip"``, ``"cpc"``, ``"curl"``, ``"apv"``) trains on a :class:`PassiveDataset`
through the same trainer loop (``fit`` with SB3 callbacks, progress bar and logger, atomic ``save`` /
``load``, resume), exposes ``representation(obs)`` and ``loss(batch)`` (the finetuning regulariser's
term), and writes checkpoints the features extractor loads. Pick one by name::

    model = make_pretrainer("vip", passive, preset="image", seed=0).fit(50_000)
    model.save("vip.pt")
    same = load_pretrainer("vip.pt")                 # the checkpoint names its method
    IQL(..., policy_kwargs=pretrained_policy_kwargs("vip.pt", freeze=False), passive_dataset=passive,
        representation_alpha=paper_alpha("vip", "xmagical"))

:mod:`sb3_icvf.baselines` re-exports these names (it holds the comparison methods' classes).
"""

from __future__ import annotations

import os
from typing import Any

import torch as th

from sb3_icvf.baselines.apv import APV
from sb3_icvf.baselines.cpc import CPC
from sb3_icvf.baselines.curl import CURL
from sb3_icvf.baselines.vip import VIP
from sb3_icvf.checkpoint import load_checkpoint
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.icvf import ICVF
from sb3_icvf.pretrain.base import Pretrainer

#: method name (as checkpoints record it) -> pretrainer class
METHODS: dict[str, type[Pretrainer]] = {cls.METHOD: cls for cls in (ICVF, VIP, CPC, CURL, APV)}

#: the ICVF paper's regulariser weight alpha per method and domain (its appendix table)
PAPER_ALPHA: dict[str, dict[str, float]] = {
    "icvf": {"antmaze": 100.0, "xmagical": 10.0, "atari": 10.0},
    "vip": {"antmaze": 10.0, "xmagical": 10.0, "atari": 10.0},
    "cpc": {"antmaze": 1.0, "xmagical": 1.0, "atari": 10.0},
    "curl": {"antmaze": 1.0, "xmagical": 1.0, "atari": 10.0},
    "apv": {"antmaze": 1000.0, "xmagical": 1.0, "atari": 10.0},
}
#: the domains :data:`PAPER_ALPHA` gives an alpha for
DOMAINS = ("antmaze", "xmagical", "atari")


def method_class(method: str) -> type[Pretrainer]:
    """The pretrainer class of ``method``; an unknown name is an error that lists the valid ones."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; valid methods: {sorted(METHODS)}")
    return METHODS[method]


def make_pretrainer(
    method: str,
    dataset: PassiveDataset | None,
    config: Any = None,
    *,
    preset: str | None = None,
    seed: int | None = None,
    device: th.device | str = "auto",
    **kwargs: Any,
) -> Pretrainer:
    """A fresh pretrainer of ``method`` on ``dataset``: ``config`` (its config or a dict; unknown keys are
    errors), ``preset`` ("state" / "image"), ``seed`` and further overrides as keyword arguments."""
    cls = method_class(method)
    if seed is not None:
        kwargs["seed"] = int(seed)
    return cls(dataset, config, preset=preset, device=device, **kwargs)


def load_pretrainer(
    path: str | os.PathLike, dataset: PassiveDataset | None = None, device: th.device | str = "auto", **kwargs: Any
) -> Pretrainer:
    """Rebuild the pretrainer a checkpoint holds, whatever its method (read from the checkpoint)."""
    method = load_checkpoint(path)["method"]
    if method not in METHODS:
        raise ValueError(f"checkpoint {path} holds method {method!r}, which has no pretrainer; known: {sorted(METHODS)}")
    return METHODS[method].load(path, dataset, device, **kwargs)


def paper_alpha(method: str | os.PathLike, domain: str) -> float:
    """The paper's regulariser weight for ``method`` (a name, or a checkpoint whose method is read) in ``domain``."""
    if domain not in DOMAINS:
        raise ValueError(f"unknown domain {domain!r}; valid domains: {DOMAINS}")
    name = str(method)
    if name not in PAPER_ALPHA:
        if not os.path.exists(name):
            raise ValueError(f"unknown method {name!r}; valid methods: {sorted(PAPER_ALPHA)} (or a checkpoint path)")
        name = load_checkpoint(name)["method"]
        if name not in PAPER_ALPHA:
            raise ValueError(f"the paper gives no alpha for method {name!r}; it does for {sorted(PAPER_ALPHA)}")
    return PAPER_ALPHA[name][domain]


__all__ = [
    "DOMAINS",
    "METHODS",
    "PAPER_ALPHA",
    "load_pretrainer",
    "make_pretrainer",
    "method_class",
    "paper_alpha",
]
