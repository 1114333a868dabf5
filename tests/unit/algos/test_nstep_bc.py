"""n-step returns from an offline dataset, and CQL QR-DQN's behaviour-cloning setting (td_weight 0)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from sb3_icvf.algos import CQLQRDQN
from sb3_icvf.algos.offline import DatasetReplayBuffer
from sb3_icvf.data.offline import OfflineDataset


def two_episodes() -> OfflineDataset:
    """Episode A: 5 transitions, terminated; episode B: 3 transitions, truncated. Observation = row id."""
    rows_a, rows_b = 6, 4
    obs = np.arange(rows_a + rows_b, dtype=np.float32).reshape(-1, 1)
    ends = np.zeros(len(obs), dtype=bool)
    ends[[rows_a - 1, rows_a + rows_b - 1]] = True
    n = len(obs)
    rewards = np.arange(n, dtype=np.float32) + 1.0  # per row; episode-ending rows are ignored
    term = np.zeros(n, dtype=bool)
    trunc = np.zeros(n, dtype=bool)
    term[rows_a - 2] = True
    trunc[rows_a + rows_b - 2] = True
    return OfflineDataset.from_arrays(obs, np.zeros(n, dtype=np.int64), rewards, term, trunc, episode_ends=ends,
                                      action_space=spaces.Discrete(2))


def expected(data: OfflineDataset, t: int, n: int, gamma: float) -> tuple[float, float, float, float]:
    """By hand: sum of up to n rewards within t's episode, the next observation, done and gamma ** k."""
    rows = data.transition_rows
    total, k = 0.0, 0
    while k < n and t + k < len(data) and (k == 0 or rows[t + k] == rows[t + k - 1] + 1):
        total += gamma**k * float(data.rewards[t + k])
        k += 1
    last = t + k - 1
    return total, float(rows[last] + 1), float(data.terminations[last]), gamma**k


@pytest.mark.parametrize("n", [1, 2, 3, 10])
def test_n_step_sums_rewards_within_the_episode(n: int) -> None:
    data = two_episodes()
    buf = DatasetReplayBuffer(data, data.action_space, th.device("cpu"), seed=0, n_step=n, gamma=0.5)
    batch = buf.sample(200)
    idx = np.random.default_rng(0).integers(0, len(data), size=200)
    assert len(set(idx.tolist())) == len(data)  # every transition drawn, the episode ends included
    for j, t in enumerate(idx):
        total, nxt, done, disc = expected(data, int(t), n, 0.5)
        assert batch.rewards[j, 0].item() == pytest.approx(total)
        assert batch.next_observations[j, 0].item() == nxt
        assert batch.dones[j, 0].item() == done
        if n == 1:
            assert batch.discounts is None
        else:
            assert batch.discounts[j, 0].item() == pytest.approx(disc)
    if n >= 5:  # from episode A's first transition the sum stops at its termination, never reaching B
        j = int(np.flatnonzero(idx == 0)[0])
        assert batch.dones[j, 0].item() == 1.0 and batch.next_observations[j, 0].item() == 5.0


def test_bad_n_step_is_a_clear_error() -> None:
    data = two_episodes()
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="n_step"):
            DatasetReplayBuffer(data, data.action_space, th.device("cpu"), n_step=bad)


class TwoStateEnv(gym.Env):
    """Spaces only (the offline learner never steps it)."""

    observation_space = spaces.Box(-np.inf, np.inf, (1,), np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        return np.zeros(1, np.float32), {}

    def step(self, action):
        return np.zeros(1, np.float32), 0.0, True, False, {}


def test_cql_qrdqn_n_step_uses_the_buffers_discounts_and_saves_it(tmp_path) -> None:
    data = two_episodes()
    model = CQLQRDQN("MlpPolicy", TwoStateEnv(), dataset=data, n_step=3, gamma=0.5, seed=0,
                     policy_kwargs={"net_arch": [8], "n_quantiles": 4})
    assert model.replay_buffer.n_step == 3 and model.replay_buffer.gamma == 0.5
    model.learn(5)
    model.save(tmp_path / "m.zip")
    loaded = CQLQRDQN.load(tmp_path / "m.zip", env=TwoStateEnv())
    loaded.set_dataset(data)
    assert loaded.n_step == 3 and loaded.replay_buffer.n_step == 3


def test_td_weight_zero_is_behaviour_cloning() -> None:
    """With td_weight 0 and cql_alpha 1 the learner fits the data's action in each state, whatever the rewards."""
    rng = np.random.default_rng(0)
    n = 400
    obs = rng.normal(size=(n + 1, 1)).astype(np.float32)
    actions = (obs[:-1, 0] > 0).astype(np.int64)  # the data's rule
    rewards = np.where(actions == 1, -1.0, 1.0).astype(np.float32)  # the rewards favour the other action
    ends = np.zeros(n + 1, dtype=bool)
    ends[-1] = True
    data = OfflineDataset.from_arrays(obs, np.r_[actions, 0], np.r_[rewards, 0.0], np.zeros(n + 1, bool),
                                      episode_ends=ends, action_space=spaces.Discrete(2))
    model = CQLQRDQN("MlpPolicy", TwoStateEnv(), dataset=data, td_weight=0.0, cql_alpha=1.0, learning_rate=3e-3,
                     batch_size=64, seed=0, policy_kwargs={"net_arch": [32], "n_quantiles": 4})
    model.learn(400)
    pred, _ = model.predict(obs[:-1], deterministic=True)
    assert np.mean(pred == actions) > 0.95


def test_bad_td_weight() -> None:
    with pytest.raises(ValueError, match="td_weight"):
        CQLQRDQN("MlpPolicy", TwoStateEnv(), td_weight=-1.0)
    with pytest.raises(ValueError, match="both 0"):
        CQLQRDQN("MlpPolicy", TwoStateEnv(), td_weight=0.0, cql_alpha=0.0)
    with pytest.raises(ValueError, match="n_step"):
        CQLQRDQN("MlpPolicy", TwoStateEnv(), n_step=0)
