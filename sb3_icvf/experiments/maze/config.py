"""The maze experiment's config: the data collect makes, the pre-training length, IQL's data, settings and
evaluation, and the whole experiment (:class:`MazeConfig`), checked when it loads (a goal inside a wall is an
error then); with the geometry it checks (free start and goal cells)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from sb3_icvf.experiments.framework.config import PretrainConfig as _PretrainConfig
from sb3_icvf.experiments.framework.config import Sections, check_arm_settings, check_learner_keywords, choice
from sb3_icvf.experiments.maze.arms import ARMS, GOAL_CELLS, MODES, PLACEMENTS, START_CELL, TASKS, MazeTask


@dataclass
class DataConfig:
    """What collect makes per dataset: size, episode length, seed and extra collector settings."""

    transitions: int = 1_000_000
    episode_steps: int = 1000
    seed: int = 0
    collect: dict = field(default_factory=dict)  # AntMazeCollectConfig / PointMazeCollectConfig keys

    def __post_init__(self) -> None:
        if int(self.transitions) < 2 or int(self.episode_steps) <= 0:
            raise ValueError("data.transitions must be >= 2 and data.episode_steps positive")


@dataclass
class PretrainConfig(_PretrainConfig):
    """Pre-training settings; the paper's AntMaze length by default."""

    steps: int = 250_000


@dataclass
class DownstreamConfig:
    """IQL's data, settings and evaluation."""

    transitions: int = 250_000  #: labelled transitions IQL learns from (relabelled for the task's goal)
    steps: int = 1_000_000  #: IQL gradient steps per unit (``maze_steps`` and an arm's ``steps`` override it)
    #: gradient steps between evaluations (each saves the unit's model: a stopped unit resumes there)
    eval_interval: int = 100_000
    eval_episodes: int = 50  #: episodes from the start cell per evaluation; the score is their success rate
    eval_seed: int = 10_000_000  #: first episode seed of the evaluation (no dataset uses these seeds)
    #: evaluate the actor's mean action (True) or sample from it (False; differs only for IQL's Gaussian actor,
    #: ``policy_kwargs={"actor": "gaussian"}``, where an averaged gait can stand still and sampled ones move)
    eval_deterministic: bool = True
    goal_cells: dict = field(default_factory=dict)  # per maze, overriding GOAL_CELLS
    start_cell: list = field(default_factory=lambda: list(START_CELL))
    mode: str = "regularised"
    placement: str = "v_only"
    alpha: float = 100.0
    net_arch: list = field(default_factory=lambda: [256, 256])
    iql: dict = field(default_factory=lambda: {"expectile": 0.9, "temperature": 10.0})
    arm_settings: dict = field(default_factory=dict)  # per arm: mode / placement / alpha / steps
    #: per maze (UMaze, Medium, Large), overriding ``steps``: a larger maze needs more IQL steps for its value to
    #: reach the start, and one run should still cover every dataset (an arm's own ``steps`` wins over both)
    maze_steps: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        choice(self.mode, MODES, "mode")
        choice(self.placement, PLACEMENTS, "placement")
        check_arm_settings(self.arm_settings, ("mode", "placement", "alpha", "steps"),
                           {"mode": MODES, "placement": PLACEMENTS})
        if int(self.steps) <= 0 or int(self.eval_interval) <= 0 or int(self.eval_episodes) <= 0:
            raise ValueError("downstream.steps, eval_interval and eval_episodes must be positive")
        for maze, steps in self.maze_steps.items():
            choice(maze, list(GOAL_CELLS), "maze of downstream.maze_steps")
            if isinstance(steps, bool) or not isinstance(steps, int) or steps <= 0:
                raise ValueError(f"downstream.maze_steps[{maze!r}] must be a positive integer, got {steps!r}")
        if int(self.transitions) < 2:
            raise ValueError(f"downstream.transitions must be >= 2, got {self.transitions}")
        if not isinstance(self.eval_deterministic, bool):
            raise ValueError(f"downstream.eval_deterministic must be true or false, got {self.eval_deterministic!r}")
        import gymnasium as gym
        import numpy as np

        from sb3_icvf.algos import IQL

        check_learner_keywords("downstream.iql", IQL, self.iql, gym.spaces.Box(-1.0, 1.0, (1,), np.float32))


@dataclass
class MazeConfig(Sections):
    """The whole experiment; read from YAML with :meth:`from_yaml` (unknown keys are errors)."""

    SECTIONS = {"data": DataConfig, "pretrain": PretrainConfig, "downstream": DownstreamConfig}

    name: str = "antmaze"
    datasets: list = field(default_factory=lambda: ["antmaze-medium-diverse", "antmaze-large-diverse"])
    seeds: list = field(default_factory=lambda: [0, 1, 2])
    arms: list = field(default_factory=lambda: ["none", "icvf", "oracle"])
    data: DataConfig = field(default_factory=DataConfig)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)
    downstream: DownstreamConfig = field(default_factory=DownstreamConfig)
    cache_dir: str = "results/cache/maze"
    workers: int = 1
    code: dict = field(default_factory=dict)  # provenance recorded when a run starts (never part of a key)

    def __post_init__(self) -> None:
        for name in self.datasets:
            choice(name, list(TASKS), "dataset")
        for arm in self.arms:
            choice(arm, list(ARMS), "arm")
        if not self.seeds or not self.datasets or not self.arms:
            raise ValueError("seeds, datasets and arms must each name at least one entry")
        self.pretrain.check_methods({ARMS[a].method for a in self.arms if ARMS[a].representation is not None})
        for name in self.datasets:  # a goal or start inside a wall is an error now, not after collecting
            task = TASKS[name]
            goal_cell(self, task.maze)
            start_cell(self, task.maze)


def grid_of(task: MazeTask) -> Any:
    """The task's :class:`~envs.maze.MazeGrid` (the env's own map and cell size)."""
    from envs.maze import maze_grid

    return maze_grid(task.maze, task.body)


def _free_cell(maze: str, cell: Any, what: str) -> tuple[int, int]:
    from envs.maze import maze_map

    rows = maze_map(maze)
    r, c = (int(v) for v in cell)
    if not (0 <= r < len(rows) and 0 <= c < len(rows[0])):
        raise ValueError(f"{what} {[r, c]} lies outside the {maze} maze ({len(rows)} x {len(rows[0])} cells)")
    if rows[r][c] == 1:
        raise ValueError(f"{what} {[r, c]} lies inside a wall of the {maze} maze")
    return r, c


def goal_cell(cfg: MazeConfig, maze: str) -> tuple[int, int]:
    """The evaluation goal cell of ``maze`` (config override or :data:`GOAL_CELLS`), checked free."""
    return _free_cell(maze, cfg.downstream.goal_cells.get(maze, GOAL_CELLS[maze]), f"goal cell of {maze}")


def start_cell(cfg: MazeConfig, maze: str) -> tuple[int, int]:
    """The evaluation start cell, checked free."""
    return _free_cell(maze, cfg.downstream.start_cell, f"start cell of {maze}")


__all__ = [
    "DataConfig", "DownstreamConfig", "MazeConfig", "PretrainConfig", "goal_cell", "grid_of", "start_cell"
]
