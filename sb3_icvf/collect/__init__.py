"""Behaviour-data collection: the SweepToTop sweep API here, one submodule per env family.

``sb3_icvf.collect`` re-exports the SweepToTop collector (:mod:`sb3_icvf.collect.sweep`) and the shared
output helpers (:func:`check_output`, :func:`write_episodes`, :data:`FORMATS`) that the other collectors
use. The others are imported by name so that importing this package stays light:
:mod:`sb3_icvf.collect.maze` (PointMaze), :mod:`sb3_icvf.collect.antmaze` (AntMaze),
:mod:`sb3_icvf.collect.atari` (ALE RAM controllers), :mod:`sb3_icvf.collect.ant_controller`
(the shipped AntMaze locomotion controller) and :mod:`sb3_icvf.collect.maze_loaders` (the public
D4RL-Minari and OGBench maze datasets, checked against the maze geometry of :mod:`envs.maze`, which is
why they live here and not in :mod:`sb3_icvf.data`).
"""

from __future__ import annotations

from sb3_icvf.collect.sweep import (
    FORMATS,
    POLICIES,
    SweepCollectConfig,
    check_output,
    collect_sweep,
    collect_sweep_episodes,
    episodes_to_offline,
    make_policy,
    make_sweep_env,
    write_episodes,
)

__all__ = [
    "FORMATS",
    "POLICIES",
    "SweepCollectConfig",
    "check_output",
    "collect_sweep",
    "collect_sweep_episodes",
    "episodes_to_offline",
    "make_policy",
    "make_sweep_env",
    "write_episodes",
]
