"""AntMaze datasets made here: the trained ant controller driven through the planner's waypoints, with noise.

D4RL's antmaze recipe on gymnasium-robotics' ``AntMaze_{maze}-v5`` (29-d flat observation, x, y first):

- ``play``: each episode starts at D4RL's hand-picked start cell and is commanded to one of its hand-picked
  goal cells (:data:`PLAY_TASKS`); on arrival the ant is sent to another of those cells (start included).
- ``diverse``: random start cell, random goal cells (a new one on each arrival).

Each step the direction is the unit vector from the ant's (x, y) to :class:`envs.maze.WaypointPlanner`'s
next waypoint; Gaussian noise (``noise`` std) is added to the controller's action, which is then clipped
to the action box. Episodes last ``episode_steps`` (D4RL: 1000) and end early, truncated, if the ant
flips (torso upside down: it cannot get up again). Rewards are the env's sparse goal reward for the
maze's fixed evaluation goal (:data:`EVAL_GOAL_CELLS`, as D4RL's files are labelled for one task);
there are no terminations. Episode ``i`` is reset with seed ``seed + i``; tasks and noise come from
one RNG seeded with ``seed``.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from envs.maze.ant_direction import torso_up_z
from sb3_icvf.collect.ant_controller import DEFAULT_CONTROLLER_PATH, AntController
from sb3_icvf.collect.sweep import _choose, check_output, write_episodes
from sb3_icvf.data import OfflineDataset

DATASET_KINDS: tuple[str, ...] = ("play", "diverse")
#: The hand-picked goal cells of D4RL's "play" datasets, (row, col): the ``g`` cells of the maps its
#: generation script used (``U_MAZE``, ``BIG_MAZE``, ``HARDEST_MAZE`` of ``d4rl/locomotion/maze_env.py``),
#: whose walls are gymnasium-robotics' ``U_MAZE``, ``MEDIUM_MAZE`` and ``LARGE_MAZE`` cell for cell.
PLAY_GOAL_CELLS: dict[str, tuple[tuple[int, int], ...]] = {
    "UMaze": ((3, 1),),
    "Medium": ((2, 6), (5, 1), (6, 5)),
    "Large": ((1, 6), (3, 5), (3, 10), (5, 2), (7, 4), (7, 6), (7, 9)),
}
#: D4RL's play start: the ``r`` cell (1, 1) of the same maps (its play data was collected without
#: ``--multi_start``, so every episode starts there).
PLAY_START_CELL: tuple[int, int] = (1, 1)
#: (start cell, goal cell) pairs of the "play" datasets: D4RL's start to each of its hand-picked goals. On
#: arrival the ant is sent on to another hand-picked goal, so an episode tours them (D4RL's ant idled at
#: its goal instead, which adds nothing a value function can learn from).
PLAY_TASKS: dict[str, tuple[tuple[tuple[int, int], tuple[int, int]], ...]] = {
    maze: tuple((PLAY_START_CELL, goal) for goal in goals) for maze, goals in PLAY_GOAL_CELLS.items()
}
#: How close (world units) the ant must come to a cell-centre waypoint before the planner moves on: a quarter
#: of the ant's 4-unit cell, so a slightly drifting ant does not circle a waypoint (the planner's default is
#: a tenth of a cell).
WAYPOINT_RADIUS = 1.0
#: The evaluation goal each dataset's rewards are computed for (the goal cells of D4RL's antmaze tasks,
#: as Minari's regeneration of them places them in gymnasium-robotics' maps).
EVAL_GOAL_CELLS: dict[str, tuple[int, int]] = {"UMaze": (3, 3), "Medium": (6, 6), "Large": (7, 9)}


@dataclass(frozen=True)
class AntMazeCollectConfig:
    """What to collect: maze, dataset kind, size, noise, seed and the controller file (None: the shipped one)."""

    maze: str = "Medium"
    kind: str = "diverse"
    transitions: int = 1_000_000
    episode_steps: int = 1000
    noise: float = 0.2
    seed: int = 0
    controller: str | None = None
    goal_radius: float = 0.45
    smoothing: float = 0.0

    def validated(self) -> AntMazeCollectConfig:
        """A copy with canonical names; ValueError naming the bad field otherwise."""
        from envs.maze import canonical_maze

        maze = canonical_maze(self.maze)
        if maze not in PLAY_TASKS:
            raise ValueError(f"no AntMaze datasets for maze {maze!r}; valid: {', '.join(PLAY_TASKS)}")
        kind = _choose(self.kind, DATASET_KINDS, "dataset kind")
        for name in ("transitions", "episode_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value <= 0:
                raise ValueError(f"{name} must be a positive int, got {value!r}")
        if not (np.isfinite(self.noise) and self.noise >= 0):
            raise ValueError(f"noise must be a finite number >= 0 (action noise std), got {self.noise!r}")
        if not (np.isfinite(self.goal_radius) and self.goal_radius > 0):
            raise ValueError(f"goal_radius must be a positive number, got {self.goal_radius!r}")
        if not (np.isfinite(self.smoothing) and 0 <= self.smoothing < 1):
            raise ValueError(f"smoothing must be in [0, 1), got {self.smoothing!r}")
        return AntMazeCollectConfig(
            maze,
            kind,
            int(self.transitions),
            int(self.episode_steps),
            float(self.noise),
            int(self.seed),
            self.controller,
            float(self.goal_radius),
            float(self.smoothing),
        )

    @property
    def env_id(self) -> str:
        """The gymnasium-robotics id the data comes from."""
        from envs.maze import maze_env_id

        return maze_env_id("ant", self.maze)


def make_antmaze_env(maze: str, **kwargs: Any) -> Any:
    """``AntMaze_{maze}-v5`` with the flat 29-d observation, never ending at the goal (continuing task)."""
    from envs.maze import make_maze_env

    return make_maze_env("ant", maze, continuing_task=True, **kwargs)


def ant_is_healthy(env: Any) -> bool:
    """Whether the ant of an AntMaze env is not upside down (its torso's up axis points up) and its state
    is finite. Ant-v5's height range is not used: a hop above it is no fall, and an ant on its back rests
    inside it."""
    ant = env.unwrapped.ant_env
    qpos = ant.data.qpos
    return bool(np.isfinite(qpos).all() and np.isfinite(ant.data.qvel).all()) and torso_up_z(qpos[3:7]) > 0.0


def drive(
    env: Any,
    controller: AntController,
    planner: Any,
    obs: np.ndarray,
    steps: int,
    *,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
    on_goal: Callable[[np.ndarray], bool] | None = None,
    goal_radius: float = 0.45,
    record: bool = True,
    smoothing: float = 0.0,
) -> dict[str, Any]:
    """Run up to ``steps`` steps steering to ``planner``'s waypoints; stop when the ant flips or ``on_goal``
    (called with the position on arrival within ``goal_radius`` of ``planner.goal_xy``) returns False.

    ``smoothing`` in [0, 1) low-passes the commanded direction: each step keeps that fraction of the last
    one and adds the rest of the unit vector to the waypoint, so a new waypoint turns the ant over a few
    steps instead of at once (sharp commanded turns are where a walking ant tips over).

    Returns the observations (T + 1), actions, rewards (T), ``goals_reached``, ``flipped``, ``truncated``
    (the env's time limit) and ``steps`` (T). The planner's goal may be changed by ``on_goal``.
    """
    if not (np.isfinite(smoothing) and 0.0 <= smoothing < 1.0):
        raise ValueError(
            f"smoothing must be in [0, 1) (the share of the last direction kept), got {smoothing!r}"
        )
    rng = rng if rng is not None else np.random.default_rng(0)
    low, high = env.action_space.low, env.action_space.high
    observations, actions, rewards = [obs], [], []
    waypoint = np.asarray(obs[:2], dtype=np.float64)
    direction: np.ndarray | None = None
    reached, flipped, truncated, t = 0, False, False, 0
    while t < steps:
        xy = np.asarray(obs[:2], dtype=np.float64)
        with contextlib.suppress(ValueError):  # pressed into a wall's cell by contact: keep the last waypoint
            waypoint = planner.next_waypoint(xy)
        to_waypoint = waypoint - xy
        norm = float(np.hypot(*to_waypoint))
        target = to_waypoint / norm if norm > 1e-8 else np.zeros(2)
        direction = target if direction is None else smoothing * direction + (1.0 - smoothing) * target
        action = controller.act(obs, direction)
        if noise > 0:
            action = action + noise * rng.standard_normal(action.shape)
        action = np.clip(action, low, high).astype(np.float32)
        obs, reward, _, truncated, _ = env.step(action)
        t += 1
        if record:
            observations.append(obs)
            actions.append(action)
            rewards.append(reward)
        if not ant_is_healthy(env):
            flipped = True
            break
        if np.hypot(*(np.asarray(obs[:2], dtype=np.float64) - planner.goal_xy)) <= goal_radius:
            reached += 1
            if on_goal is None or not on_goal(np.asarray(obs[:2], dtype=np.float64)):
                break
        if truncated:
            break
    return {
        "observations": observations,
        "actions": actions,
        "rewards": rewards,
        "goals_reached": reached,
        "flipped": flipped,
        "truncated": bool(truncated),
        "steps": t,
        "last_obs": obs,
    }


def _cell_xy(grid: Any, cell: Any) -> np.ndarray:
    return grid.cell_to_xy(np.asarray(cell, dtype=np.int64))


def far_goal_cell(grid: Any, start_cell: Any, rng: np.random.Generator) -> tuple[int, int]:
    """A random free cell at least half the largest BFS distance from ``start_cell`` (at least one cell) away."""
    dist = grid.distances_from(start_cell)
    far = np.argwhere(dist >= max(1, int(np.ceil(dist.max() / 2))))
    if len(far) == 0:
        raise ValueError(f"no free cell can be reached from {tuple(start_cell)}")
    r, c = far[rng.integers(len(far))]
    return int(r), int(c)


def evaluate_goal_reaching(
    controller: AntController,
    maze: str,
    episodes: int,
    *,
    seed: int = 0,
    budget: int | None = None,
    noise: float = 0.0,
    smoothing: float = 0.0,
) -> dict[str, Any]:
    """Fraction of planner goals the controller reaches in ``maze`` within ``budget`` steps (default: the env's
    time limit, 700 for UMaze, 1000 for Medium and Large, as D4RL evaluates).

    Episode ``i`` (reset seed ``seed + i``) starts in a random free cell; its goal is a random free cell far
    from it (:func:`far_goal_cell`), placed by the env with its own position noise. Success: within
    ``envs.maze.GOAL_RADIUS`` of the goal (the env's ``info["success"]`` radius).
    """
    from envs.maze import GOAL_RADIUS, MazeGrid, WaypointPlanner

    if isinstance(episodes, bool) or int(episodes) != episodes or episodes <= 0:
        raise ValueError(f"episodes must be a positive int, got {episodes!r}")
    env = make_antmaze_env(maze, **({"max_episode_steps": int(budget)} if budget is not None else {}))
    try:
        grid = MazeGrid.from_env(env)
        limit = int(env.spec.max_episode_steps)
        rng = np.random.default_rng(seed)
        free = grid.free_cell_list()
        successes, flips, steps_to_goal, path_cells = 0, 0, [], []
        for i in range(int(episodes)):
            start = free[rng.integers(len(free))]
            goal = far_goal_cell(grid, start, rng)
            obs, info = env.reset(
                seed=seed + i, options={"reset_cell": np.array(start), "goal_cell": np.array(goal)}
            )
            planner = WaypointPlanner(grid, info["goal"], radius=WAYPOINT_RADIUS)
            out = drive(
                env,
                controller,
                planner,
                obs,
                limit,
                noise=noise,
                rng=rng,
                goal_radius=GOAL_RADIUS,
                record=False,
                smoothing=smoothing,
            )
            path_cells.append(len(grid.shortest_path(start, goal)) - 1)
            flips += int(out["flipped"])
            if out["goals_reached"]:
                successes += 1
                steps_to_goal.append(out["steps"])
    finally:
        env.close()
    return {
        "maze": maze,
        "episodes": int(episodes),
        "budget": limit,
        "goal_success": successes / episodes,
        "flipped": flips,
        "mean_path_cells": float(np.mean(path_cells)),
        "mean_steps_to_goal": float(np.mean(steps_to_goal)) if steps_to_goal else None,
    }


def collect_antmaze_episodes(
    cfg: AntMazeCollectConfig, *, progress: bool = False, controller: AntController | None = None
) -> tuple[list[dict[str, Any]], dict[str, Any], Any]:
    """Roll out ``cfg.transitions`` transitions; return (episodes in Minari's layout, metadata, the env).

    Each episode maps ``observations`` (T + 1 rows, float32), ``actions``, ``rewards``, ``terminations``,
    ``truncations`` (T rows), its reset ``seed`` and ``options`` (start and evaluation-goal cells).
    """
    from tqdm.auto import tqdm

    from envs.maze import MazeGrid, WaypointPlanner

    cfg = cfg.validated()
    if controller is None:
        controller = AntController.load(cfg.controller or DEFAULT_CONTROLLER_PATH)
    env = make_antmaze_env(cfg.maze, max_episode_steps=cfg.episode_steps)
    grid = MazeGrid.from_env(env)
    rng = np.random.default_rng(cfg.seed)
    free = grid.free_cell_list()
    play_goals = sorted({g for _, g in PLAY_TASKS[cfg.maze]} | {s for s, _ in PLAY_TASKS[cfg.maze]})
    eval_goal = EVAL_GOAL_CELLS[cfg.maze]

    def next_goal(current_xy: np.ndarray) -> np.ndarray:
        here = tuple(int(v) for v in grid.xy_to_cell(current_xy))
        pool = [c for c in (play_goals if cfg.kind == "play" else free) if c != here]
        return _cell_xy(grid, pool[rng.integers(len(pool))])

    episodes: list[dict[str, Any]] = []
    total, reached, flips = 0, 0, 0
    bar = tqdm(
        total=cfg.transitions, desc=f"collect {cfg.env_id} {cfg.kind}", unit="step", disable=not progress
    )
    t0 = time.perf_counter()
    try:
        while total < cfg.transitions:
            if cfg.kind == "play":
                start, goal = PLAY_TASKS[cfg.maze][rng.integers(len(PLAY_TASKS[cfg.maze]))]
            else:
                i, j = rng.choice(len(free), size=2, replace=False)
                start, goal = free[i], free[j]
            ep_seed = cfg.seed + len(episodes)
            options = {"reset_cell": np.array(start), "goal_cell": np.array(eval_goal)}
            obs, _ = env.reset(seed=ep_seed, options=options)
            planner = WaypointPlanner(grid, _cell_xy(grid, goal), radius=WAYPOINT_RADIUS)

            def on_goal(xy: np.ndarray, planner: Any = planner) -> bool:
                planner.set_goal(next_goal(xy))
                return True

            steps = min(cfg.episode_steps, cfg.transitions - total)
            out = drive(
                env,
                controller,
                planner,
                obs,
                steps,
                noise=cfg.noise,
                rng=rng,
                on_goal=on_goal,
                goal_radius=cfg.goal_radius,
                smoothing=cfg.smoothing,
            )
            n = out["steps"]
            truncations = np.zeros(n, dtype=bool)
            truncations[-1] = True
            episodes.append(
                {
                    "observations": np.asarray(out["observations"], dtype=np.float32),
                    "actions": np.asarray(out["actions"], dtype=np.float32),
                    "rewards": np.asarray(out["rewards"], dtype=np.float32),
                    "terminations": np.zeros(n, dtype=bool),
                    "truncations": truncations,
                    "seed": ep_seed,
                    "options": {"reset_cell": list(start), "goal_cell": list(eval_goal)},
                }
            )
            total += n
            reached += out["goals_reached"]
            flips += int(out["flipped"])
            bar.update(n)
    finally:
        bar.close()
    metadata = {
        "collector": "antmaze-collect",
        "env_id": cfg.env_id,
        "body": "ant",
        "dataset_kind": cfg.kind,
        **asdict(cfg),
        "controller": str(cfg.controller or DEFAULT_CONTROLLER_PATH.name),
        "controller_info": controller.info,
        "eval_goal_cell": list(eval_goal),
        "play_tasks": [[list(s), list(g)] for s, g in PLAY_TASKS[cfg.maze]] if cfg.kind == "play" else None,
        "maze_grid": grid.to_dict(),
        "num_transitions": int(total),
        "num_episodes": len(episodes),
        "goals_reached": int(reached),
        "flipped_episodes": int(flips),
        "collect_seconds": time.perf_counter() - t0,
    }
    return episodes, metadata, env


def collect_antmaze(
    cfg: AntMazeCollectConfig,
    *,
    npz: str | os.PathLike | None = None,
    minari_id: str | None = None,
    overwrite: bool = False,
    progress: bool = False,
    controller: AntController | None = None,
) -> dict[str, Any]:
    """Collect ``cfg`` once and write it as an npz :class:`OfflineDataset` and/or a local Minari dataset.

    Both targets are checked before collecting (FileExistsError unless ``overwrite``); returns a summary.
    """
    from gymnasium import spaces

    if npz is None and minari_id is None:
        raise ValueError("give an npz path and/or a Minari dataset id to write")
    cfg = cfg.validated()
    npz_path = check_output(npz, "npz", overwrite) if npz is not None else None
    minari_path = check_output(minari_id, "minari", overwrite) if minari_id is not None else None
    episodes, metadata, env = collect_antmaze_episodes(cfg, progress=progress, controller=controller)
    try:
        if npz_path is not None:  # uncompressed: float observations hardly compress
            write_episodes(
                npz, npz_path, "npz", episodes, None, env.action_space, metadata, {}, compress=False
            )
        if minari_path is not None:
            obs_space = spaces.Box(-np.inf, np.inf, env.observation_space.shape, dtype=np.float32)
            info = {
                "algorithm_name": "ant-controller+waypoint-planner",
                "description": f"{metadata['num_transitions']} transitions of the ant controller driven "
                f"through waypoints ({cfg.kind}, action noise {cfg.noise}) in {cfg.env_id}; 29-d "
                "observations, x and y first",
            }
            spaces_pair = (obs_space, env.action_space)
            write_episodes(
                minari_id, minari_path, "minari", episodes, spaces_pair, env.action_space, metadata, info
            )
    finally:
        env.close()
    return {
        "npz": str(npz_path) if npz_path else None,
        "minari": str(minari_path) if minari_path else None,
        **metadata,
    }


def load_antmaze_npz(path: str | os.PathLike, **kw: Any) -> OfflineDataset:
    """Read a dataset written by :func:`collect_antmaze` and check it is a 29-d AntMaze dataset."""
    ds = OfflineDataset.from_npz(path, **kw)
    if ds.observation_space.shape != (29,):
        raise ValueError(f"{path} holds {ds.observation_space.shape} observations, not the ant's 29-d layout")
    return ds


def summary_row(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The fields of a collection summary worth printing in a table."""
    keys = ("env_id", "dataset_kind", "num_transitions", "num_episodes", "goals_reached", "flipped_episodes")
    return {k: summary[k] for k in keys} | {"out": summary.get("npz") or summary.get("minari")}


__all__ = [
    "DATASET_KINDS",
    "EVAL_GOAL_CELLS",
    "PLAY_TASKS",
    "WAYPOINT_RADIUS",
    "AntMazeCollectConfig",
    "ant_is_healthy",
    "collect_antmaze",
    "collect_antmaze_episodes",
    "drive",
    "evaluate_goal_reaching",
    "far_goal_cell",
    "load_antmaze_npz",
    "make_antmaze_env",
    "summary_row",
]
