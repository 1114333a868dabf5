"""The :class:`Pretrainer` base class: a method's four pieces on the shared parts, joined by a thin loop.

The parts, one module each: :mod:`~sb3_icvf.pretrain.config` (the config mixin and its resolution from
presets, dicts and overrides), :mod:`~sb3_icvf.pretrain.sampling` (batches as a pure function of the step),
:mod:`~sb3_icvf.pretrain.checkpointing` (atomic checkpoints, exact resume),
:class:`sb3_icvf.distributed.DataParallel` (the one distributed mechanism) and
:mod:`~sb3_icvf.pretrain.reporting` (SB3's logger, callbacks and progress bar). This module builds the
model (``_setup_model``), takes one gradient step (``train_step``) and loops (``fit``).
"""

from __future__ import annotations

import copy
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar, Self

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.preprocessing import is_image_space, preprocess_obs
from stable_baselines3.common.utils import get_device
from torch import nn

from sb3_icvf import distributed
from sb3_icvf.checkpoint import check_space_compatible, dict_to_space, load_checkpoint
from sb3_icvf.data.augment import ImageAugmentation
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.pretrain import checkpointing, reporting
from sb3_icvf.pretrain.config import PretrainConfig, resolve_config
from sb3_icvf.pretrain.sampling import (
    CHUNK,
    Draw,
    StepDraw,
    StepSampler,
    batch_to_device,
    seed_key,
    step_generator,
)

#: a training batch: packed preprocessed observation rows ``(R * B, ...)`` and per-sample floats ``(F, B)``
Batch = tuple[th.Tensor, th.Tensor]


def find_cxx_compiler() -> str | None:
    """The C++ compiler torch.compile's CPU backend would call ($CXX, else g++, c++ or clang++ on PATH), or None."""
    for name in (os.environ.get("CXX"), "g++", "c++", "clang++"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


class Pretrainer:
    """Base class of the representation pretrainers on a :class:`PassiveDataset`.

    :param dataset: passive data (observations and episode ends); may be None when only loading
        a checkpoint for inference.
    :param config: the method's config dataclass or a dict; keyword arguments override its entries.
    :param preset: "state" or "image" (the method's two settings) applied before overrides.
    :param observation_space: needed only without a dataset.
    :param device: torch device ("auto" picks CUDA when present).
    :param verbose: 1 prints the logger's table to stdout.
    :param log_dir: folder for SB3's csv and tensorboard outputs (None: stdout only).
    :param compile: run each update's forward and backward as one ``torch.compile`` graph (one process only).

    **Adding a method.** A method is a subclass that supplies four things; everything else (SB3 logging and
    callbacks with a progress bar, batches that are a pure function of the step, image augmentation seeded by
    the step, a Polyak target, Adam, atomic checkpoints that resume exactly, torchrun, ``representation``)
    comes from the base class:

    1. ``CONFIG_CLASS``: a ``@dataclass`` subclassing :class:`~sb3_icvf.pretrain.config.PretrainConfig`,
       with the fields the trainer reads (``learning_rate``, ``adam_eps``, ``batch_size``, ``seed``,
       ``augmentation``; ``tau`` with a target; optionally ``mixed_precision``) and the method's own.
    2. ``BUILDER``: ``(config, observation_space) -> nn.Module`` (a class, or a function wrapped in
       ``staticmethod``). The module has ``features_dim``, ``ensemble_size`` and
       ``representation(obs, member) -> (N, features_dim)``, and ``encoder`` (and ``phi``) for the finetuning
       regulariser; :class:`sb3_icvf.baselines.base.RepresentationNetwork` is one to subclass.
    3. ``_draw_chunk(chunk, n) -> (rows, floats, None)``: the dataset rows ``(R, n)`` (int64) and per-sample
       floats ``(F, n)`` (F may be 0) of ``n`` samples, drawn from ``np.random.default_rng(self._seed_key(chunk))``
       (``chunk`` numbers the call; :class:`~sb3_icvf.pretrain.sampling.StepSampler` cuts it into the batches
       of ``CHUNK`` steps). Row block ``r`` of a batch arrives as ``obs[r * B : (r + 1) * B]``.
    4. ``loss(batch) -> (loss, info)``: ``batch = (obs, floats)``, ``obs`` the ``R * B`` preprocessed (and,
       with ``config.augmentation``, augmented) observations, ``floats`` ``(F, B)`` float32; ``info`` maps
       names to detached scalar tensors, logged as ``train/<name>``. It is also the regulariser's term.

    Class attributes a method may set: ``METHOD`` (the name checkpoints record; add the class to
    :data:`sb3_icvf.methods.METHODS` to make it loadable by name), ``PRESETS`` (named config overrides),
    ``USES_TARGET`` (keep a Polyak copy ``self.target_network``, rate ``config.tau``, stepped towards the
    parameters before each update; default True), ``SUPPORTS_DISTRIBUTED`` and ``CHUNK``. Hooks it may
    override: ``sample_batch`` (e.g. CURL's two views), ``update_loss`` (what is backpropagated, e.g. the
    sharded ICVF's weighted loss; an ``info["loss"]`` it sets is what the logs report), ``_gather`` (reading
    the rows) and ``_reset_sampling`` (samplers cached for a dataset). A complete (toy) method::

        @dataclass
        class NextStepConfig(PretrainConfig):
            features_dim: int = 8
            learning_rate: float = 1e-3
            adam_eps: float = 1e-8
            batch_size: int = 32
            seed: int = 0
            augmentation: dict = field(default_factory=dict)

        class NextStepNetwork(nn.Module):
            ensemble_size = 1

            def __init__(self, config, observation_space):
                super().__init__()
                self.encoder = nn.Flatten()
                self.phi = nn.Linear(int(np.prod(observation_space.shape)), config.features_dim)
                self.features_dim = config.features_dim

            def representation(self, obs, member=0):
                return self.phi(self.encoder(obs))

        class NextStep(Pretrainer):  # phi(s) predicts phi(s') (a toy: nothing keeps phi from shrinking)
            METHOD = "next_step"
            CONFIG_CLASS = NextStepConfig
            BUILDER = NextStepNetwork
            USES_TARGET = False

            def _draw_chunk(self, chunk, n):
                rng = np.random.default_rng(self._seed_key(chunk))
                valid = self._require_dataset().transition_indices  # rows i with i -> i + 1 in one episode
                s = valid[rng.integers(0, len(valid), size=n)]
                return np.stack([s, s + 1]), np.zeros((0, n), np.float32), None

            def loss(self, batch):
                obs, _ = batch
                e = self.network.representation(obs)
                b = len(e) // 2
                loss = (e[:b] - e[b:]).square().sum(1).mean()
                return loss, {"distance": loss.detach()}

    ``NextStep(dataset, batch_size=16).fit(1000, checkpoint_path="next_step.pt")`` then trains, logs, saves and
    resumes it; ``tests/unit/pretrain/test_parts.py`` runs this very example.
    """

    METHOD: ClassVar[str] = ""
    CONFIG_CLASS: ClassVar[type]
    PRESETS: ClassVar[dict[str, dict[str, Any]]] = {"state": {}}
    BUILDER: ClassVar[Callable[[Any, gym.spaces.Box], nn.Module]]
    USES_TARGET: ClassVar[bool] = True
    SUPPORTS_DISTRIBUTED: ClassVar[bool] = True  # under torchrun: rank 0's start, gradients averaged by DDP
    CHUNK: ClassVar[int] = CHUNK  # batches of indices drawn per sampler call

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
            raise ValueError(f"{name} trains in one process; distributed (torchrun) pre-training is not implemented for it")
        if str(device).startswith("cuda") and not th.cuda.is_available():
            raise ValueError(f"{name}(device={str(device)!r}): no CUDA GPU is visible to torch here; use device='cpu' "
                             "(or 'auto', which picks CUDA only when present)")
        self.device = distributed.resolve_device(get_device(device), self.dist)
        self.verbose = verbose if self.dist.is_main else 0
        self.num_timesteps = 0
        self.loss_history: list[float] = []
        self._pending: list[th.Tensor] = []
        self._setup_model()
        self.set_logger(reporting.make_logger(log_dir, self.verbose, self.dist.is_main))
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

    def _setup_model(self) -> None:
        """As ``BaseAlgorithm._setup_model``: seed, the step sampler, the network (and its target), Adam, augmentation."""
        th.manual_seed(self.config.seed)
        self.step_sampler = StepSampler(self._draw_chunk, self.config.batch_size, type(self).CHUNK)
        self.network = type(self).BUILDER(self.config, self.observation_space).to(self.device)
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
                if not is_image_space(self.observation_space, check_channels=False, normalized_image=False):
                    raise ValueError(
                        f"augmentation needs image observations (a uint8 Box of shape (C, H, W)), got "
                        f"{self.observation_space}"
                    )
                self.augmentation = augmentation
        self._parallel: distributed.DataParallel | None = None  # built on the first distributed step

    @classmethod
    def resolve_config(cls, config: Any = None, preset: str | None = None, **kwargs: Any) -> Any:
        """The config from a preset, a config object or dict, and overrides (unknown keys are errors)."""
        return resolve_config(cls.CONFIG_CLASS, cls.PRESETS, cls.__name__, config, preset, **kwargs)

    # ----------------------------------------------------------------- SB3-style plumbing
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

    @property
    def global_batch_size(self) -> int:
        """Samples per gradient step over all ranks: ``world_size x batch_size``."""
        return self.dist.world_size * self.config.batch_size

    @property
    def sharding(self) -> bool:
        """True when this rank samples from its own shard of the episodes (the ICVF only)."""
        return False

    def set_dataset(self, dataset: PassiveDataset) -> None:
        """Attach (or replace) the passive dataset, checking it matches the observation space."""
        check_space_compatible(self.observation_space, dataset.observation_space, f"{type(self).__name__} model")
        self.dataset = dataset
        self.step_sampler.reset()
        self._reset_sampling()

    def _reset_sampling(self) -> None:
        """Forget samplers built for the previous dataset (subclasses that cache one override this)."""

    def _require_dataset(self) -> PassiveDataset:
        if self.dataset is None:
            raise ValueError(f"no dataset attached: pass one to {type(self).__name__}(...) or use set_dataset()")
        return self.dataset

    # ----------------------------------------------------------------- sampling (pieces of the sampling part)
    def _seed_key(self, *words: int) -> list[int]:
        """``[seed, *words]``, plus the rank in a distributed run: each rank has its own stream."""
        return seed_key(self.config.seed, *words, rank=self.dist.rank if self.dist.enabled else None)

    def _draw_chunk(self, chunk: int, n: int) -> Draw:
        """Dataset rows ``(R, n)``, floats ``(F, n)`` and (sharded ICVF only) random rows of ``n`` samples.

        ``chunk`` numbers the call: draw from an RNG seeded by ``self._seed_key(chunk)``.
        """
        raise NotImplementedError

    def _step_chunk(self, step: int) -> StepDraw:
        """Rows ``(R * B,)``, floats ``(F, B)`` and (sharded) random rows of the batch of gradient step ``step``
        (:class:`~sb3_icvf.pretrain.sampling.StepSampler`: a pure function of the step)."""
        return self.step_sampler(step)

    def _gather(self, idx: np.ndarray, random_rows: np.ndarray | None) -> th.Tensor:
        """The observations of rows ``idx`` on the device, not yet preprocessed."""
        return batch_to_device(self._require_dataset().get(idx), self.device)

    def sample_batch(self, step: int | None = None) -> Batch:
        """One training batch of step ``step`` (default: the current one), preprocessed, not augmented."""
        idx, floats, random_rows = self._step_chunk(self.num_timesteps if step is None else step)
        obs = self._gather(idx, random_rows)
        return preprocess_obs(obs, self.observation_space), batch_to_device(floats, self.device)

    def _generator(self, step: int, *words: int) -> th.Generator:
        """A torch generator on the device seeded by ``(seed, step, *words)`` (and the rank)."""
        return step_generator(self._seed_key(step, *words), self.device)

    def augment_batch(self, obs: th.Tensor, step: int) -> th.Tensor:
        """``config.augmentation`` applied to a preprocessed batch, seeded by ``(seed, step)`` (and the rank) (identity if unset)."""
        if self.augmentation is None:
            return obs
        return self.augmentation(obs, self._generator(step))

    # ----------------------------------------------------------------- one update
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
        self._parallel = None

    def autocast(self) -> Any:
        """The loss's precision context: bfloat16 autocast with ``config.mixed_precision="bf16"`` (weights,
        gradients and Adam stay float32), else a no-op."""
        enabled = getattr(self.config, "mixed_precision", "no") == "bf16"
        return th.autocast(device_type=self.device.type, dtype=th.bfloat16, enabled=enabled)

    def update_loss(self, batch: Batch) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """The loss one update backpropagates, under :meth:`autocast` (the ICVF's weighs a shard's share)."""
        with self.autocast():
            return self.loss(batch)

    def _update_fn(self) -> Callable[[Batch], tuple[th.Tensor, dict[str, th.Tensor]]]:
        """:meth:`update_loss`, or in a distributed run the same through :class:`~sb3_icvf.distributed.DataParallel`
        (built once, on the first step: it starts every rank from rank 0's network and target)."""
        if not self.dist.enabled:
            return self.update_loss
        if self._parallel is None:
            self._parallel = distributed.DataParallel(
                self.network, self.update_loss, self.device, self.target_network, self.dist
            )
        return self._parallel

    @property
    def _ddp(self) -> distributed.DataParallel | None:
        """The distributed wrapper once built (its ``ddp`` is the DistributedDataParallel module), else None."""
        return self._parallel

    def _loss_backward(self, obs: th.Tensor, floats: th.Tensor) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        loss, info = self._update_fn()((obs, floats))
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

        As the ICVF release, the target moves towards the parameters *before* this step's update. Returns the
        loss's diagnostics and ``"loss"`` (detached).
        """
        with distributed.collective_errors(self.num_timesteps, self.dist):
            obs, floats = self.sample_batch()
            obs = self.augment_batch(obs, self.num_timesteps)
            self.optimizer.zero_grad(set_to_none=True)
            loss, info = self.loss_backward((obs, floats))  # under torchrun, backward averages the gradients
        self.update_target()
        self.optimizer.step()
        if "loss" not in info:
            info["loss"] = loss.detach()
        return info

    # ----------------------------------------------------------------- the loop
    def _flush_losses(self) -> None:
        if self._pending:
            self.loss_history.extend(th.stack(self._pending).cpu().tolist())
            self._pending.clear()

    def _init_callback(self, callback: Any, progress_bar: bool) -> BaseCallback:
        """As ``BaseAlgorithm._init_callback``: lists, callables and a progress bar."""
        return reporting.init_callback(self, callback, progress_bar)

    def _log(self, info: dict[str, th.Tensor], t0: float, n0: int) -> None:
        reporting.record_step(self, info, self._pending, t0, n0)

    def _check_fit(self, total_steps: Any, checkpoint_interval: int | None) -> None:
        """Bad arguments, no dataset or a dataset smaller than a batch are errors before anything runs."""
        if isinstance(total_steps, bool) or not isinstance(total_steps, (int, np.integer)) or total_steps <= 0:
            raise ValueError(f"total_steps must be a positive integer, got {total_steps!r}")
        if checkpoint_interval is not None and checkpoint_interval <= 0:
            raise ValueError(f"checkpoint_interval must be positive, got {checkpoint_interval}")
        n_trans = len(self._require_dataset().transition_indices)
        if n_trans < self.config.batch_size:
            raise ValueError(
                f"the dataset has {n_trans} transitions, fewer than one batch of {self.config.batch_size}"
            )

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
        self._check_fit(total_steps, checkpoint_interval)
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
        name = self.config.config_name() if isinstance(self.config, PretrainConfig) else self.METHOD
        distributed.check_same(self.config.to_dict(), f"the {name} config", self.dist)
        ds = self._require_dataset()
        shape = (len(ds), ds.num_episodes, tuple(ds.obs_shape), str(ds.observation_space.dtype))
        distributed.check_same(shape, "the dataset (rows, episodes, observation shape, dtype)", self.dist)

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

    # ----------------------------------------------------------------- persistence (the checkpointing part)
    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        """As ``BaseAlgorithm._get_torch_save_params``: the attributes whose ``state_dict`` a checkpoint holds,
        under these names, and (none) the torch variables saved whole."""
        state_dicts = ["network", "optimizer"]
        if self.target_network is not None:
            state_dicts.append("target_network")
        return state_dicts, []

    def _state(self) -> dict[str, Any]:
        """The checkpoint dict (:func:`sb3_icvf.pretrain.checkpointing.checkpoint_state`)."""
        return checkpointing.checkpoint_state(self)

    def save(self, path: str | os.PathLike) -> Path:
        """Write a checkpoint atomically (temp file + rename); it records method, config and space. Rank 0 only writes."""
        return checkpointing.save(self, path)

    def _load_own(self, path: str | os.PathLike) -> dict[str, Any]:
        """The checkpoint at ``path``, which must hold this class's method."""
        return checkpointing.read_own(self, path)

    def _read_resume(self, path: str | os.PathLike) -> dict[str, Any] | None:
        """The checkpoint at ``path`` if there is one: read by rank 0 and broadcast (other nodes need no copy)."""
        return checkpointing.read_resume(self, path)

    def _restore(self, ckpt: dict[str, Any], resume: bool) -> None:
        checkpointing.restore(self, ckpt, resume)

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
        checkpointing.check_method(ckpt, cls.METHOD, path, cls.__name__)
        space = dict_to_space(ckpt["observation_space"])
        if dataset is not None:
            check_space_compatible(space, dataset.observation_space, f"checkpoint {path}")
        model = cls(dataset, ckpt["config"], observation_space=space, device=device, **kwargs)
        model._restore(ckpt, resume=False)
        return model


__all__ = ["Batch", "Pretrainer", "find_cxx_compiler"]
