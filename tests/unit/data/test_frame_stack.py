"""Frame stacking by index in PassiveDataset / OfflineDataset, checked against Gymnasium's FrameStackObservation."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.wrappers import FrameStackObservation

from sb3_icvf.algos.offline import DatasetReplayBuffer
from sb3_icvf.data import GoalSampler, OfflineDataset, PassiveDataset
from sb3_icvf.data.offline import rows_for_transitions
from sb3_icvf.icvf import ICVF

LENGTHS = (2, 6, 1, 9)  # steps per episode; an episode of T steps has T + 1 frames


class FrameEnv(gym.Env):
    """Emits fixed random frames episode by episode, so a wrapper's stacks can be compared with the dataset's."""

    def __init__(self, frames: np.ndarray, lengths: tuple[int, ...]) -> None:
        self.frames, self.lengths = frames, lengths
        self.observation_space = spaces.Box(0, 255, frames.shape[1:], np.uint8)
        self.action_space = spaces.Discrete(2)
        self.episode, self.row, self.t = -1, 0, 0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if self.episode >= 0:
            self.row += 1
        self.episode, self.t = self.episode + 1, 0
        return self.frames[self.row], {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.row, self.t = self.row + 1, self.t + 1
        return self.frames[self.row], 0.0, self.t == self.lengths[self.episode], False, {}


def _frames(shape: tuple[int, ...], seed: int = 0) -> np.ndarray:
    n = sum(LENGTHS) + len(LENGTHS)
    return np.random.default_rng(seed).integers(0, 256, size=(n, *shape), dtype=np.uint8)


def _ends() -> np.ndarray:
    ends = np.zeros(sum(LENGTHS) + len(LENGTHS), dtype=bool)
    ends[np.cumsum(np.array(LENGTHS) + 1) - 1] = True
    return ends


def _wrapper_stacks(frames: np.ndarray, k: int) -> np.ndarray:
    """Every observation FrameStackObservation(k, padding_type="reset") emits over all episodes."""
    env = FrameStackObservation(FrameEnv(frames, LENGTHS), k, padding_type="reset")
    out = []
    for _ in LENGTHS:
        obs, _ = env.reset()
        out.append(obs)
        done = False
        while not done:
            obs, _, done, _, _ = env.step(0)
            out.append(obs)
    return np.stack(out)


# ----------------------------------------------------------------------------------------- stacking


@pytest.mark.parametrize("k", [2, 4])
def test_grayscale_stacks_match_gymnasium(k: int) -> None:
    frames = _frames((84, 84))
    ds = PassiveDataset(frames, _ends(), frame_stack=k)
    assert ds.observation_space == spaces.Box(0, 255, (k, 84, 84), np.uint8)
    assert ds.frame_stack == k and np.shares_memory(ds.observations, frames)  # one copy of each frame
    batch = ds.get(np.arange(len(ds)))
    assert batch.dtype == np.uint8 and batch.shape == (len(ds), k, 84, 84)
    np.testing.assert_array_equal(batch, _wrapper_stacks(frames, k))


def test_rgb_stacks_are_channel_first_and_match_gymnasium() -> None:
    frames = _frames((6, 5, 3), seed=1)
    hwc = PassiveDataset(frames, _ends(), frame_stack=3)
    chw = PassiveDataset(frames.transpose(0, 3, 1, 2).copy(), _ends(), frame_stack=3)
    assert hwc.obs_shape == chw.obs_shape == (9, 6, 5)
    idx = np.array([0, 3, 4, 9, 21, 5])
    expected = _wrapper_stacks(frames, 3)[idx]  # (B, k, H, W, C) -> (B, k * C, H, W), frame-major
    expected = expected.transpose(0, 1, 4, 2, 3).reshape(len(idx), 9, 6, 5)
    np.testing.assert_array_equal(hwc.get(idx), expected)
    np.testing.assert_array_equal(chw.get(idx), expected)


def test_vectors_and_batch_shapes() -> None:
    x = np.arange(24, dtype=np.float32).reshape(12, 2)
    ends = np.zeros(12, bool)
    ends[[4, 11]] = True
    ds = PassiveDataset(x, ends, frame_stack=3)
    assert ds.observation_space.shape == (6,)
    np.testing.assert_array_equal(ds.get([0]), [[0, 1, 0, 1, 0, 1]])
    np.testing.assert_array_equal(ds.get([6]), [[10, 11, 10, 11, 12, 13]])  # row 5 starts episode 2
    np.testing.assert_array_equal(ds.get([8]), [[12, 13, 14, 15, 16, 17]])
    assert ds.get(np.array([[1, 2], [3, 4]])).shape == (2, 2, 6)
    np.testing.assert_array_equal(ds.episode_first, [0] * 5 + [5] * 7)


def test_override_space_and_bad_frame_stack() -> None:
    space = spaces.Box(0, 255, (4, 84, 84), np.uint8)
    ds = PassiveDataset(_frames((84, 84)), _ends(), frame_stack=4, observation_space=space)
    assert ds.observation_space is space
    with pytest.raises(ValueError, match=r"needs a uint8 Box of shape \(4, 84, 84\)"):
        PassiveDataset(_frames((84, 84)), _ends(), frame_stack=4, observation_space=spaces.Box(0, 255, (1, 84, 84), np.uint8))
    for bad in (0, -1, 1.5, True, "4"):
        with pytest.raises(ValueError, match="frame_stack must be a positive integer"):
            PassiveDataset(_frames((8, 8)), _ends(), frame_stack=bad)
    with pytest.raises(ValueError, match="context has 3 rows but observations has 22"):
        PassiveDataset(_frames((8, 8)), _ends(), frame_stack=2, context=np.zeros(3, bool))


# -------------------------------------------------------------------------------- derived datasets


def test_head_take_concatenate_and_npz_keep_the_stacking(tmp_path) -> None:
    frames = _frames((8, 8))
    ds = PassiveDataset(frames, _ends(), frame_stack=4, sources=np.zeros(len(frames), int), source_names=["v"])
    head = ds.head(10)
    assert head.frame_stack == 4 and head.obs_shape == (4, 8, 8)
    np.testing.assert_array_equal(head.get(np.arange(10)), ds.get(np.arange(10)))
    both = PassiveDataset.concatenate([ds, ds], names=["a", "b"])
    assert both.frame_stack == 4 and len(both) == 2 * len(ds)
    np.testing.assert_array_equal(both.get(np.arange(len(ds), 2 * len(ds))), ds.get(np.arange(len(ds))))
    with pytest.raises(ValueError, match="frame_stack=1, but dataset 'a' has frame_stack=4"):
        PassiveDataset.concatenate([ds, PassiveDataset(np.repeat(frames[:, None], 4, 1), _ends())], names=["a", "c"])

    sub = ds.take(np.arange(5, 12), np.eye(7, dtype=bool)[-1], context=np.eye(7, dtype=bool)[0])
    assert sub.frame_stack == 4 and sub.context is not None and sub.context[0]
    np.testing.assert_array_equal(sub.transition_indices, np.arange(1, 6))

    for compress in (False, True):
        path = tmp_path / f"stacked{compress}.npz"
        sub.save_npz(path, compress=compress)
        back = PassiveDataset.from_npz(path)
        assert back.frame_stack == 4 and back.observation_space == sub.observation_space
        np.testing.assert_array_equal(back.context, sub.context)
        np.testing.assert_array_equal(back.get(np.arange(7)), sub.get(np.arange(7)))
        assert type(back.get(np.arange(3))) is np.ndarray
    path = tmp_path / "plain.npz"
    PassiveDataset(frames, _ends()).save_npz(path)
    assert PassiveDataset.from_npz(path).frame_stack == 1
    assert PassiveDataset.from_npz(path, frame_stack=2).obs_shape == (2, 8, 8)


def test_rows_for_transitions_keeps_history_once() -> None:
    first = PassiveDataset(_frames((2, 2)), _ends()).episode_first  # episodes start at rows 0, 3, 10, 12
    take, ends, context = rows_for_transitions(np.array([1, 5, 7, 12, 20]), first, frame_stack=4)
    np.testing.assert_array_equal(take, [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 13, 17, 18, 19, 20, 21])
    np.testing.assert_array_equal(np.flatnonzero(ends), [2, 8, 10, 15])
    np.testing.assert_array_equal(np.flatnonzero(~ends & ~context), [1, 5, 7, 9, 14])
    take1, ends1, context1 = rows_for_transitions(np.array([3, 4, 6]), first, frame_stack=1)
    np.testing.assert_array_equal(take1, [3, 4, 5, 6, 7])
    np.testing.assert_array_equal(ends1, [0, 0, 1, 0, 1])
    assert not context1.any()


def _offline(k: int, seed: int = 0) -> OfflineDataset:
    frames = _frames((8, 8), seed)
    n = int(np.count_nonzero(~_ends()))
    rng = np.random.default_rng(seed)
    term = np.zeros(n, bool)
    term[np.cumsum(LENGTHS) - 1] = True
    return OfflineDataset.from_arrays(
        frames, rng.integers(0, 3, n), np.arange(n, dtype=np.float32), term, episode_ends=_ends(), frame_stack=k
    )


def test_subsample_by_transition_keeps_the_stacks() -> None:
    data = _offline(4)
    for seed in range(5):
        sub = data.subsample(6, by="transition", seed=seed)
        chosen = sub.rewards.astype(int)  # reward t marks original transition t
        new, old = sub.get(np.arange(6)), data.get(chosen)
        for key in ("observations", "next_observations", "actions", "dones"):
            np.testing.assert_array_equal(new[key], old[key])
        assert len(sub.observations) <= 6 * 5  # at most k - 1 history frames + itself + next per transition
        assert sub.frame_stack == 4 and sub.passive().context is not None
    whole = data.subsample(fraction=1.0, by="transition")
    assert len(whole.observations) == len(data.observations) and whole.passive().context is None


def test_sb3_replay_buffers_and_goal_sampler() -> None:
    data = _offline(4, seed=2)
    buffer = data.to_replay_buffer()
    assert buffer.observations.shape == (len(data), 1, 4, 8, 8)
    everything = buffer._get_samples(np.arange(len(data)))
    expected = data.get(np.arange(len(data)))
    np.testing.assert_array_equal(everything.observations.numpy(), expected["observations"])
    np.testing.assert_array_equal(everything.next_observations.numpy(), expected["next_observations"])
    samples = DatasetReplayBuffer(data, data.action_space, "cpu", seed=0).sample(5)
    assert samples.observations.shape == (5, 4, 8, 8) and samples.next_observations.dtype.is_floating_point is False
    batch = GoalSampler(data.passive()).sample(32, np.random.default_rng(0))
    assert data.passive().get(batch.goal_idx).shape == (32, 4, 8, 8)


def test_icvf_fits_on_stacked_frames() -> None:
    frames = _frames((36, 36), seed=3)
    ds = PassiveDataset(frames, _ends(), frame_stack=4)
    model = ICVF(ds, encoder="nature", hidden_dims=(16, 8), batch_size=8, ensemble_size=1, device="cpu")
    assert model.observation_space.shape == (4, 36, 36)
    model.fit(3, log_interval=0)
    assert model.num_timesteps == 3 and len(model.loss_history) == 3 and np.isfinite(model.loss_history).all()
    assert model.representation(ds.get(np.arange(4))).shape == (4, 8)


def test_sb3_cnn_policy_and_the_atari_env_accept_the_stacked_space() -> None:
    from stable_baselines3.common.policies import ActorCriticCnnPolicy

    data = OfflineDataset.from_arrays(
        _frames((84, 84)), np.zeros(18, np.int64), np.zeros(18, np.float32), np.zeros(18, bool),
        episode_ends=_ends(), frame_stack=4, action_space=spaces.Discrete(6),
    )
    policy = ActorCriticCnnPolicy(data.observation_space, data.action_space, lambda _: 1e-3)
    actions, _ = policy.predict(data.get(np.arange(3))["observations"])
    assert actions.shape == (3,)
    atari = pytest.importorskip("envs.atari")
    pytest.importorskip("ale_py")
    env = atari.make_atari_env("Pong", seed=0)
    assert env.observation_space == data.observation_space
    data.check_spaces(env)  # the DQN wrapper's (4, 84, 84) uint8 stacks are the dataset's observations
    env.close()


def test_minari_frames_load_stacked(minari_root) -> None:
    from sb3_icvf.data.io import write_minari_dataset

    rng = np.random.default_rng(0)
    episodes = [
        {
            "observations": rng.integers(0, 256, size=(t + 1, 8, 8), dtype=np.uint8),
            "actions": rng.integers(0, 2, size=t),
            "rewards": np.zeros(t),
            "terminations": np.eye(t, dtype=bool)[-1],
            "truncations": np.zeros(t, dtype=bool),
        }
        for t in (3, 5)
    ]
    write_minari_dataset("gray-v0", episodes, (spaces.Box(0, 255, (8, 8), np.uint8), spaces.Discrete(2)))
    passive = PassiveDataset.from_minari("gray-v0", frame_stack=3)
    offline = OfflineDataset.from_minari("gray-v0", frame_stack=3)
    assert passive.obs_shape == offline.observation_space.shape == (3, 8, 8)
    second = episodes[1]["observations"]
    np.testing.assert_array_equal(passive.get([5])[0], second[[0, 0, 1]])  # row 5 = frame 1 of episode 2
    np.testing.assert_array_equal(offline.get(np.array([3]))["observations"][0], second[[0, 0, 0]])
