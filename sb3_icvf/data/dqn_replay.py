"""Loader of the DQN Replay Dataset (Agarwal et al. 2020): Dopamine replay-buffer checkpoints -> OfflineDataset.

A run directory (e.g. ``Pong/1/replay_logs``) holds, per checkpoint ``N``, the gzipped ``np.save`` arrays of
a Dopamine ``OutOfGraphReplayBuffer``: ``$store$_observation_ckpt.N.gz`` ``(M, 84, 84)`` uint8 single frames,
``$store$_action_ckpt.N.gz`` ``(M,)``, ``$store$_reward_ckpt.N.gz`` ``(M,)``, ``$store$_terminal_ckpt.N.gz``
``(M,)`` 0/1, ``add_count_ckpt.N.gz`` (a scalar: transitions ever added) and ``invalid_range_ckpt.N.gz``
(the slots next to the write cursor that start no valid transition).

How the buffer is read:

* **Order.** The buffer is circular: with ``add_count >= M`` the oldest slot is ``add_count % M``; otherwise
  slots ``0 .. add_count - 1`` are filled in order.
* **Rows.** Slot ``j`` holds ``(s_j, a_j, r_j, terminal_j)``: the frame the agent saw, the action it took,
  the reward it got and whether that step ended the episode. Dopamine writes ``padding`` (its stack size
  minus one, 3 for Atari) all-zero transitions before every episode; they are checked to be zero and dropped.
  Stacks are instead built by index with the first frame repeated (see :mod:`sb3_icvf.data.passive`).
* **Transitions into a terminal.** Dopamine stores no frame of the terminal state (its next state has
  "undefined contents"). Here the transition keeps ``terminations=True`` and its next observation row is a
  copy of the transition's own last frame, one extra frame per episode: it ends the episode and is never
  bootstrapped from (``dones = 1``).
* **Buffer edges.** The newest slot has no stored successor: it ends a truncated episode (no transition
  starts there). When the buffer has wrapped, the oldest episode lost its beginning; its first
  ``frame_stack - 1`` rows are kept as context only (history for the next rows), as are the slots of
  ``invalid_range``, so every transition has a true frame stack, as Dopamine's own sampler requires.
* **Memory.** Each 84x84 frame is stored once (``frame_stack=4`` stacks by index). With ``n_transitions``,
  that many transitions are drawn uniformly over all loaded checkpoints and only the frames their stacks
  and next observations need are kept (at most ``frame_stack + 1`` per transition, fewer where they overlap);
  observations are decompressed in chunks, so the whole checkpoint is never in memory.
"""

from __future__ import annotations

import contextlib
import gzip
import os
import re
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from gymnasium import spaces
from tqdm.auto import tqdm

from sb3_icvf.data.offline import OfflineDataset, rows_for_transitions
from sb3_icvf.data.passive import PassiveDataset, episode_first_rows
from sb3_icvf.errors import CorruptFileError

#: What a truncated or corrupt replay file is called in errors (CorruptFileError names the file).
_REPLAY = "DQN-Replay file"

STORE_PREFIX = "$store$_"
#: The array names of one checkpoint, as Dopamine names its files ``{name}_ckpt.{N}.gz``.
REPLAY_ARRAYS = (
    f"{STORE_PREFIX}observation",
    f"{STORE_PREFIX}action",
    f"{STORE_PREFIX}reward",
    f"{STORE_PREFIX}terminal",
    "add_count",
    "invalid_range",
)
DOPAMINE_PADDING = 3  # Dopamine's Atari stack size (4) minus one zero transitions before each episode
_CHUNK_ROWS = 4096
_CKPT_PATTERN = re.compile(r"^\$store\$_observation_ckpt\.(\d+)\.gz$")


def replay_file(directory: str | os.PathLike, name: str, checkpoint: int) -> Path:
    """Path of array ``name`` (one of :data:`REPLAY_ARRAYS`) of checkpoint ``checkpoint`` in ``directory``."""
    return Path(directory) / f"{name}_ckpt.{checkpoint}.gz"


def list_replay_checkpoints(directory: str | os.PathLike) -> list[int]:
    """Checkpoint numbers in a replay directory (those with an observation file), sorted."""
    directory = Path(directory)
    if not directory.is_dir():
        raise FileNotFoundError(f"no such replay directory: {directory}")
    found = (_CKPT_PATTERN.match(p.name) for p in directory.iterdir())
    return sorted(int(m.group(1)) for m in found if m)


@contextlib.contextmanager
def _open_npy(path: Path) -> Iterator[tuple[IO[bytes], tuple[int, ...], np.dtype]]:
    """Open a gzipped ``.npy`` stream positioned at its data; yields the stream, shape and dtype."""
    with gzip.open(path, "rb") as f:
        try:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
            else:
                raise ValueError(f"unsupported .npy format version {version}")
        except (OSError, EOFError, ValueError, zlib.error) as exc:
            raise CorruptFileError(path, _REPLAY, f"not a gzipped numpy array (np.save inside gzip): {exc}") from exc
        if fortran:
            raise ValueError(f"{path} holds a Fortran-ordered array; Dopamine writes C order")
        if dtype.hasobject:
            raise ValueError(f"{path} holds Python objects, not a plain numpy array")
        yield f, tuple(int(d) for d in shape), dtype


def _read_array(path: Path) -> np.ndarray:
    """Read a whole (small) gzipped ``.npy`` array."""
    with _open_npy(path) as (f, shape, dtype):
        count = int(np.prod(shape))
        try:
            data = f.read(count * dtype.itemsize)
        except (OSError, EOFError, zlib.error) as exc:
            raise CorruptFileError.from_exception(path, _REPLAY, exc) from exc
    if len(data) != count * dtype.itemsize:
        raise CorruptFileError(path, _REPLAY, f"{len(data)} of {count * dtype.itemsize} data bytes")
    return np.frombuffer(data, dtype=dtype).reshape(shape)


@dataclass
class _Layout:
    """One checkpoint as dataset rows: the storage slot each row copies, its flags and per-row step data."""

    checkpoint: int
    obs_path: Path
    frame_shape: tuple[int, int]
    slots: np.ndarray  # storage slot of each row (a terminal's extra next row copies the terminal's slot)
    ends: np.ndarray
    context: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminals: np.ndarray
    padding_slots: np.ndarray  # slots of the dropped padding transitions (checked to hold zero frames)
    n_slots: int
    add_count: int
    lead_slots: np.ndarray  # wrapped buffer: leading slots that may be the rest of a padding run
    lead_next_slot: int  # the slot after them (the frame that replaces them if they are padding)

    @property
    def transition_rows(self) -> np.ndarray:
        return np.flatnonzero(~(self.ends | self.context))

    def select(self, rows: np.ndarray, frame_stack: int) -> None:
        """Keep only transitions at sorted ``rows`` and the rows their stacks and next observations need."""
        take, ends, context = rows_for_transitions(rows, episode_first_rows(self.ends), frame_stack)
        self.slots, self.actions = self.slots[take], self.actions[take]
        self.rewards, self.terminals = self.rewards[take], self.terminals[take]
        self.ends, self.context = ends, context


def _layout(directory: Path, checkpoint: int, frame_stack: int, padding: int) -> _Layout:
    """Read the small arrays of one checkpoint and lay its slots out as rows (see the module docstring)."""
    paths = {name: replay_file(directory, name, checkpoint) for name in REPLAY_ARRAYS}
    missing = [str(p) for p in paths.values() if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"checkpoint {checkpoint} of {directory} lacks {missing}")
    obs_path = paths[f"{STORE_PREFIX}observation"]
    with _open_npy(obs_path) as (_, obs_shape, obs_dtype):
        pass
    if len(obs_shape) != 3 or obs_dtype != np.uint8 or obs_shape[0] == 0:
        raise ValueError(
            f"{obs_path} holds a {obs_dtype} array of shape {obs_shape}; expected (M, H, W) uint8 frames "
            "(M >= 1, e.g. (1000000, 84, 84))"
        )
    m = obs_shape[0]
    arrays = {}
    for key, kinds in (("action", "iu"), ("reward", "iuf"), ("terminal", "iub")):
        path = paths[f"{STORE_PREFIX}{key}"]
        arr = _read_array(path)
        if arr.ndim != 1 or arr.dtype.kind not in kinds:
            raise ValueError(f"{path} holds a {arr.dtype} array of shape {arr.shape}; expected a 1-D {key} array")
        if len(arr) != m:
            raise ValueError(
                f"{path} holds {len(arr)} {key}s but {obs_path} holds {m} observations: the files of "
                f"checkpoint {checkpoint} disagree"
            )
        arrays[key] = arr
    actions, rewards, terminal = arrays["action"], arrays["reward"].astype(np.float32), arrays["terminal"]
    if not np.all((terminal == 0) | (terminal == 1)):
        raise ValueError(f"{paths[STORE_PREFIX + 'terminal']} holds values other than 0 and 1")
    if actions.size and actions.min() < 0:
        raise ValueError(f"{paths[STORE_PREFIX + 'action']} holds negative actions (min {actions.min()})")
    add_count_arr = _read_array(paths["add_count"])
    if add_count_arr.size != 1 or add_count_arr.dtype.kind not in "iu" or int(add_count_arr.reshape(-1)[0]) < 0:
        raise ValueError(
            f"{paths['add_count']} must hold one non-negative integer, got a {add_count_arr.dtype} array of "
            f"shape {add_count_arr.shape}"
        )
    add_count = int(add_count_arr.reshape(-1)[0])
    invalid = _read_array(paths["invalid_range"])
    if invalid.ndim != 1 or invalid.dtype.kind not in "iuf" or (invalid.size and (invalid.min() < 0 or invalid.max() >= m)):
        raise ValueError(
            f"{paths['invalid_range']} must hold slot indices in [0, {m}), got a {invalid.dtype} array of "
            f"shape {invalid.shape}"
        )

    wrapped = add_count >= m
    order = (add_count % m + np.arange(m)) % m if wrapped else np.arange(add_count)
    n = len(order)
    if n < 2:
        raise ValueError(f"checkpoint {checkpoint} of {directory} holds {n} transitions (add_count {add_count})")
    term = terminal[order].astype(bool)
    pad = np.zeros(n, dtype=bool)
    lead = 0
    if wrapped and padding:  # the oldest slots may be the tail of a padding run whose terminal was overwritten
        zero = (actions[order[: padding + 1]] == 0) & (rewards[order[: padding + 1]] == 0) & ~term[: padding + 1]
        lead = int(np.argmin(zero)) if not zero.all() else padding
    if padding:
        after = (np.flatnonzero(term)[:, None] + np.arange(1, padding + 1)).reshape(-1)
        pad[after[after < n]] = True
        if not wrapped:
            pad[:padding] = True
        slots = order[pad]
        bad = (actions[slots] != 0) | (rewards[slots] != 0) | (terminal[slots] != 0)
        if bad.any():
            s = int(slots[np.argmax(bad)])
            raise ValueError(
                f"slot {s} of checkpoint {checkpoint} should be one of the {padding} zero padding transitions "
                f"Dopamine writes before each episode, but holds action {actions[s]}, reward {rewards[s]}, "
                f"terminal {terminal[s]}; pass padding=0 for buffers written without padding"
            )
    keep = order[~pad]
    kept_term = terminal[keep].astype(bool)
    # rows: each kept slot, plus a copy of each terminal slot's frame as its episode's final row
    pos = np.arange(len(keep)) + np.r_[0, np.cumsum(kept_term)[:-1]]
    n_rows = len(keep) + int(kept_term.sum())
    finals = pos[kept_term] + 1
    row_slots = np.empty(n_rows, dtype=np.int64)
    row_slots[pos], row_slots[finals] = keep, keep[kept_term]
    ends = np.zeros(n_rows, dtype=bool)
    ends[finals] = True
    ends[-1] = True
    context = np.zeros(n_rows, dtype=bool)
    context[pos[np.isin(keep, invalid)]] = True
    if wrapped:  # the oldest episode lost its start: its first rows only serve as stack history
        first_end = int(np.argmax(ends))
        context[: min(max(frame_stack - 1, lead), first_end)] = True
    context &= ~ends
    per_row = {}
    for key, values, dtype in (("actions", actions, np.int64), ("rewards", rewards, np.float32), ("terminals", terminal, bool)):
        out = np.zeros(n_rows, dtype=dtype)
        out[pos] = values[keep]
        per_row[key] = out
    return _Layout(
        checkpoint=checkpoint,
        obs_path=obs_path,
        frame_shape=(obs_shape[1], obs_shape[2]),
        slots=row_slots,
        ends=ends,
        context=context,
        padding_slots=np.sort(order[pad]),
        n_slots=m,
        add_count=add_count,
        lead_slots=order[:lead],
        lead_next_slot=int(order[lead]) if lead else -1,
        **per_row,
    )


def _fill_frames(layout: _Layout, out: np.ndarray, bar: Any, chunk_rows: int) -> None:
    """Stream the checkpoint's observations in chunks, copying each needed slot into its rows of ``out``."""
    by_slot = np.argsort(layout.slots, kind="stable")
    sorted_slots = layout.slots[by_slot]
    needed_until = int(max(sorted_slots[-1], layout.padding_slots[-1] if len(layout.padding_slots) else 0)) + 1
    h, w = layout.frame_shape
    buf = np.empty((chunk_rows, h, w), dtype=np.uint8)
    with _open_npy(layout.obs_path) as (f, _, _):
        for start in range(0, needed_until, chunk_rows):
            count = min(chunk_rows, layout.n_slots - start)
            view = memoryview(buf).cast("B")[: count * h * w]
            got = 0
            try:
                while got < len(view):
                    n = f.readinto(view[got:])
                    if not n:
                        break
                    got += n
            except (OSError, EOFError, zlib.error) as exc:
                raise CorruptFileError.from_exception(layout.obs_path, _REPLAY, exc) from exc
            if got != len(view):
                raise CorruptFileError(
                    layout.obs_path,
                    _REPLAY,
                    f"its header announces {layout.n_slots} frames but the data ends inside frame "
                    f"{start + got // (h * w)}",
                )
            chunk = buf[:count]
            lo, hi = np.searchsorted(sorted_slots, [start, start + count])
            out[by_slot[lo:hi]] = chunk[sorted_slots[lo:hi] - start]
            p_lo, p_hi = np.searchsorted(layout.padding_slots, [start, start + count])
            pads = layout.padding_slots[p_lo:p_hi] - start
            if len(pads) and chunk[pads].any():
                s = int(pads[np.argmax(chunk[pads].reshape(len(pads), -1).any(axis=1))]) + start
                raise ValueError(
                    f"slot {s} of {layout.obs_path} should be a zero padding frame (Dopamine's episode start) "
                    "but is not; pass padding=0 for buffers written without padding"
                )
            bar.update(count * h * w)
    if len(layout.lead_slots):
        # leading zero frames are the rest of a padding run: repeat the episode's first frame instead, as
        # everywhere else (they are context rows, only ever seen as stack history)
        lead_rows = np.flatnonzero(np.isin(layout.slots, layout.lead_slots))
        source = np.flatnonzero(layout.slots == layout.lead_next_slot)
        if len(lead_rows) and len(source):
            zero_rows = lead_rows[~out[lead_rows].reshape(len(lead_rows), -1).any(axis=1)]
            out[zero_rows] = out[source[0]]


def load_dqn_replay(
    directory: str | os.PathLike,
    checkpoints: int | Sequence[int] | None = None,
    *,
    n_transitions: int | None = None,
    seed: int = 0,
    frame_stack: int = 4,
    padding: int = DOPAMINE_PADDING,
    action_space: spaces.Discrete | None = None,
    progress: bool = False,
    chunk_rows: int = _CHUNK_ROWS,
) -> OfflineDataset:
    """Read Dopamine replay checkpoints of one run directory into an OfflineDataset (see the module docstring).

    :param directory: the run's ``replay_logs`` folder.
    :param checkpoints: checkpoint number(s) to read (default: every one in the folder), each its own
        episodes (checkpoints are separate buffers).
    :param n_transitions: draw this many transitions uniformly without replacement (seeded by ``seed``) over
        all the checkpoints' transitions and keep only the frames they need; None keeps every transition.
    :param frame_stack: frames per observation, stacked by index (4: the DQN input ``(4, 84, 84)``).
    :param padding: zero transitions Dopamine writes before each episode (its stack size - 1); 0 for none.
    :param action_space: the game's action space; inferred as ``Discrete(max action + 1)`` when None.
    :param progress: show a tqdm bar over the decompressed observation bytes.
    """
    directory = Path(directory)
    if checkpoints is None:
        found = list_replay_checkpoints(directory)
        if not found:
            raise FileNotFoundError(
                f"no replay checkpoints in {directory} (expected files like "
                f"{replay_file(directory, REPLAY_ARRAYS[0], 0).name})"
            )
        checkpoints = found
    elif isinstance(checkpoints, int | np.integer):
        checkpoints = [int(checkpoints)]
    checkpoints = [int(c) for c in checkpoints]
    if not checkpoints or len(set(checkpoints)) != len(checkpoints):
        raise ValueError(f"checkpoints must be distinct checkpoint numbers, got {checkpoints}")
    if isinstance(frame_stack, bool) or not isinstance(frame_stack, int) or frame_stack < 1:
        raise ValueError(f"frame_stack must be a positive integer, got {frame_stack!r}")
    if isinstance(padding, bool) or not isinstance(padding, int) or padding < 0:
        raise ValueError(f"padding must be a non-negative integer, got {padding!r}")
    if chunk_rows < 1:
        raise ValueError(f"chunk_rows must be positive, got {chunk_rows}")

    layouts = [_layout(directory, c, frame_stack, padding) for c in checkpoints]
    shapes = {layout.frame_shape for layout in layouts}
    if len(shapes) > 1:
        raise ValueError(f"the checkpoints hold frames of different shapes: {sorted(shapes)}")
    counts = np.array([len(layout.transition_rows) for layout in layouts])
    total = int(counts.sum())
    if n_transitions is not None:
        if isinstance(n_transitions, bool) or not 2 <= int(n_transitions) <= total:
            raise ValueError(
                f"n_transitions must lie in [2, {total}] (the checkpoints' transitions), got {n_transitions!r}"
            )
        chosen = np.sort(np.random.default_rng(seed).choice(total, size=int(n_transitions), replace=False))
        bounds = np.r_[0, np.cumsum(counts)]
        for i, layout in enumerate(layouts):
            local = chosen[(chosen >= bounds[i]) & (chosen < bounds[i + 1])] - bounds[i]
            if len(local):
                layout.select(layout.transition_rows[local], frame_stack)
        layouts = [layout for layout, c in zip(layouts, np.diff(np.searchsorted(chosen, bounds)), strict=True) if c]

    n_rows = sum(len(layout.slots) for layout in layouts)
    h, w = layouts[0].frame_shape
    frames = np.empty((n_rows, h, w), dtype=np.uint8)
    total_bytes = sum(
        (int(max(layout.slots.max(), layout.padding_slots.max() if len(layout.padding_slots) else 0)) + 1) * h * w
        for layout in layouts
    )
    row = 0
    with tqdm(total=total_bytes, unit="B", unit_scale=True, desc="DQN replay", disable=not progress) as bar:
        for layout in layouts:
            _fill_frames(layout, frames[row : row + len(layout.slots)], bar, chunk_rows)
            row += len(layout.slots)

    def cat(key: str) -> np.ndarray:
        return np.concatenate([getattr(layout, key) for layout in layouts])

    metadata = {
        "source": "dqn_replay",
        "checkpoints": [
            {"checkpoint": layout.checkpoint, "slots": layout.n_slots, "add_count": layout.add_count}
            for layout in layouts
        ],
        "padding": padding,
        "frame_stack": frame_stack,
    }
    if n_transitions is not None:
        metadata["subsample"] = {"n_transitions": int(n_transitions), "seed": seed, "of": total}
    passive = PassiveDataset(
        frames, cat("ends"), frame_stack=frame_stack, context=cat("context"), metadata=metadata, check_finite=False
    )
    return OfflineDataset(
        passive, cat("actions"), cat("rewards"), cat("terminals"), action_space=action_space
    )


__all__ = ["DOPAMINE_PADDING", "REPLAY_ARRAYS", "list_replay_checkpoints", "load_dqn_replay", "replay_file"]
