"""Environments for sb3-icvf experiments; importing this package registers their Gymnasium ids."""

from envs import gridworld, sweep

__all__ = ["gridworld", "sweep"]
