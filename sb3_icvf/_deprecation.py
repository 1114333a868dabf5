"""One way to keep old public names working: a module ``__getattr__`` that warns with the new spelling."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any


def deprecated_names(module: str, old: dict[str, tuple[Any, str]]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``module``: each old name returns its object with a ``DeprecationWarning``
    naming its new spelling (``old[name] = (object, new spelling)``); any other name is an AttributeError."""

    def __getattr__(name: str) -> Any:
        if name in old:
            value, new = old[name]
            warnings.warn(f"{module}.{name} is deprecated; use {new}", DeprecationWarning, stacklevel=2)
            return value
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__


__all__ = ["deprecated_names"]
