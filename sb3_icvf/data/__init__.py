"""Datasets and samplers: passive frames for ICVF pre-training, actionful transitions for offline RL."""

from .goals import GoalBatch, GoalSampler
from .offline import OfflineDataset
from .passive import PassiveDataset

__all__ = ["GoalBatch", "GoalSampler", "OfflineDataset", "PassiveDataset"]
