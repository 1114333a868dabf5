"""The ICVF pretrainer: learns ``V(s, s+, z) = phi(s)^T T(z) psi(s+)`` from passive data.

The loss is the expectile-weighted TD loss of the authors' release (weights from the sign of the
intention's advantage), trained with Adam and a Polyak-averaged target network. Logging goes
through SB3's logger, callbacks are SB3 callbacks, checkpoints are atomic and resumable.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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
from sb3_icvf.data.goals import GoalSampler
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.data.sharding import ShardedGoalSampler, ShardPlan
from sb3_icvf.nets import ENCODERS, VARIANTS, build_encoder, build_value_network
from sb3_icvf.nets.icvf_heads import MonolithicICVF, MultilinearICVF

METHOD = "icvf"
_SHARED_STREAM = 2**63  # third seed word of the stream all ranks share (ranks are smaller)


@dataclass
class ICVFConfig:
    """Every ICVF setting; defaults are the authors' release (state/maze config)."""

    encoder: str = "mlp"  # "mlp" (flatten), "nature" (DQN CNN) or "impala"; shared by all heads
    encoder_kwargs: dict = field(default_factory=dict)  # passed to the encoder constructor
    hidden_dims: tuple[int, ...] = (256, 256)  # phi, psi and T MLPs; d = hidden_dims[-1]
    variant: str = "multilinear"  # "multilinear", "no_intent" (single-intent ablation) or "monolithic"
    ensemble_size: int = 2  # independent value networks, evaluated as one batched module
    final_activation: bool = True  # ReLU after the last layer of phi/psi/T (release: on)
    gamma: float = 0.99  # discount
    expectile: float = 0.9  # weight of transitions with non-negative intention advantage
    tau: float = 0.005  # Polyak rate of the target network, every step
    learning_rate: float = 3e-4  # Adam
    adam_eps: float = 1e-8  # Adam epsilon
    batch_size: int = 256
    min_q: bool = True  # advantage uses the min over members of V_target(s', s_z, z) (else the mean)
    p_curr: float = 0.2  # goal = the state itself
    p_traj: float = 0.5  # goal = a later state of the same trajectory
    p_random: float = 0.3  # goal = a uniform state of the dataset
    p_samegoal: float = 0.5  # outcome s+ = intention s_z
    intent_sametraj: bool = False  # intentions only from the same trajectory (p_random 0)
    goal_mode: str = "default"  # "default" or "atari" (the release's near-future video goals)
    seed: int = 0
    # image augmentation of training batches (keys of data.augment.ImageAugmentation: pad, contrast,
    # brightness, pad_mode); {} = none. Applied in train_step only, to s, s+, s_z and s' independently.
    augmentation: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # YAML reads 1e-3 as a string: coerce numbers, name bad ones
            value = getattr(self, f.name)
            if f.type in ("float", "int") and not isinstance(value, bool):
                try:
                    number = float(value)
                    if f.type == "int" and not number.is_integer():
                        raise ValueError
                    setattr(self, f.name, number if f.type == "float" else int(number))
                except (TypeError, ValueError):
                    raise ValueError(f"config key {f.name!r} must be a {f.type}, got {value!r}") from None
        self.hidden_dims = tuple(int(h) for h in self.hidden_dims)
        self.encoder_kwargs = dict(self.encoder_kwargs)
        if self.encoder not in ENCODERS:
            raise ValueError(f"unknown encoder {self.encoder!r}; valid encoders: {ENCODERS}")
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown variant {self.variant!r}; valid variants: {VARIANTS}")
        if not self.hidden_dims or min(self.hidden_dims) <= 0:
            raise ValueError(f"hidden_dims must be positive layer sizes, got {self.hidden_dims}")
        if self.ensemble_size < 1:
            raise ValueError(f"ensemble_size must be >= 1, got {self.ensemble_size}")
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"gamma must lie in (0, 1), got {self.gamma}")
        if not 0.0 < self.expectile < 1.0:
            raise ValueError(f"expectile must lie in (0, 1), got {self.expectile}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must lie in (0, 1], got {self.tau}")
        if self.learning_rate <= 0 or self.adam_eps <= 0:
            raise ValueError("learning_rate and adam_eps must be positive")
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")
        if self.augmentation:  # validated and stored in full, so equal settings compare equal on resume
            self.augmentation = ImageAugmentation.from_dict(dict(self.augmentation)).to_dict()
        else:
            self.augmentation = {}

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ICVFConfig:
        """Build a config, naming any unknown key (a typo must not be silently ignored)."""
        unknown = sorted(set(values) - set(cls.field_names()))
        if unknown:
            raise ValueError(f"unknown ICVF config keys {unknown}; valid keys: {cls.field_names()}")
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["hidden_dims"] = list(self.hidden_dims)
        return d


# The release's two configurations: maze states and x-magical images.
PRESETS: dict[str, dict[str, Any]] = {
    "state": {},
    "image": {"encoder": "impala", "learning_rate": 5e-5, "adam_eps": 3.125e-4, "batch_size": 64},
}


def build_network(config: ICVFConfig, observation_space: gym.spaces.Box) -> MultilinearICVF | MonolithicICVF:
    """The value network a config describes, for observations of ``observation_space``."""
    encoder, enc_dim = build_encoder(config.encoder, observation_space, **config.encoder_kwargs)
    return build_value_network(
        config.variant, encoder, enc_dim, config.hidden_dims, config.ensemble_size, config.final_activation
    )


def icvf_loss(
    network: MultilinearICVF | MonolithicICVF,
    target_network: MultilinearICVF | MonolithicICVF,
    sgzn: th.Tensor,
    rewards: th.Tensor,
    config: ICVFConfig,
) -> tuple[th.Tensor, dict[str, th.Tensor]]:
    """The ICVF loss on one batch.

    ``sgzn``: preprocessed observations packed as ``[s; s+; s_z; s']`` (4B rows); ``rewards``:
    ``(4, B)`` holding ``r_g, m_g, r_z, m_z``. Returns ``sum_i mean(w(adv) (q_i - v_i)^2)`` and
    detached diagnostics. Also used by the finetuning regulariser.
    """
    b = sgzn.shape[0] // 4
    r_g, m_g, r_z, m_z = rewards
    intent = config.variant != "no_intent"
    with th.no_grad():
        v_next_g, v_next_z, v_z = target_network.target_values(sgzn, need_intent=intent)
        q = r_g + config.gamma * m_g * v_next_g
        if intent:
            next_v_zz = v_next_z.min(0).values if config.min_q else v_next_z.mean(0)
            adv = r_z + config.gamma * m_z * next_v_zz - v_z.mean(0)
            weight = th.where(adv >= 0, config.expectile, 1.0 - config.expectile)
        else:  # single intent: advantage fixed to 0
            adv = th.zeros_like(r_g)
            weight = th.full_like(r_g, config.expectile)
    v = network.values(sgzn[: 3 * b])
    loss = (weight * (q - v).square()).mean(1).sum()
    info = {"v": v.detach().mean(), "q": q.mean(), "adv": adv.mean(), "adv_positive": (adv >= 0).float().mean()}
    return loss, info


class _StepProgressBar(ProgressBarCallback):
    """SB3's progress bar, advanced by one per gradient step (there is no vectorised env)."""

    def _on_step(self) -> bool:
        self.pbar.update(1)
        return True


class ICVF:
    """Intention-conditioned value function pretrainer on a :class:`PassiveDataset`.

    :param dataset: passive data (observations and episode ends); may be None when only loading
        a checkpoint for inference.
    :param config: an :class:`ICVFConfig` or dict; keyword arguments override its entries.
    :param preset: "state" or "image" (the release's two settings) applied before overrides.
    :param observation_space: needed only without a dataset.
    :param device: torch device ("auto" picks CUDA when present).
    :param verbose: 1 prints the logger's table to stdout.
    :param log_dir: folder for SB3's csv and tensorboard outputs (None: stdout only).

    With ``config.augmentation`` set (e.g. ``augmentation={"pad": 4, "contrast": 0.1}``; see
    :class:`~sb3_icvf.data.augment.ImageAugmentation`), every training batch is augmented after
    preprocessing, with a generator seeded by ``(seed, step)`` so a resumed run sees the same batches.
    It is part of the config, hence of the checkpoint; ``sample_batch`` and inference are never augmented.

    Under ``torchrun`` (a process group initialised, e.g. by :func:`sb3_icvf.distributed.init_from_env`)
    the online network trains under DistributedDataParallel: ``batch_size`` is the per-rank batch (the
    global batch is ``world_size x batch_size``; the loss is a batch mean, so the averaged gradient is
    that of the global batch and the learning rate means what it means in one process). Each rank draws
    its batches from its own stream, seeded by ``(seed, chunk, rank)``; the target follows the same
    Polyak update on every rank. Only rank 0 logs and writes checkpoints; a checkpoint resumes at any
    world size with the same global batch. ``shard=True`` gives each rank a block of whole episodes
    (:mod:`sb3_icvf.data.sharding`), with the goal distribution of the whole dataset. Callbacks run on
    every rank: one that stops training must decide alike on all of them.
    """

    CHUNK = 64  # batches of indices drawn per sampler call

    def __init__(
        self,
        dataset: PassiveDataset | None,
        config: ICVFConfig | dict[str, Any] | None = None,
        *,
        preset: str | None = None,
        observation_space: gym.spaces.Box | None = None,
        device: th.device | str = "auto",
        verbose: int = 0,
        log_dir: str | os.PathLike | None = None,
        shard: bool = False,
        **kwargs: Any,
    ) -> None:
        values: dict[str, Any] = {}
        if preset is not None:
            if preset not in PRESETS:
                raise ValueError(f"unknown preset {preset!r}; valid presets: {sorted(PRESETS)}")
            values.update(PRESETS[preset])
        if isinstance(config, ICVFConfig):
            values.update(config.to_dict())
        elif config is not None:
            values.update(config)
        values.update(kwargs)
        self.config = ICVFConfig.from_dict(values)
        if dataset is not None:
            if not isinstance(dataset, PassiveDataset):
                raise TypeError(f"dataset must be a PassiveDataset, got {type(dataset).__name__}")
            if observation_space is not None:
                check_space_compatible(observation_space, dataset.observation_space, "given observation space")
            observation_space = dataset.observation_space
        if observation_space is None:
            raise ValueError("ICVF needs a dataset or an observation_space")
        self.dataset = dataset
        self.observation_space = observation_space
        self.dist = distributed.current()
        self.shard = bool(shard)
        self.device = distributed.resolve_device(get_device(device), self.dist)
        self.verbose = verbose if self.dist.is_main else 0
        self.num_timesteps = 0
        self.loss_history: list[float] = []
        self._pending: list[th.Tensor] = []
        th.manual_seed(self.config.seed)
        # (index, obs indices, rewards, random rows of every rank when sharded)
        self._chunk: tuple[int, np.ndarray, np.ndarray, np.ndarray | None] | None = None
        self._ddp: distributed.DDPValues | None = None
        self._sharded: ShardedGoalSampler | None = None
        self.network = build_network(self.config, observation_space).to(self.device)
        self.target_network = copy.deepcopy(self.network).requires_grad_(False)
        # fused Adam: one kernel for all parameters (CPU and CUDA), several-fold cheaper on small nets
        self.optimizer = th.optim.Adam(
            self.network.parameters(), lr=self.config.learning_rate, eps=self.config.adam_eps, fused=True
        )
        self._online_params = list(self.network.parameters())
        self._target_params = list(self.target_network.parameters())
        self._sampler: GoalSampler | None = None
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
        check_space_compatible(self.observation_space, dataset.observation_space, "ICVF model")
        self.dataset = dataset
        self._sampler = None
        self._sharded = None
        self._chunk = None

    @property
    def sampler(self) -> GoalSampler:
        if self.dataset is None:
            raise ValueError("no dataset attached: pass one to ICVF(...) or use set_dataset()")
        if self._sampler is None:
            c = self.config
            self._sampler = GoalSampler(
                self.dataset, c.p_curr, c.p_traj, c.p_random, c.p_samegoal, c.intent_sametraj, c.goal_mode
            )
        return self._sampler

    @property
    def sharding(self) -> bool:
        """True when this rank samples from its own shard of whole episodes (``shard=True``, world size > 1)."""
        return self.shard and self.dist.enabled

    @property
    def sharded_sampler(self) -> ShardedGoalSampler:
        """This rank's sampler over its shard, with the goal distribution of the whole dataset."""
        if self.dataset is None:
            raise ValueError("no dataset attached: pass one to ICVF(...) or use set_dataset()")
        if self._sharded is None:
            c = self.config
            plan = ShardPlan.by_episode(self.dataset, self.dist.world_size)
            self._sharded = ShardedGoalSampler(
                self.dataset, plan, self.dist.rank, c.p_curr, c.p_traj, c.p_random, c.p_samegoal,
                c.intent_sametraj, c.goal_mode,
            )
        return self._sharded

    def _seed_key(self, *words: int) -> list[int]:
        """``[seed, *words]``, plus the rank in a distributed run: each rank has its own stream."""
        return [self.config.seed, *words, *([self.dist.rank] if self.dist.enabled else [])]

    # ----------------------------------------------------------------- training
    def _step_chunk(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Indices, rewards and (sharded) every rank's random rows of the batch of gradient step ``step``.

        Indices are drawn ``CHUNK`` batches at a time from an RNG seeded by ``(seed, chunk)`` (and the rank
        in a distributed run), which amortises numpy's per-call cost and makes the batch a pure function
        of the step: a resumed run sees exactly the batches an uninterrupted one would.
        """
        chunk, offset = divmod(step, self.CHUNK)
        b, k = self.config.batch_size, self.CHUNK
        if self._chunk is None or self._chunk[0] != chunk:
            rng = np.random.default_rng(self._seed_key(chunk))
            random_rows = None
            if self.sharding:
                shared = np.random.default_rng([self.config.seed, chunk, _SHARED_STREAM])
                part = self.sharded_sampler.sample(k * b, rng, shared)
                gb, random_rows = part.batch, part.random_rows
            else:
                gb = self.sampler.sample(k * b, rng)
            idx = np.stack([gb.obs_idx, gb.goal_idx, gb.intent_idx, gb.next_idx]).reshape(4, k, b)
            rew = np.stack([gb.rewards, gb.masks, gb.intent_rewards, gb.intent_masks]).reshape(4, k, b)
            self._chunk = (
                chunk,
                np.ascontiguousarray(idx.transpose(1, 0, 2)),
                np.ascontiguousarray(rew.transpose(1, 0, 2)),
                random_rows,
            )
        _, idx, rew, random_rows = self._chunk
        rows = None if random_rows is None else random_rows[:, :, offset * b : (offset + 1) * b]
        return idx[offset].reshape(-1), rew[offset], None if rows is None else rows.reshape(len(rows), -1)

    def _indices(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        """Indices ``[s; s+; s_z; s']`` (global rows) and ``(4, B)`` rewards of the batch of step ``step``."""
        idx, rew, _ = self._step_chunk(step)
        return idx, rew

    def _gather_sharded(self, idx: np.ndarray, random_rows: np.ndarray) -> th.Tensor:
        """Observations of a sharded batch: own rows read locally, other shards' random rows by all-to-all."""
        sampler, b = self.sharded_sampler, self.config.batch_size
        recv_pos, recv_counts, send_rows, send_counts = sampler.exchange_plan(random_rows)
        local = np.ones(len(idx), dtype=bool)
        local[b + recv_pos] = False
        obs = np.empty((len(idx), *self.observation_space.shape), dtype=self.observation_space.dtype)
        obs[local] = sampler.shard.get(idx[local] - sampler.lo)
        send = th.as_tensor(sampler.shard.get(send_rows), device=self.device)
        recv = distributed.exchange_rows(send, send_counts, recv_counts)
        out = th.as_tensor(obs, device=self.device)
        out[th.as_tensor(b + recv_pos, device=self.device)] = recv
        return out

    def sample_batch(self, step: int | None = None) -> tuple[th.Tensor, th.Tensor]:
        """One training batch: packed observations ``[s; s+; s_z; s']`` and ``(4, B)`` rewards/masks.

        When sharded it is a collective (every rank must call it for the same step).
        """
        idx, rewards, random_rows = self._step_chunk(self.num_timesteps if step is None else step)
        if random_rows is not None:
            obs = self._gather_sharded(idx, random_rows)
        else:
            obs = th.as_tensor(self.dataset.get(idx), device=self.device)
        obs = preprocess_obs(obs, self.observation_space)
        return obs, th.as_tensor(rewards, device=self.device)

    def augment_batch(self, obs: th.Tensor, step: int) -> th.Tensor:
        """``config.augmentation`` applied to a preprocessed batch, seeded by ``(seed, step)`` (and the rank) (identity if unset)."""
        if self.augmentation is None:
            return obs
        seed = np.random.SeedSequence(self._seed_key(step)).generate_state(1, np.uint64)[0]
        generator = th.Generator(device=obs.device)
        generator.manual_seed(int(seed))
        return self.augmentation(obs, generator)

    def train_step(self) -> dict[str, th.Tensor]:
        """One gradient step on a fresh (augmented, if configured) batch and the Polyak update of the target.

        As the release, the target moves towards the parameters *before* this step's update
        (the ones the loss was computed with), so the update happens before ``optimizer.step``.
        """
        with distributed.collective_errors(self.num_timesteps, self.dist):
            obs, rewards = self.sample_batch()
            obs = self.augment_batch(obs, self.num_timesteps)
            loss, info = icvf_loss(self._online_values(), self.target_network, obs, rewards, self.config)
            self.optimizer.zero_grad(set_to_none=True)
            weight = self.sharded_sampler.plan.loss_weight(self.dist.rank) if self.sharding else 1.0
            (loss * weight if weight != 1.0 else loss).backward()  # DDP all-reduces (averages) here
        # Polyak averaging as SB3's polyak_update, in one fused foreach call
        with th.no_grad():  # the target must stay out of autograd (else each step chains onto the last)
            th._foreach_lerp_(self._target_params, self._online_params, self.config.tau)
        self.optimizer.step()
        info["loss"] = loss.detach()
        return info

    def _online_values(self) -> MultilinearICVF | MonolithicICVF | distributed.DDPValues:
        """The online network, or in a distributed run its DDP wrapper (built once: it broadcasts rank 0's weights)."""
        if not self.dist.enabled:
            return self.network
        if self._ddp is None:
            distributed.broadcast_module(self.target_network, info=self.dist)
            self._ddp = distributed.DDPValues(self.network, self.device)
        return self._ddp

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
    ) -> ICVF:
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
        if self.dataset is None:
            raise ValueError("no dataset attached: pass one to ICVF(...) or use set_dataset()")
        n_trans = len(self.dataset.transition_indices)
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
        distributed.check_same(self.config.to_dict(), "the ICVF config", self.dist)
        ds = self.dataset
        shape = (len(ds), ds.num_episodes, tuple(ds.obs_shape), str(ds.observation_space.dtype))
        distributed.check_same(shape, "the dataset (rows, episodes, observation shape, dtype)", self.dist)
        distributed.check_same(self.shard, "shard", self.dist)

    def _read_resume(self, path: str | os.PathLike) -> dict[str, Any] | None:
        """The checkpoint at ``path`` if there is one: read by rank 0 and broadcast (other nodes need no copy)."""
        if not self.dist.enabled:
            return load_checkpoint(path, METHOD) if Path(path).exists() else None
        ckpt, error = None, None
        if self.dist.is_main and Path(path).exists():
            try:
                ckpt = load_checkpoint(path, METHOD)
            except (ValueError, FileNotFoundError) as exc:
                error = str(exc)
        distributed.agree(error, self.dist)
        return distributed.broadcast_object(ckpt, 0, self.dist)

    def _log(self, info: dict[str, th.Tensor], t0: float, n0: int) -> None:
        recent = th.stack(self._pending).mean() if self._pending else th.tensor(float("nan"), device=self.device)
        stats = th.stack([recent.float(), *(info[k].float() for k in ("v", "q", "adv", "adv_positive"))])
        stats = distributed.all_reduce_mean(stats, self.dist).tolist()  # means over ranks (a collective)
        self.logger.record("train/loss", stats[0])
        for key, value in zip(("v", "q", "adv", "adv_positive"), stats[1:], strict=True):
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

    @th.no_grad()
    def value(self, s: np.ndarray, g: np.ndarray, z: np.ndarray) -> np.ndarray:
        """``V(s, s+, z)`` averaged over the ensemble, for equal-length batches, ``(N,)``."""
        tensors = [preprocess_obs(th.as_tensor(x, device=self.device), self.observation_space) for x in (s, g, z)]
        return self.network(*tensors).mean(0).cpu().numpy()

    # ----------------------------------------------------------------- persistence
    def _state(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "version": VERSION,
            "method": METHOD,
            "config": self.config.to_dict(),
            "observation_space": space_to_dict(self.observation_space),
            "features_dim": self.features_dim,
            "network": self.network.state_dict(),
            "target_network": self.target_network.state_dict(),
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

    @property
    def global_batch_size(self) -> int:
        """Samples per gradient step over all ranks: ``world_size x batch_size``."""
        return self.dist.world_size * self.config.batch_size

    def save(self, path: str | os.PathLike) -> Path:
        """Write a checkpoint atomically (temp file + rename); it records config and space. Rank 0 only writes."""
        self._flush_losses()
        if not self.dist.is_main:
            return Path(path)
        return atomic_save(self._state(), path)

    def _restore(self, ckpt: dict[str, Any], resume: bool) -> None:
        check_space_compatible(dict_to_space(ckpt["observation_space"]), self.observation_space)
        saved = ICVFConfig.from_dict(ckpt["config"])
        if resume:
            # the per-rank batch may change with the world size; the global batch may not
            diff = {k for k in ICVFConfig.field_names() if getattr(saved, k) != getattr(self.config, k)}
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
    ) -> ICVF:
        """Rebuild an ICVF from a checkpoint (weights, target, optimizer, step count and RNGs)."""
        ckpt = load_checkpoint(path, METHOD)
        space = dict_to_space(ckpt["observation_space"])
        if dataset is not None:
            check_space_compatible(space, dataset.observation_space, f"checkpoint {path}")
        model = cls(dataset, ckpt["config"], observation_space=space, device=device, **kwargs)
        model._restore(ckpt, resume=False)
        return model


__all__ = ["ICVF", "ICVFConfig", "PRESETS", "build_network", "icvf_loss"]
