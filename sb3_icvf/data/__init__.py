"""Datasets and samplers for ICVF pre-training."""

from .passive import PassiveDataset

__all__ = ["PassiveDataset"]
