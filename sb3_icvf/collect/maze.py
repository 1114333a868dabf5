"""PointMaze data, D4RL's maze2d recipe: a noisy waypoint PD controller walking to random goals, no resets.

The env is ``PointMaze_{maze}-v3`` made continuing with ``reset_target=True``: whenever the point comes
within 0.45 of its goal the env draws a new goal in a random free cell (gymnasium-robotics' own rule,
uniform over the free cells plus uniform noise of a quarter cell), and the controller
(:class:`envs.maze.PointWaypointController`: BFS waypoints, ``p = 10``, ``d = -1``, Gaussian action noise,
std 0.5 by default) follows. The env is reset once, with ``seed``; the noise comes from ``seed`` too.

Episodes: one long walk cut every ``episode_steps`` steps (default 1000), like D4RL's timeouts. Each cut
is a truncation and the next episode starts where the last one ended (its first observation repeats the
previous episode's last), so every episode has T + 1 observations as Minari expects. Rewards are the env's
sparse reward (1 on the step that reaches the current goal, else 0); nothing terminates.

Observations are the flat 4-d (x, y, vx, vy) of :class:`envs.maze.FlattenMazeObservation`; the goal in
force at each observation is kept in the Minari dataset's ``infos["goal"]`` (with ``infos["success"]``).
Output as in :mod:`sb3_icvf.collect`: ``fmt="npz"`` writes the compressed file ``out``; ``fmt="minari"``
writes the Minari dataset id ``out`` under ``MINARI_DATASETS_PATH``. Collection settings, the maze grid and
measured figures (seconds, goals reached, mean speed) are in the metadata of both.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from sb3_icvf.collect import check_output, write_episodes

POLICY_NAME = "waypoint-pd"


@dataclass(frozen=True)
class PointMazeCollectConfig:
    """What to collect: maze, length, episode cut and the controller's gains and noise."""

    maze: str = "UMaze"
    transitions: int = 1_000_000
    episode_steps: int = 1000
    noise_std: float = 0.5
    p_gain: float = 10.0
    d_gain: float = -1.0
    jitter: float = 0.0
    seed: int = 0

    def validated(self) -> PointMazeCollectConfig:
        """A copy with the canonical maze name; ValueError naming any bad field."""
        from envs.maze import canonical_maze

        for name in ("transitions", "episode_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value <= 0:
                raise ValueError(f"{name} must be a positive int, got {value!r}")
        if self.transitions < 2:
            raise ValueError(f"transitions must be >= 2, got {self.transitions}")
        for name in ("noise_std", "p_gain", "d_gain", "jitter"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not np.isfinite(value):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if self.noise_std < 0:
            raise ValueError(f"noise_std must be >= 0, got {self.noise_std}")
        return PointMazeCollectConfig(
            maze=canonical_maze(self.maze),
            transitions=int(self.transitions),
            episode_steps=int(self.episode_steps),
            noise_std=float(self.noise_std),
            p_gain=float(self.p_gain),
            d_gain=float(self.d_gain),
            jitter=float(self.jitter),
            seed=int(self.seed),
        )

    @property
    def env_id(self) -> str:
        """The gymnasium-robotics id of the maze."""
        from envs.maze import maze_env_id

        return maze_env_id("point", self.maze)


def make_collect_env(cfg: PointMazeCollectConfig) -> Any:
    """The continuing, goal-redrawing point env of ``cfg`` (flat observations, no time limit in reach)."""
    from envs.maze import make_maze_env

    return make_maze_env(
        "point",
        cfg.maze,
        continuing_task=True,
        reset_target=True,
        max_episode_steps=cfg.transitions + 1,
    )


def collect_pointmaze_stream(
    cfg: PointMazeCollectConfig, *, progress: bool = False
) -> tuple[dict[str, np.ndarray], dict[str, Any], Any]:
    """Walk ``cfg.transitions`` steps; return (arrays, metadata, env).

    Arrays: ``observations``, ``goals`` and ``success`` (T + 1 rows: the goal in force and whether it was
    reached, per observation), ``actions`` and ``rewards`` (T rows).
    The env is returned open (its spaces and spec describe the data).
    """
    from tqdm.auto import tqdm

    from envs.maze import MazeGrid, PointWaypointController

    cfg = cfg.validated()
    env = make_collect_env(cfg)
    grid = MazeGrid.from_env(env)
    controller = PointWaypointController(
        grid, p_gain=cfg.p_gain, d_gain=cfg.d_gain, noise_std=cfg.noise_std, jitter=cfg.jitter, seed=cfg.seed
    )
    n = cfg.transitions
    obs_rows = np.empty((n + 1, 4), dtype=np.float32)
    goals = np.empty((n + 1, 2), dtype=np.float64)
    actions = np.empty((n, 2), dtype=np.float32)
    rewards = np.empty(n, dtype=np.float32)
    success = np.empty(n + 1, dtype=bool)
    base = env.unwrapped
    start = time.perf_counter()
    obs, info = env.reset(seed=cfg.seed)
    obs_rows[0], goals[0], success[0] = obs, info["goal"], info["success"]
    update = max(1, n // 200)
    bar = tqdm(total=n, desc=f"collect {cfg.env_id}", unit="step", disable=not progress, mininterval=1.0)
    try:
        for t in range(n):
            action = controller(obs, base.goal)
            obs, reward, terminated, truncated, info = env.step(action)
            if terminated or truncated:  # cannot happen: continuing task, time limit beyond reach
                raise RuntimeError(f"the continuing env ended at step {t} (terminated={terminated})")
            obs_rows[t + 1], goals[t + 1], success[t + 1] = obs, info["goal"], info["success"]
            actions[t], rewards[t] = action, reward
            if (t + 1) % update == 0:
                bar.update(update)
        bar.update(n - bar.n)
    finally:
        bar.close()
    seconds = time.perf_counter() - start
    planner = controller.planner
    step_len = np.linalg.norm(np.diff(obs_rows[:, :2].astype(np.float64), axis=0), axis=1)
    metadata = {
        "collector": "pointmaze-collect",
        "env_id": cfg.env_id,
        "body": "point",
        "policy": POLICY_NAME,
        **asdict(cfg),
        "reset_seed": cfg.seed,
        "num_transitions": n,
        "num_episodes": -(-n // cfg.episode_steps),
        "goals_reached": int(rewards.sum()),
        "goals_set": int(controller.goals_set),
        "replans": int(planner.replans if planner is not None else 0),
        "mean_speed": float(step_len.mean()),
        "cells_visited": int(np.count_nonzero(grid.visit_counts(obs_rows[:, :2]))),
        "cells_free": len(grid.free_cells),
        "seconds": round(seconds, 2),
        "steps_per_second": round(n / seconds, 1),
        "reward": "sparse: 1 on the step reaching the current goal (within 0.45), else 0",
        "episodes": "one walk cut every episode_steps steps (truncations); no reset between episodes",
        "maze_grid": grid.to_dict(),
    }
    arrays = {
        "observations": obs_rows,
        "goals": goals,
        "actions": actions,
        "rewards": rewards,
        "success": success,
    }
    return arrays, metadata, env


def split_episodes(arrays: dict[str, np.ndarray], episode_steps: int) -> list[dict[str, Any]]:
    """Cut the walk into Minari-layout episodes of ``episode_steps`` steps (views; the last may be shorter).

    Episode k has observations ``[k L, (k + 1) L]`` (T + 1 rows, sharing its last row with the next episode's
    first), its T steps, truncation on its last step, and ``infos`` with the goal and success per observation.
    """
    n = len(arrays["actions"])
    episodes = []
    for start in range(0, n, episode_steps):
        stop = min(start + episode_steps, n)
        steps = stop - start
        trunc = np.zeros(steps, dtype=bool)
        trunc[-1] = True
        episodes.append(
            {
                "observations": arrays["observations"][start : stop + 1],
                "actions": arrays["actions"][start:stop],
                "rewards": arrays["rewards"][start:stop],
                "terminations": np.zeros(steps, dtype=bool),
                "truncations": trunc,
                "infos": {
                    "goal": arrays["goals"][start : stop + 1],
                    "success": arrays["success"][start : stop + 1],
                },
            }
        )
    return episodes


def write_pointmaze(
    arrays: dict[str, np.ndarray],
    metadata: dict[str, Any],
    env: Any,
    out: str | os.PathLike,
    fmt: str = "minari",
    *,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Write a walk from :func:`collect_pointmaze_stream` to ``out`` (npz file or Minari dataset id); return a
    summary (the metadata, where it went, and how long the write took)."""

    path = check_output(out, fmt, overwrite)  # validates fmt (npz or minari) and the target
    fmt = str(fmt).lower()
    episodes = split_episodes(arrays, int(metadata["episode_steps"]))
    start = time.perf_counter()
    info = {
        "algorithm_name": f"pointmaze-{POLICY_NAME}",
        "description": f"{metadata['num_transitions']} transitions of a noisy waypoint PD controller walking "
        f"to random goals in {metadata['env_id']} without resets (noise std {metadata['noise_std']}, "
        f"seed {metadata['seed']})",
    }
    write_episodes(out, path, fmt, episodes, env, env.action_space, metadata, info)
    return {
        "out": str(path),
        "format": fmt,
        **metadata,
        "write_seconds": round(time.perf_counter() - start, 2),
    }


def collect_pointmaze(
    cfg: PointMazeCollectConfig,
    out: str | os.PathLike,
    fmt: str = "minari",
    *,
    overwrite: bool = False,
    progress: bool = False,
) -> dict[str, Any]:
    """Collect ``cfg`` and write it to ``out`` (npz file or Minari dataset id); return a summary."""
    cfg = cfg.validated()
    check_output(out, fmt, overwrite)  # fail before the walk, not after it
    arrays, metadata, env = collect_pointmaze_stream(cfg, progress=progress)
    try:
        return write_pointmaze(arrays, metadata, env, out, fmt, overwrite=overwrite)
    finally:
        env.close()


__all__ = [
    "POLICY_NAME",
    "PointMazeCollectConfig",
    "collect_pointmaze",
    "collect_pointmaze_stream",
    "make_collect_env",
    "split_episodes",
    "write_pointmaze",
]
