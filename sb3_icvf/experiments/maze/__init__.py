"""The maze experiment (the paper's Table 3 on AntMaze, and its cheap PointMaze sibling): pre-train on
1M observation-only maze frames, then learn to reach one goal with IQL from a subsample of episodes.

Stages, each cached by the config that makes it and the code version (an interrupted run resumes):

1. **collect**: per dataset, ``data.transitions`` transitions made here (AntMaze: the shipped ant
   controller through the planner's waypoints, ``play`` or ``diverse``; PointMaze: the noisy waypoint
   PD controller), written once as an npz;
2. **pretrain**: per dataset, representation arm and seed, an ICVF on the whole dataset with actions
   and rewards stripped (separate 2 x 256 MLPs for phi, psi and T: the release's state config);
3. **downstream**: per dataset, arm and seed, IQL on whole episodes summing to ``downstream.transitions``
   (the ``oracle``: every transition), rewards relabelled for the evaluation goal (D4RL's goal cell,
   gymnasium-robotics' success radius) in the ``r - 1`` convention with a termination on arrival; the
   representation copied into the first layers of V(s) (``placement: v_only``; Q and actor untouched)
   and finetuned with the ICVF loss as a regulariser (``mode: regularised``, the paper's alpha 100);
   success rate over ``eval_episodes`` episodes from D4RL's start cell, every ``eval_interval`` steps;
4. **report**: metrics CSV, a table laid out like the paper's Table 3 (arms x datasets, mean +- std
   over seeds), learning curves and ``summary.json`` (``{task}/{arm}/mean|std|n_seeds``).

Arms are registry entries (:data:`ARMS`, :func:`register_arm`): comparison methods join by name.

The package reads top to bottom: :mod:`.arms`, :mod:`.config`, :mod:`.stages`, :mod:`.probes` (the
representation probes and the actor diagnosis), :mod:`.report`.
"""

from __future__ import annotations

from sb3_icvf.experiments.framework.units import freeze_code
from sb3_icvf.experiments.maze.arms import (
    ARMS,
    EPISODE_STEPS,
    GOAL_CELLS,
    MODES,
    PLACEMENTS,
    START_CELL,
    TASKS,
    ArmSpec,
    MazeTask,
    arm_setting,
    register_arm,
)
from sb3_icvf.experiments.maze.config import (
    DataConfig,
    DownstreamConfig,
    MazeConfig,
    PretrainConfig,
    goal_cell,
    grid_of,
    start_cell,
)
from sb3_icvf.experiments.maze.probes import (
    DECODE_GROUPS,
    actor_probe,
    decode_probe,
    plot_vzz_heatmaps,
    run_maze_probes,
    value_probe,
)
from sb3_icvf.experiments.maze.report import finished_units, iql_steps, run_maze, summarise
from sb3_icvf.experiments.maze.stages import (
    CACHE_VERSION,
    check_layout,
    collect_one,
    collect_spec,
    data_path,
    downstream_one,
    evaluate,
    goal_cells_away,
    goal_xy,
    icvf_overrides,
    labelled_data,
    load_dataset,
    make_eval_env,
    policy_kwargs_for,
    pretrain_one,
    pretrain_path,
    relabel_for_goal,
    unit_key,
    unit_path,
)

__all__ = [
    "ARMS", "CACHE_VERSION", "DECODE_GROUPS", "EPISODE_STEPS", "GOAL_CELLS", "MODES", "PLACEMENTS", "START_CELL",
    "TASKS", "ArmSpec", "DataConfig", "DownstreamConfig", "MazeConfig", "MazeTask", "PretrainConfig", "actor_probe",
    "arm_setting", "check_layout", "collect_one", "collect_spec", "data_path", "decode_probe", "downstream_one",
    "evaluate", "finished_units", "freeze_code", "goal_cell", "goal_cells_away", "goal_xy", "grid_of",
    "icvf_overrides", "iql_steps", "labelled_data", "load_dataset", "make_eval_env", "plot_vzz_heatmaps",
    "policy_kwargs_for", "pretrain_one", "pretrain_path", "register_arm", "relabel_for_goal", "run_maze",
    "run_maze_probes", "start_cell", "summarise", "unit_key", "unit_path", "value_probe",
]
