"""Datasets and samplers for ICVF pre-training."""

from .goals import GoalBatch, GoalSampler
from .passive import PassiveDataset

__all__ = ["GoalBatch", "GoalSampler", "PassiveDataset"]
