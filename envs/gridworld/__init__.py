"""Rooms-and-doors gridworld with passive data collection and exact ICVFs; registers Gymnasium ids."""

from __future__ import annotations

import gymnasium

from envs.gridworld.data import collect_passive, one_hot
from envs.gridworld.env import RoomsGridEnv
from envs.gridworld.exact import goal_values, hitting_icvf, optimal_policy_matrices, successor_icvf
from envs.gridworld.layout import ACTION_DELTAS, FOUR_ROOMS, N_ACTIONS, GridLayout

ENV_IDS = {
    "Gridworld-FourRooms-OneHot-v0": "onehot",
    "Gridworld-FourRooms-RowCol-v0": "rowcol",
}

for _env_id, _obs_type in ENV_IDS.items():
    if _env_id not in gymnasium.registry:
        gymnasium.register(
            id=_env_id,
            entry_point="envs.gridworld.env:RoomsGridEnv",
            max_episode_steps=200,
            kwargs={"obs_type": _obs_type},
        )

__all__ = [
    "ACTION_DELTAS",
    "ENV_IDS",
    "FOUR_ROOMS",
    "N_ACTIONS",
    "GridLayout",
    "RoomsGridEnv",
    "collect_passive",
    "goal_values",
    "hitting_icvf",
    "one_hot",
    "optimal_policy_matrices",
    "successor_icvf",
]
