"""The trainer loop every representation method shares: config, sampling by step, fit, logging, checkpoints.

A method (the ICVF, or one of :mod:`sb3_icvf.baselines`) is a :class:`Pretrainer` subclass that supplies
its config dataclass, its network builder, how it draws the dataset rows of a batch (``_draw_chunk``) and
its loss on a batch (``loss``). Everything else is here, once: SB3 logging and callbacks with a progress
bar, batches that are a pure function of the step (exact resume), image augmentation seeded by the step,
a Polyak target when the method has one, atomic checkpoints that name their method, and
``representation(obs)`` for inference.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar, Self

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    ConvertCallback,
    ProgressBarCallback,
)
from stable_baselines3.common.logger import HumanOutputFormat, Logger, configure
from stable_baselines3.common.preprocessing import is_image_space, preprocess_obs
from stable_baselines3.common.utils import get_device
from torch import nn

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
from sb3_icvf.data.augment import ImageAugmentation
from sb3_icvf.data.passive import PassiveDataset

#: a training batch: packed preprocessed observation rows ``(R * B, ...)`` and per-sample floats ``(F, B)``
Batch = tuple[th.Tensor, th.Tensor]


MIXED_PRECISION = ("no", "bf16")


def check_mixed_precision(value: Any) -> None:
    """A ValueError unless ``value`` is one of :data:`MIXED_PRECISION`."""
    if value not in MIXED_PRECISION:
        raise ValueError(f"unknown mixed_precision {value!r}; valid: {', '.join(MIXED_PRECISION)}")


def find_cxx_compiler() -> str | None:
    """The C++ compiler torch.compile's CPU backend would call ($CXX, else g++, c++ or clang++ on PATH), or None."""
    import shutil

    for name in (os.environ.get("CXX"), "g++", "c++", "clang++"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def batch_to_device(array: np.ndarray, device: th.device) -> th.Tensor:
    """A sampled batch as a tensor on ``device``, in its own dtype (uint8 frames stay uint8: 4x fewer bytes to
    move, normalised on the device). On CUDA the host copy is pinned (PyTorch's caching host allocator, which
    tracks the copy's stream, so a buffer is never reused while in flight) and copied without blocking."""
    tensor = th.from_numpy(np.ascontiguousarray(array))
    if device.type == "cuda":
        return tensor.pin_memory().to(device, non_blocking=True)
    return tensor.to(device)


def coerce_config_numbers(config: Any) -> None:
    """Turn numeric strings (YAML reads ``1e-3`` as one) into a dataclass's float/int fields, naming bad ones."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if f.type in ("float", "int") and not isinstance(value, bool):
            try:
                number = float(value)
                if f.type == "int" and not number.is_integer():
                    raise ValueError
                setattr(config, f.name, number if f.type == "float" else int(number))
            except (TypeError, ValueError):
                raise ValueError(f"config key {f.name!r} must be a {f.type}, got {value!r}") from None


class _StepProgressBar(ProgressBarCallback):
    """SB3's progress bar, advanced by one per gradient step (there is no vectorised env)."""

    def _on_step(self) -> bool:
        self.pbar.update(1)
        return True


def check_method(ckpt: dict[str, Any], method: str, path: str | os.PathLike, cls_name: str) -> None:
    """Raise a clear error when a checkpoint of one method is loaded (or resumed) as another."""
    if ckpt["method"] != method:
        raise ValueError(
            f"checkpoint {path} holds method {ckpt['method']!r}, expected {method!r}: load it with the "
            f"{ckpt['method']!r} class or with sb3_icvf.load_pretrainer(path), not {cls_name}"
        )


class Pretrainer:
    """Base class of the representation pretrainers on a :class:`PassiveDataset` (see the module docstring).

    :param dataset: passive data (observations and episode ends); may be None when only loading
        a checkpoint for inference.
    :param config: the method's config dataclass or a dict; keyword arguments override its entries.
    :param preset: "state" or "image" (the method's two settings) applied before overrides.
    :param observation_space: needed only without a dataset.
    :param device: torch device ("auto" picks CUDA when present).
    :param verbose: 1 prints the logger's table to stdout.
    :param log_dir: folder for SB3's csv and tensorboard outputs (None: stdout only).

    Subclasses set ``METHOD``, ``CONFIG_CLASS``, ``PRESETS`` and ``BUILDER`` (``(config, space) -> network``,
    a module with ``encoder``, ``representation(obs, member)``, ``features_dim`` and ``ensemble_size``), and
    implement ``_draw_chunk`` and ``loss``. ``USES_TARGET``: keep a Polyak copy (rate ``config.tau``) of the
    network. The config needs ``learning_rate``, ``adam_eps``, ``batch_size``, ``seed`` and ``augmentation``.
    """

    METHOD: ClassVar[str] = ""
    CONFIG_CLASS: ClassVar[type]
    PRESETS: ClassVar[dict[str, dict[str, Any]]] = {"state": {}}
    BUILDER: ClassVar[Callable[[Any, gym.spaces.Box], nn.Module]]
    USES_TARGET: ClassVar[bool] = True
    SUPPORTS_DISTRIBUTED: ClassVar[bool] = True  # under torchrun: rank 0's start, gradients averaged
    CHUNK = 64  # batches of indices drawn per sampler call

    def __init__(
        self,
        dataset: PassiveDataset | None,
        config: Any = None,
        *,
        preset: str | None = None,
        observation_space: gym.spaces.Box | None = None,
        device: th.device | str = "auto",
        verbose: int = 0,
        log_dir: str | os.PathLike | None = None,
        compile: bool = False,
        **kwargs: Any,
    ) -> None:
        self.config = self.resolve_config(config, preset, **kwargs)
        name = type(self).__name__
        if dataset is not None:
            if not isinstance(dataset, PassiveDataset):
                raise TypeError(f"dataset must be a PassiveDataset, got {type(dataset).__name__}")
            if observation_space is not None:
                check_space_compatible(observation_space, dataset.observation_space, "given observation space")
            observation_space = dataset.observation_space
        if observation_space is None:
            raise ValueError(f"{name} needs a dataset or an observation_space")
        self.dataset = dataset
        self.observation_space = observation_space
        self.dist = distributed.current()
        if self.dist.enabled and not self.SUPPORTS_DISTRIBUTED:
            raise ValueError(
                f"{name} trains in one process; distributed (torchrun) pre-training is implemented for the ICVF only"
            )
        if str(device).startswith("cuda") and not th.cuda.is_available():
            raise ValueError(f"{name}(device={str(device)!r}): no CUDA GPU is visible to torch here; use device='cpu' "
                             "(or 'auto', which picks CUDA only when present)")
        self.device = distributed.resolve_device(get_device(device), self.dist)
        self.verbose = verbose if self.dist.is_main else 0
        self.num_timesteps = 0
        self.loss_history: list[float] = []
        self._pending: list[th.Tensor] = []
        th.manual_seed(self.config.seed)
        # (index, obs indices, floats, random rows of every rank when sharded)
        self._chunk: tuple[int, np.ndarray, np.ndarray, np.ndarray | None] | None = None
        self.network = type(self).BUILDER(self.config, observation_space).to(self.device)
        self.target_network = copy.deepcopy(self.network).requires_grad_(False) if self.USES_TARGET else None
        # fused Adam: one kernel for all parameters (CPU and CUDA), several-fold cheaper on small nets
        self.optimizer = th.optim.Adam(
            self.network.parameters(), lr=self.config.learning_rate, eps=self.config.adam_eps, fused=True
        )
        self._online_params = list(self.network.parameters())
        self._target_params = [] if self.target_network is None else list(self.target_network.parameters())
        self.augmentation: ImageAugmentation | None = None
        if self.config.augmentation:
            augmentation = ImageAugmentation.from_dict(self.config.augmentation)
            if not augmentation.is_identity:
                if not is_image_space(observation_space, check_channels=False, normalized_image=False):
                    raise ValueError(
                        f"augmentation needs image observations (a uint8 Box of shape (C, H, W)), got {observation_space}"
                    )
                self.augmentation = augmentation
        self.set_logger(self._make_logger(log_dir))
        self.compile = bool(compile)
        if self.compile and self.dist.enabled:
            raise ValueError(f"{name}(compile=True) runs in one process; under torchrun leave compile off")
        if self.compile and self.device.type == "cpu" and find_cxx_compiler() is None:
            raise ValueError(
                f"{name}(compile=True) on CPU needs a C++ compiler for torch.compile's Inductor backend and none "
                "was found ($CXX, g++, c++, clang++ on PATH): install one, or leave compile off (eager is as fast "
                "on CPU, see bench_pretrain --compile)"
            )
        self._compiled: Any = None

    @classmethod
    def resolve_config(cls, config: Any = None, preset: str | None = None, **kwargs: Any) -> Any:
        """The config from a preset, a config object or dict, and overrides (unknown keys are errors)."""
        values: dict[str, Any] = {}
        if preset is not None:
            if preset not in cls.PRESETS:
                raise ValueError(f"unknown preset {preset!r}; valid presets: {sorted(cls.PRESETS)}")
            values.update(cls.PRESETS[preset])
        if isinstance(config, cls.CONFIG_CLASS):
            values.update(config.to_dict())
        elif dataclasses.is_dataclass(config) and not isinstance(config, type):
            raise TypeError(f"{cls.__name__} takes a {cls.CONFIG_CLASS.__name__} or a dict, got {type(config).__name__}")
        elif config is not None:
            values.update(config)
        values.update(kwargs)
        return cls.CONFIG_CLASS.from_dict(values)

    # ----------------------------------------------------------------- SB3-style plumbing
    def _make_logger(self, log_dir: str | os.PathLike | None) -> Logger:
        if not self.dist.is_main:  # only rank 0 logs
            return Logger(folder=None, output_formats=[])
        formats = ["stdout"] if self.verbose else []
        if log_dir is None:
            return Logger(folder=None, output_formats=[HumanOutputFormat(sys.stdout)] if self.verbose else [])
        return configure(str(log_dir), [*formats, "csv", "tensorboard"])

    def set_logger(self, logger: Logger) -> None:
        """Use an SB3 logger (as ``BaseAlgorithm.set_logger``)."""
        self._logger = logger

    @property
    def logger(self) -> Logger:
        return self._logger

    def get_env(self) -> None:
        """Pretraining has no environment; present so SB3 callbacks can attach to this object."""
        return None

    @property
    def features_dim(self) -> int:
        return int(self.network.features_dim)

    def set_dataset(self, dataset: PassiveDataset) -> None:
        """Attach (or replace) the passive dataset, checking it matches the observation space."""
        check_space_compatible(self.observation_space, dataset.observation_space, f"{type(self).__name__} model")
        self.dataset = dataset
        self._chunk = None
        self._reset_sampling()

    def _reset_sampling(self) -> None:
        """Forget samplers built for the previous dataset (subclasses that cache one override this)."""

    def _require_dataset(self) -> PassiveDataset:
        if self.dataset is None:
            raise ValueError(f"no dataset attached: pass one to {type(self).__name__}(...) or use set_dataset()")
        return self.dataset

    def _seed_key(self, *words: int) -> list[int]:
        """``[seed, *words]``, plus the rank in a distributed run: each rank has its own stream."""
        return [self.config.seed, *words, *([self.dist.rank] if self.dist.enabled else [])]

    @property
    def sharding(self) -> bool:
        """True when this rank samples from its own shard of the episodes (the ICVF only)."""
        return False

    # ----------------------------------------------------------------- sampling
    def _draw_chunk(self, chunk: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Dataset rows ``(R, n)``, floats ``(F, n)`` and (sharded ICVF only) random rows of ``n`` samples.

        ``chunk`` numbers the call: draw from an RNG seeded by ``self._seed_key(chunk)``.
        """
        raise NotImplementedError

    def _step_chunk(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Rows ``(R * B,)``, floats ``(F, B)`` and (sharded) random rows of the batch of gradient step ``step``.

        Indices are drawn ``CHUNK`` batches at a time from an RNG seeded by ``(seed, chunk)`` (and the rank
        in a distributed run), which amortises numpy's per-call cost and makes the batch a pure function
        of the step: a resumed run sees exactly the batches an uninterrupted one would.
        """
        chunk, offset = divmod(step, self.CHUNK)
        b, k = self.config.batch_size, self.CHUNK
        if self._chunk is None or self._chunk[0] != chunk:
            idx, floats, random_rows = self._draw_chunk(chunk, k * b)
            idx = idx.reshape(len(idx), k, b)
            floats = np.asarray(floats, dtype=np.float32).reshape(len(floats), k, b)
            self._chunk = (
                chunk,
                np.ascontiguousarray(idx.transpose(1, 0, 2)),
                np.ascontiguousarray(floats.transpose(1, 0, 2)),
                random_rows,
            )
        _, idx, floats, random_rows = self._chunk
        rows = None if random_rows is None else random_rows[:, :, offset * b : (offset + 1) * b]
        return idx[offset].reshape(-1), floats[offset], None if rows is None else rows.reshape(len(rows), -1)

    def sample_batch(self, step: int | None = None) -> Batch:
        """One training batch of step ``step`` (default: the current one), preprocessed, not augmented."""
        idx, floats, _ = self._step_chunk(self.num_timesteps if step is None else step)
        obs = batch_to_device(self._require_dataset().get(idx), self.device)
        return preprocess_obs(obs, self.observation_space), batch_to_device(floats, self.device)

    def _generator(self, step: int, *words: int) -> th.Generator:
        """A torch generator on the device seeded by ``(seed, step, *words)`` (and the rank)."""
        seed = np.random.SeedSequence(self._seed_key(step, *words)).generate_state(1, np.uint64)[0]
        generator = th.Generator(device=self.device)
        generator.manual_seed(int(seed))
        return generator

    def augment_batch(self, obs: th.Tensor, step: int) -> th.Tensor:
        """``config.augmentation`` applied to a preprocessed batch, seeded by ``(seed, step)`` (and the rank) (identity if unset)."""
        if self.augmentation is None:
            return obs
        return self.augmentation(obs, self._generator(step))

    # ----------------------------------------------------------------- training
    def loss(self, batch: Batch) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """The method's loss on a (preprocessed, augmented) batch and detached diagnostics; also the regulariser's."""
        raise NotImplementedError

    def update_target(self) -> None:
        """Polyak update of the target towards the online parameters (as SB3's ``polyak_update``, fused)."""
        if self.target_network is not None:
            with th.no_grad():  # the target must stay out of autograd (else each step chains onto the last)
                th._foreach_lerp_(self._target_params, self._online_params, self.config.tau)

    def share_representation(self, encoder: nn.Module, phi: nn.Module | None) -> None:
        """Replace the online encoder and phi by given modules (the regulariser's: a learner's features extractor)."""
        self.network.encoder = encoder
        if phi is not None:
            self.network.phi = phi
        self._online_params = list(self.network.parameters())

    def autocast(self) -> Any:
        """The loss's precision context: bfloat16 autocast with ``config.mixed_precision="bf16"`` (weights,
        gradients and Adam stay float32), else a no-op."""
        enabled = getattr(self.config, "mixed_precision", "no") == "bf16"
        return th.autocast(device_type=self.device.type, dtype=th.bfloat16, enabled=enabled)

    def update_loss(self, batch: Batch) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """The loss one update backpropagates, under :meth:`autocast` (the ICVF's weighs a shard's share)."""
        with self.autocast():
            return self.loss(batch)

    def _loss_backward(self, obs: th.Tensor, floats: th.Tensor) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        loss, info = self.update_loss((obs, floats))
        loss.backward()
        return loss, info

    def loss_backward(self, batch: Batch) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """Forward and backward of one update; with ``compile=True`` as one ``torch.compile`` graph (compiled
        once per shape on the first call, ``dynamic=False``; CUDA graphs via ``mode="reduce-overhead"`` on GPU)."""
        if not self.compile:
            return self._loss_backward(*batch)
        if self._compiled is None:
            mode = "reduce-overhead" if self.device.type == "cuda" else None
            self._compiled = th.compile(self._loss_backward, dynamic=False, mode=mode)
        return self._compiled(*batch)

    def train_step(self) -> dict[str, th.Tensor]:
        """One gradient step on a fresh (augmented, if configured) batch, then the target update and Adam.

        As the ICVF release, the target moves towards the parameters *before* this step's update.
        """
        with distributed.collective_errors(self.num_timesteps, self.dist):
            if self.dist.enabled and not getattr(self, "_ranks_synced", False):
                self._sync_start()
            obs, floats = self.sample_batch()
            obs = self.augment_batch(obs, self.num_timesteps)
            self.optimizer.zero_grad(set_to_none=True)
            loss, info = self.loss_backward((obs, floats))
            if self.dist.enabled:
                self._average_gradients()
        self.update_target()
        self.optimizer.step()
        info["loss"] = loss.detach()
        return info

    def _sync_start(self) -> None:
        """First step of a distributed run: every rank starts from rank 0's online and target parameters."""
        distributed.broadcast_module(self.network, info=self.dist)
        if self.target_network is not None:
            distributed.broadcast_module(self.target_network, info=self.dist)
        self._ranks_synced = True

    def _average_gradients(self) -> None:
        """Average the optimiser's gradients over ranks in one all-reduce (what DDP's reducer does), so a step
        of N ranks x b is a step on the global batch N x b and the parameters stay equal on every rank."""
        params = [p for group in self.optimizer.param_groups for p in group["params"] if p.grad is not None]
        if not params:
            return
        flat = th.cat([p.grad.reshape(-1) for p in params])
        flat = distributed.all_reduce_mean(flat, self.dist)
        offset = 0
        for p in params:
            n = p.grad.numel()
            p.grad.copy_(flat[offset : offset + n].view_as(p.grad))
            offset += n

    def _flush_losses(self) -> None:
        if self._pending:
            self.loss_history.extend(th.stack(self._pending).cpu().tolist())
            self._pending.clear()

    def _init_callback(self, callback: Any, progress_bar: bool) -> BaseCallback:
        """As ``BaseAlgorithm._init_callback``: lists, callables and a progress bar."""
        if isinstance(callback, list):
            callback = CallbackList(callback)
        if not isinstance(callback, BaseCallback):
            callback = ConvertCallback(callback)
        if progress_bar:
            callback = CallbackList([callback, _StepProgressBar()])
        callback.init_callback(self)
        return callback

    def fit(
        self,
        total_steps: int,
        callback: Any = None,
        progress_bar: bool = False,
        log_interval: int = 1000,
        checkpoint_path: str | os.PathLike | None = None,
        checkpoint_interval: int | None = None,
    ) -> Self:
        """Train until ``total_steps`` gradient steps have been taken in all (counting resumed ones).

        With ``checkpoint_path``, an existing checkpoint there is resumed from, and the state is
        saved to it (atomically) every ``checkpoint_interval`` steps and at the end, so an
        interrupted run continues where it stopped and gives the same losses as an unbroken one.
        In a distributed run rank 0 reads the checkpoint and broadcasts it, and only rank 0 writes it.
        """
        if isinstance(total_steps, bool) or not isinstance(total_steps, (int, np.integer)) or total_steps <= 0:
            raise ValueError(f"total_steps must be a positive integer, got {total_steps!r}")
        if checkpoint_interval is not None and checkpoint_interval <= 0:
            raise ValueError(f"checkpoint_interval must be positive, got {checkpoint_interval}")
        dataset = self._require_dataset()
        n_trans = len(dataset.transition_indices)
        if n_trans < self.config.batch_size:
            raise ValueError(
                f"the dataset has {n_trans} transitions, fewer than one batch of {self.config.batch_size}"
            )
        if self.dist.enabled:
            self._check_ranks_agree()
        if checkpoint_path is not None:
            ckpt = self._read_resume(checkpoint_path)
            if ckpt is not None:
                self._restore(ckpt, resume=True)
        total_timesteps = total_steps  # noqa: F841  (read from locals() by SB3 callbacks, e.g. the progress bar)
        callback = self._init_callback(callback, progress_bar and self.dist.is_main)
        callback.on_training_start(locals(), globals())
        self.network.train()
        t0, n0 = time.perf_counter(), self.num_timesteps
        while self.num_timesteps < total_steps:
            info = self.train_step()
            self.num_timesteps += 1
            self._pending.append(info["loss"])
            if log_interval and self.num_timesteps % log_interval == 0:
                self._log(info, t0, n0)
                self._flush_losses()
            callback.update_locals(locals())
            if not callback.on_step():
                break
            if checkpoint_path is not None and checkpoint_interval and self.num_timesteps % checkpoint_interval == 0:
                self.save(checkpoint_path)
        self._flush_losses()
        if checkpoint_path is not None:
            self.save(checkpoint_path)
            distributed.barrier(self.dist)  # the checkpoint exists when fit returns, on every rank
        callback.on_training_end()
        return self

    def _check_ranks_agree(self) -> None:
        """Fail on every rank, naming the odd one, when ranks were given different configs or datasets."""
        distributed.check_same(self.config.to_dict(), f"the {self.METHOD} config", self.dist)
        ds = self._require_dataset()
        shape = (len(ds), ds.num_episodes, tuple(ds.obs_shape), str(ds.observation_space.dtype))
        distributed.check_same(shape, "the dataset (rows, episodes, observation shape, dtype)", self.dist)

    def _load_own(self, path: str | os.PathLike) -> dict[str, Any]:
        """The checkpoint at ``path``, which must hold this class's method."""
        ckpt = load_checkpoint(path)
        check_method(ckpt, self.METHOD, path, type(self).__name__)
        return ckpt

    def _read_resume(self, path: str | os.PathLike) -> dict[str, Any] | None:
        """The checkpoint at ``path`` if there is one: read by rank 0 and broadcast (other nodes need no copy)."""
        if not self.dist.enabled:
            return self._load_own(path) if Path(path).exists() else None
        ckpt, error = None, None
        if self.dist.is_main and Path(path).exists():
            try:
                ckpt = self._load_own(path)
            except (ValueError, FileNotFoundError) as exc:
                error = str(exc)
        distributed.agree(error, self.dist)
        return distributed.broadcast_object(ckpt, 0, self.dist)

    def _log(self, info: dict[str, th.Tensor], t0: float, n0: int) -> None:
        keys = [k for k in info if k != "loss"]
        recent = th.stack(self._pending).mean() if self._pending else th.tensor(float("nan"), device=self.device)
        stats = th.stack([recent.float(), *(info[k].float() for k in keys)])
        stats = distributed.all_reduce_mean(stats, self.dist).tolist()  # means over ranks (a collective)
        self.logger.record("train/loss", stats[0])
        for key, value in zip(keys, stats[1:], strict=True):
            self.logger.record(f"train/{key}", value)
        elapsed = max(time.perf_counter() - t0, 1e-9)
        self.logger.record("time/steps_per_s", (self.num_timesteps - n0) / elapsed)
        self.logger.record("time/total_steps", self.num_timesteps)
        if self.dist.enabled:
            self.logger.record("time/world_size", self.dist.world_size)
            self.logger.record("time/samples_per_s", (self.num_timesteps - n0) / elapsed * self.global_batch_size)
        self.logger.dump(step=self.num_timesteps)

    # ----------------------------------------------------------------- inference
    @th.no_grad()
    def representation(self, obs: np.ndarray | th.Tensor, batch_size: int = 4096, member: int = 0) -> np.ndarray:
        """phi(s) for observations in the observation space's layout, ``(N, d)`` float32."""
        obs_t = th.as_tensor(obs)
        shape = tuple(self.observation_space.shape)
        if tuple(obs_t.shape) == shape:
            obs_t = obs_t.unsqueeze(0)
        if tuple(obs_t.shape[1:]) != shape:
            raise ValueError(f"observations of shape {tuple(obs_t.shape)} do not match the space's {shape}")
        if not obs_t.is_floating_point() and obs_t.dtype != th.uint8:
            raise ValueError(f"observations must be float or uint8, got {obs_t.dtype}")
        self.network.eval()
        out = []
        for chunk in obs_t.split(batch_size):
            x = preprocess_obs(chunk.to(self.device), self.observation_space)
            out.append(self.network.representation(x, member).cpu())
        self.network.train()
        return th.cat(out).numpy()

    # ----------------------------------------------------------------- persistence
    def _state(self) -> dict[str, Any]:
        state = {
            "format": FORMAT,
            "version": VERSION,
            "method": self.METHOD,
            "config": self.config.to_dict(),
            "observation_space": space_to_dict(self.observation_space),
            "features_dim": self.features_dim,
            "network": self.network.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "num_timesteps": self.num_timesteps,
            "loss_history": th.tensor(self.loss_history, dtype=th.float64),
            "rng": {"torch": th.get_rng_state()},
            "distributed": {
                "world_size": self.dist.world_size,
                "global_batch_size": self.global_batch_size,
                "sharded": self.sharding,
            },
        }
        if self.target_network is not None:
            state["target_network"] = self.target_network.state_dict()
        return state

    @property
    def global_batch_size(self) -> int:
        """Samples per gradient step over all ranks: ``world_size x batch_size``."""
        return self.dist.world_size * self.config.batch_size

    def save(self, path: str | os.PathLike) -> Path:
        """Write a checkpoint atomically (temp file + rename); it records method, config and space. Rank 0 only writes."""
        self._flush_losses()
        if not self.dist.is_main:
            return Path(path)
        return atomic_save(self._state(), path)

    def _restore(self, ckpt: dict[str, Any], resume: bool) -> None:
        check_space_compatible(dict_to_space(ckpt["observation_space"]), self.observation_space)
        config_cls = self.CONFIG_CLASS
        saved = config_cls.from_dict(ckpt["config"])
        if resume:
            # the per-rank batch may change with the world size; the global batch may not
            diff = {k for k in config_cls.field_names() if getattr(saved, k) != getattr(self.config, k)}
            saved_world = int(ckpt.get("distributed", {}).get("world_size", 1))
            saved_global = saved.batch_size * saved_world
            if saved_global == self.global_batch_size:
                diff.discard("batch_size")
            if diff - {"batch_size"}:
                raise ValueError(f"cannot resume: the checkpoint's config differs in {sorted(diff)}")
            if saved_global != self.global_batch_size:
                raise ValueError(
                    f"cannot resume: the checkpoint's config differs in ['batch_size']: it was trained with a "
                    f"global batch of {saved_global} ({saved_world} x {saved.batch_size}), this run's is "
                    f"{self.global_batch_size} ({self.dist.world_size} x {self.config.batch_size}); keep the "
                    "global batch (sb3-icvf pretrain --global-batch-size)"
                )
        try:
            self.network.load_state_dict(ckpt["network"])
            if self.target_network is not None:
                self.target_network.load_state_dict(ckpt.get("target_network", ckpt["network"]))
            if "optimizer" in ckpt:
                self.optimizer.load_state_dict(ckpt["optimizer"])
        except (RuntimeError, KeyError, ValueError) as exc:
            raise ValueError(f"checkpoint weights do not fit the network its config describes: {exc}") from exc
        self.num_timesteps = int(ckpt.get("num_timesteps", 0))
        self.loss_history = ckpt["loss_history"].tolist() if "loss_history" in ckpt else []
        self._pending.clear()
        rng = ckpt.get("rng")
        if rng is not None:
            th.set_rng_state(rng["torch"])

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        dataset: PassiveDataset | None = None,
        device: th.device | str = "auto",
        **kwargs: Any,
    ) -> Self:
        """Rebuild a pretrainer from a checkpoint of its method (weights, target, optimizer, step count and RNGs)."""
        ckpt = load_checkpoint(path)
        check_method(ckpt, cls.METHOD, path, cls.__name__)
        space = dict_to_space(ckpt["observation_space"])
        if dataset is not None:
            check_space_compatible(space, dataset.observation_space, f"checkpoint {path}")
        model = cls(dataset, ckpt["config"], observation_space=space, device=device, **kwargs)
        model._restore(ckpt, resume=False)
        return model


__all__ = ["Batch", "Pretrainer", "check_method", "coerce_config_numbers"]
