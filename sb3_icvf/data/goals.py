"""Goal and intention sampling for ICVF training, vectorised over the batch.

Follows the authors' release: a batch index ``i`` (a valid transition ``i -> i + 1``), an outcome
``s+`` and an intention ``s_z``, each drawn from the current state, a later state of the same
trajectory, or a uniform state of the dataset; rewards and masks come from index equality.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sb3_icvf.data.passive import PassiveDataset


@dataclass
class GoalBatch:
    """Indices of one ICVF batch and the rewards/masks derived from them (all numpy arrays)."""

    obs_idx: np.ndarray
    next_idx: np.ndarray
    goal_idx: np.ndarray
    intent_idx: np.ndarray
    rewards: np.ndarray  # r_g = 1[i == goal] - 1
    masks: np.ndarray  # m_g = 1 - 1[i == goal]
    intent_rewards: np.ndarray  # r_z
    intent_masks: np.ndarray  # m_z


class GoalSampler:
    """Samples ``(s, s', s+, s_z)`` index tuples as the ICVF release does.

    ``mode="default"``: the mixture p_curr / p_traj / p_random for both s+ and s_z, with
    ``s+ = s_z`` with probability ``p_samegoal``. ``mode="atari"``: the release's video variant,
    ``goal = i + 1 + U{0..99}`` (``= i`` with probability 0.1) and ``intent = goal + U{0..99}``
    (``= goal`` with probability 0.1), clipped to the end of the trajectory.
    """

    MODES = ("default", "atari")

    def __init__(
        self,
        dataset: PassiveDataset,
        p_curr: float = 0.2,
        p_traj: float = 0.5,
        p_random: float = 0.3,
        p_samegoal: float = 0.5,
        intent_sametraj: bool = False,
        mode: str = "default",
        atari_horizon: int = 100,
        atari_p_same: float = 0.1,
    ) -> None:
        if mode not in self.MODES:
            raise ValueError(f"unknown goal sampling mode {mode!r}; valid modes: {self.MODES}")
        for name, p in (("p_curr", p_curr), ("p_traj", p_traj), ("p_random", p_random), ("p_samegoal", p_samegoal)):
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {p}")
        if abs(p_curr + p_traj + p_random - 1.0) > 1e-6:
            raise ValueError(f"p_curr + p_traj + p_random must sum to 1, got {p_curr + p_traj + p_random}")
        if p_curr >= 1.0 and p_traj > 0:
            raise ValueError("p_curr = 1 leaves no probability for trajectory goals")
        self.dataset = dataset
        self.p_curr, self.p_traj, self.p_random = p_curr, p_traj, p_random
        self.p_samegoal = p_samegoal
        self.intent_sametraj = intent_sametraj
        self.mode = mode
        self.atari_horizon = atari_horizon
        self.atari_p_same = atari_p_same
        self._valid = dataset.transition_indices
        if len(self._valid) == 0:
            raise ValueError("the dataset has no transitions (every row ends an episode)")
        self._final = dataset.episode_last
        self._n = len(dataset)

    def _mixture(self, idx: np.ndarray, rng: np.random.Generator, p_curr: float, p_traj: float) -> np.ndarray:
        """One draw of the release's ``sample_goals``: current, same-trajectory or random state."""
        b = len(idx)
        goal = rng.integers(0, self._n, size=b)
        final = self._final[idx]
        d = rng.random(b)
        middle = np.round(idx * d + final * (1.0 - d)).astype(np.int64)
        p_traj_cond = p_traj / (1.0 - p_curr) if p_curr < 1.0 else 0.0
        goal = np.where(rng.random(b) < p_traj_cond, middle, goal)
        return np.where(rng.random(b) < p_curr, idx, goal)

    def _atari(self, idx: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """The release's video variant: near-future goals and intentions, within the trajectory."""
        b = len(idx)
        final = self._final[idx]
        goal = idx + 1 + rng.integers(0, self.atari_horizon, size=b)
        goal = np.where(rng.random(b) < self.atari_p_same, idx, goal)
        goal = np.minimum(goal, final)
        intent = goal + rng.integers(0, self.atari_horizon, size=b)
        intent = np.where(rng.random(b) < self.atari_p_same, goal, intent)
        intent = np.minimum(intent, final)
        return goal, intent

    def sample(self, batch_size: int, rng: np.random.Generator) -> GoalBatch:
        """Draw one batch of indices with rewards and masks (no Python loop over samples)."""
        idx = self._valid[rng.integers(0, len(self._valid), size=batch_size)]
        if self.mode == "atari":
            goal, intent = self._atari(idx, rng)
        else:
            if self.intent_sametraj:
                intent = self._mixture(idx, rng, self.p_curr, 1.0 - self.p_curr)
            else:
                intent = self._mixture(idx, rng, self.p_curr, self.p_traj)
            goal = self._mixture(idx, rng, self.p_curr, self.p_traj)
            goal = np.where(rng.random(batch_size) < self.p_samegoal, intent, goal)
        success = (idx == goal).astype(np.float32)
        intent_success = (idx == intent).astype(np.float32)
        return GoalBatch(
            obs_idx=idx,
            next_idx=idx + 1,
            goal_idx=goal,
            intent_idx=intent,
            rewards=success - 1.0,
            masks=1.0 - success,
            intent_rewards=intent_success - 1.0,
            intent_masks=1.0 - intent_success,
        )


__all__ = ["GoalBatch", "GoalSampler"]
