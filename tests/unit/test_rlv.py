"""Tests for RLV: inverse and reward models on toy linear systems, relabelling passive data, joining it with
the actionful data for an offline learner, and clear errors without actionful data or with mismatched spaces."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from sb3_icvf.algos import CQLSAC
from sb3_icvf.data import OfflineDataset, PassiveDataset
from sb3_icvf.rlv import InverseModel, RewardModel, fit_inverse_model, fit_reward_model, relabel, rlv_dataset

th.set_num_threads(1)
B = np.array([[1.0], [-0.5], [0.25]], np.float32)  # s' = 0.8 s + B a: 3-d states, 1-d actions in [-2, 2]
BOX = spaces.Box(-2.0, 2.0, (1,), np.float32)
FIT = {"steps": 300, "batch_size": 64, "hidden_dims": (32, 32), "device": "cpu"}


def task_reward(obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
    """The toy task's reward: minus the next state's squared norm and a small action cost."""
    return -(next_obs**2).sum(axis=1) - 0.1 * (actions**2).reshape(len(actions), -1).sum(axis=1)


def linear_rollouts(n_episodes: int, length: int, seed: int, discrete: bool = False) -> tuple[np.ndarray, ...]:
    """Rows of episodes of s' = 0.8 s + B a (Box) or s' = 0.8 s + 0.5 e_a (Discrete(3)); actions per row."""
    rng = np.random.default_rng(seed)
    obs, acts, ends = [], [], []
    for _ in range(n_episodes):
        s = rng.uniform(-1, 1, 3).astype(np.float32)
        for t in range(length + 1):
            a = rng.integers(3) if discrete else rng.uniform(-2, 2, 1).astype(np.float32)
            obs.append(s)
            acts.append(a)
            ends.append(t == length)
            s = 0.8 * s + (0.5 * np.eye(3, dtype=np.float32)[a] if discrete else B @ a)
    return np.asarray(obs, np.float32), np.asarray(acts), np.asarray(ends)


def actionful_data(n_episodes: int = 10, length: int = 50, seed: int = 0, discrete: bool = False) -> OfflineDataset:
    obs, acts, ends = linear_rollouts(n_episodes, length, seed, discrete)
    rewards = task_reward(obs[:-1], acts[:-1], obs[1:])
    rewards = np.append(rewards, 0.0).astype(np.float32)
    return OfflineDataset.from_arrays(
        obs, acts, rewards, np.zeros(len(obs), bool), episode_ends=ends,
        action_space=spaces.Discrete(3) if discrete else BOX,
    )


def passive_data(seed: int = 1, discrete: bool = False) -> tuple[PassiveDataset, np.ndarray]:
    """Passive frames of the same system (other episodes) and their hidden per-transition actions."""
    obs, acts, ends = linear_rollouts(6, 40, seed, discrete)
    passive = PassiveDataset.from_arrays(obs, ends)
    return passive, acts[passive.transition_indices]


@pytest.fixture(scope="module")
def box_models() -> tuple[OfflineDataset, InverseModel]:
    data = actionful_data()
    return data, fit_inverse_model(data, **FIT)


def r2(pred: np.ndarray, true: np.ndarray) -> float:
    pred, true = pred.reshape(len(pred), -1), true.reshape(len(true), -1)
    return float(1 - ((pred - true) ** 2).sum() / ((true - true.mean(0)) ** 2).sum())


# ------------------------------------------------------------------------------------------ inverse model


def test_inverse_model_recovers_continuous_actions(box_models):
    data, model = box_models
    passive, true_actions = passive_data()
    rows = passive.transition_indices
    pred = model.predict(passive.get(rows), passive.get(rows + 1))
    assert pred.shape == (len(rows), 1) and pred.dtype == np.float32
    assert np.all(np.abs(pred) <= 2.0)
    assert r2(pred, true_actions) > 0.95
    assert model.losses[-1] < 0.2 * model.losses[0]


def test_inverse_model_classifies_discrete_actions():
    data = actionful_data(discrete=True)
    model = fit_inverse_model(data, **FIT)
    passive, true_actions = passive_data(discrete=True)
    rows = passive.transition_indices
    pred = model.predict(passive.get(rows), passive.get(rows + 1))
    assert pred.dtype == np.int64 and set(np.unique(pred)) <= {0, 1, 2}
    assert (pred == true_actions).mean() > 0.95


def test_reward_model_fits_the_task_reward():
    data = actionful_data()
    model = fit_reward_model(data, **{**FIT, "steps": 600})
    passive, true_actions = passive_data()
    rows = passive.transition_indices
    obs, nxt = passive.get(rows), passive.get(rows + 1)
    pred = model.predict(obs, true_actions, nxt)
    assert pred.shape == (len(rows),)
    assert r2(pred, task_reward(obs, true_actions, nxt)) > 0.8


# ------------------------------------------------------------------------------------------ relabelling


def test_relabelled_dataset_has_the_passive_frames_and_the_actionful_spaces(box_models):
    data, inverse = box_models
    passive, true_actions = passive_data()
    out = relabel(passive, inverse, reward=task_reward)
    assert out.passive() is passive  # the frames are shared, not copied
    assert out.observation_space == data.observation_space and out.action_space == data.action_space
    assert len(out) == len(passive.transition_indices)
    assert not out.terminations.any()
    batch = out.get(np.arange(len(out)))
    np.testing.assert_array_equal(batch["observations"], passive.get(passive.transition_indices))
    np.testing.assert_allclose(batch["rewards"], task_reward(batch["observations"], batch["actions"],
                                                             batch["next_observations"]), rtol=1e-5)
    assert r2(out.actions, true_actions) > 0.95
    # a constant reward and a fitted reward model work too
    assert np.all(relabel(passive, inverse, reward=-1.0).rewards == -1.0)
    reward_model = fit_reward_model(data, **{**FIT, "steps": 20})
    assert isinstance(reward_model, RewardModel)
    assert np.isfinite(relabel(passive, inverse, reward=reward_model).rewards).all()


def test_rlv_dataset_joins_actionful_and_relabelled_for_a_learner(box_models):
    data, inverse = box_models
    passive, _ = passive_data()
    joined = rlv_dataset(data, passive, reward=task_reward, inverse_model=inverse)
    assert len(joined) == len(data) + len(passive.transition_indices)
    assert joined.passive().source_names == ["actionful", "passive"]
    np.testing.assert_array_equal(joined.actions[: len(data)], data.actions)
    # any offline learner trains on it (Pendulum-v1 has the toy's spaces: 3-d observations, actions in [-2, 2])
    model = CQLSAC("MlpPolicy", gym.make("Pendulum-v1"), dataset=joined, batch_size=16, cql_n_actions=2,
                   policy_kwargs={"net_arch": [16]}, seed=0)
    model.learn(3)
    assert model._n_updates == 3
    # the default fits both models here
    fitted = rlv_dataset(data, passive, reward="model", inverse_kwargs={**FIT, "steps": 5},
                         reward_kwargs={**FIT, "steps": 5})
    assert len(fitted) == len(joined) and np.isfinite(fitted.rewards).all()


# ------------------------------------------------------------------------------------------ bad input


def test_rlv_without_actionful_data_is_a_clear_error():
    passive, _ = passive_data()
    for missing in (None, []):
        with pytest.raises(ValueError, match="needs actionful data"):
            rlv_dataset(missing, passive, reward=task_reward)
        with pytest.raises(ValueError, match="needs actionful data"):
            fit_inverse_model(missing)
    with pytest.raises(TypeError, match="PassiveDataset"):
        rlv_dataset(passive, passive, reward=task_reward)


def test_mismatched_observation_spaces_are_refused(box_models):
    data, inverse = box_models
    other = PassiveDataset.from_arrays(np.zeros((40, 5), np.float32), np.arange(40) % 20 == 19)
    with pytest.raises(ValueError, match="observation space mismatch"):
        rlv_dataset(data, other, reward=task_reward, inverse_model=inverse)
    with pytest.raises(ValueError, match="observation space mismatch"):
        relabel(other, inverse, reward=task_reward)
    passive, _ = passive_data()
    stacked = PassiveDataset(passive.observations, passive.episode_ends, frame_stack=2)
    with pytest.raises(ValueError, match="observation space mismatch|frame_stack"):
        relabel(stacked, inverse, reward=task_reward)


def test_bad_reward_and_models_are_refused(box_models):
    data, inverse = box_models
    passive, _ = passive_data()
    with pytest.raises(TypeError, match="reward must be"):
        relabel(passive, inverse, reward=None)
    with pytest.raises(ValueError, match="reward must be 'model'"):
        rlv_dataset(data, passive, reward="task", inverse_model=inverse)
    with pytest.raises(ValueError, match="returned 1 rewards"):
        relabel(passive, inverse, reward=lambda o, a, n: np.zeros(1))
    with pytest.raises(TypeError, match="InverseModel"):
        relabel(passive, object(), reward=0.0)
    discrete_inverse = fit_inverse_model(actionful_data(discrete=True), **{**FIT, "steps": 2})
    with pytest.raises(ValueError, match="action space mismatch"):
        rlv_dataset(data, passive, reward=0.0, inverse_model=discrete_inverse)
    with pytest.raises(ValueError, match="steps"):
        fit_inverse_model(data, steps=0)
