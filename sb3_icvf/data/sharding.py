"""Sharding a passive dataset by episode across ranks, with the goal distribution of the whole dataset.

Each rank holds a contiguous block of whole episodes (a view, so a memory-mapped dataset stays one file
that each node pages in only where its ranks read). Sampling stays exact:

- **Batch index.** Rank r draws ``i`` uniformly over its own ``n_r`` transitions; its loss is weighted by
  ``n_r * W / n``, so the DDP-averaged gradient is that of ``i`` uniform over all ``n`` transitions.
- **Random goals.** The release draws a "random" outcome or intention uniformly over *all* rows; a
  shard-local uniform row would never pair a state with another shard's rows. Here the mixture coins
  (current / same trajectory / random, and ``s+ = s_z``) and the random rows come from a stream shared
  by all ranks, drawn for the global batch, so every rank knows which rows every other rank needs; the
  owners send them in one all-to-all per step (:meth:`ShardedGoalSampler.exchange_plan`).
- **Trajectory goals** (and the ``"atari"`` mode's near-future goals) lie in the episode of ``i``, hence
  in the rank's own shard.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sb3_icvf.data.goals import GoalBatch, GoalSampler
from sb3_icvf.data.passive import PassiveDataset

_CURR, _TRAJ, _RAND = 0, 1, 2


@dataclass(frozen=True)
class ShardPlan:
    """Row boundaries of ``world_size`` shards of whole episodes, and each shard's row and transition counts."""

    bounds: np.ndarray  # (W + 1,) int64: shard s holds rows bounds[s] .. bounds[s + 1] - 1
    transitions: np.ndarray  # (W,) int64: transitions starting in each shard

    @classmethod
    def by_episode(cls, dataset: PassiveDataset, world_size: int) -> ShardPlan:
        """Cut at the episode ends nearest to equal row counts; every shard gets at least one transition."""
        if world_size < 1:
            raise ValueError(f"world_size must be >= 1, got {world_size}")
        n = len(dataset)
        cuts = np.flatnonzero(dataset.episode_ends) + 1  # possible shard ends (row after an episode's last)
        if len(cuts) < world_size:
            raise ValueError(
                f"cannot shard {len(cuts)} episodes across {world_size} ranks: each rank needs whole episodes"
            )
        targets = n * np.arange(1, world_size) / world_size
        inner = cuts[np.clip(np.searchsorted(cuts, targets), 0, len(cuts) - 1)]
        bounds = np.concatenate([[0], inner, [n]]).astype(np.int64)
        if np.any(np.diff(bounds) <= 0):  # very uneven episodes: fall back to equal episode counts
            bounds = np.concatenate([[0], cuts[np.arange(1, world_size) * len(cuts) // world_size - 1], [n]])
            bounds = bounds.astype(np.int64)
        valid = dataset.transition_indices
        transitions = np.diff(np.searchsorted(valid, bounds)).astype(np.int64)
        if np.any(transitions == 0):
            empty = int(np.flatnonzero(transitions == 0)[0])
            raise ValueError(f"shard {empty} of {world_size} would hold no transition: use fewer ranks or no sharding")
        return cls(bounds=bounds, transitions=transitions)

    @property
    def world_size(self) -> int:
        return len(self.bounds) - 1

    @property
    def rows(self) -> int:
        """Rows of the whole dataset."""
        return int(self.bounds[-1])

    def owner(self, rows: np.ndarray) -> np.ndarray:
        """The shard holding each (global) row."""
        return np.searchsorted(self.bounds, rows, side="right") - 1

    def loss_weight(self, rank: int) -> float:
        """``n_r * W / n``: the weight that makes the average over ranks the average over all transitions."""
        return float(self.transitions[rank] * self.world_size / self.transitions.sum())


@dataclass
class ShardedChunk:
    """``k`` batches of one rank (global row indices) and the random rows of every rank (for the exchange)."""

    batch: GoalBatch  # k * b samples of this rank, global rows
    random_rows: np.ndarray  # (W, 2, k * b): random goal and random intention rows of every rank, -1 where not


class ShardedGoalSampler:
    """The :class:`GoalSampler` distribution for one rank of a dataset sharded by :class:`ShardPlan`."""

    def __init__(
        self,
        dataset: PassiveDataset,
        plan: ShardPlan,
        rank: int,
        p_curr: float = 0.2,
        p_traj: float = 0.5,
        p_random: float = 0.3,
        p_samegoal: float = 0.5,
        intent_sametraj: bool = False,
        mode: str = "default",
    ) -> None:
        if len(dataset) != plan.rows:
            raise ValueError(f"the shard plan covers {plan.rows} rows but the dataset has {len(dataset)}")
        if not 0 <= rank < plan.world_size:
            raise ValueError(f"rank {rank} outside a world of {plan.world_size}")
        self.plan, self.rank = plan, rank
        self.lo, self.hi = int(plan.bounds[rank]), int(plan.bounds[rank + 1])
        self.shard = dataset.rows(self.lo, self.hi)
        # validates the probabilities; also the sampler of trajectory-only modes
        self.local = GoalSampler(self.shard, p_curr, p_traj, p_random, p_samegoal, intent_sametraj, mode)
        self.p_curr, self.p_traj, self.p_samegoal = p_curr, p_traj, p_samegoal
        self.intent_sametraj, self.mode = intent_sametraj, mode

    def _kinds(self, rng: np.random.Generator, shape: tuple[int, ...], p_traj: float) -> tuple[np.ndarray, np.ndarray]:
        """The shared part of the release's mixture: which component, and the uniform row if random."""
        u = rng.integers(0, self.plan.rows, size=shape)
        p_traj_cond = p_traj / (1.0 - self.p_curr) if self.p_curr < 1.0 else 0.0
        traj = rng.random(shape) < p_traj_cond
        curr = rng.random(shape) < self.p_curr
        return np.where(curr, _CURR, np.where(traj, _TRAJ, _RAND)), u

    def sample(self, batch_size: int, rng: np.random.Generator, shared_rng: np.random.Generator) -> ShardedChunk:
        """``batch_size`` samples of this rank from its own ``rng`` and the ranks' common ``shared_rng``.

        Every rank must draw the same ``batch_size`` from an equally seeded ``shared_rng``.
        """
        w, lo = self.plan.world_size, self.lo
        if self.mode == "atari":  # goals and intentions stay in the trajectory: nothing to exchange
            gb = self.local.sample(batch_size, rng)
            for name in ("obs_idx", "next_idx", "goal_idx", "intent_idx"):
                setattr(gb, name, getattr(gb, name) + lo)
            return ShardedChunk(gb, np.full((w, 2, 0), -1, dtype=np.int64))
        shape = (w, batch_size)
        intent_kind, intent_u = self._kinds(shared_rng, shape, 1.0 - self.p_curr if self.intent_sametraj else self.p_traj)
        goal_kind, goal_u = self._kinds(shared_rng, shape, self.p_traj)
        same = shared_rng.random(shape) < self.p_samegoal
        goal_kind, goal_u = np.where(same, intent_kind, goal_kind), np.where(same, intent_u, goal_u)

        valid = self.local._valid
        idx = valid[rng.integers(0, len(valid), size=batch_size)]
        final = self.shard.episode_last[idx]
        d_intent, d_goal = rng.random(batch_size), rng.random(batch_size)
        idx = idx + lo
        final = final + lo

        def pick(kind: np.ndarray, u: np.ndarray, d: np.ndarray) -> np.ndarray:
            middle = np.round(idx * d + final * (1.0 - d)).astype(np.int64)
            return np.where(kind == _CURR, idx, np.where(kind == _TRAJ, middle, u))

        r = self.rank
        intent = pick(intent_kind[r], intent_u[r], d_intent)
        goal = np.where(same[r], intent, pick(goal_kind[r], goal_u[r], d_goal))
        random_rows = np.stack([np.where(goal_kind == _RAND, goal_u, -1), np.where(intent_kind == _RAND, intent_u, -1)], 1)
        success = (idx == goal).astype(np.float32)
        intent_success = (idx == intent).astype(np.float32)
        gb = GoalBatch(
            obs_idx=idx,
            next_idx=idx + 1,
            goal_idx=goal,
            intent_idx=intent,
            rewards=success - 1.0,
            masks=1.0 - success,
            intent_rewards=intent_success - 1.0,
            intent_masks=1.0 - intent_success,
        )
        return ShardedChunk(gb, random_rows)

    def exchange_plan(
        self, random_rows: np.ndarray
    ) -> tuple[np.ndarray, list[int], np.ndarray, list[int]]:
        """What this rank receives and sends for one batch, given ``random_rows`` ``(W, 2b)`` of every rank.

        Returns ``(recv_positions, recv_counts, send_rows, send_counts)``: positions within this rank's
        ``[s+; s_z]`` rows that other ranks fill (ordered by owner), rows per owner, the local rows this rank
        sends (ordered by receiving rank), and rows per receiver.
        """
        w = self.plan.world_size
        recv_positions = np.zeros(0, dtype=np.int64)
        recv_counts = [0] * w
        send_rows: list[np.ndarray] = []
        send_counts = [0] * w
        for q in range(w):
            rows = random_rows[q]
            owners = self.plan.owner(np.maximum(rows, 0))
            need = np.flatnonzero((rows >= 0) & (owners != q))
            need = need[np.argsort(owners[need], kind="stable")]
            if q == self.rank:
                recv_positions = need
                recv_counts = np.bincount(owners[need], minlength=w).tolist()
            else:
                mine = need[owners[need] == self.rank]
                send_rows.append(rows[mine] - self.lo)
                send_counts[q] = len(mine)
        sends = np.concatenate(send_rows) if send_rows else np.zeros(0, dtype=np.int64)
        return recv_positions, recv_counts, sends.astype(np.int64), send_counts


__all__ = ["ShardPlan", "ShardedChunk", "ShardedGoalSampler"]
