"""The checkpoint part: a pretrainer's state as a checkpoint, written atomically, restored for inference or resume.

The file format (a ``torch.save`` dict of plain data, validated on read) is :mod:`sb3_icvf.checkpoint`'s; this
module decides what a pretrainer puts in it and takes back out:

- ``format``, ``version``, ``method``, ``config`` (``config.to_dict()``), ``observation_space``, ``features_dim``;
- the state dicts the pretrainer's ``_get_torch_save_params`` names, under those names (``network``,
  ``optimizer`` and, with a target, ``target_network``);
- ``num_timesteps``, ``loss_history`` (float64), ``rng`` (``{"torch": th.get_rng_state()}``) and
  ``distributed`` (``world_size``, ``global_batch_size``, ``sharded``).

Resuming restores all of it, so a run stopped at step t and resumed gives the losses and parameters of an
unbroken run (batches are a pure function of the step, :mod:`sb3_icvf.pretrain.sampling`). In a
distributed run rank 0 reads the checkpoint and broadcasts it, and only rank 0 writes.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch as th

from sb3_icvf import distributed
from sb3_icvf.checkpoint import (
    FORMAT,
    VERSION,
    atomic_save,
    check_space_compatible,
    dict_to_space,
    load_checkpoint,
    space_to_dict,
)

if TYPE_CHECKING:
    from sb3_icvf.pretrain.base import Pretrainer


def check_method(ckpt: dict[str, Any], method: str, path: str | os.PathLike, cls_name: str) -> None:
    """Raise a clear error when a checkpoint of one method is loaded (or resumed) as another."""
    if ckpt["method"] != method:
        raise ValueError(
            f"checkpoint {path} holds method {ckpt['method']!r}, expected {method!r}: load it with the "
            f"{ckpt['method']!r} class or with sb3_icvf.load_pretrainer(path), not {cls_name}"
        )


def read_own(model: Pretrainer, path: str | os.PathLike) -> dict[str, Any]:
    """The checkpoint at ``path``, which must hold ``model``'s method."""
    ckpt = load_checkpoint(path)
    check_method(ckpt, model.METHOD, path, type(model).__name__)
    return ckpt


def read_resume(model: Pretrainer, path: str | os.PathLike) -> dict[str, Any] | None:
    """The checkpoint at ``path`` if there is one: read by rank 0 and broadcast (other nodes need no copy)."""
    info = model.dist
    if not info.enabled:
        return read_own(model, path) if Path(path).exists() else None
    ckpt, error = None, None
    if info.is_main and Path(path).exists():
        try:
            ckpt = read_own(model, path)
        except (ValueError, FileNotFoundError) as exc:
            error = str(exc)
    distributed.agree(error, info)
    return distributed.broadcast_object(ckpt, 0, info)


def checkpoint_state(model: Pretrainer) -> dict[str, Any]:
    """The checkpoint dict of ``model`` (see the module docstring for its keys)."""
    state_dicts, _ = model._get_torch_save_params()
    state: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "method": model.METHOD,
        "config": model.config.to_dict(),
        "observation_space": space_to_dict(model.observation_space),
        "features_dim": model.features_dim,
    }
    state.update({name: getattr(model, name).state_dict() for name in state_dicts})
    state.update(
        num_timesteps=model.num_timesteps,
        loss_history=th.tensor(model.loss_history, dtype=th.float64),
        rng={"torch": th.get_rng_state()},
        distributed={
            "world_size": model.dist.world_size,
            "global_batch_size": model.global_batch_size,
            "sharded": model.sharding,
        },
    )
    return state


def save(model: Pretrainer, path: str | os.PathLike) -> Path:
    """Write ``model``'s checkpoint atomically (temp file + rename); only rank 0 writes."""
    model._flush_losses()
    if not model.dist.is_main:
        return Path(path)
    return atomic_save(checkpoint_state(model), path)


def check_resumable(model: Pretrainer, ckpt: dict[str, Any]) -> None:
    """Raise unless ``model`` may continue ``ckpt``'s run: the same config, and the same global batch (the
    per-rank batch may change with the world size)."""
    config_cls = type(model.config)
    saved = config_cls.from_dict(ckpt["config"])
    diff = {k for k in config_cls.field_names() if getattr(saved, k) != getattr(model.config, k)}
    saved_world = int(ckpt.get("distributed", {}).get("world_size", 1))
    saved_global = saved.batch_size * saved_world
    if saved_global == model.global_batch_size:
        diff.discard("batch_size")
    if diff - {"batch_size"}:
        raise ValueError(f"cannot resume: the checkpoint's config differs in {sorted(diff)}")
    if saved_global != model.global_batch_size:
        raise ValueError(
            f"cannot resume: the checkpoint's config differs in ['batch_size']: it was trained with a "
            f"global batch of {saved_global} ({saved_world} x {saved.batch_size}), this run's is "
            f"{model.global_batch_size} ({model.dist.world_size} x {model.config.batch_size}); keep the "
            "global batch (sb3-icvf pretrain --global-batch-size)"
        )


def restore(model: Pretrainer, ckpt: dict[str, Any], resume: bool) -> None:
    """Load ``ckpt`` into ``model``: weights (a missing target is the network's copy), optimizer, step count,
    loss history and the torch RNG. ``resume`` first checks the run may be continued (:func:`check_resumable`)."""
    check_space_compatible(dict_to_space(ckpt["observation_space"]), model.observation_space)
    if resume:
        check_resumable(model, ckpt)
    state_dicts, _ = model._get_torch_save_params()
    try:
        for name in state_dicts:
            if name == "target_network":
                source = ckpt.get(name, ckpt["network"])
            elif name == "network" or name in ckpt:
                source = ckpt[name]
            else:  # e.g. a checkpoint without optimizer state
                continue
            getattr(model, name).load_state_dict(source)
    except (RuntimeError, KeyError, ValueError) as exc:
        raise ValueError(f"checkpoint weights do not fit the network its config describes: {exc}") from exc
    model.num_timesteps = int(ckpt.get("num_timesteps", 0))
    model.loss_history = ckpt["loss_history"].tolist() if "loss_history" in ckpt else []
    model._pending.clear()
    rng = ckpt.get("rng")
    if rng is not None:
        th.set_rng_state(rng["torch"])


__all__ = ["check_method", "check_resumable", "checkpoint_state", "read_own", "read_resume", "restore", "save"]
