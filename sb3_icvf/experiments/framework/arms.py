"""Arm registries: each experiment's arms are named entries (a frozen dataclass spec each), checked when
registered, so comparison methods and variants join an experiment by name."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


class ArmRegistry(dict):
    """``name -> spec``; :meth:`register` adds an arm after ``check(name, spec)`` (a ValueError for a bad one)."""

    def __init__(self, arms: dict[str, Any], check: Callable[[str, Any], None]) -> None:
        super().__init__(arms)
        self.check = check

    def register(self, name: str, spec: Any) -> None:
        """Add an arm that configs can then name in ``arms``."""
        if name in self:
            raise ValueError(f"arm {name!r} is already registered")
        self.check(name, spec)
        self[name] = spec


__all__ = ["ArmRegistry"]
