"""The checkpoint format shared by every representation method: atomic writes, validated reads.

A checkpoint is a ``torch.save`` dict holding plain data only (readable with ``weights_only``):
the method name, its config, the observation space it was trained on, the network weights and,
for resuming, the target network, optimizer and RNG states.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.preprocessing import is_image_space

from sb3_icvf.data.io import atomic_write
from sb3_icvf.errors import CorruptFileError

FORMAT = "sb3-icvf-checkpoint"
VERSION = 1
REQUIRED_KEYS = ("format", "version", "method", "config", "observation_space", "features_dim", "network")
# members every zip written by an SB3 algorithm's ``save`` holds (a torch.save file is a zip too, of other names)
SB3_ZIP_MEMBERS = frozenset({"data", "_stable_baselines3_version"})


def atomic_save(obj: Any, path: str | os.PathLike) -> Path:
    """``torch.save`` to a temporary file beside ``path``, then rename: a crash never leaves half a file."""
    with atomic_write(path) as f:
        th.save(obj, f)
    return Path(path)


def space_to_dict(space: gym.spaces.Box) -> dict[str, Any]:
    """A Box as plain data (shape, dtype, bounds) for the checkpoint."""
    if not isinstance(space, gym.spaces.Box):
        raise TypeError(f"only Box observation spaces are supported, got {space}")
    return {
        "shape": list(space.shape),
        "dtype": str(np.dtype(space.dtype)),
        "low": th.from_numpy(np.array(space.low)),
        "high": th.from_numpy(np.array(space.high)),
    }


def dict_to_space(d: dict[str, Any]) -> gym.spaces.Box:
    """Inverse of :func:`space_to_dict`."""
    dtype = np.dtype(d["dtype"])
    return gym.spaces.Box(
        low=d["low"].numpy().astype(dtype), high=d["high"].numpy().astype(dtype), shape=tuple(d["shape"]), dtype=dtype
    )


def describe_space(space: gym.spaces.Box) -> str:
    """Short human description used in error messages."""
    kind = "image" if is_image_space(space, check_channels=False) else "vector"
    return f"{kind} {tuple(space.shape)} {np.dtype(space.dtype)}"


def check_space_compatible(trained: gym.spaces.Box, given: gym.spaces.Space, what: str = "checkpoint") -> None:
    """Raise a clear error unless ``given`` has the shape, dtype and image-ness ``trained`` had."""
    if not isinstance(given, gym.spaces.Box):
        raise ValueError(f"the {what} was trained on {describe_space(trained)} observations, got {given}")
    same = (
        tuple(trained.shape) == tuple(given.shape)
        and np.dtype(trained.dtype) == np.dtype(given.dtype)
        and is_image_space(trained, check_channels=False) == is_image_space(given, check_channels=False)
    )
    if not same:
        raise ValueError(
            f"observation space mismatch: the {what} was trained on {describe_space(trained)} "
            f"observations, but this one is {describe_space(given)}"
        )


def is_sb3_model_zip(path: str | os.PathLike) -> bool:
    """True when ``path`` is a zip written by an SB3 algorithm's ``save`` (its ``data`` and version members)."""
    try:
        if not zipfile.is_zipfile(path):
            return False
        with zipfile.ZipFile(path) as archive:
            return set(archive.namelist()) >= SB3_ZIP_MEMBERS
    except (OSError, zipfile.BadZipFile):
        return False


def load_checkpoint(path: str | os.PathLike, method: str | None = None) -> dict[str, Any]:
    """Read and validate a checkpoint; missing, corrupt or foreign files raise errors naming ``path``.

    A file torch cannot read (truncated, corrupt, not a ``torch.save`` file) raises :class:`CorruptFileError`;
    an SB3 model zip (``model.save()``) raises a ValueError that says so.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    if is_sb3_model_zip(path):
        raise ValueError(
            f"{path} is not an sb3-icvf checkpoint (it is an SB3 model zip, written by an algorithm's save()): "
            "give the .pt file of `sb3-icvf pretrain --out` or a pretrainer's save(); an SB3 model loads with "
            "its algorithm's load()"
        )
    try:
        ckpt = th.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for truncated or foreign files
        raise CorruptFileError.from_exception(path, "checkpoint", exc) from exc
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise ValueError(f"{path} is not an sb3-icvf checkpoint (no '{FORMAT}' format marker)")
    missing = [k for k in REQUIRED_KEYS if k not in ckpt]
    if missing:
        raise ValueError(f"checkpoint {path} lacks the keys {missing}")
    if ckpt["version"] > VERSION:
        raise ValueError(f"checkpoint {path} has format version {ckpt['version']}; this library reads <= {VERSION}")
    if method is not None and ckpt["method"] != method:
        raise ValueError(f"checkpoint {path} holds method {ckpt['method']!r}, expected {method!r}")
    return ckpt


__all__ = [
    "FORMAT",
    "REQUIRED_KEYS",
    "SB3_ZIP_MEMBERS",
    "VERSION",
    "atomic_save",
    "check_space_compatible",
    "describe_space",
    "dict_to_space",
    "is_sb3_model_zip",
    "load_checkpoint",
    "space_to_dict",
]
