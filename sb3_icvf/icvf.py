"""The ICVF pretrainer: learns ``V(s, s+, z) = phi(s)^T T(z) psi(s+)`` from passive data.

The loss is the expectile-weighted TD loss of the authors' release (weights from the sign of the
intention's advantage), trained with Adam and a Polyak-averaged target network. Logging goes
through SB3's logger, callbacks are SB3 callbacks, checkpoints are atomic and resumable.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.preprocessing import preprocess_obs

from sb3_icvf import distributed
from sb3_icvf.data.augment import ImageAugmentation
from sb3_icvf.data.goals import GoalSampler
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.data.sharding import ShardedGoalSampler, ShardPlan
from sb3_icvf.nets import ENCODERS, VARIANTS, build_encoder, build_value_network
from sb3_icvf.nets.icvf_heads import MonolithicICVF, MultilinearICVF
from sb3_icvf.pretrain.base import Pretrainer
from sb3_icvf.pretrain.config import PretrainConfig, check_mixed_precision, coerce_config_numbers
from sb3_icvf.pretrain.sampling import Draw

METHOD = "icvf"
_SHARED_STREAM = 2**63  # third seed word of the stream all ranks share (ranks are smaller)


@dataclass
class ICVFConfig(PretrainConfig):
    """Every ICVF setting; defaults are the authors' release (state/maze config)."""

    encoder: str = "mlp"  # "mlp" (flatten), "nature" (DQN CNN), "impala" or "nature_release"; shared by all heads
    encoder_kwargs: dict = field(default_factory=dict)  # passed to the encoder constructor
    hidden_dims: tuple[int, ...] = (256, 256)  # phi, psi and T MLPs; d = hidden_dims[-1]
    variant: str = "multilinear"  # "multilinear", "no_intent" (single-intent ablation) or "monolithic"
    ensemble_size: int = 2  # independent value networks, evaluated as one batched module
    final_activation: bool = True  # ReLU after the last layer of phi/psi/T (release: on)
    # phi, psi and T as GELU + LayerNorm MLPs (the release's use_layer_norm, off there too): every activated
    # layer renormalised per frame, which changes how phi's scale trains (tried against Atari's flat phi)
    layer_norm: bool = False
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
    # "bf16": the loss's forward under torch.autocast(bfloat16) (GPU tensor cores; runs on CPU too); "no": float32
    mixed_precision: str = "no"

    def __post_init__(self) -> None:
        check_mixed_precision(self.mixed_precision)
        coerce_config_numbers(self)  # YAML reads 1e-3 as a string: coerce numbers, name bad ones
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


# The release's two configurations: maze states and x-magical images.
PRESETS: dict[str, dict[str, Any]] = {
    "state": {},
    "image": {"encoder": "impala", "learning_rate": 5e-5, "adam_eps": 3.125e-4, "batch_size": 64},
}


def build_network(config: ICVFConfig, observation_space: gym.spaces.Box) -> MultilinearICVF | MonolithicICVF:
    """The value network a config describes, for observations of ``observation_space``."""
    encoder, enc_dim = build_encoder(config.encoder, observation_space, **config.encoder_kwargs)
    return build_value_network(
        config.variant, encoder, enc_dim, config.hidden_dims, config.ensemble_size, config.final_activation,
        config.layer_norm,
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


class ICVF(Pretrainer):
    """Intention-conditioned value function pretrainer on a :class:`PassiveDataset`.

    :param dataset: passive data (observations and episode ends); may be None when only loading
        a checkpoint for inference.
    :param config: an :class:`ICVFConfig` or dict; keyword arguments override its entries.
    :param preset: "state" or "image" (the release's two settings) applied before overrides.
    :param observation_space: needed only without a dataset.
    :param device: torch device ("auto" picks CUDA when present).
    :param verbose: 1 prints the logger's table to stdout.
    :param log_dir: folder for SB3's csv and tensorboard outputs (None: stdout only).

    The trainer loop (fit, callbacks, logging, checkpoints, resume) is :class:`~sb3_icvf.pretrain.Pretrainer`'s,
    shared with the baseline methods of :mod:`sb3_icvf.baselines`.

    With ``config.augmentation`` set (e.g. ``augmentation={"pad": 4, "contrast": 0.1}``; see
    :class:`~sb3_icvf.data.augment.ImageAugmentation`), every training batch is augmented after
    preprocessing, with a generator seeded by ``(seed, step)`` so a resumed run sees the same batches.
    It is part of the config, hence of the checkpoint; ``sample_batch`` and inference are never augmented.

    Under ``torchrun`` (a process group initialised, e.g. by :func:`sb3_icvf.distributed.init_from_env`)
    the loss runs through DistributedDataParallel (:class:`sb3_icvf.distributed.DataParallel`, as every
    method's): ``batch_size`` is the per-rank batch (the global batch is ``world_size x batch_size``; the
    loss is a batch mean, so the averaged gradient is that of the global batch and the learning rate means
    what it means in one process). Each rank draws
    its batches from its own stream, seeded by ``(seed, chunk, rank)``; the target follows the same
    Polyak update on every rank. Only rank 0 logs and writes checkpoints; a checkpoint resumes at any
    world size with the same global batch. ``shard=True`` gives each rank a block of whole episodes
    (:mod:`sb3_icvf.data.sharding`), with the goal distribution of the whole dataset. Callbacks run on
    every rank: one that stops training must decide alike on all of them.
    """

    METHOD = METHOD
    CONFIG_CLASS = ICVFConfig
    PRESETS = PRESETS
    BUILDER = staticmethod(build_network)
    SUPPORTS_DISTRIBUTED = True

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
        self.shard = bool(shard)
        self._sharded: ShardedGoalSampler | None = None
        self._sampler: GoalSampler | None = None
        super().__init__(
            dataset, config, preset=preset, observation_space=observation_space, device=device,
            verbose=verbose, log_dir=log_dir, **kwargs,
        )

    def _reset_sampling(self) -> None:
        self._sampler = None
        self._sharded = None

    @property
    def sampler(self) -> GoalSampler:
        if self._sampler is None:
            c = self.config
            self._sampler = GoalSampler(
                self._require_dataset(), c.p_curr, c.p_traj, c.p_random, c.p_samegoal, c.intent_sametraj, c.goal_mode
            )
        return self._sampler

    @property
    def sharding(self) -> bool:
        """True when this rank samples from its own shard of whole episodes (``shard=True``, world size > 1)."""
        return self.shard and self.dist.enabled

    @property
    def sharded_sampler(self) -> ShardedGoalSampler:
        """This rank's sampler over its shard, with the goal distribution of the whole dataset."""
        if self._sharded is None:
            c = self.config
            dataset = self._require_dataset()
            plan = ShardPlan.by_episode(dataset, self.dist.world_size)
            self._sharded = ShardedGoalSampler(
                dataset, plan, self.dist.rank, c.p_curr, c.p_traj, c.p_random, c.p_samegoal,
                c.intent_sametraj, c.goal_mode,
            )
        return self._sharded

    # ----------------------------------------------------------------- training
    def _draw_chunk(self, chunk: int, n: int) -> Draw:
        """Rows ``[s; s+; s_z; s']`` ``(4, n)``, floats ``r_g, m_g, r_z, m_z`` ``(4, n)`` and (sharded) random rows."""
        rng = np.random.default_rng(self._seed_key(chunk))
        random_rows = None
        if self.sharding:
            shared = np.random.default_rng([self.config.seed, chunk, _SHARED_STREAM])
            part = self.sharded_sampler.sample(n, rng, shared)
            gb, random_rows = part.batch, part.random_rows
        else:
            gb = self.sampler.sample(n, rng)
        idx = np.stack([gb.obs_idx, gb.goal_idx, gb.intent_idx, gb.next_idx])
        rew = np.stack([gb.rewards, gb.masks, gb.intent_rewards, gb.intent_masks])
        return idx, rew, random_rows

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

    def _gather(self, idx: np.ndarray, random_rows: np.ndarray | None) -> th.Tensor:
        """Observations of rows ``idx``; when sharded a collective, so ``sample_batch`` (packed observations
        ``[s; s+; s_z; s']`` and ``(4, B)`` rewards/masks) must be called by every rank for the same step."""
        if random_rows is not None:
            return self._gather_sharded(idx, random_rows)
        return super()._gather(idx, random_rows)

    def loss(self, batch: tuple[th.Tensor, th.Tensor], network: Any = None) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """:func:`icvf_loss` on a batch ``([s; s+; s_z; s'], rewards)`` (``network``: the online one by default)."""
        obs, rewards = batch
        return icvf_loss(self.network if network is None else network, self.target_network, obs, rewards, self.config)

    def update_loss(self, batch: tuple[th.Tensor, th.Tensor]) -> tuple[th.Tensor, dict[str, th.Tensor]]:
        """The loss weighted by the rank's share of transitions when sharded (``info["loss"]`` keeps the loss
        itself, which the logs report)."""
        with self.autocast():
            loss, info = self.loss(batch)
        weight = self.sharded_sampler.plan.loss_weight(self.dist.rank) if self.sharding else 1.0
        info["loss"] = loss.detach()
        return (loss * weight if weight != 1.0 else loss), info

    def _check_ranks_agree(self) -> None:
        """Fail on every rank, naming the odd one, when ranks were given different configs, datasets or shard flags."""
        super()._check_ranks_agree()
        distributed.check_same(self.shard, "shard", self.dist)

    # ----------------------------------------------------------------- inference
    @th.no_grad()
    def value(self, s: np.ndarray, g: np.ndarray, z: np.ndarray) -> np.ndarray:
        """``V(s, s+, z)`` averaged over the ensemble, for equal-length batches, ``(N,)``."""
        tensors = [preprocess_obs(th.as_tensor(x, device=self.device), self.observation_space) for x in (s, g, z)]
        return self.network(*tensors).mean(0).cpu().numpy()


__all__ = ["ICVF", "ICVFConfig", "PRESETS", "build_network", "icvf_loss"]
