"""The shared offline learn loop: N gradient steps from a fixed dataset, SB3 callbacks per step.

``OfflineAlgorithmMixin`` goes before an SB3 ``OffPolicyAlgorithm`` subclass in the MRO. It
replaces ``learn()`` (no environment steps: the env only provides spaces and evaluation), serves
batches from an ``OfflineDataset`` through a buffer with SB3's ``ReplayBuffer.sample`` contract,
and keeps the dataset out of ``model.save()`` (re-attach it with ``set_dataset``).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_icvf.checkpoint import check_space_compatible
from sb3_icvf.data.augment import ImageAugmentation
from sb3_icvf.regularizer import PretrainRegularizer


def as_augmentation(value: Any) -> ImageAugmentation | None:
    """A learner's ``augmentation`` argument as an :class:`ImageAugmentation` (None, or the identity: none);
    a mapping is read by :meth:`ImageAugmentation.from_dict`, so an unknown key is named."""
    if value is None:
        return None
    augmentation = value if isinstance(value, ImageAugmentation) else ImageAugmentation.from_dict(value)
    return None if augmentation.is_identity else augmentation


class DatasetReplayBuffer:
    """Uniform transition batches from an ``OfflineDataset`` as SB3 ``ReplayBufferSamples``.

    Frames are gathered from the dataset's single copy at sampling time (no second copy of next
    observations, no per-transition Python loop). Box actions are rescaled to [-1, 1], as SB3's
    off-policy algorithms store them for squashed policies.

    With ``n_step > 1`` each sample is an n-step transition, as SB3's ``NStepReplayBuffer`` gives it:
    the discounted sum of up to ``n_step`` rewards of the same episode, the observation after the last
    of them, its termination, and ``discounts = gamma ** k`` (k: the steps summed, fewer at an episode's end).

    With ``augmentation`` (image observations only) the observations and the next observations of every batch
    are augmented independently, as DrQ does for pixel RL; the batch stays on the 0-255 scale SB3's
    preprocessing divides, as floats.
    """

    def __init__(self, dataset: Any, action_space: spaces.Space, device: th.device, seed: int | None = None,
                 n_step: int = 1, gamma: float = 0.99, augmentation: ImageAugmentation | None = None) -> None:
        if isinstance(n_step, bool) or int(n_step) != n_step or n_step < 1:
            raise ValueError(f"n_step must be a positive integer, got {n_step!r}")
        if augmentation is not None and not is_image_space(dataset.observation_space, check_channels=False):
            raise ValueError(f"augmentation is for image observations (uint8, channel first); this dataset's "
                             f"observation space is {dataset.observation_space}")
        self.augmentation = augmentation
        self._generator: th.Generator | None = None
        if augmentation is not None:
            self._generator = th.Generator(device=device)
            self._generator.manual_seed(int(np.random.default_rng(seed).integers(2**62)))
        self.dataset = dataset
        self.action_space = action_space
        self.device = device
        self.rng = np.random.default_rng(seed)
        self.n_step = int(n_step)
        self.gamma = float(gamma)
        self._left: np.ndarray | None = None  # per transition: transitions left in its episode, itself included
        if self.n_step > 1:
            rows = np.asarray(dataset.transition_rows)
            breaks = np.r_[rows[1:] != rows[:-1] + 1, True]  # True at the last transition of each episode
            ends = np.flatnonzero(breaks)
            idx = np.arange(len(rows))
            self._left = ends[np.searchsorted(ends, idx)] - idx + 1
        self._scale: tuple[np.ndarray, np.ndarray] | None = None
        if isinstance(action_space, spaces.Box) and np.all(np.isfinite(action_space.low)) and np.all(
            np.isfinite(action_space.high)
        ):
            low = action_space.low.astype(np.float32).reshape(1, -1)
            high = action_space.high.astype(np.float32).reshape(1, -1)
            self._scale = (low, high)

    def size(self) -> int:
        return len(self.dataset)

    def _n_step(self, idx: np.ndarray, batch: dict[str, np.ndarray]) -> th.Tensor:
        """Turn ``batch`` (one-step, at ``idx``) into n-step transitions in place; returns the discounts."""
        assert self._left is not None
        k = np.minimum(self.n_step, self._left[idx])  # steps summed per sample (>= 1)
        offsets = np.arange(self.n_step)
        mask = offsets[None, :] < k[:, None]
        steps = np.where(mask, idx[:, None] + offsets[None, :], idx[:, None])
        rewards = np.asarray(self.dataset.rewards, dtype=np.float32)[steps] * mask
        batch["rewards"] = (rewards * (self.gamma ** offsets[None, :]).astype(np.float32)).sum(1)
        last = (idx + k - 1)[k > 1]
        if len(last):  # only the frames after the last summed step: no second gather of the observations
            later = k > 1
            batch["next_observations"][later] = self.dataset.passive().get(self.dataset.transition_rows[last] + 1)
            batch["dones"][later] = np.asarray(self.dataset.terminations[last], dtype=np.float32)
        return th.as_tensor((self.gamma ** k).astype(np.float32).reshape(-1, 1), device=self.device)

    def sample(self, batch_size: int, env: Any = None) -> ReplayBufferSamples:
        idx = self.rng.integers(0, len(self.dataset), size=batch_size)
        batch = self.dataset.get(idx)
        discounts = self._n_step(idx, batch) if self.n_step > 1 else None
        actions = np.asarray(batch["actions"])
        if isinstance(self.action_space, spaces.Discrete):
            actions = actions.reshape(batch_size, 1)
        else:
            actions = actions.reshape(batch_size, -1).astype(np.float32, copy=False)
            if self._scale is not None:
                low, high = self._scale
                actions = 2.0 * (actions - low) / (high - low) - 1.0

        def to(x: np.ndarray) -> th.Tensor:
            return th.as_tensor(x, device=self.device)

        def frames(x: np.ndarray) -> th.Tensor:
            if self.augmentation is None:
                return to(x)
            images = to(x).float().div_(255.0)  # ImageAugmentation works on [0, 1]
            return self.augmentation(images, generator=self._generator).mul_(255.0)

        return ReplayBufferSamples(
            observations=frames(batch["observations"]),
            actions=to(actions),
            next_observations=frames(batch["next_observations"]),
            dones=to(np.asarray(batch["dones"], dtype=np.float32).reshape(batch_size, 1)),
            rewards=to(np.asarray(batch["rewards"], dtype=np.float32).reshape(batch_size, 1)),
            discounts=discounts,
        )


class OfflineAlgorithmMixin:
    """Offline training for SB3 off-policy algorithms (mix in before the algorithm class).

    Also carries the representation regulariser: with ``representation_alpha > 0`` and a passive
    dataset, each gradient step adds ``alpha * ICVF loss`` through the learner's ICVF extractor; and the
    batches' image augmentation (``augmentation``, set by each learner's constructor; see
    :class:`DatasetReplayBuffer`).
    """

    # what every offline learner passes to its SB3 parent: no buffer of its own, no rollouts
    OFFLINE_KWARGS: dict[str, Any] = {"buffer_size": 1, "learning_starts": 0, "train_freq": 1, "gradient_steps": 1}

    dataset: Any = None
    passive_dataset: Any = None
    regularizer: PretrainRegularizer | None = None
    representation_alpha: float = 0.0
    augmentation: ImageAugmentation | None = None

    def _representation_extractor(self) -> Any:
        """The features extractor that carries the pretrained representation (per algorithm)."""
        raise NotImplementedError

    def set_passive_dataset(self, passive_dataset: Any, representation_alpha: float | None = None) -> None:
        """Attach passive data for the regulariser (again after ``load``: the zip holds no datasets)."""
        if representation_alpha is not None:
            self.representation_alpha = representation_alpha
        self.passive_dataset = passive_dataset
        self.regularizer = None
        if self.representation_alpha > 0:
            if passive_dataset is None:
                raise ValueError("representation_alpha > 0 needs a passive_dataset")
            self.regularizer = PretrainRegularizer(
                self._representation_extractor(), passive_dataset, self.representation_alpha, self.device
            )

    def _check_dataset(self, dataset: Any) -> None:
        if dataset is None:
            raise ValueError("dataset is None")
        if len(dataset) < 2:
            raise ValueError(f"the offline dataset has {len(dataset)} transitions; at least 2 are needed")
        check_space_compatible(dataset.observation_space, self.observation_space, "offline dataset")
        if hasattr(dataset, "check_spaces"):
            dataset.check_spaces((self.observation_space, self.action_space))

    def set_dataset(self, dataset: Any) -> None:
        """Attach the offline dataset (checked against the model's spaces) that ``learn`` trains on."""
        self._check_dataset(dataset)
        self.dataset = dataset
        self.replay_buffer = DatasetReplayBuffer(  # type: ignore[assignment]
            dataset, self.action_space, self.device, self.seed, n_step=getattr(self, "n_step", 1),
            gamma=float(getattr(self, "gamma", 0.99)), augmentation=self.augmentation)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "dataset", "passive_dataset", "regularizer"]  # type: ignore[misc]

    def learn(
        self,
        total_timesteps: int,
        callback: Any = None,
        log_interval: int = 1000,
        tb_log_name: str = "run",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> Any:
        """Run ``total_timesteps`` gradient steps on the dataset; callbacks fire once per step."""
        if self.dataset is None:
            raise ValueError("no offline dataset attached: pass dataset=... or call set_dataset() before learn()")
        if self.representation_alpha > 0 and self.regularizer is None:  # e.g. after load(): the zip holds no data
            raise ValueError(
                f"representation_alpha={self.representation_alpha} but no passive dataset is attached: call "
                "set_passive_dataset() before learn() (or set_passive_dataset(None, representation_alpha=0))"
            )
        if isinstance(total_timesteps, bool) or int(total_timesteps) != total_timesteps or total_timesteps <= 0:
            raise ValueError(f"total_timesteps must be a positive integer, got {total_timesteps!r}")
        total_timesteps, callback = self._setup_learn(  # type: ignore[attr-defined]
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        callback.on_training_start(locals(), globals())
        t0, n0 = time.perf_counter(), self.num_timesteps
        while self.num_timesteps < total_timesteps:
            self.train(gradient_steps=1, batch_size=self.batch_size)  # type: ignore[attr-defined]
            self.num_timesteps += 1
            callback.update_locals(locals())
            if not callback.on_step():
                break
            if log_interval and self.num_timesteps % log_interval == 0:
                elapsed = max(time.perf_counter() - t0, 1e-9)
                self.logger.record("time/gradient_steps_per_s", (self.num_timesteps - n0) / elapsed)
                self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
                self.logger.dump(step=self.num_timesteps)
        callback.on_training_end()
        return self


__all__ = ["DatasetReplayBuffer", "OfflineAlgorithmMixin", "as_augmentation"]
