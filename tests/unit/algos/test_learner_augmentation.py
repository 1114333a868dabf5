"""The offline learners' image augmentation (``augmentation=``): DrQ's random shift of each batch's frames."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import torch.nn.functional as F

from sb3_icvf.algos import CQLQRDQN, CQLSAC, IQL
from sb3_icvf.algos.offline import DatasetReplayBuffer, as_augmentation
from sb3_icvf.data.augment import ImageAugmentation
from sb3_icvf.data.offline import OfflineDataset

SIZE = 36  # the smallest frames SB3's Nature CNN takes


class FramesEnv(gym.Env):
    """Spaces only (offline learners never step it)."""

    observation_space = gym.spaces.Box(0, 255, (SIZE, SIZE, 3), np.uint8)

    def __init__(self, action_space: gym.Space) -> None:
        self.action_space = action_space

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        return self.observation_space.sample(), 0.0, False, True, {}


def frames_dataset(action_space: gym.Space, n: int = 40) -> OfflineDataset:
    """Random channel-first frames in two episodes, random actions of ``action_space``."""
    rng = np.random.default_rng(0)
    ends = np.zeros(n + 2, dtype=bool)
    ends[n // 2] = ends[-1] = True
    obs = rng.integers(0, 256, (n + 2, 3, SIZE, SIZE), dtype=np.uint8)
    if isinstance(action_space, gym.spaces.Discrete):
        actions = rng.integers(0, action_space.n, n)
    else:
        actions = rng.uniform(-1, 1, (n, *action_space.shape)).astype(np.float32)
    return OfflineDataset.from_arrays(obs, actions, rng.standard_normal(n).astype(np.float32), np.zeros(n, bool),
                                      episode_ends=ends, action_space=action_space)


BOX = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)


def test_the_buffer_shifts_each_frame_by_a_crop_of_its_padded_self() -> None:
    data = frames_dataset(BOX)
    pad = 2
    plain = DatasetReplayBuffer(data, BOX, th.device("cpu"), seed=5).sample(8)
    shifted = DatasetReplayBuffer(data, BOX, th.device("cpu"), seed=5, augmentation=ImageAugmentation(pad=pad))
    batch = shifted.sample(8)
    assert batch.observations.dtype == th.float32 and batch.observations.shape == plain.observations.shape
    np.testing.assert_array_equal(batch.actions.numpy(), plain.actions.numpy())  # the same transitions
    moved = 0
    for key in ("observations", "next_observations"):
        original = getattr(plain, key).float()
        padded = F.pad(original, (pad,) * 4, mode="replicate")
        for i in range(len(original)):  # each frame is one of the (2p + 1)^2 windows of its padded original
            out = getattr(batch, key)[i]
            assert th.allclose(out, out.round(), atol=1e-3) and out.min() >= 0 and out.max() <= 255
            windows = [(dy, dx) for dy in range(2 * pad + 1) for dx in range(2 * pad + 1)
                       if th.allclose(padded[i, :, dy:dy + SIZE, dx:dx + SIZE], out, atol=1e-3)]
            assert windows, (key, i)
            moved += windows != [(pad, pad)]
    assert moved > 8  # most frames moved; observations and next observations draw their own offsets
    again = DatasetReplayBuffer(data, BOX, th.device("cpu"), seed=5, augmentation=ImageAugmentation(pad=pad))
    assert th.equal(again.sample(8).observations, batch.observations)  # the seed fixes the shifts


def test_bad_augmentation_is_named() -> None:
    vectors = OfflineDataset.from_arrays(np.zeros((5, 3), np.float32), np.zeros((4, 2), np.float32),
                                         np.zeros(4, np.float32), np.zeros(4, bool), action_space=BOX)
    with pytest.raises(ValueError, match="augmentation is for image observations"):
        DatasetReplayBuffer(vectors, BOX, th.device("cpu"), augmentation=ImageAugmentation(pad=4))
    with pytest.raises(ValueError, match=r"unknown augmentation keys \['pda'\]"):
        IQL("MlpPolicy", "Pendulum-v1", augmentation={"pda": 4})
    with pytest.raises(ValueError, match="pad must be a non-negative integer"):
        CQLSAC("MlpPolicy", "Pendulum-v1", augmentation={"pad": -1})
    assert as_augmentation({"pad": 0}) is None and as_augmentation(None) is None  # the identity is no augmentation


@pytest.mark.parametrize("algo", ["iql", "cqlsac", "cqlqrdqn"])
def test_learners_train_on_shifted_frames_and_keep_the_setting(algo: str, tmp_path) -> None:
    space = gym.spaces.Discrete(3) if algo == "cqlqrdqn" else BOX
    data = frames_dataset(space)
    cls = {"iql": IQL, "cqlsac": CQLSAC, "cqlqrdqn": CQLQRDQN}[algo]
    model = cls("CnnPolicy", FramesEnv(space), dataset=data, batch_size=4, seed=0, device="cpu",
                augmentation={"pad": 2}, policy_kwargs={"net_arch": [8]} if algo != "cqlqrdqn" else None)
    assert model.augmentation == ImageAugmentation(pad=2) and model.replay_buffer.augmentation == model.augmentation
    model.learn(2)
    model.save(tmp_path / "model")
    loaded = cls.load(tmp_path / "model", env=FramesEnv(space), device="cpu")
    assert loaded.augmentation == ImageAugmentation(pad=2)
    loaded.set_dataset(data)
    assert loaded.replay_buffer.augmentation == ImageAugmentation(pad=2)
    loaded.learn(1)
