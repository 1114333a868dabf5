"""The reporting part of the training loop: SB3's logger, SB3 callbacks and the progress bar.

As ``BaseAlgorithm``: a logger made from a folder (csv and tensorboard, stdout with ``verbose``), callbacks
given as a list, a callable or a ``BaseCallback``, and a progress bar advanced once per gradient step.
Only rank 0 of a distributed run logs; the logged values are means over ranks.
"""

from __future__ import annotations

import os
import sys
import time
from typing import TYPE_CHECKING, Any

import torch as th
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    ConvertCallback,
    ProgressBarCallback,
)
from stable_baselines3.common.logger import HumanOutputFormat, Logger, configure

from sb3_icvf import distributed

if TYPE_CHECKING:
    from sb3_icvf.pretrain.base import Pretrainer


class StepProgressBar(ProgressBarCallback):
    """SB3's progress bar, advanced by one per gradient step (there is no vectorised env)."""

    def _on_step(self) -> bool:
        self.pbar.update(1)
        return True


def make_logger(log_dir: str | os.PathLike | None, verbose: int, is_main: bool = True) -> Logger:
    """SB3's logger: stdout when ``verbose``, plus csv and tensorboard in ``log_dir``; silent off rank 0."""
    if not is_main:
        return Logger(folder=None, output_formats=[])
    formats = ["stdout"] if verbose else []
    if log_dir is None:
        return Logger(folder=None, output_formats=[HumanOutputFormat(sys.stdout)] if verbose else [])
    return configure(str(log_dir), [*formats, "csv", "tensorboard"])


def init_callback(model: Any, callback: Any, progress_bar: bool) -> BaseCallback:
    """As ``BaseAlgorithm._init_callback``: lists, callables and a progress bar, bound to ``model``."""
    if isinstance(callback, list):
        callback = CallbackList(callback)
    if not isinstance(callback, BaseCallback):
        callback = ConvertCallback(callback)
    if progress_bar:
        callback = CallbackList([callback, StepProgressBar()])
    callback.init_callback(model)
    return callback


def record_step(model: Pretrainer, info: dict[str, th.Tensor], recent: list[th.Tensor], t0: float, n0: int) -> None:
    """Record and dump ``train/loss`` (the mean of the ``recent`` losses), ``train/<key>`` for the step's other
    diagnostics (means over ranks: a collective), and the ``time/`` rates since ``(t0, n0)``."""
    keys = [k for k in info if k != "loss"]
    mean = th.stack(recent).mean() if recent else th.tensor(float("nan"), device=model.device)
    stats = th.stack([mean.float(), *(info[k].float() for k in keys)])
    stats = distributed.all_reduce_mean(stats, model.dist).tolist()
    logger = model.logger
    logger.record("train/loss", stats[0])
    for key, value in zip(keys, stats[1:], strict=True):
        logger.record(f"train/{key}", value)
    elapsed = max(time.perf_counter() - t0, 1e-9)
    logger.record("time/steps_per_s", (model.num_timesteps - n0) / elapsed)
    logger.record("time/total_steps", model.num_timesteps)
    if model.dist.enabled:
        logger.record("time/world_size", model.dist.world_size)
        logger.record("time/samples_per_s", (model.num_timesteps - n0) / elapsed * model.global_batch_size)
    logger.dump(step=model.num_timesteps)


__all__ = ["StepProgressBar", "init_callback", "make_logger", "record_step"]
