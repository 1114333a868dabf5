"""Batched image augmentation (random shift, contrast and brightness jitter) and its ICVF hook."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
import torch.nn.functional as F

from sb3_icvf.data import PassiveDataset
from sb3_icvf.data.augment import PAD_MODES, ImageAugmentation
from sb3_icvf.icvf import ICVF, ICVFConfig


def _batch(b: int = 16, c: int = 4, h: int = 12, w: int = 10, seed: int = 0) -> th.Tensor:
    return th.rand((b, c, h, w), generator=th.Generator().manual_seed(seed))


def _gen(seed: int) -> th.Generator:
    return th.Generator().manual_seed(seed)


def test_zero_settings_are_the_identity() -> None:
    x = _batch()
    assert ImageAugmentation()(x, _gen(0)) is x
    assert ImageAugmentation(pad=0, contrast=0.0, brightness=0.0).is_identity


@pytest.mark.parametrize("pad_mode", ["replicate", "constant"])
def test_shift_crops_a_window_of_the_padded_image(pad_mode: str) -> None:
    x = _batch(b=64)
    p = 2
    out = ImageAugmentation(pad=p, pad_mode=pad_mode)(x, _gen(1))
    assert out.shape == x.shape and out.dtype == x.dtype
    padded = F.pad(x, (p, p, p, p), mode=pad_mode)
    found = []
    for i in range(len(x)):  # brute force: which window of the padded image is sample i?
        hits = [
            (dy, dx)
            for dy in range(2 * p + 1)
            for dx in range(2 * p + 1)
            if th.equal(out[i], padded[i, :, dy : dy + x.shape[2], dx : dx + x.shape[3]])
        ]
        assert hits, f"sample {i} is not a crop of its padded image"
        found.append(hits[0])
    dys, dxs = zip(*found, strict=True)
    assert set(dys) == set(range(2 * p + 1)) and set(dxs) == set(range(2 * p + 1))  # U{0..2p} on both axes


def test_contrast_scales_the_demeaned_image() -> None:
    x = 0.4 + 0.2 * _batch()  # values in [0.4, 0.6]: no clamping at contrast 0.5
    out = ImageAugmentation(contrast=0.5)(x, _gen(2))
    centred, moved = (x - x.mean(dim=(1, 2, 3), keepdim=True)).flatten(1), (out - x.mean(dim=(1, 2, 3), keepdim=True)).flatten(1)
    scale = (centred * moved).sum(1) / centred.square().sum(1)  # least squares: out - mean = (1 + j_c)(x - mean)
    assert th.allclose(moved, scale[:, None] * centred, atol=1e-5)
    assert scale.min() >= 0.5 - 1e-5 and scale.max() <= 1.5 + 1e-5
    assert scale.std() > 0.05  # drawn per sample


def test_brightness_adds_an_offset_per_sample_and_stays_in_range() -> None:
    x = 0.4 + 0.2 * _batch()
    out = ImageAugmentation(brightness=0.3)(x, _gen(3))
    shift = (out - x).flatten(1)
    assert th.allclose(shift, shift[:, :1].expand_as(shift), atol=1e-6)
    assert shift.abs().max() <= 0.3 + 1e-6 and shift[:, 0].std() > 0.05
    strong = ImageAugmentation(pad=3, contrast=5.0, brightness=2.0)(_batch(), _gen(4))
    assert strong.min() >= 0.0 and strong.max() <= 1.0 and strong.shape == (16, 4, 12, 10)


def test_same_seed_same_output() -> None:
    aug = ImageAugmentation(pad=2, contrast=0.2, brightness=0.1)
    x = _batch()
    assert th.equal(aug(x, _gen(7)), aug(x, _gen(7)))
    assert not th.equal(aug(x, _gen(7)), aug(x, _gen(8)))
    assert th.equal(x, _batch())  # the input is untouched


def test_bad_settings_and_inputs() -> None:
    with pytest.raises(ValueError, match=r"unknown augmentation keys \['crop'\]; valid keys: \['pad'"):
        ImageAugmentation.from_dict({"crop": 4})
    for kw, match in [
        ({"pad": -1}, "pad must be"),
        ({"pad": 1.5}, "pad must be"),
        ({"contrast": -0.1}, "contrast must be"),
        ({"brightness": float("nan")}, "brightness must be"),
        ({"brightness": True}, "brightness must be"),
        ({"pad_mode": "reflect101"}, "unknown pad_mode"),
    ]:
        with pytest.raises(ValueError, match=match):
            ImageAugmentation(**kw)
    assert ImageAugmentation.from_dict({"contrast": "1e-1"}).contrast == 0.1  # YAML's reading of 1e-1
    aug = ImageAugmentation(pad=1)
    with pytest.raises(ValueError, match=r"shape \(B, C, H, W\)"):
        aug(th.rand(3, 8, 8))
    with pytest.raises(TypeError, match="after preprocessing"):
        aug(th.zeros((2, 1, 8, 8), dtype=th.uint8))


# ------------------------------------------------------------------------------------------- ICVF hook


def _frames(n: int = 60, seed: int = 0) -> PassiveDataset:
    frames = np.random.default_rng(seed).integers(0, 256, size=(n, 36, 36), dtype=np.uint8)
    ends = np.zeros(n, bool)
    ends[29::30] = True
    return PassiveDataset(frames, ends, frame_stack=2)


def _model(ds: PassiveDataset, **kw) -> ICVF:
    return ICVF(ds, encoder="nature", hidden_dims=(8,), batch_size=4, ensemble_size=1, device="cpu", **kw)


def test_icvf_augments_training_batches_only(tmp_path) -> None:
    ds = _frames()
    model = _model(ds, augmentation={"pad": 2, "brightness": 0.1})
    assert model.config.augmentation == {"pad": 2, "contrast": 0.0, "brightness": 0.1, "pad_mode": "replicate"}
    obs, _ = model.sample_batch(0)
    assert th.equal(obs, _model(ds).sample_batch(0)[0])  # sampling itself is not augmented
    augmented = model.augment_batch(obs, 0)
    assert augmented.shape == obs.shape and not th.equal(augmented, obs)
    assert th.equal(augmented, model.augment_batch(obs, 0)) and not th.equal(augmented, model.augment_batch(obs, 1))

    model.fit(2, log_interval=0)
    path = model.save(tmp_path / "aug.pt")
    back = ICVF.load(path, ds)
    assert back.augmentation == model.augmentation and back.config.augmentation == model.config.augmentation

    # a resumed run repeats the unbroken run's augmented batches, hence its losses
    unbroken = _model(ds, augmentation={"pad": 2, "brightness": 0.1}).fit(4, log_interval=0)
    _model(ds, augmentation={"pad": 2, "brightness": 0.1}).fit(2, log_interval=0, checkpoint_path=tmp_path / "r.pt")
    resumed = _model(ds, augmentation={"pad": 2, "brightness": 0.1}).fit(
        4, log_interval=0, checkpoint_path=tmp_path / "r.pt"
    )
    np.testing.assert_allclose(resumed.loss_history, unbroken.loss_history, rtol=1e-5)


def test_icvf_augmentation_errors() -> None:
    with pytest.raises(ValueError, match="unknown augmentation keys"):
        ICVFConfig(augmentation={"shift": 4})
    vectors = PassiveDataset(np.zeros((40, 3), np.float32), np.eye(40, dtype=bool)[-1])
    with pytest.raises(ValueError, match="augmentation needs image observations"):
        ICVF(vectors, augmentation={"pad": 1})
    assert ICVF(vectors, augmentation={"pad": 0}).augmentation is None  # the identity needs no images


# ------------------------------------------------------------------------------- per-batch crop (crop_mode)


def _marked(b: int = 32, c: int = 3, h: int = 12, w: int = 10) -> tuple[th.Tensor, th.Tensor]:
    """A zero batch with one marker pixel (value 1) per sample at a distinct interior position, and the positions."""
    rng = np.random.default_rng(0)
    where = th.as_tensor(np.stack([rng.integers(3, h - 3, b), rng.integers(3, w - 3, b)], 1))
    x = th.zeros((b, c, h, w))
    x[th.arange(b), :, where[:, 0], where[:, 1]] = 1.0
    return x, where


def _marker_shifts(out: th.Tensor, where: th.Tensor) -> set[tuple[int, int]]:
    """The (dy, dx) each sample's marker moved by (asserting it is still there, once per channel)."""
    shifts = set()
    for i in range(len(out)):
        hits = (out[i] == 1.0).nonzero()
        assert len(hits) == out.shape[1] and (hits[:, 1:] == hits[0, 1:]).all()
        shifts.add((int(hits[0, 1] - where[i, 0]), int(hits[0, 2] - where[i, 1])))
    return shifts


@pytest.mark.parametrize("pad_mode", ["replicate", "constant"])
def test_batch_crop_shifts_every_image_by_the_same_offset(pad_mode: str) -> None:
    x, where = _marked()
    aug = ImageAugmentation(pad=3, pad_mode=pad_mode, crop_mode="batch")
    offsets = set()
    for seed in range(12):
        out = aug(x, _gen(seed))
        assert out.shape == x.shape and out.dtype == x.dtype
        (shift,) = _marker_shifts(out, where)  # one shift for the whole batch
        offsets.add(shift)
        padded = F.pad(x, (3, 3, 3, 3), mode=pad_mode)
        dy, dx = 3 - shift[0], 3 - shift[1]
        assert th.equal(out, padded[:, :, dy : dy + x.shape[2], dx : dx + x.shape[3]])
    assert len(offsets) > 1 and all(abs(dy) <= 3 and abs(dx) <= 3 for dy, dx in offsets)  # drawn per call
    assert len(_marker_shifts(ImageAugmentation(pad=3, pad_mode=pad_mode)(x, _gen(0)), where)) > 1  # per sample


def test_batch_crop_keeps_per_sample_jitter_and_the_gather_path_agrees() -> None:
    x = _batch(b=32)
    aug = ImageAugmentation(pad=2, brightness=0.2, crop_mode="batch")
    out = aug(x, _gen(5))
    assert th.equal(out, aug(x, _gen(5))) and not th.equal(out, aug(x, _gen(6)))
    offsets = th.randint(0, 5, (2, 1), generator=_gen(9))
    sliced = aug._shift(x, offsets)  # CPU: one slice of the padded batch
    gathered = aug._shift(x, offsets.expand(2, 32).contiguous())  # the per-sample gather other devices take
    assert th.equal(sliced, gathered)
    for mode in PAD_MODES:
        one = ImageAugmentation(pad=2, pad_mode=mode)
        assert th.equal(one._shift(x, offsets), one._shift(x, offsets.expand(2, 32).contiguous()))


def test_per_sample_crop_matches_crop_after_pad() -> None:
    """The default path (a clamped-index gather for replicate) picks the same pixels as padding then cropping."""
    x = _batch(b=24, c=4, h=9, w=11)
    for mode in PAD_MODES:
        for p in (1, 4, 12):  # a pad wider than the frame too
            offsets = th.randint(0, 2 * p + 1, (2, 24), generator=_gen(p))
            out = ImageAugmentation(pad=p, pad_mode=mode)._shift(x, offsets)
            padded = F.pad(x, (p, p, p, p), mode=mode)
            expected = th.stack([padded[i, :, dy : dy + 9, dx : dx + 11] for i, (dy, dx) in enumerate(offsets.T.tolist())])
            assert th.equal(out, expected), (mode, p)


def test_jitter_leaves_the_input_untouched_without_a_shift() -> None:
    x = _batch()
    before = x.clone()
    out = ImageAugmentation(contrast=0.3, brightness=0.2)(x, _gen(1))
    assert th.equal(x, before) and not th.equal(out, x)


def test_crop_mode_validation_and_dict_form() -> None:
    with pytest.raises(ValueError, match=r"unknown crop_mode 'image'; valid modes: \('sample', 'batch'\)"):
        ImageAugmentation(pad=2, crop_mode="image")
    with pytest.raises(ValueError, match="unknown crop_mode"):
        ImageAugmentation.from_dict({"crop_mode": ["batch"]})
    # the default is left out of the dict: configs (and checkpoints) from before the field compare equal
    assert ImageAugmentation().to_dict() == {"pad": 0, "contrast": 0.0, "brightness": 0.0, "pad_mode": "replicate"}
    assert ImageAugmentation(pad=8, crop_mode="sample").to_dict() == ImageAugmentation(pad=8).to_dict()
    assert ImageAugmentation.from_dict({"pad": 8, "contrast": 0.1, "brightness": 0.1}).to_dict() == {
        "pad": 8, "contrast": 0.1, "brightness": 0.1, "pad_mode": "replicate"
    }
    batch = ImageAugmentation(pad=4, crop_mode="batch")
    assert batch.to_dict()["crop_mode"] == "batch" and ImageAugmentation.from_dict(batch.to_dict()) == batch
    assert "crop_mode" in ImageAugmentation.field_names()
    assert ImageAugmentation(crop_mode="batch").is_identity
    assert ICVFConfig(augmentation={"pad": 2}).augmentation == {
        "pad": 2, "contrast": 0.0, "brightness": 0.0, "pad_mode": "replicate"
    }
    assert ICVFConfig(augmentation={"pad": 2, "crop_mode": "batch"}).augmentation["crop_mode"] == "batch"


def test_icvf_trains_with_batch_crop(tmp_path) -> None:
    ds = _frames()
    model = _model(ds, augmentation={"pad": 2, "crop_mode": "batch"})
    assert model.augmentation == ImageAugmentation(pad=2, crop_mode="batch")
    model.fit(2, log_interval=0)
    assert np.isfinite(model.loss_history).all()
    back = ICVF.load(model.save(tmp_path / "batch.pt"), ds)
    assert back.augmentation == model.augmentation
