"""Passive datasets as folders of ``.npy`` files, written in chunks and memory-mapped on read.

A folder holds ``observations.npy`` (frames, stored once as given), ``episode_ends.npy`` and
``meta.json`` (image layout, frame stack, metadata). Writing streams chunks into the ``.npy`` (its
header is rewritten with the final row count on close), so a dataset larger than memory, e.g. a
Minari dataset read one episode at a time (:func:`minari_to_npy_folder`), never has to fit in RAM.
Reading memory-maps the frames: every process of a node that opens the folder shares one copy in the
page cache instead of holding its own.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import struct
from pathlib import Path
from typing import Any

import numpy as np

from sb3_icvf.data import io
from sb3_icvf.data.passive import PassiveDataset

FORMAT = "sb3-icvf-npy-folder"
OBSERVATIONS = "observations.npy"
EPISODE_ENDS = "episode_ends.npy"
META = "meta.json"
_HEADER_BYTES = 256  # fixed .npy v1.0 header length, so the final shape can be written in place
_MAGIC = b"\x93NUMPY\x01\x00"


def _npy_header(shape: tuple[int, ...], dtype: np.dtype) -> bytes:
    """A ``.npy`` v1.0 header of exactly ``_HEADER_BYTES`` bytes (spaces pad the dict, as numpy's own)."""
    text = repr({"descr": np.lib.format.dtype_to_descr(np.dtype(dtype)), "fortran_order": False, "shape": tuple(shape)})
    length = _HEADER_BYTES - len(_MAGIC) - 2
    if len(text) + 1 > length:
        raise ValueError(f"observation shape {shape} is too long for the .npy header")
    return _MAGIC + struct.pack("<H", length) + (text.ljust(length - 1) + "\n").encode("latin1")


def is_npy_folder(path: str | os.PathLike) -> bool:
    """True when ``path`` is a folder holding ``observations.npy`` and ``episode_ends.npy``."""
    p = Path(path)
    return p.is_dir() and (p / OBSERVATIONS).is_file() and (p / EPISODE_ENDS).is_file()


class NpyFolderWriter:
    """Append chunks of frames and episode ends; :meth:`close` moves the finished folder onto ``path``.

    The first chunk fixes the frame shape and dtype (float64 is stored as float32). Until ``close`` the
    data lives in a hidden temporary folder beside ``path``; an exception inside ``with`` removes it.
    """

    def __init__(self, path: str | os.PathLike, *, overwrite: bool = False) -> None:
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path} exists (pass overwrite=True to replace it)")
        self.overwrite = overwrite
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.name}.{secrets.token_hex(4)}.tmp")
        self._tmp.mkdir()
        self._file = open(self._tmp / OBSERVATIONS, "wb")  # noqa: SIM115  (closed in close/abort)
        self._frame: tuple[int, ...] | None = None
        self._dtype: np.dtype | None = None
        self._rows = 0
        self._ends: list[np.ndarray] = []

    def __enter__(self) -> NpyFolderWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is not None:
            self.abort()

    @property
    def rows(self) -> int:
        """Rows appended so far."""
        return self._rows

    def append(self, observations: np.ndarray, episode_ends: np.ndarray) -> None:
        """Append ``len(observations)`` rows; ``episode_ends`` flags the last row of each episode."""
        obs = np.asarray(observations)
        ends = np.asarray(episode_ends, dtype=bool)
        if obs.ndim < 2 or len(obs) != len(ends) or ends.ndim != 1:
            raise ValueError(f"need observations (N, ...) and episode_ends (N,), got {obs.shape} and {ends.shape}")
        if obs.dtype == np.float64:
            obs = obs.astype(np.float32)
        if self._frame is None:
            self._frame, self._dtype = tuple(obs.shape[1:]), obs.dtype
            self._file.write(_npy_header((0, *self._frame), self._dtype))
        elif tuple(obs.shape[1:]) != self._frame or obs.dtype != self._dtype:
            raise ValueError(f"chunk of {obs.dtype} {obs.shape[1:]} after chunks of {self._dtype} {self._frame}")
        self._file.write(np.ascontiguousarray(obs).tobytes())
        self._ends.append(ends.copy())
        self._rows += len(obs)

    def close(
        self, *, image_layout: str | None = "auto", frame_stack: int = 1, metadata: dict[str, Any] | None = None
    ) -> Path:
        """Write the final header, the episode ends and ``meta.json``, then move the folder onto ``path``."""
        if self._frame is None or self._dtype is None:
            self.abort()
            raise ValueError("no rows were appended")
        self._file.seek(0)
        self._file.write(_npy_header((self._rows, *self._frame), self._dtype))
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        ends = np.concatenate(self._ends)
        ends[-1] = True
        np.save(self._tmp / EPISODE_ENDS, ends)
        meta = {"format": FORMAT, "image_layout": image_layout, "frame_stack": int(frame_stack), "metadata": metadata or {}}
        (self._tmp / META).write_text(json.dumps(meta, default=io.json_default, indent=1) + "\n")
        if self.path.exists():
            if not self.overwrite:
                self.abort()
                raise FileExistsError(f"{self.path} appeared while writing")
            shutil.rmtree(self.path) if self.path.is_dir() else self.path.unlink()
        os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the partial folder."""
        if not self._file.closed:
            self._file.close()
        shutil.rmtree(self._tmp, ignore_errors=True)


def save_npy_folder(
    dataset: PassiveDataset, path: str | os.PathLike, *, chunk_rows: int = 65536, overwrite: bool = False
) -> Path:
    """Write ``dataset`` as a ``.npy`` folder, ``chunk_rows`` rows at a time (a memmap is never read whole).

    Context flags and sources are not kept (the folder holds frames, episode ends and metadata).
    """
    if dataset.context is not None or dataset.sources is not None:
        raise ValueError("npy folders keep frames, episode ends and metadata only: this dataset has context or sources")
    with NpyFolderWriter(path, overwrite=overwrite) as writer:
        for start in range(0, len(dataset), chunk_rows):
            stop = min(start + chunk_rows, len(dataset))
            writer.append(dataset.observations[start:stop], dataset.episode_ends[start:stop])
        layout = dataset.image_layout  # None for vectors: stays a vector on reading
        return writer.close(image_layout=layout, frame_stack=dataset.frame_stack, metadata=dataset.metadata)


def load_npy_folder(path: str | os.PathLike, *, mmap: bool = True, check_finite: bool = True) -> PassiveDataset:
    """Open a ``.npy`` folder; with ``mmap`` (default) the frames stay on disk, read on demand."""
    p = Path(path)
    if not is_npy_folder(p):
        raise FileNotFoundError(f"no npy dataset folder at {p} (expected {OBSERVATIONS} and {EPISODE_ENDS})")
    meta: dict[str, Any] = {}
    if (p / META).is_file():
        meta = json.loads((p / META).read_text())
        if meta.get("format") != FORMAT:
            raise ValueError(f"{p / META} is not an {FORMAT} description")
    obs = np.load(p / OBSERVATIONS, mmap_mode="r" if mmap else None, allow_pickle=False)
    ends = np.load(p / EPISODE_ENDS, allow_pickle=False)
    return PassiveDataset(
        obs,
        ends,
        image_layout=meta.get("image_layout", "auto"),
        frame_stack=int(meta.get("frame_stack", 1)),
        metadata=meta.get("metadata") or {},
        check_finite=check_finite,
    )


def minari_to_npy_folder(
    dataset_id_or_path: str | os.PathLike,
    path: str | os.PathLike,
    *,
    obs_key: str | None = None,
    overwrite: bool = False,
) -> Path:
    """Stream a local Minari dataset (HDF5) into a ``.npy`` folder, one episode in memory at a time.

    All T + 1 observations of each episode are kept, the last one ending the episode (as
    :meth:`PassiveDataset.from_minari`); dict observations need ``obs_key``.
    """
    dataset = io.open_minari(dataset_id_or_path)
    with NpyFolderWriter(path, overwrite=overwrite) as writer:
        for episode in dataset.iterate_episodes():
            obs = episode.observations
            if isinstance(obs, dict):
                if obs_key is None or obs_key not in obs:
                    raise KeyError(f"Minari dataset {dataset.id!r} has dict observations: pass obs_key, one of {list(obs)}")
                obs = obs[obs_key]
            elif obs_key is not None:
                raise ValueError(f"obs_key={obs_key!r} given but Minari dataset {dataset.id!r} has non-dict observations")
            obs = np.asarray(obs)
            ends = np.zeros(len(obs), dtype=bool)
            ends[-1] = True
            writer.append(obs, ends)
        metadata = {"source": "minari", "minari_dataset_id": dataset.id, **({"obs_key": obs_key} if obs_key else {})}
        return writer.close(metadata=metadata)


__all__ = [
    "NpyFolderWriter",
    "is_npy_folder",
    "load_npy_folder",
    "minari_to_npy_folder",
    "save_npy_folder",
]
