"""The two reference configs the pre-training benchmarks time (``scripts/bench_pretrain.py``,
``scripts/bench_distributed.py``): (a) 29-d state vectors and (b) 64x64x3 uint8 frames, random data of
the reference sizes, and the ICVF each config trains."""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_icvf.data.passive import PassiveDataset


def _episodes(n: int, length: int) -> np.ndarray:
    ends = np.zeros(n, dtype=bool)
    ends[length - 1 :: length] = True
    return ends


def state_dataset(seed: int = 0) -> PassiveDataset:
    """100k 29-d observations in 1000-step episodes."""
    obs = np.random.default_rng(seed).standard_normal((100_000, 29)).astype(np.float32)
    return PassiveDataset.from_arrays(obs, _episodes(len(obs), 1000))


def image_dataset(seed: int = 0) -> PassiveDataset:
    """5k 64x64x3 uint8 frames in 100-step episodes."""
    frames = np.random.default_rng(seed).integers(0, 256, size=(5_000, 64, 64, 3), dtype=np.uint8)
    return PassiveDataset.from_arrays(frames, _episodes(len(frames), 100))


def state_model(seed: int = 0, dataset: PassiveDataset | None = None, device: str = "cpu", **kw: Any) -> Any:
    """(a) 29-d observations, [256, 256], d 256, ensemble 2, batch 256."""
    from sb3_icvf.icvf import ICVF

    ds = state_dataset(seed) if dataset is None else dataset
    return ICVF(ds, preset="state", hidden_dims=(256, 256), ensemble_size=2, batch_size=256, seed=seed,
                device=device, **kw)


def image_model(seed: int = 0, dataset: PassiveDataset | None = None, device: str = "cpu", **kw: Any) -> Any:
    """(b) 64x64x3 uint8 frames, IMPALA encoder, batch 64."""
    from sb3_icvf.icvf import ICVF

    ds = image_dataset(seed) if dataset is None else dataset
    return ICVF(ds, preset="image", hidden_dims=(256, 256), ensemble_size=2, seed=seed, device=device, **kw)


__all__ = ["image_dataset", "image_model", "state_dataset", "state_model"]
