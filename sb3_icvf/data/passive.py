"""Observation-only ("passive") datasets: frames plus episode boundaries, the input of ICVF pre-training.

Observations are stored once, as given (uint8 images keep their on-disk layout, possibly a memmap);
``get`` gathers a batch in the layout SB3 policies expect (channel-first uint8 images, float32 vectors).

Frame stacking is by index: with ``frame_stack=k`` each row is one frame, and the observation of row ``i``
is frames ``i - k + 1 .. i`` concatenated along the channel axis, with indices before the first row of
``i``'s episode clamped to that row (the episode's first frame is repeated, as Gymnasium's
``FrameStackObservation(env, k, padding_type="reset")`` does after a reset). Every frame is stored once;
``get`` builds the stacks of a batch with one gather.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_icvf.data import io

IMAGE_LAYOUTS = ("chw", "hwc")
_FLOAT_DTYPES = (np.float16, np.float32, np.float64)
_CHANNELS = (1, 3, 4)
_MAX_STACKED_CHANNELS = 16
_FINITE_CHECK_BYTES = 64 << 20


def detect_image_layout(frame_shape: tuple[int, ...]) -> str:
    """Guess ``"hwc"`` or ``"chw"`` for one frame shape ``(A, B, C)`` from which axis looks like channels.

    The last axis wins if it has 1, 3 or 4 entries, then the first; otherwise a small axis (<= 16, a frame
    stack) facing a large one. Anything else raises ValueError.
    """
    first, last = frame_shape[0], frame_shape[-1]
    if last in _CHANNELS:
        return "hwc"
    if first in _CHANNELS:
        return "chw"
    if first <= _MAX_STACKED_CHANNELS < last:
        return "chw"
    if last <= _MAX_STACKED_CHANNELS < first:
        return "hwc"
    raise ValueError(
        f"cannot find the channel axis of images of shape {frame_shape}; pass image_layout='chw' or 'hwc'"
    )


def _as_bool_flags(values: Any, name: str, n: int) -> np.ndarray:
    """Validate a boolean-like (bool or 0/1) vector of length ``n`` and return a fresh bool copy."""
    arr = np.asarray(values)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if len(arr) != n:
        raise ValueError(f"{name} has {len(arr)} rows but observations has {n}")
    if arr.dtype == bool:
        return arr.copy()
    if arr.dtype.kind not in "iuf" or not np.all((arr == 0) | (arr == 1)):
        raise TypeError(f"{name} must be boolean-like (bool or 0/1 values), got dtype {arr.dtype}")
    return arr.astype(bool)


def episode_first_rows(episode_ends: np.ndarray) -> np.ndarray:
    """For each row, the index of the first row of its episode (episodes end at the True rows), int64."""
    ends = np.asarray(episode_ends, dtype=bool)
    starts = np.zeros(len(ends), dtype=bool)
    starts[:1] = True
    starts[1:] = ends[:-1]
    return np.maximum.accumulate(np.where(starts, np.arange(len(ends), dtype=np.int64), 0))


def _first_nonfinite_row(obs: np.ndarray) -> int | None:
    """Index of the first row holding NaN/Inf, scanning in chunks so a large memmap is never copied whole."""
    row_bytes = max(1, obs[0].nbytes)
    step = max(1, _FINITE_CHECK_BYTES // row_bytes)
    axes = tuple(range(1, obs.ndim))
    for start in range(0, len(obs), step):
        ok = np.isfinite(obs[start : start + step]).all(axis=axes)
        if not ok.all():
            return start + int(np.argmin(ok))
    return None


_NPZ_EXTRA_KEYS = (
    "frame_stack",
    "context",
    "sources",
    "source_names",
    "image_layout",
    "metadata",
    "observation_low",
    "observation_high",
)


def npz_extra_keys(keys: Sequence[str]) -> list[str]:
    """The optional keys written by :meth:`PassiveDataset.save_npz` (beyond frames and boundaries) in ``keys``."""
    return [k for k in _NPZ_EXTRA_KEYS if k in keys]


def npz_extra_kwargs(arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """Constructor keywords (stacking, sources, layout, metadata, space override) restored from those arrays."""
    kw: dict[str, Any] = {}
    if "frame_stack" in arrays:
        kw["frame_stack"] = int(arrays["frame_stack"])
    if "context" in arrays:
        kw["context"] = arrays["context"]
    if "sources" in arrays:
        kw["sources"] = arrays["sources"]
        if "source_names" in arrays:
            kw["source_names"] = [str(s) for s in arrays["source_names"]]
    if "image_layout" in arrays:
        kw["image_layout"] = str(arrays["image_layout"]) or None
    if "metadata" in arrays:
        kw["metadata"] = io.loads_metadata(str(arrays["metadata"]))
    if "observation_low" in arrays and "observation_high" in arrays:
        low, high = arrays["observation_low"], arrays["observation_high"]
        kw["observation_space"] = spaces.Box(low, high, low.shape, dtype=low.dtype)
    return kw


class PassiveDataset:
    """Frames of consecutive time steps with episode ends; ``i -> i + 1`` is a transition unless ``episode_ends[i]``.

    Storage rules (no copy of ``observations`` unless listed): uint8 ``(N, H, W, C)`` / ``(N, C, H, W)`` are
    images (layout ``"auto"``-detected or given); uint8 ``(N, H, W)`` is grayscale, viewed as ``(N, 1, H, W)``;
    other uint8 arrays (e.g. ``(N, D)``, or any with ``image_layout=None``) are vectors cast to float32 by
    ``get``. float32/float16 are kept, float64 is converted to float32 once (a copy). ``episode_ends`` is
    copied and its last row forced True. ``check_finite=False`` skips the NaN/Inf scan (a full read).

    ``frame_stack=k`` makes each observation the last ``k`` frames of its episode (see the module
    docstring): grayscale ``(N, 84, 84)`` frames give ``(k, 84, 84)`` observations, ``C``-channel images
    ``(k * C, H, W)``, vectors ``(k * D,)``. ``context`` (optional, per row) flags rows kept only as
    frame-stack history or as the next frame of a kept transition (subsampled stacked data): no transition
    starts at a context row, although it shares an episode with the rows around it.
    """

    def __init__(
        self,
        observations: np.ndarray,
        episode_ends: np.ndarray,
        *,
        image_layout: str | None = "auto",
        sources: np.ndarray | None = None,
        source_names: Sequence[str] | None = None,
        metadata: dict[str, Any] | None = None,
        observation_space: spaces.Box | None = None,
        check_finite: bool = True,
        frame_stack: int = 1,
        context: np.ndarray | None = None,
    ) -> None:
        if isinstance(frame_stack, bool) or not isinstance(frame_stack, int | np.integer) or frame_stack < 1:
            raise ValueError(f"frame_stack must be a positive integer, got {frame_stack!r}")
        obs = observations if isinstance(observations, np.ndarray) else np.asarray(observations)
        if obs.ndim < 2:
            raise ValueError(
                f"observations must have shape (N, ...) with at least 2 dimensions, got shape {obs.shape}"
            )
        if len(obs) == 0:
            raise ValueError(f"empty dataset: observations has 0 rows (shape {obs.shape})")
        if image_layout not in (*IMAGE_LAYOUTS, "auto", None):
            raise ValueError(f"image_layout must be 'auto', 'chw', 'hwc' or None, got {image_layout!r}")
        is_float = obs.dtype in _FLOAT_DTYPES
        if not is_float and obs.dtype != np.uint8:
            raise TypeError(
                f"observations must be float32 (float16/float64 are accepted too) or uint8 images, got dtype "
                f"{obs.dtype} of shape {obs.shape}: cast state vectors with observations.astype(np.float32), "
                "images (values 0..255) with observations.astype(np.uint8), before saving the dataset"
            )

        layout: str | None = None
        if obs.dtype == np.uint8 and image_layout is not None and obs.ndim > 2:
            if obs.ndim == 3:
                obs, layout = np.expand_dims(obs, 1), "chw"  # grayscale: a view, not a copy
            elif obs.ndim == 4:
                layout = detect_image_layout(obs.shape[1:]) if image_layout == "auto" else image_layout
            else:
                raise ValueError(
                    f"cannot read uint8 observations of shape {obs.shape} as images (expected (N, H, W), "
                    "(N, H, W, C) or (N, C, H, W)); pass image_layout=None to treat them as vectors"
                )
        elif image_layout in IMAGE_LAYOUTS:
            raise ValueError(
                f"image_layout={image_layout!r} needs uint8 observations of rank 3 or 4, got {obs.dtype} {obs.shape}"
            )
        if obs.dtype == np.float64:
            obs = obs.astype(np.float32)  # the one documented copy
        if is_float and check_finite:
            bad = _first_nonfinite_row(obs)
            if bad is not None:
                raise ValueError(f"observations contain NaN or Inf (first at row {bad})")

        n = len(obs)
        ends = _as_bool_flags(episode_ends, "episode_ends", n)
        ends[-1] = True
        ends.flags.writeable = False
        ctx = None
        if context is not None:
            ctx = _as_bool_flags(context, "context", n)
            if not ctx.any():
                ctx = None
            else:
                ctx.flags.writeable = False

        if sources is None and source_names is not None:
            if len(source_names) != 1:
                raise ValueError(f"source_names has {len(source_names)} names but no sources were given")
            sources = np.zeros(n, dtype=np.int16)
        src = None
        names = None
        if sources is not None:
            src = np.asarray(sources)
            if src.ndim != 1 or len(src) != n:
                raise ValueError(f"sources has shape {src.shape} but observations has {n} rows")
            if src.dtype.kind not in "iu":
                raise TypeError(f"sources must be integer labels, got dtype {src.dtype}")
            lo, hi = int(src.min()), int(src.max())
            names = (
                [str(s) for s in source_names]
                if source_names is not None
                else [str(i) for i in range(hi + 1)]
            )
            if lo < 0 or hi >= len(names):
                raise ValueError(f"sources span [{lo}, {hi}] but there are {len(names)} source names")
            if len(set(names)) != len(names):
                raise ValueError(f"source_names must be unique, got {names}")
            if len(names) > np.iinfo(np.int16).max:
                raise ValueError(f"too many sources for int16 labels: {len(names)}")
            src = src.astype(np.int16)
            src.flags.writeable = False

        self.observations: np.ndarray = obs
        self.episode_ends: np.ndarray = ends
        self.sources: np.ndarray | None = src
        self.source_names: list[str] | None = names
        self.image_layout: str | None = layout
        self.metadata: dict[str, Any] = dict(metadata or {})
        self.frame_stack: int = int(frame_stack)
        self.context: np.ndarray | None = ctx
        self._observation_space = self._make_space(observation_space)
        self._space_overridden = observation_space is not None
        self._episode_first: np.ndarray | None = None
        self._episode_last: np.ndarray | None = None
        self._transition_indices: np.ndarray | None = None

    def _make_space(self, override: spaces.Box | None) -> spaces.Box:
        """Build the policy-facing space, or validate the user's override against the data."""
        if self.image_layout is not None:
            c_h_w = (
                self.observations.shape[1:]
                if self.image_layout == "chw"
                else (self.observations.shape[3], *self.observations.shape[1:3])
            )
            shape = tuple(int(d) for d in c_h_w)
            shape = (shape[0] * self.frame_stack, *shape[1:])
            space = spaces.Box(0, 255, shape, dtype=np.uint8)
        else:
            shape = tuple(int(d) for d in self.observations.shape[1:])
            shape = (shape[0] * self.frame_stack, *shape[1:])
            space = spaces.Box(-np.inf, np.inf, shape, dtype=np.float32)
        if override is None:
            return space
        if (
            not isinstance(override, spaces.Box)
            or override.shape != space.shape
            or override.dtype != space.dtype
        ):
            raise ValueError(
                f"observation_space {override} does not match the data, which needs a {space.dtype} "
                f"Box of shape {space.shape}"
            )
        return override

    # ------------------------------------------------------------------------------------------ views

    def __len__(self) -> int:
        return len(self.observations)

    def __repr__(self) -> str:
        return (
            f"PassiveDataset(rows={len(self)}, episodes={self.num_episodes}, obs_shape={self.obs_shape}, "
            f"image_layout={self.image_layout!r}, frame_stack={self.frame_stack}, sources={self.source_names})"
        )

    @property
    def observation_space(self) -> spaces.Box:
        """Observation space as SB3 policies see it: uint8 Box(0, 255, (C, H, W)) or float32 vectors."""
        return self._observation_space

    @property
    def obs_shape(self) -> tuple[int, ...]:
        """Shape of one observation returned by :meth:`get`."""
        return self._observation_space.shape

    def get(self, indices: np.ndarray) -> np.ndarray:
        """Gather observations at ``indices`` in ``observation_space`` layout (uint8 CHW images, float32 vectors).

        Only the gathered batch is transposed/cast, never the stored array. With ``frame_stack > 1`` the
        stacks come from one gather of an ``(*indices.shape, k)`` index array (no Python loop).
        """
        idx = np.asarray(indices)
        if self.frame_stack > 1:
            return self._get_stacked(idx)
        batch = self.observations[idx]
        if self.image_layout == "hwc":
            # a channel-first view of the fresh batch: its memory is channels-last, as convolutions prefer
            return np.moveaxis(batch, -1, -3)
        if self.image_layout == "chw":
            return np.asarray(batch)
        return np.asarray(batch, dtype=np.float32)

    def _get_stacked(self, idx: np.ndarray) -> np.ndarray:
        """``get`` for ``frame_stack > 1``: frames ``i - k + 1 .. i`` clamped to the episode's first row."""
        k = self.frame_stack
        stack = idx[..., None] + np.arange(1 - k, 1, dtype=np.int64)
        np.maximum(stack, self.episode_first[idx][..., None], out=stack)
        frames = np.asarray(self.observations[stack])  # (*B, k, *frame); a plain array even from a memmap
        lead = idx.shape
        if self.image_layout == "hwc":
            # (*B, k, H, W, C) -> (*B, H, W, k * C) channels-last memory, viewed channel-first
            h_w_kc = np.moveaxis(frames, len(lead), -2).reshape(*lead, *frames.shape[-3:-1], -1)
            return np.moveaxis(h_w_kc, -1, -3)
        merged = frames.reshape(*lead, k * frames.shape[len(lead) + 1], *frames.shape[len(lead) + 2 :])
        if self.image_layout == "chw":
            return np.asarray(merged)
        return np.asarray(merged, dtype=np.float32)

    @property
    def episode_first(self) -> np.ndarray:
        """For each row, the index of the first row of its episode (int64, cached, read-only)."""
        if self._episode_first is None:
            first = episode_first_rows(self.episode_ends)
            first.flags.writeable = False
            self._episode_first = first
        return self._episode_first

    @property
    def episode_last(self) -> np.ndarray:
        """For each row, the index of the last row of its episode (int64, cached, read-only)."""
        if self._episode_last is None:
            ends = np.flatnonzero(self.episode_ends)
            last = ends[np.searchsorted(ends, np.arange(len(self)))].astype(np.int64)
            last.flags.writeable = False
            self._episode_last = last
        return self._episode_last

    @property
    def transition_indices(self) -> np.ndarray:
        """Rows ``i`` whose successor ``i + 1`` is in the same episode, context rows excepted (int64, cached)."""
        if self._transition_indices is None:
            starts = ~self.episode_ends if self.context is None else ~(self.episode_ends | self.context)
            idx = np.flatnonzero(starts).astype(np.int64)
            idx.flags.writeable = False
            self._transition_indices = idx
        return self._transition_indices

    @property
    def num_episodes(self) -> int:
        """Number of episodes (rows flagged in ``episode_ends``)."""
        return int(np.count_nonzero(self.episode_ends))

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays this dataset holds: frames, flags, sources and the index caches built so far."""
        arrays = (
            self.observations,
            self.episode_ends,
            self.context,
            self.sources,
            self._episode_first,
            self._episode_last,
            self._transition_indices,
        )
        return int(sum(a.nbytes for a in arrays if a is not None))

    def head(self, n: int) -> PassiveDataset:
        """The first ``n`` rows (a view of the observations), with row ``n - 1`` ending an episode."""
        if not 1 <= n <= len(self):
            raise ValueError(f"head needs 1 <= n <= {len(self)}, got {n}")
        return self._derive(
            self.observations[:n],
            self.episode_ends[:n],
            None if self.sources is None else self.sources[:n],
            None if self.context is None else self.context[:n],
        )

    def rows(self, start: int, stop: int) -> PassiveDataset:
        """Rows ``start .. stop - 1`` (a view: a memmap stays a memmap), e.g. one rank's shard of whole episodes.

        ``start`` must begin an episode, so frame stacks are those of the full dataset.
        """
        if not 0 <= start < stop <= len(self):
            raise ValueError(f"rows needs 0 <= start < stop <= {len(self)}, got {start}, {stop}")
        if start > 0 and not self.episode_ends[start - 1]:
            raise ValueError(f"row {start} does not begin an episode")
        return self._derive(
            self.observations[start:stop],
            self.episode_ends[start:stop],
            None if self.sources is None else self.sources[start:stop],
            None if self.context is None else self.context[start:stop],
        )

    def take(
        self, rows: np.ndarray, episode_ends: np.ndarray, context: np.ndarray | None = None
    ) -> PassiveDataset:
        """The given rows (a copy) as a new dataset with ``episode_ends`` (and ``context`` flags, default none).

        Layout, frame stacking, sources and metadata are kept. With ``frame_stack > 1`` the stacks are rebuilt
        from the new rows, so the caller keeps each row's history (see ``OfflineDataset.subsample``).
        """
        rows = np.asarray(rows, dtype=np.int64)
        return self._derive(
            self.observations[rows], episode_ends, None if self.sources is None else self.sources[rows], context
        )

    def _derive(
        self, obs: np.ndarray, ends: np.ndarray, sources: np.ndarray | None, context: np.ndarray | None = None
    ) -> PassiveDataset:
        """A dataset of already-validated rows that keeps this one's layout, stacking, names, metadata and space."""
        return PassiveDataset(
            obs,
            ends,
            image_layout=self.image_layout,
            sources=sources,
            source_names=self.source_names,
            metadata=self.metadata,
            observation_space=self._observation_space if self._space_overridden else None,
            check_finite=False,
            frame_stack=self.frame_stack,
            context=context,
        )

    # ----------------------------------------------------------------------------------- constructors

    @classmethod
    def from_arrays(
        cls,
        observations: np.ndarray,
        episode_ends: np.ndarray | None = None,
        *,
        terminals: np.ndarray | None = None,
        truncations: np.ndarray | None = None,
        **kw: Any,
    ) -> PassiveDataset:
        """Build from arrays; ``episode_ends`` or ``terminals | truncations``; neither means one long episode."""
        if episode_ends is not None and (terminals is not None or truncations is not None):
            raise ValueError("pass either episode_ends or terminals/truncations, not both")
        n = len(observations)
        if episode_ends is None:
            episode_ends = np.zeros(n, dtype=bool)
            for name, flags in (("terminals", terminals), ("truncations", truncations)):
                if flags is not None:
                    episode_ends = episode_ends | _as_bool_flags(flags, name, n)
        return cls(observations, episode_ends, **kw)

    @classmethod
    def from_npz(
        cls, path: str | os.PathLike, *, mmap: bool = True, obs_key: str = "observations", **kw: Any
    ) -> PassiveDataset:
        """Read an npz with ``obs_key`` plus ``episode_ends``, ``dones`` or ``terminals``/``truncations``/``timeouts``.

        With ``mmap`` the observations of an uncompressed npz are memory-mapped (read-only); compressed
        archives are loaded into memory. Keys written by :meth:`save_npz` (sources, layout, metadata) are restored.
        """
        keys = io.npz_keys(path)
        if obs_key not in keys:
            raise KeyError(f"{path} has no {obs_key!r} array; keys present: {keys}")
        end_keys = next(
            (group for group in (["episode_ends"], ["dones"], ["dones_float"]) if group[0] in keys),
            [k for k in ("terminals", "terminations", "truncations", "timeouts") if k in keys],
        )
        if not end_keys:
            raise KeyError(
                f"{path} has no episode boundaries: expected 'episode_ends', 'dones' or "
                f"'terminals'/'truncations'/'timeouts'; keys present: {keys}"
            )
        arrays = io.read_npz(
            path, [obs_key, *end_keys, *npz_extra_keys(keys)], mmap_keys={obs_key} if mmap else ()
        )
        ends = np.zeros(len(arrays[obs_key]), dtype=bool)
        for k in end_keys:
            ends |= _as_bool_flags(arrays[k], k, len(ends))
        kw = {**npz_extra_kwargs(arrays), **kw}
        return cls(arrays[obs_key], ends, **kw)

    def save_npz(self, path: str | os.PathLike, *, compress: bool = False) -> None:
        """Write everything :meth:`from_npz` restores, atomically; uncompressed files can be memory-mapped back."""
        io.save_npz(path, self.npz_arrays(), compress=compress)

    def npz_arrays(self) -> dict[str, np.ndarray]:
        """The arrays :meth:`save_npz` writes (observations by reference), for formats that extend it."""
        arrays: dict[str, np.ndarray] = {
            "observations": self.observations,
            "episode_ends": self.episode_ends,
            "image_layout": np.array(self.image_layout or ""),
            "metadata": np.array(io.dumps_metadata(self.metadata)),
        }
        if self.frame_stack > 1:
            arrays["frame_stack"] = np.array(self.frame_stack, dtype=np.int64)
        if self.context is not None:
            arrays["context"] = self.context
        if self.sources is not None and self.source_names is not None:
            arrays["sources"] = self.sources
            arrays["source_names"] = np.array(self.source_names, dtype=str)
        if self._space_overridden:
            arrays["observation_low"] = self._observation_space.low
            arrays["observation_high"] = self._observation_space.high
        return arrays

    @classmethod
    def from_minari(
        cls, dataset_id_or_path: str | os.PathLike, *, obs_key: str | None = None, **kw: Any
    ) -> PassiveDataset:
        """Read a local Minari dataset (an id under ``MINARI_DATASETS_PATH`` or a dataset directory).

        All T + 1 observations of each episode are kept, the last one ending the episode; dict observations
        need ``obs_key``. The Minari id and env spec id go into ``metadata``.
        """
        obs, ends, meta = io.read_minari(dataset_id_or_path, obs_key=obs_key)
        meta.update(kw.pop("metadata", None) or {})
        if "frame_stack" in meta:  # datasets written with stacking by index record it
            kw.setdefault("frame_stack", int(meta["frame_stack"]))
        return cls(obs, ends, metadata=meta, **kw)

    @classmethod
    def concatenate(
        cls, datasets: Sequence[PassiveDataset], names: Sequence[str] | None = None
    ) -> PassiveDataset:
        """Stack datasets (a copy) with a source label per row, e.g. for cross-embodiment data.

        Dataset ``i`` is labelled ``names[i]`` (default ``"i"``); one that already has sources keeps them as
        ``"names[i]/old"`` (or ``"old"`` when ``names`` is None). Equal names share a label. All datasets
        must share ``observation_space`` and ``frame_stack``; stored image layouts may differ (the first
        one's is used).
        """
        datasets = list(datasets)
        if not datasets:
            raise ValueError("concatenate needs at least one dataset")
        if names is not None and len(names) != len(datasets):
            raise ValueError(f"got {len(names)} names for {len(datasets)} datasets")
        labels = [str(i) for i in range(len(datasets))] if names is None else [str(n) for n in names]
        first = datasets[0]
        for label, ds in zip(labels[1:], datasets[1:], strict=True):
            if ds.observation_space != first.observation_space:
                raise ValueError(
                    f"dataset {label!r} has observation_space {ds.observation_space}, but dataset "
                    f"{labels[0]!r} has {first.observation_space}"
                )
            if ds.frame_stack != first.frame_stack:
                raise ValueError(
                    f"dataset {label!r} has frame_stack={ds.frame_stack}, but dataset {labels[0]!r} has "
                    f"frame_stack={first.frame_stack}"
                )

        total = sum(len(ds) for ds in datasets)
        dtype = np.result_type(*(ds.observations.dtype for ds in datasets))
        obs = np.empty((total, *first.observations.shape[1:]), dtype=dtype)
        ends = np.empty(total, dtype=bool)
        context = np.zeros(total, dtype=bool)
        sources = np.empty(total, dtype=np.int16)
        all_names: list[str] = []
        row = 0
        for label, ds in zip(labels, datasets, strict=True):
            part = ds.observations
            if ds.image_layout != first.image_layout:
                part = np.moveaxis(part, 1, -1) if first.image_layout == "hwc" else np.moveaxis(part, -1, 1)
            rows = slice(row, row + len(ds))
            obs[rows] = part
            ends[rows] = ds.episode_ends
            if ds.context is not None:
                context[rows] = ds.context
            if ds.sources is None:
                own = [label]
                local = np.zeros(len(ds), dtype=np.int16)
            else:
                own = [f"{label}/{s}" if names is not None else s for s in ds.source_names or []]
                local = ds.sources
            mapping = []
            for name in own:
                if name not in all_names:
                    all_names.append(name)
                mapping.append(all_names.index(name))
            sources[rows] = np.asarray(mapping, dtype=np.int16)[local]
            row += len(ds)
        meta = {
            "concatenated": [
                {"name": label, "metadata": ds.metadata} for label, ds in zip(labels, datasets, strict=True)
            ]
        }
        return cls(
            obs,
            ends,
            image_layout=first.image_layout,
            sources=sources,
            source_names=all_names,
            metadata=meta,
            observation_space=first.observation_space if first._space_overridden else None,
            check_finite=False,
            frame_stack=first.frame_stack,
            context=context,
        )


__all__ = [
    "IMAGE_LAYOUTS",
    "PassiveDataset",
    "detect_image_layout",
    "episode_first_rows",
    "npz_extra_keys",
    "npz_extra_kwargs",
]
