"""Implicit Q-Learning, offline, in SB3's algorithm layout."""

from sb3_icvf.algos.iql.iql import IQL
from sb3_icvf.algos.iql.policies import CnnPolicy, IQLPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["IQL", "CnnPolicy", "IQLPolicy", "MlpPolicy", "MultiInputPolicy"]
