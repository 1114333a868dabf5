"""Probes: the MLP value-head probe and the statistics of IQL's advantage weights."""

from __future__ import annotations

import numpy as np
import pytest


def test_mlp_probe_reads_a_value_and_shows_a_small_scale_slows_it() -> None:
    from sb3_icvf.probes import mlp_probe_r2

    rng = np.random.default_rng(0)
    x = rng.standard_normal((2000, 4)).astype(np.float32)
    y = np.sin(2 * x[:, 0]) + x[:, 1] ** 2
    test = np.arange(2000) % 5 == 0
    good = mlp_probe_r2(x, y, test, hidden=(64, 64), steps=800)
    assert good > 0.8
    tiny = x * 1e-3  # the same information at a thousandth of the scale: the head learns it far slower
    assert mlp_probe_r2(tiny, y, test, hidden=(64, 64), steps=800) < good - 0.3
    assert mlp_probe_r2(tiny, y, test, hidden=(64, 64), steps=800, standardize=True) > 0.8
    with pytest.raises(ValueError, match="same rows"):
        mlp_probe_r2(x[:10], y, test)
    with pytest.raises(ValueError, match="finite"):
        mlp_probe_r2(np.full_like(x, np.nan), y, test)
    with pytest.raises(ValueError, match="held-out"):
        mlp_probe_r2(x, y, np.ones(2000, dtype=bool))


def test_mlp_probe_trains_an_encoder_end_to_end_on_uint8_rows() -> None:
    import torch as th

    from sb3_icvf.probes import mlp_probe_r2

    rng = np.random.default_rng(1)
    frames = rng.integers(0, 256, (1500, 2, 4, 4), dtype=np.uint8)
    y = frames[:, 0, 0, 0].astype(np.float64) / 255.0  # one pixel's brightness
    test = np.arange(1500) % 5 == 0

    class Flat(th.nn.Module):
        features_dim = 16

        def __init__(self) -> None:
            super().__init__()
            self.lin = th.nn.Linear(32, 16)

        def forward(self, x: th.Tensor) -> th.Tensor:
            return th.relu(self.lin(x.flatten(1)))

    assert mlp_probe_r2(frames, y, test, hidden=(32,), steps=600, encoder=Flat()) > 0.8


def test_mlp_probe_finetunes_a_pretrained_extractor(tmp_path) -> None:
    import torch as th

    from sb3_icvf.data import PassiveDataset
    from sb3_icvf.extractor import PretrainedFeaturesExtractor
    from sb3_icvf.icvf import ICVF
    from sb3_icvf.probes import mlp_probe_r2

    rng = np.random.default_rng(2)
    obs = rng.standard_normal((600, 3)).astype(np.float32)
    ends = np.zeros(600, dtype=bool)
    ends[49::50] = True
    data = PassiveDataset.from_arrays(obs, ends)
    ICVF(data, {"hidden_dims": (32, 8), "batch_size": 32}).fit(5).save(tmp_path / "icvf.pt")
    ext = PretrainedFeaturesExtractor(data.observation_space, tmp_path / "icvf.pt", freeze=False)
    before = [p.detach().clone() for p in ext.parameters()]
    test = np.arange(600) % 5 == 0
    r2 = mlp_probe_r2(obs, obs[:, 0], test, hidden=(32,), steps=200, encoder=ext)
    assert np.isfinite(r2)
    assert any(not th.equal(a, b) for a, b in zip(before, ext.parameters(), strict=True))  # trained


def test_advantage_weight_stats_measures_what_the_actor_imitates() -> None:
    from sb3_icvf.probes import advantage_weight_stats

    flat = advantage_weight_stats(np.zeros(100), temperature=1.0, max_weight=100.0)
    assert flat["ess_fraction"] == pytest.approx(1.0) and flat["weight_mean"] == pytest.approx(1.0)
    # one row with a huge advantage: clipped, and it dominates the effective sample
    adv = np.zeros(100)
    adv[0] = 50.0
    one = advantage_weight_stats(adv, temperature=1.0, max_weight=100.0)
    assert one["share_clipped"] == pytest.approx(0.01)
    assert one["ess_fraction"] == pytest.approx(199.0**2 / (100 * (100.0**2 + 99)))
    # the marked rows' share of the weight rises above their base rate when their advantages are higher
    marked = np.arange(100) < 25
    stats = advantage_weight_stats(np.where(marked, 1.0, 0.0), 1.0, 100.0, marked=marked)
    assert stats["marked_share"] == pytest.approx(0.25)
    assert stats["marked_weight_share"] == pytest.approx(25 * np.e / (25 * np.e + 75))
    assert advantage_weight_stats(np.ones(10), 0.0, 100.0)["weight_mean"] == 1.0  # temperature 0: plain BC
    with pytest.raises(ValueError, match="finite"):
        advantage_weight_stats(np.array([0.0, np.nan]), 1.0, 100.0)
    with pytest.raises(ValueError, match="non-empty"):
        advantage_weight_stats(np.array([]), 1.0, 100.0)
    with pytest.raises(ValueError, match="temperature"):
        advantage_weight_stats(np.zeros(3), -1.0, 100.0)
    with pytest.raises(ValueError, match="boolean"):
        advantage_weight_stats(np.zeros(3), 1.0, 100.0, marked=np.ones(3))
