"""Offline RL datasets: frames stored once, plus actions, rewards and end flags for each transition.

Layout: the frames are a :class:`~sb3_icvf.data.passive.PassiveDataset` (an episode of T steps has T + 1
observation rows, the last one flagged in ``episode_ends``), so :meth:`OfflineDataset.passive` hands the
same frames to ICVF pre-training without a copy. Transition ``t`` goes from row ``transition_rows[t]`` to the
next row; ``transition_rows`` is exactly the rows that do not end an episode (the passive dataset's
``transition_indices``). The per-transition arrays (``actions``, ``rewards``, ``terminations``,
``truncations``) are compact: one entry per transition, ``len(self)`` rows, no unused slots.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer

from sb3_icvf.data import io
from sb3_icvf.data.passive import PassiveDataset, _as_bool_flags, npz_extra_keys, npz_extra_kwargs

ActionSpace = spaces.Box | spaces.Discrete
SUBSAMPLE_BY = ("episode", "transition")
_CHUNK_BYTES = 64 << 20  # rows handled per step when comparing or copying observations
_TERMINATION_KEYS = ("terminations", "terminals")
_TRUNCATION_KEYS = ("truncations", "timeouts")


def _segment_rows(breaks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row layout of transitions cut into episodes after each True in ``breaks`` (the last one always cuts).

    Returns ``(rows, finals, cut)``: the row of each transition, the row of each episode's final
    observation (one extra row per episode) and the cut mask actually used.
    """
    cut = np.asarray(breaks, dtype=bool).copy()
    cut[-1] = True
    episode = np.zeros(len(cut), dtype=np.int64)
    np.cumsum(cut[:-1], out=episode[1:])
    rows = np.arange(len(cut), dtype=np.int64) + episode
    return rows, rows[cut] + 1, cut


def rows_for_transitions(
    rows: np.ndarray, episode_first: np.ndarray, frame_stack: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The observation rows that transitions starting at sorted, unique ``rows`` need, and their new layout.

    Transition ``r`` needs its frame-stack history ``max(r - k + 1, episode_first[r]) .. r`` and its next
    row ``r + 1``. Windows that share a row form one new episode (a contiguous run of original rows), so no
    frame is kept twice. Returns ``(take, episode_ends, context)``: the original rows to keep, in order,
    and per kept row whether it ends a new episode or is context only (a kept row that starts no kept
    transition and does not end an episode).
    """
    rows = np.asarray(rows, dtype=np.int64)
    lo = np.maximum(rows - (frame_stack - 1), episode_first[rows])
    hi = rows + 1
    starts = np.ones(len(rows), dtype=bool)
    starts[1:] = lo[1:] > hi[:-1]
    first = np.flatnonzero(starts)
    last = np.r_[first[1:] - 1, len(rows) - 1]
    seg_lo, lengths = lo[first], hi[last] - lo[first] + 1
    out_start = np.cumsum(lengths) - lengths
    take = np.repeat(seg_lo - out_start, lengths) + np.arange(int(lengths.sum()), dtype=np.int64)
    ends = np.zeros(len(take), dtype=bool)
    ends[out_start + lengths - 1] = True
    context = ~ends
    context[np.searchsorted(take, rows)] = False
    return take, ends, context


def _rows_equal(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-row exact equality of two equally shaped arrays, in chunks so no full-size temporary is made."""
    out = np.empty(len(a), dtype=bool)
    step = max(1, _CHUNK_BYTES // max(1, a[0].nbytes)) if len(a) else 1
    axes = tuple(range(1, a.ndim))
    for start in range(0, len(a), step):
        out[start : start + step] = np.all(a[start : start + step] == b[start : start + step], axis=axes)
    return out


def _length(name: str, values: Any, n: int, n_rows: int | None = None) -> np.ndarray:
    """``values`` as an array of ``n`` transitions (or ``n_rows`` per observation row), else a ValueError."""
    arr = np.asarray(values)
    if arr.ndim == 0:
        raise ValueError(f"{name} must be an array with one entry per transition, got a scalar")
    if len(arr) == n or (n_rows is not None and len(arr) == n_rows):
        return arr
    rows = f" (or {n_rows} observation rows)" if n_rows is not None else ""
    raise ValueError(f"{name} has {len(arr)} rows but the dataset has {n} transitions{rows}")


def _first(mask: np.ndarray) -> int:
    """Index of the first True entry of a non-empty mask with at least one True."""
    return int(np.argmax(mask))


def _check_actions(actions: np.ndarray, space: spaces.Space | None) -> tuple[np.ndarray, ActionSpace]:
    """Validate actions against ``space`` (or infer one) and return a read-only copy with the space.

    Inference: integer actions of shape (T,) or (T, 1) give ``Discrete(max + 1)``; float actions of shape
    (T, *shape) give ``Box(-1, 1)`` when they all fit in it (the D4RL/OGBench convention), else a Box of
    the per-dimension data range.
    """
    kind = actions.dtype.kind
    if space is None:
        if kind in "iu":
            if actions.min() < 0:
                t = _first(actions.reshape(len(actions), -1).min(axis=1) < 0)
                raise ValueError(
                    f"cannot infer a Discrete action space: action {actions[t]} at transition {t} is "
                    "negative; pass action_space"
                )
            space = spaces.Discrete(int(actions.max()) + 1)
        elif kind == "f":
            if actions.ndim < 2:
                raise ValueError(
                    f"float actions of shape {actions.shape} are ambiguous: reshape them to (T, 1) or "
                    "pass action_space"
                )
            bad = ~np.isfinite(actions).reshape(len(actions), -1).all(axis=1)
            if bad.any():
                raise ValueError(f"actions contain NaN or Inf (first at transition {_first(bad)})")
            low, high = actions.min(axis=0), actions.max(axis=0)
            if low.min() >= -1 and high.max() <= 1:
                space = spaces.Box(-1.0, 1.0, actions.shape[1:], dtype=np.float32)
            else:
                space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        else:
            raise TypeError(f"actions must be integers (Discrete) or floats (Box), got dtype {actions.dtype}")

    if isinstance(space, spaces.Discrete):
        if kind not in "iu":
            raise TypeError(f"Discrete actions must be integers, got dtype {actions.dtype}")
        if actions.ndim == 2 and actions.shape[1] == 1:
            actions = actions[:, 0]
        if actions.ndim != 1:
            raise ValueError(f"Discrete actions must have shape (T,) or (T, 1), got {actions.shape}")
        start, n = int(space.start), int(space.n)
        bad = (actions < start) | (actions >= start + n)
        if bad.any():
            t = _first(bad)
            raise ValueError(
                f"action {actions[t]} at transition {t} is outside the action space {space} "
                f"(valid: {start}..{start + n - 1})"
            )
        out = actions.astype(np.int64)
    elif isinstance(space, spaces.Box):
        if kind not in "iuf":
            raise TypeError(f"Box actions must be numeric, got dtype {actions.dtype}")
        if actions.shape[1:] != space.shape:
            raise ValueError(
                f"actions have shape {actions.shape[1:]} per transition (array {actions.shape}) but the "
                f"action space {space} needs {space.shape}"
            )
        out = actions.astype(space.dtype)
        flat = out.reshape(len(out), -1)
        bad = ~np.isfinite(flat).all(axis=1)
        if bad.any():
            raise ValueError(f"actions contain NaN or Inf (first at transition {_first(bad)})")
        bad = ~((flat >= space.low.reshape(-1)) & (flat <= space.high.reshape(-1))).all(axis=1)
        if bad.any():
            t = _first(bad)
            raise ValueError(
                f"action {out[t]} at transition {t} is outside the action space bounds "
                f"(low {space.low}, high {space.high})"
            )
    else:
        raise TypeError(f"action_space must be a gymnasium Box or Discrete, got {space!r}")
    out.flags.writeable = False
    return out, space


def _space_mismatch(space: spaces.Space, reference: spaces.Space, what: str, ref: str) -> str | None:
    """How ``space`` differs from dataset ``ref``'s ``reference`` (a phrase), or None when they are equal;
    names the difference when joining datasets."""
    if space == reference:
        return None
    if type(space) is not type(reference):
        return f"{what} space {space}, but dataset {ref!r} has {reference} (a {type(reference).__name__})"
    for attr in ("shape", "dtype", "n", "start"):
        mine, theirs = getattr(space, attr, None), getattr(reference, attr, None)
        if mine != theirs:
            return f"{what} {attr} {mine} ({space}), but dataset {ref!r} has {theirs} ({reference})"
    return f"{what} space {space}, but dataset {ref!r} has {reference} (the bounds differ)"


def _unpack_spaces(env_or_spaces: Any) -> tuple[Any, Any]:
    """``(observation_space, action_space)`` of an env / VecEnv or of such a pair."""
    if isinstance(env_or_spaces, tuple | list):
        if len(env_or_spaces) != 2:
            raise TypeError(f"expected (observation_space, action_space), got {len(env_or_spaces)} items")
        return env_or_spaces[0], env_or_spaces[1]
    if not hasattr(env_or_spaces, "observation_space") or not hasattr(env_or_spaces, "action_space"):
        raise TypeError(
            f"expected an env or an (observation_space, action_space) pair, got {env_or_spaces!r}"
        )
    return env_or_spaces.observation_space, env_or_spaces.action_space


class OfflineDataset:
    """Actionful transitions with episode structure, for offline RL (see the module docstring for the layout).

    ``terminations`` stop bootstrapping, ``truncations`` only mark a time limit; a flagged transition must be
    the last of its episode. The last transition of an episode may carry neither flag (cut data: bootstrap).
    Frames follow :class:`PassiveDataset` rules (no copy of the observations unless documented there).
    """

    def __init__(
        self,
        frames: PassiveDataset,
        actions: np.ndarray,
        rewards: np.ndarray,
        terminations: np.ndarray,
        truncations: np.ndarray | None = None,
        *,
        action_space: spaces.Space | None = None,
    ) -> None:
        """Attach per-transition arrays to ``frames``: one entry per transition, or one per frame row (then
        the entries of episode-ending rows are ignored). ``action_space`` is inferred when None."""
        if not isinstance(frames, PassiveDataset):
            raise TypeError(f"frames must be a PassiveDataset, got {type(frames).__name__}")
        rows = frames.transition_indices
        n, n_rows = len(rows), len(frames)
        if n == 0:
            raise ValueError(f"empty dataset: 0 transitions ({n_rows} observation rows, all ending episodes)")
        if n == 1:
            raise ValueError("one-transition dataset: at least 2 transitions are needed")

        def per_transition(name: str, values: Any) -> np.ndarray:
            arr = _length(name, values, n, n_rows)
            return arr if len(arr) == n else arr[rows]

        acts, space = _check_actions(per_transition("actions", actions), action_space)
        rew = per_transition("rewards", rewards)
        if rew.ndim != 1 or rew.dtype.kind not in "iufb":
            raise ValueError(f"rewards must be a 1-D numeric array, got {rew.dtype} of shape {rew.shape}")
        rew = rew.astype(np.float32)
        bad = ~np.isfinite(rew)
        if bad.any():
            raise ValueError(f"rewards contain NaN or Inf (first at transition {_first(bad)}: {rew[bad][0]})")
        term = _as_bool_flags(per_transition("terminations", terminations), "terminations", n)
        trunc = (
            np.zeros(n, dtype=bool)
            if truncations is None
            else _as_bool_flags(per_transition("truncations", truncations), "truncations", n)
        )
        bad = (term | trunc) & ~frames.episode_ends[rows + 1]
        if bad.any():
            t = _first(bad)
            raise ValueError(
                f"transition {t} (row {rows[t]}) is terminated/truncated but row {rows[t] + 1} does not end "
                "its episode: episode_ends and the flags disagree"
            )
        self._set(frames, acts, space, rew, term, trunc)

    def _set(
        self,
        frames: PassiveDataset,
        actions: np.ndarray,
        action_space: ActionSpace,
        rewards: np.ndarray,
        terminations: np.ndarray,
        truncations: np.ndarray,
    ) -> None:
        """Store validated parts (read-only)."""
        for arr in (rewards, terminations, truncations):
            arr.flags.writeable = False
        self._frames = frames
        self.actions: np.ndarray = actions
        self._action_space: ActionSpace = action_space
        self.rewards: np.ndarray = rewards
        self.terminations: np.ndarray = terminations
        self.truncations: np.ndarray = truncations

    def _derive(
        self, frames: PassiveDataset, transitions: np.ndarray | None = None, **arrays: np.ndarray
    ) -> OfflineDataset:
        """A dataset of validated parts: this one's arrays (shared, or at ``transitions``) unless in ``arrays``."""
        parts = {
            "actions": self.actions,
            "rewards": self.rewards,
            "terminations": self.terminations,
            "truncations": self.truncations,
        }
        for key, value in parts.items():
            parts[key] = arrays.get(key, value if transitions is None else value[transitions])
        out = object.__new__(type(self))
        out._set(frames, action_space=self._action_space, **parts)
        return out

    # ------------------------------------------------------------------------------------------ views

    def __len__(self) -> int:
        return len(self.rewards)

    def __repr__(self) -> str:
        return (
            f"OfflineDataset(transitions={len(self)}, episodes={self.num_episodes}, "
            f"observation_space={self.observation_space}, action_space={self.action_space})"
        )

    @property
    def observation_space(self) -> spaces.Box:
        """Observation space as SB3 policies see it (channel-first uint8 images or float32 vectors)."""
        return self._frames.observation_space

    @property
    def action_space(self) -> ActionSpace:
        """The given or inferred action space (gymnasium Box or Discrete)."""
        return self._action_space

    @property
    def observations(self) -> np.ndarray:
        """Stored observation rows (shared with :meth:`passive`, possibly a memmap)."""
        return self._frames.observations

    @property
    def episode_ends(self) -> np.ndarray:
        """Per observation row: True at the last row of each episode."""
        return self._frames.episode_ends

    @property
    def transition_rows(self) -> np.ndarray:
        """int64 observation row of each transition; its next observation is the following row."""
        return self._frames.transition_indices

    @property
    def num_episodes(self) -> int:
        """Number of episodes (runs of rows)."""
        return self._frames.num_episodes

    @property
    def frame_stack(self) -> int:
        """Frames per observation (stacked by index from the single stored copy; see PassiveDataset)."""
        return self._frames.frame_stack

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays this dataset holds: the frames' (see PassiveDataset.nbytes) plus the transitions'."""
        per_transition = (self.actions, self.rewards, self.terminations, self.truncations)
        return self._frames.nbytes + int(sum(a.nbytes for a in per_transition))

    @property
    def metadata(self) -> dict[str, Any]:
        """Free-form provenance (shared with the frames)."""
        return self._frames.metadata

    def passive(self) -> PassiveDataset:
        """The frames as a PassiveDataset, for ICVF pre-training: the same object, nothing copied."""
        return self._frames

    def get(self, transitions: np.ndarray) -> dict[str, np.ndarray]:
        """Gather a batch: observations, actions, rewards, next_observations and dones (float32 terminations).

        Observations follow ``observation_space`` (uint8 CHW images, float32 vectors). ``dones`` are the
        terminations only: a truncated transition still bootstraps from its next observation.
        """
        t = np.asarray(transitions)
        if t.dtype.kind not in "iu":
            raise TypeError(f"transitions must be integer indices, got dtype {t.dtype}")
        rows = self.transition_rows[t]
        return {
            "observations": self._frames.get(rows),
            "actions": self.actions[t],
            "rewards": self.rewards[t],
            "next_observations": self._frames.get(rows + 1),
            "dones": self.terminations[t].astype(np.float32),
        }

    # ----------------------------------------------------------------------------------- constructors

    @classmethod
    def from_arrays(
        cls,
        observations: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        terminations: np.ndarray,
        truncations: np.ndarray | None = None,
        *,
        episode_ends: np.ndarray | None = None,
        next_observations: np.ndarray | None = None,
        action_space: spaces.Space | None = None,
        **kw: Any,
    ) -> OfflineDataset:
        """Build from the two common layouts; ``kw`` goes to :class:`PassiveDataset` (image_layout, metadata, ...).

        (a) Flat D4RL-style transitions: ``next_observations`` given, every array has N rows. An episode is
        cut after each terminated/truncated transition and wherever ``next_observations[t] !=
        observations[t + 1]``; rows are the observations plus each episode's final next observation (a copy).
        (b) Minari-style rows (no ``next_observations``): T + 1 observation rows per episode, stored as given.
        Episodes come from ``episode_ends`` (per row; per-transition arrays may then also be per row, the
        episode-ending entries ignored) or, without it, are cut after each terminated/truncated transition.
        """
        if next_observations is None:
            if episode_ends is None:
                return cls._from_flagged_rows(
                    observations, actions, rewards, terminations, truncations, action_space, kw
                )
            frames = PassiveDataset(observations, episode_ends, **kw)
            return cls(frames, actions, rewards, terminations, truncations, action_space=action_space)
        if episode_ends is not None:
            raise ValueError("pass episode_ends (row layout) or next_observations (flat layout), not both")

        obs, nxt = np.asarray(observations), np.asarray(next_observations)
        if obs.ndim == 0 or len(obs) == 0:
            raise ValueError(f"empty dataset: observations has shape {obs.shape}")
        if nxt.shape != obs.shape:
            raise ValueError(f"next_observations has shape {nxt.shape} but observations has {obs.shape}")
        if nxt.dtype != obs.dtype:
            raise TypeError(f"next_observations has dtype {nxt.dtype} but observations has {obs.dtype}")
        n = len(obs)
        for name, arr in (("actions", actions), ("rewards", rewards)):
            _length(name, arr, n)
        term = _as_bool_flags(_length("terminations", terminations, n), "terminations", n)
        trunc = (
            np.zeros(n, dtype=bool)
            if truncations is None
            else _as_bool_flags(_length("truncations", truncations, n), "truncations", n)
        )
        cuts = term | trunc
        cuts[:-1] |= ~_rows_equal(nxt[:-1], obs[1:])
        rows, finals, cut = _segment_rows(cuts)
        dtype = np.float32 if obs.dtype == np.float64 else obs.dtype
        out = np.empty((n + len(finals), *obs.shape[1:]), dtype=dtype)
        out[rows] = obs
        out[finals] = nxt[cut]
        ends = np.zeros(len(out), dtype=bool)
        ends[finals] = True
        frames = PassiveDataset(out, ends, **kw)
        return cls(frames, actions, rewards, term, trunc, action_space=action_space)

    @classmethod
    def _from_flagged_rows(
        cls,
        observations: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        terminations: np.ndarray,
        truncations: np.ndarray | None,
        action_space: spaces.Space | None,
        kw: dict[str, Any],
    ) -> OfflineDataset:
        """Layout (b) without episode_ends: cut after each flagged transition, then expect T + E rows."""
        rew = np.asarray(rewards)
        if rew.ndim == 0 or len(rew) == 0:
            raise ValueError(f"empty dataset: rewards has shape {rew.shape}")
        n = len(rew)
        term = _as_bool_flags(_length("terminations", terminations, n), "terminations", n)
        trunc = (
            np.zeros(n, dtype=bool)
            if truncations is None
            else _as_bool_flags(_length("truncations", truncations, n), "truncations", n)
        )
        _, finals, _ = _segment_rows(term | trunc)
        n_obs, expected = len(observations), n + len(finals)
        if n_obs != expected:
            raise ValueError(
                f"observations has {n_obs} rows but {n} transitions in {len(finals)} episodes (cut after each "
                f"termination/truncation) need {expected} (T + 1 per episode); pass episode_ends, or "
                "next_observations for flat D4RL-style transitions"
            )
        ends = np.zeros(n_obs, dtype=bool)
        ends[finals] = True
        frames = PassiveDataset(observations, ends, **kw)
        return cls(frames, actions, rew, term, trunc, action_space=action_space)

    @classmethod
    def from_npz(
        cls, path: str | os.PathLike, *, mmap: bool = True, obs_key: str = "observations", **kw: Any
    ) -> OfflineDataset:
        """Read an npz: ``obs_key``, ``actions``, ``rewards``, ``terminations``/``terminals``, optional
        ``truncations``/``timeouts`` and either ``episode_ends`` (row layout, as :meth:`save_npz` writes) or
        ``next_observations`` (flat D4RL/OGBench layout); see :meth:`from_arrays`.

        With ``mmap`` the (next) observations of an uncompressed npz are memory-mapped; the row layout then
        keeps the memmap as the frames. Extra keys written by :meth:`save_npz` are restored.
        """
        keys = io.npz_keys(path)
        missing = [k for k in (obs_key, "actions", "rewards") if k not in keys]
        term_key = next((k for k in _TERMINATION_KEYS if k in keys), None)
        if term_key is None:
            missing.append("terminations (or terminals)")
        if missing:
            raise KeyError(f"{path} lacks {missing}; keys present: {keys}")
        trunc_key = next((k for k in _TRUNCATION_KEYS if k in keys), None)
        layout_key = next((k for k in ("episode_ends", "next_observations") if k in keys), None)
        action_keys = [k for k in ("action_low", "action_high", "action_n") if k in keys]
        wanted = [obs_key, "actions", "rewards", term_key, *([trunc_key] if trunc_key else [])]
        wanted += [*([layout_key] if layout_key else []), *npz_extra_keys(keys), *action_keys]
        arrays = io.read_npz(path, wanted, mmap_keys={obs_key, "next_observations"} if mmap else ())

        kw = {**npz_extra_kwargs(arrays), **kw}
        if "action_n" in arrays:
            n_actions, start = (int(v) for v in arrays["action_n"])
            kw.setdefault("action_space", spaces.Discrete(n_actions, start=start))
        elif "action_low" in arrays and "action_high" in arrays:
            low, high = arrays["action_low"], arrays["action_high"]
            kw.setdefault("action_space", spaces.Box(low, high, low.shape, dtype=low.dtype))
        if layout_key is not None:
            kw[layout_key] = arrays[layout_key]
        return cls.from_arrays(
            arrays[obs_key],
            arrays["actions"],
            arrays["rewards"],
            arrays[term_key],
            arrays[trunc_key] if trunc_key else None,
            **kw,
        )

    def save_npz(self, path: str | os.PathLike, compress: bool = False) -> None:
        """Atomically write the row layout (frames as :meth:`PassiveDataset.save_npz` plus transitions and
        action space), which :meth:`from_npz` restores and :meth:`PassiveDataset.from_npz` also reads."""
        arrays = self._frames.npz_arrays()
        arrays.update(
            actions=self.actions,
            rewards=self.rewards,
            terminations=self.terminations,
            truncations=self.truncations,
        )
        space = self._action_space
        if isinstance(space, spaces.Discrete):
            arrays["action_n"] = np.array([space.n, space.start], dtype=np.int64)
        else:
            arrays["action_low"], arrays["action_high"] = space.low, space.high
        io.save_npz(path, arrays, compress=compress)

    @classmethod
    def from_minari(
        cls, dataset_id_or_path: str | os.PathLike, obs_key: str | None = None, **kw: Any
    ) -> OfflineDataset:
        """Read a local Minari dataset (an id under ``MINARI_DATASETS_PATH`` or a directory), Box or Discrete
        actions; each episode's T + 1 observations and T steps are kept as is, with Minari's action space."""
        obs, ends, steps, meta = io.read_minari_steps(dataset_id_or_path, obs_key=obs_key)
        meta.update(kw.pop("metadata", None) or {})
        if "frame_stack" in meta:  # datasets written with stacking by index record it
            kw.setdefault("frame_stack", int(meta["frame_stack"]))
        frames = PassiveDataset(obs, ends, metadata=meta, **kw)
        return cls(
            frames,
            steps["actions"],
            steps["rewards"],
            steps["terminations"],
            steps["truncations"],
            action_space=steps["action_space"],
        )

    @classmethod
    def concatenate(
        cls, datasets: Sequence[OfflineDataset], names: Sequence[str] | None = None
    ) -> OfflineDataset:
        """Join datasets (frames copied once) episode after episode, e.g. to mix expert and noisy data.

        The frames are :meth:`PassiveDataset.concatenate` of the inputs' :meth:`passive` views (a source
        label per row, ``names[i]`` or ``"i"``; metadata ``{"concatenated": [{"name", "metadata"}, ...]}``),
        so every episode stays intact and frames are stored once (stacks are still built by index). The
        per-transition arrays follow in the same order, so transition ``t`` of input ``i`` is transition
        ``offset_i + t`` of the result. All inputs must share ``observation_space`` (shape, dtype,
        bounds), ``frame_stack`` and ``action_space``; stored frame layouts and float widths may differ,
        as for PassiveDataset.
        """
        datasets = list(datasets)
        if not datasets:
            raise ValueError("concatenate needs at least one dataset")
        if names is not None and len(names) != len(datasets):
            raise ValueError(f"got {len(names)} names for {len(datasets)} datasets")
        labels = [str(i) for i in range(len(datasets))] if names is None else [str(n) for n in names]
        for label, ds in zip(labels, datasets, strict=True):
            if not isinstance(ds, OfflineDataset):
                raise TypeError(f"dataset {label!r} is a {type(ds).__name__}, not an OfflineDataset")
        first, ref = datasets[0], labels[0]
        for label, ds in zip(labels[1:], datasets[1:], strict=True):
            what = _space_mismatch(ds.observation_space, first.observation_space, "observation", ref)
            if what is None and ds.frame_stack != first.frame_stack:
                what = (
                    f"frame_stack={ds.frame_stack}, but dataset {ref!r} has frame_stack={first.frame_stack}"
                )
            if what is None:
                what = _space_mismatch(ds.action_space, first.action_space, "action", ref)
            if what is not None:
                raise ValueError(f"cannot concatenate: dataset {label!r} has {what}")

        frames = PassiveDataset.concatenate([ds.passive() for ds in datasets], names)
        parts = {
            key: np.concatenate([getattr(ds, key) for ds in datasets])
            for key in ("actions", "rewards", "terminations", "truncations")
        }
        parts["actions"].flags.writeable = False
        out = object.__new__(cls)
        out._set(frames, action_space=first.action_space, **parts)
        return out

    # ------------------------------------------------------------------------------------ transforms

    def subsample(
        self,
        n_transitions: int | None = None,
        fraction: float | None = None,
        *,
        by: str = "episode",
        seed: int = 0,
    ) -> OfflineDataset:
        """A random subset (copied frames) of at least ``n_transitions`` or ``ceil(fraction * len)`` transitions.

        ``by="episode"`` keeps whole random episodes, in their original order, until the count is reached
        (it may overshoot). ``by="transition"`` keeps exactly that many uniform transitions and only the
        observation rows they need (with ``frame_stack = k`` also each one's ``k - 1`` earlier frames of
        its episode, kept as context rows; see :func:`rows_for_transitions`): kept transitions whose rows
        overlap stay one episode, others become short episodes whose last transition carries its
        original flags (unflagged ones bootstrap).
        """
        if (n_transitions is None) == (fraction is None):
            raise ValueError("pass exactly one of n_transitions and fraction")
        if by not in SUBSAMPLE_BY:
            raise ValueError(f"by must be one of {SUBSAMPLE_BY}, got {by!r}")
        total = len(self)
        if fraction is not None:
            if not 0 < fraction <= 1:
                raise ValueError(f"fraction must be in (0, 1], got {fraction}")
            n = math.ceil(fraction * total)
        else:
            n = int(n_transitions)  # type: ignore[arg-type]
        if not 2 <= n <= total:
            raise ValueError(
                f"subsample needs 2 <= n_transitions <= {total} (the dataset's transitions), got {n}"
            )
        rng = np.random.default_rng(seed)
        rows, ends = self.transition_rows, self.episode_ends

        if by == "episode":
            episode_of_row = np.cumsum(ends) - ends  # episode ids 0 .. E - 1
            counts = np.bincount(episode_of_row[rows], minlength=self.num_episodes)
            order = rng.permutation(self.num_episodes)
            k = int(np.searchsorted(np.cumsum(counts[order]), n)) + 1
            keep = np.zeros(self.num_episodes, dtype=bool)
            keep[order[:k]] = True
            keep_rows = keep[episode_of_row]
            frames = self._frames.take(np.flatnonzero(keep_rows), ends[keep_rows])
            chosen: np.ndarray = keep[episode_of_row[rows]]
        else:
            chosen = np.sort(rng.choice(total, size=n, replace=False))
            take, new_ends, context = rows_for_transitions(
                rows[chosen], self._frames.episode_first, self._frames.frame_stack
            )
            frames = self._frames.take(take, new_ends, context)
        frames.metadata["subsample"] = {"by": by, "n_transitions": n, "seed": seed, "of": total}
        return self._derive(frames, chosen)

    def with_rewards(
        self, *, shift: float = 0.0, scale: float = 1.0, clip: tuple[float, float] | None = None
    ) -> OfflineDataset:
        """A dataset with rewards ``clip(scale * r + shift)`` (e.g. IQL's ``r - 1``), sharing frames and actions."""
        for name, value in (("shift", shift), ("scale", scale)):
            if not isinstance(value, numbers.Real) or isinstance(value, bool) or not math.isfinite(value):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if clip is not None and not (
            isinstance(clip, tuple | list)
            and len(clip) == 2
            and all(
                isinstance(v, numbers.Real) and not isinstance(v, bool) and not math.isnan(v) for v in clip
            )
            and clip[0] <= clip[1]
        ):
            raise ValueError(f"clip must be a (low, high) pair of numbers with low <= high, got {clip!r}")
        new = self.rewards.astype(np.float64) * scale + shift
        if clip is not None:
            new = np.clip(new, clip[0], clip[1])
        with np.errstate(over="ignore"):
            new = new.astype(np.float32)
        bad = ~np.isfinite(new)
        if bad.any():
            raise ValueError(f"transformed rewards overflow float32 (first at transition {_first(bad)})")
        return self._derive(self._frames, rewards=new)

    # ------------------------------------------------------------------------------------ SB3 bridges

    def to_replay_buffer(
        self, buffer_cls: type[ReplayBuffer] = ReplayBuffer, device: str = "cpu", **kw: Any
    ) -> ReplayBuffer:
        """A full SB3 replay buffer (``n_envs=1``, ``buffer_size = len(self)``) filled by array slicing.

        Memory: SB3 keeps ``observations`` and ``next_observations`` as separate arrays, so the buffer holds
        every frame about twice (2 x transitions x frame bytes, plus this dataset's frames). The memory-saving
        ``optimize_memory_usage=True`` reads a transition's next observation from the next slot, which is
        wrong at every episode end here, so it is refused. ``dones`` get the terminations and ``timeouts``
        the truncations that are not terminations, so sampled dones never stop bootstrapping on a time limit.
        """
        if kw.get("optimize_memory_usage"):
            raise ValueError(
                "optimize_memory_usage=True takes next observations from the next buffer slot, which is wrong "
                "at episode ends; use the default optimize_memory_usage=False"
            )
        if kw.get("n_envs", 1) != 1:
            raise ValueError(f"to_replay_buffer fills a single-env buffer, got n_envs={kw['n_envs']}")
        n = len(self)
        buffer = buffer_cls(n, self.observation_space, self.action_space, device=device, **kw)
        if buffer.buffer_size != n or buffer.n_envs != 1:
            raise ValueError(f"{buffer_cls.__name__} made a buffer of size {buffer.buffer_size}, not {n}")
        rows = self.transition_rows
        obs_bytes = int(np.prod(self.observation_space.shape)) * self.observations.itemsize
        step = max(1, _CHUNK_BYTES // max(1, obs_bytes))
        for start in range(0, n, step):  # chunks bound the temporary copies of the frames
            chunk = rows[start : start + step]
            buffer.observations[start : start + step, 0] = self._frames.get(chunk)
            buffer.next_observations[start : start + step, 0] = self._frames.get(chunk + 1)
        buffer.actions[:, 0] = self.actions.reshape(n, -1)
        buffer.rewards[:, 0] = self.rewards
        buffer.dones[:, 0] = self.terminations
        buffer.timeouts[:, 0] = self.truncations & ~self.terminations
        buffer.pos, buffer.full = 0, True
        return buffer

    def check_spaces(self, env_or_spaces: Any) -> None:
        """Raise ValueError naming the mismatch when an env's (or pair's) spaces cannot take this data.

        Observations: a Box of the same shape (an HWC uint8 image env matches CHW data, as SB3 transposes
        it). Actions: the same space type and shape, with every stored action inside the env's space.
        """
        obs_space, act_space = _unpack_spaces(env_or_spaces)
        ours = self.observation_space
        is_image = self._frames.image_layout is not None
        shape = getattr(obs_space, "shape", None)
        shape_ok = isinstance(obs_space, spaces.Box) and (
            shape == ours.shape
            or (is_image and len(shape) == 3 and (shape[2], shape[0], shape[1]) == ours.shape)
        )
        if not shape_ok or (is_image and obs_space.dtype != np.uint8):
            raise ValueError(
                f"observation space mismatch: the env has {obs_space} but the dataset's observations are {ours}"
            )

        acts = self.actions
        if isinstance(self._action_space, spaces.Discrete):
            if not isinstance(act_space, spaces.Discrete):
                raise ValueError(
                    f"action space mismatch: the env has {act_space} but the dataset's actions are Discrete"
                )
            start, n = int(act_space.start), int(act_space.n)
            bad = (acts < start) | (acts >= start + n)
        else:
            if not isinstance(act_space, spaces.Box) or act_space.shape != self._action_space.shape:
                raise ValueError(
                    f"action space mismatch: the env has {act_space} but the dataset's actions are "
                    f"{self._action_space}"
                )
            flat = acts.reshape(len(acts), -1)
            bad = ~((flat >= act_space.low.reshape(-1)) & (flat <= act_space.high.reshape(-1))).all(axis=1)
        if bad.any():
            t = _first(bad)
            raise ValueError(
                f"action space mismatch: action {acts[t]} at transition {t} is outside the env's {act_space}"
            )


__all__ = ["SUBSAMPLE_BY", "ActionSpace", "OfflineDataset", "rows_for_transitions"]
