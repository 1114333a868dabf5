"""Batched image augmentation for video frames, as the ICVF paper's appendix describes (Atari videos).

Three stages on a preprocessed float batch ``(B, C, H, W)`` (values in [0, 1]), each one tensor op for the
whole batch, with per-sample random parameters drawn from a ``torch.Generator``:

1. **random shift**: pad by ``pad`` pixels (edge-replicated, as DrQ does) and crop an ``H x W`` window at an
   offset ``U{0..2 * pad}`` in each direction, so ``U(0, 2p)`` pixels come off the width and the height;
   the offset is drawn per sample (``crop_mode="sample"``, the default) or once per call for the whole batch
   (``crop_mode="batch"``, as the authors' JAX release crops its Atari batches);
2. **contrast jitter**: ``j_c * (x - mean(x))`` with ``j_c ~ U(-contrast, contrast)``, the demeaned image
   scaled (the mean is per sample, over all its channels and pixels);
3. **brightness jitter**: ``j_b ~ U(-brightness, brightness)``, an offset per sample;

the two jitters are noise added to the (shifted) image, ``x + j_c * (x - mean) + j_b``, clamped to [0, 1].
The channels of one sample (e.g. the 4 frames of a stack) share its shift and jitter. The paper gives no
values for ``p`` or the jitter ranges; every default here is 0, the identity.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import torch as th
import torch.nn.functional as F

PAD_MODES = ("replicate", "constant")
CROP_MODES = ("sample", "batch")


def _number(value: Any) -> float | None:
    """``value`` as a float (numbers, and numeric strings as YAML reads ``1e-1``), or None (bools included)."""
    if isinstance(value, bool):
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


@dataclass(frozen=True)
class ImageAugmentation:
    """Random shift (pad + crop), contrast and brightness jitter of a float image batch (see module docstring).

    :param pad: pad width ``p`` in pixels; the crop offset is ``U{0..2p}`` per sample and axis (0: no shift).
    :param contrast: half-width of the contrast jitter ``j_c ~ U(-contrast, contrast)`` (0: none).
    :param brightness: half-width of the brightness jitter ``j_b ~ U(-brightness, brightness)`` (0: none).
    :param pad_mode: ``"replicate"`` (edge pixels, DrQ's choice) or ``"constant"`` (zeros).
    :param crop_mode: ``"sample"`` (an offset per sample) or ``"batch"`` (one offset for the whole batch, drawn
        once per call, as the release does); left out of :meth:`to_dict` at its default so the dict, hence a
        stored config and anything hashed from it, stays as it was before the field existed.
    """

    pad: int = 0
    contrast: float = 0.0
    brightness: float = 0.0
    pad_mode: str = "replicate"
    crop_mode: str = "sample"

    def __post_init__(self) -> None:
        pad = _number(self.pad)
        if pad is None or not pad.is_integer() or pad < 0:
            raise ValueError(f"pad must be a non-negative integer, got {self.pad!r}")
        object.__setattr__(self, "pad", int(pad))
        for name in ("contrast", "brightness"):
            value = _number(getattr(self, name))
            if value is None or not 0.0 <= value < float("inf"):
                raise ValueError(f"{name} must be a finite number >= 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        if self.pad_mode not in PAD_MODES:
            raise ValueError(f"unknown pad_mode {self.pad_mode!r}; valid modes: {PAD_MODES}")
        if self.crop_mode not in CROP_MODES:
            raise ValueError(f"unknown crop_mode {self.crop_mode!r}; valid modes: {CROP_MODES}")

    @classmethod
    def field_names(cls) -> list[str]:
        """The keys :meth:`from_dict` accepts."""
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ImageAugmentation:
        """Build from a mapping (e.g. ``ICVFConfig.augmentation``), naming unknown keys and the valid ones."""
        if not isinstance(values, dict):
            raise TypeError(f"augmentation settings must be a mapping, got {type(values).__name__}")
        unknown = sorted(set(values) - set(cls.field_names()))
        if unknown:
            raise ValueError(f"unknown augmentation keys {unknown}; valid keys: {cls.field_names()}")
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (what a checkpoint's config stores); ``crop_mode`` only when not the default, so
        configs written before it existed compare (and hash) equal."""
        values = dataclasses.asdict(self)
        if values["crop_mode"] == "sample":
            del values["crop_mode"]
        return values

    @property
    def is_identity(self) -> bool:
        """True when every stage is off (the batch is returned unchanged)."""
        return self.pad == 0 and self.contrast == 0.0 and self.brightness == 0.0

    def __call__(self, images: th.Tensor, generator: th.Generator | None = None) -> th.Tensor:
        """Augment a float ``(B, C, H, W)`` batch; ``generator`` (on the batch's device) makes it reproducible."""
        if images.ndim != 4:
            raise ValueError(f"expected an image batch of shape (B, C, H, W), got shape {tuple(images.shape)}")
        if not images.is_floating_point():
            raise TypeError(
                f"augment the float batch after preprocessing (images / 255), got dtype {images.dtype}"
            )
        if self.is_identity:
            return images
        b = images.shape[0]
        out = images
        if self.pad > 0:
            draws = b if self.crop_mode == "sample" else 1
            offsets = th.randint(0, 2 * self.pad + 1, (2, draws), generator=generator, device=images.device)
            out = self._shift(images, offsets)
        if self.contrast > 0.0 or self.brightness > 0.0:
            jitter = th.rand((2, b, 1, 1, 1), generator=generator, device=images.device, dtype=images.dtype)
            jitter = 2.0 * jitter - 1.0
            contrast, brightness = jitter[0] * self.contrast, jitter[1] * self.brightness
            mean = out.mean(dim=(1, 2, 3), keepdim=True)
            shifted = out + brightness
            # x + j_b + j_c * (x - mean), the same ops as th.addcmul(x + j_b, j_c, x - mean) but into buffers
            # this call owns (the crop's output is ours to overwrite; the caller's batch is not)
            centred = out.sub_(mean) if out is not images else out - mean
            out = shifted.addcmul_(contrast, centred).clamp_(0.0, 1.0)
        return out

    def _shift(self, images: th.Tensor, offsets: th.Tensor) -> th.Tensor:
        """The ``H x W`` window at ``offsets`` (``(2, B)``; ``(2, 1)``: one for all) of each padded image."""
        b, c, h, w = images.shape
        p = self.pad
        if offsets.shape[1] == 1 and images.device.type == "cpu":  # one window: a slice (no device sync on CPU)
            dy, dx = offsets[:, 0].tolist()
            return F.pad(images, (p, p, p, p), mode=self.pad_mode)[:, :, dy : dy + h, dx : dx + w].contiguous()
        offsets = offsets.expand(2, b)
        if self.pad_mode == "replicate":
            # edge replication is a clamp of the source index: gather each sample's window from the unpadded
            # batch (no padded copy, one flat index per output pixel), the same pixels as crop-after-pad
            rows = (offsets[0, :, None] - p + th.arange(h, device=images.device)).clamp_(0, h - 1)
            cols = (offsets[1, :, None] - p + th.arange(w, device=images.device)).clamp_(0, w - 1)
            index = (rows[:, :, None] * w + cols[:, None, :]).view(b, 1, h * w).expand(b, c, h * w)
            return images.reshape(b, c, h * w).gather(2, index).view(b, c, h, w)
        padded = F.pad(images, (p, p, p, p), mode=self.pad_mode)
        # (B, C, 2p + 1, 2p + 1, H, W) view of every window; one gather picks each sample's window
        windows = padded.unfold(2, h, 1).unfold(3, w, 1)
        return windows[th.arange(b, device=images.device), :, offsets[0], offsets[1]]


__all__ = ["CROP_MODES", "PAD_MODES", "ImageAugmentation"]
