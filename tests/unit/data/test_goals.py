"""Statistics of the goal / intention sampler against the exact distributions of the release's rules."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_icvf.data import PassiveDataset
from sb3_icvf.data.goals import GoalSampler

LENGTHS = (2, 5, 9, 17, 30)  # episode lengths in rows (the last row of each ends it)
N_SAMPLES = 200_000


def _dataset(lengths: tuple[int, ...] = LENGTHS) -> PassiveDataset:
    n = sum(lengths)
    ends = np.zeros(n, dtype=bool)
    ends[np.cumsum(lengths) - 1] = True
    obs = np.arange(n, dtype=np.float32)[:, None]
    return PassiveDataset.from_arrays(obs, ends)


def _goal_distribution(
    ds: PassiveDataset, i: int, p_curr: float, p_traj: float, p_random: float
) -> np.ndarray:
    """Exact probability of each row being the goal of index ``i`` under the release's mixture.

    ``round(i d + final (1 - d))`` with ``d ~ U(0, 1)`` hits ``i`` and ``final`` with probability
    ``1 / (2L)`` each and every row strictly between with ``1 / L``, where ``L = final - i``.
    """
    n = len(ds)
    final = int(ds.episode_last[i])
    length = final - i
    assert length >= 1
    p = np.full(n, p_random / n)
    p[i] += p_curr
    traj = np.zeros(n)
    traj[i : final + 1] = 1.0 / length
    traj[i] = traj[final] = 0.5 / length
    return p + p_traj * traj


def _exact(ds: PassiveDataset, p_curr: float, p_traj: float, p_random: float) -> np.ndarray:
    """Goal distributions of every valid index, rows = ``transition_indices``."""
    return np.stack([_goal_distribution(ds, int(i), p_curr, p_traj, p_random) for i in ds.transition_indices])


@pytest.fixture(scope="module")
def ds() -> PassiveDataset:
    return _dataset()


@pytest.fixture(scope="module")
def batch(ds: PassiveDataset):
    return GoalSampler(ds).sample(N_SAMPLES, np.random.default_rng(0))


def test_exact_distribution_sums_to_one(ds: PassiveDataset) -> None:
    np.testing.assert_allclose(_exact(ds, 0.2, 0.5, 0.3).sum(1), 1.0)


def test_index_is_uniform_over_transitions_never_an_episode_end(ds: PassiveDataset, batch) -> None:
    assert not ds.episode_ends[batch.obs_idx].any()
    np.testing.assert_array_equal(batch.next_idx, batch.obs_idx + 1)
    np.testing.assert_array_equal(ds.episode_last[batch.next_idx], ds.episode_last[batch.obs_idx])
    valid = ds.transition_indices
    assert set(np.unique(batch.obs_idx)) == set(valid.tolist())
    freq = np.bincount(batch.obs_idx, minlength=len(ds))[valid] / N_SAMPLES
    np.testing.assert_allclose(freq, 1.0 / len(valid), atol=0.004)


def test_goal_equals_index_fraction(ds: PassiveDataset, batch) -> None:
    dist = _exact(ds, 0.2, 0.5, 0.3)
    valid = ds.transition_indices
    expected = dist[np.arange(len(valid)), valid].mean()
    # p_curr plus the trajectory draw landing on i (1 / (2L)) plus the uniform draw hitting i
    assert expected > 0.2 + 0.5 * 0.5 / 29
    for idx_of_goal in (batch.goal_idx, batch.intent_idx):
        frac = np.mean(idx_of_goal == batch.obs_idx)
        assert abs(frac - expected) < 0.006, (frac, expected)


def test_goal_histograms_match_the_release_mixture(ds: PassiveDataset, batch) -> None:
    """Histograms of the goal row and of the offset ``goal - i`` against the exact mixture."""
    n, valid = len(ds), ds.transition_indices
    joint = _exact(ds, 0.2, 0.5, 0.3) / len(valid)  # P(i, goal), rows follow ``valid``
    marginal = joint.sum(0)
    offsets = np.zeros(2 * n)
    for row, i in enumerate(valid):
        offsets[np.arange(n) - i + n] += joint[row]
    for goals in (batch.goal_idx, batch.intent_idx):
        emp_marginal = np.bincount(goals, minlength=n) / N_SAMPLES
        emp_offsets = np.bincount(goals - batch.obs_idx + n, minlength=2 * n) / N_SAMPLES
        # sampling noise is ~0.001; an off-by-one in the trajectory rule moves bins by ~0.01-0.02
        np.testing.assert_allclose(emp_marginal, marginal, atol=0.003)
        np.testing.assert_allclose(emp_offsets, offsets, atol=0.003)


def test_same_trajectory_goals_stay_in_the_episode(ds: PassiveDataset) -> None:
    b = GoalSampler(ds, p_curr=0.2, p_traj=0.8, p_random=0.0).sample(N_SAMPLES, np.random.default_rng(1))
    last = ds.episode_last[b.obs_idx]
    for g in (b.goal_idx, b.intent_idx):
        assert (g >= b.obs_idx).all() and (g <= last).all()
    # the episode's last row is reached (it is a legal goal), not only rows before it
    assert np.any(b.goal_idx == last)
    dist = _exact(ds, 0.2, 0.8, 0.0)
    valid = ds.transition_indices
    expected = dist[np.arange(len(valid)), valid].mean()
    assert abs(np.mean(b.goal_idx == b.obs_idx) - expected) < 0.006


def test_samegoal_fraction(ds: PassiveDataset, batch) -> None:
    dist = _exact(ds, 0.2, 0.5, 0.3)
    coincide = (dist**2).sum(1).mean()  # two independent draws agreeing
    expected = 0.5 + 0.5 * coincide
    assert abs(np.mean(batch.goal_idx == batch.intent_idx) - expected) < 0.006
    for p_same in (0.0, 1.0):
        b = GoalSampler(ds, p_samegoal=p_same).sample(50_000, np.random.default_rng(2))
        frac = np.mean(b.goal_idx == b.intent_idx)
        target = p_same + (1 - p_same) * coincide
        assert abs(frac - target) < 0.01
    b = GoalSampler(ds, p_samegoal=1.0).sample(1000, np.random.default_rng(3))
    np.testing.assert_array_equal(b.goal_idx, b.intent_idx)


def test_intent_sametraj_keeps_intentions_in_the_trajectory(ds: PassiveDataset) -> None:
    b = GoalSampler(ds, intent_sametraj=True, p_samegoal=0.0).sample(N_SAMPLES, np.random.default_rng(4))
    last = ds.episode_last[b.obs_idx]
    assert (b.intent_idx >= b.obs_idx).all() and (b.intent_idx <= last).all()
    # goals still use p_random = 0.3, so some leave the trajectory
    assert np.mean((b.goal_idx < b.obs_idx) | (b.goal_idx > last)) > 0.1
    valid = ds.transition_indices
    dist = _exact(ds, 0.2, 0.8, 0.0)
    expected = dist[np.arange(len(valid)), valid].mean()
    assert abs(np.mean(b.intent_idx == b.obs_idx) - expected) < 0.006


def test_rewards_and_masks_from_index_equality(batch) -> None:
    for goal, r, m in (
        (batch.goal_idx, batch.rewards, batch.masks),
        (batch.intent_idx, batch.intent_rewards, batch.intent_masks),
    ):
        success = (batch.obs_idx == goal).astype(np.float32)
        np.testing.assert_array_equal(r, success - 1.0)
        np.testing.assert_array_equal(m, 1.0 - success)
        assert set(np.unique(r)) == {-1.0, 0.0}
        assert r.dtype == np.float32 and m.dtype == np.float32


def test_seeded_sampling_is_reproducible(ds: PassiveDataset) -> None:
    a = GoalSampler(ds).sample(500, np.random.default_rng(7))
    b = GoalSampler(ds).sample(500, np.random.default_rng(7))
    for name in ("obs_idx", "goal_idx", "intent_idx", "rewards", "intent_masks"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_atari_mode_near_future_goals() -> None:
    ds = _dataset((150, 400, 1000))
    b = GoalSampler(ds, mode="atari").sample(N_SAMPLES, np.random.default_rng(5))
    last = ds.episode_last[b.obs_idx]
    assert (b.goal_idx >= b.obs_idx).all() and (b.goal_idx <= last).all()
    assert (b.intent_idx >= b.goal_idx).all() and (b.intent_idx <= last).all()
    assert (b.goal_idx - b.obs_idx).max() <= 100
    assert (b.intent_idx - b.goal_idx).max() <= 99
    # goal = i exactly with probability 0.1 (otherwise it is at least i + 1, or clipped to final > i)
    assert abs(np.mean(b.goal_idx == b.obs_idx) - 0.1) < 0.005
    # away from episode ends the offset goal - i - 1 is uniform on {0..99}
    far = (last - b.obs_idx > 250) & (b.goal_idx != b.obs_idx)
    offsets = np.bincount(b.goal_idx[far] - b.obs_idx[far] - 1, minlength=100)
    assert len(offsets) == 100
    np.testing.assert_allclose(offsets / far.sum(), 0.01, atol=0.003)
    # intent = goal with probability 0.1 + 0.9 / 100 where no clipping happens
    far = last - b.obs_idx > 250
    assert abs(np.mean(b.intent_idx[far] == b.goal_idx[far]) - 0.109) < 0.006
    np.testing.assert_array_equal(b.rewards, (b.obs_idx == b.goal_idx) - 1.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"p_curr": -0.1, "p_traj": 0.8, "p_random": 0.3}, "p_curr must lie in"),
        ({"p_curr": 0.2, "p_traj": 1.2, "p_random": -0.4}, "p_traj must lie in"),
        ({"p_random": 1.5}, "p_random must lie in"),
        ({"p_samegoal": 1.01}, "p_samegoal must lie in"),
        ({"p_curr": 0.2, "p_traj": 0.5, "p_random": 0.2}, "must sum to 1"),
        ({"p_curr": 0.5, "p_traj": 0.5, "p_random": 0.5}, "must sum to 1"),
    ],
)
def test_bad_probabilities_raise(ds: PassiveDataset, kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        GoalSampler(ds, **kwargs)


def test_unknown_mode_raises(ds: PassiveDataset) -> None:
    with pytest.raises(ValueError, match="unknown goal sampling mode 'video'"):
        GoalSampler(ds, mode="video")


def test_dataset_without_transitions_raises() -> None:
    ds = PassiveDataset.from_arrays(np.zeros((3, 2), np.float32), np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match="no transitions"):
        GoalSampler(ds)
