"""The sampling part: a batch is a pure function of the gradient step, drawn in chunks of steps.

A method says *what* to draw in ``_draw_chunk(chunk, n)`` (dataset rows and per-sample floats of ``n``
samples, from an RNG seeded by ``seed_key(seed, chunk)``); :class:`StepSampler` says *when*: it calls it once
per ``chunk_size`` steps, cuts the draw into the batches of those steps and hands out the batch of any step.
Resuming at step t therefore sees exactly the batches an unbroken run sees, and numpy's per-call cost is
paid once per chunk. Augmentation and other per-step randomness come from :func:`step_generator`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch as th

#: what ``_draw_chunk(chunk, n)`` returns: rows ``(R, n)``, floats ``(F, n)`` and (sharded ICVF only) the
#: random rows of every rank ``(ranks, R, n)``, else None
Draw = tuple[np.ndarray, np.ndarray, np.ndarray | None]
#: the batch of one step: rows ``(R * B,)`` (row block ``r`` is ``[r * B, (r + 1) * B)``), floats ``(F, B)``
#: and (sharded) random rows ``(ranks, R * B)``
StepDraw = tuple[np.ndarray, np.ndarray, np.ndarray | None]

#: gradient steps whose batches one ``_draw_chunk`` call draws
CHUNK = 64


def seed_key(seed: int, *words: int, rank: int | None = None) -> list[int]:
    """``[seed, *words]``, plus the rank in a distributed run (each rank has its own stream)."""
    return [seed, *words, *([rank] if rank is not None else [])]


def step_generator(key: list[int], device: th.device) -> th.Generator:
    """A torch generator on ``device`` seeded by the words of ``key`` (through numpy's ``SeedSequence``)."""
    seed = np.random.SeedSequence(key).generate_state(1, np.uint64)[0]
    generator = th.Generator(device=device)
    generator.manual_seed(int(seed))
    return generator


def batch_to_device(array: np.ndarray, device: th.device) -> th.Tensor:
    """A sampled batch as a tensor on ``device``, in its own dtype (uint8 frames stay uint8: 4x fewer bytes to
    move, normalised on the device). On CUDA the host copy is pinned (PyTorch's caching host allocator, which
    tracks the copy's stream, so a buffer is never reused while in flight) and copied without blocking."""
    tensor = th.from_numpy(np.ascontiguousarray(array))
    if device.type == "cuda":
        return tensor.pin_memory().to(device, non_blocking=True)
    return tensor.to(device)


class StepSampler:
    """The batch of any gradient step, from ``draw(chunk, chunk_size * batch_size)`` calls cached one chunk at a time.

    :param draw: a method's ``_draw_chunk``: ``(chunk, n) -> (rows (R, n), floats (F, n), random rows | None)``.
    :param batch_size: samples per step.
    :param chunk_size: steps per draw.
    """

    def __init__(self, draw: Callable[[int, int], Draw], batch_size: int, chunk_size: int = CHUNK) -> None:
        self.draw = draw
        self.batch_size = int(batch_size)
        self.chunk_size = int(chunk_size)
        # (chunk index, rows (k, R, B), floats (k, F, B), random rows of every rank when sharded)
        self._cache: tuple[int, np.ndarray, np.ndarray, np.ndarray | None] | None = None

    def reset(self) -> None:
        """Forget the cached chunk (the dataset changed)."""
        self._cache = None

    def _draw(self, chunk: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray | None]:
        """Chunk ``chunk`` drawn and laid out step-major: rows ``(k, R, B)``, floats ``(k, F, B)``."""
        b, k = self.batch_size, self.chunk_size
        idx, floats, random_rows = self.draw(chunk, k * b)
        idx = idx.reshape(len(idx), k, b)
        floats = np.asarray(floats, dtype=np.float32).reshape(len(floats), k, b)
        self._cache = (
            chunk,
            np.ascontiguousarray(idx.transpose(1, 0, 2)),
            np.ascontiguousarray(floats.transpose(1, 0, 2)),
            random_rows,
        )
        return self._cache

    def __call__(self, step: int) -> StepDraw:
        """Rows ``(R * B,)``, floats ``(F, B)`` and (sharded) random rows of the batch of step ``step``."""
        chunk, offset = divmod(step, self.chunk_size)
        b = self.batch_size
        cache = self._cache
        if cache is None or cache[0] != chunk:
            cache = self._draw(chunk)
        _, idx, floats, random_rows = cache
        rows = None if random_rows is None else random_rows[:, :, offset * b : (offset + 1) * b]
        return idx[offset].reshape(-1), floats[offset], None if rows is None else rows.reshape(len(rows), -1)


__all__ = ["CHUNK", "Draw", "StepDraw", "StepSampler", "batch_to_device", "seed_key", "step_generator"]
