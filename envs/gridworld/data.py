"""Passive (action-free) gridworld datasets from a noisy goal-seeking behaviour policy, simulated in parallel."""

from __future__ import annotations

import numpy as np

from envs.gridworld.layout import GridLayout

_MAX_PARALLEL = 8192
#: Behaviour policies of :func:`collect_passive`.
BEHAVIOURS = ("goals", "random_walk")


def _resample_goals(rng: np.random.Generator, states: np.ndarray, n: int) -> np.ndarray:
    """Uniform random goal cells different from `states` (a shift by 1..n-1 modulo n)."""
    return (states + rng.integers(1, n, size=states.shape)) % n


def _simulate(
    layout: GridLayout, n_walkers: int, length: int, noise: float, rng: np.random.Generator
) -> np.ndarray:
    """Roll out `n_walkers` episodes of `length` steps side by side; returns cell indices (n_walkers, length)."""
    n = layout.n_states
    table, dist = layout.transition_table, layout.distances
    states = rng.integers(n, size=n_walkers)
    traj = np.empty((n_walkers, length), dtype=np.int64)
    if n == 1:
        traj[:] = states[:, None]
        return traj
    goals = _resample_goals(rng, states, n)
    for t in range(length):
        traj[:, t] = states
        if t == length - 1:
            break
        done = states == goals
        if done.any():
            goals[done] = _resample_goals(rng, states[done], n)
        nxt = table[states]  # (B, A)
        closer = dist[nxt, goals[:, None]] < dist[states, goals][:, None]
        greedy = np.where(closer, rng.random(nxt.shape), -1.0).argmax(axis=1)
        explore = rng.random(n_walkers) < noise
        actions = np.where(explore, rng.integers(layout.n_actions, size=n_walkers), greedy)
        states = nxt[np.arange(n_walkers), actions]
    return traj


def collect_passive(
    layout: GridLayout,
    n_transitions: int,
    noise: float = 0.3,
    episode_length: int = 100,
    seed: int = 0,
    behaviour: str = "goals",
) -> tuple[np.ndarray, np.ndarray]:
    """Sample `n_transitions` visited cells from fixed-length episodes of a noisy shortest-path walker
    (``behaviour="goals"``) or of a uniform random walk that pursues no goal (``"random_walk"``).

    Each step follows a uniformly chosen shortest-path action towards a random goal with probability
    `1 - noise`, else a uniform random action; reaching the goal draws a new goal within the same episode.
    Episodes start at a uniform random cell and are stored contiguously, back to back (the last one may be
    cut short). Returns `(states, episode_ends)`: int64 cell indices (N,) and a bool (N,) flag that is True on
    each episode's last row, i.e. where the next row is not the successor.
    """
    if int(n_transitions) != n_transitions or n_transitions <= 0:
        raise ValueError(f"n_transitions must be a positive integer, got {n_transitions!r}")
    if not 0.0 <= noise <= 1.0:
        raise ValueError(f"noise must be in [0, 1], got {noise!r}")
    if behaviour not in BEHAVIOURS:
        raise ValueError(f"unknown behaviour {behaviour!r}; valid: {', '.join(BEHAVIOURS)}")
    if behaviour == "random_walk":
        noise = 1.0  # every action uniform: the walker's own value is the only one its data shows
    if int(episode_length) != episode_length or episode_length <= 0:
        raise ValueError(f"episode_length must be a positive integer, got {episode_length!r}")
    n_transitions, episode_length = int(n_transitions), int(episode_length)
    rng = np.random.default_rng(seed)
    n_episodes = -(-n_transitions // episode_length)
    rows = np.empty((n_episodes, episode_length), dtype=np.int64)
    for start in range(0, n_episodes, _MAX_PARALLEL):
        batch = min(_MAX_PARALLEL, n_episodes - start)
        rows[start : start + batch] = _simulate(layout, batch, episode_length, float(noise), rng)
    states = rows.reshape(-1)[:n_transitions].copy()
    episode_ends = np.zeros(n_transitions, dtype=bool)
    episode_ends[episode_length - 1 :: episode_length] = True
    episode_ends[-1] = True
    return states, episode_ends


def one_hot(states: np.ndarray, n_states: int) -> np.ndarray:
    """Encode integer cell indices (N,) as float32 one-hot rows (N, n_states)."""
    states = np.asarray(states)
    if states.size and (states.min() < 0 or states.max() >= n_states):
        raise ValueError(
            f"state indices must lie in [0, {n_states}), got range [{states.min()}, {states.max()}]"
        )
    out = np.zeros((*states.shape, n_states), dtype=np.float32)
    np.put_along_axis(out, states[..., None].astype(np.int64), 1.0, axis=-1)
    return out
