"""Environments for sb3-icvf experiments; importing this package registers their Gymnasium ids."""

from envs import gridworld

__all__ = ["gridworld"]
