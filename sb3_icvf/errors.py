"""Errors shared across the project (no dependencies, so every layer may raise them)."""

from __future__ import annotations

import os
from pathlib import Path

#: Longest detail (the underlying reader's message) kept in a :class:`CorruptFileError` message.
_DETAIL_CHARS = 200


def _one_line(text: str) -> str:
    """The first non-empty line of ``text``, clipped: readers' messages can span many lines."""
    line = next((s.strip() for s in str(text).splitlines() if s.strip()), "")
    return line if len(line) <= _DETAIL_CHARS else line[: _DETAIL_CHARS - 3] + "..."


class CorruptFileError(ValueError):
    """A file that exists but cannot be read (truncated, corrupt or of another format); names the file.

    A ValueError, so code and the command line that handle bad input already handle it; ``path`` is the
    file, ``what`` the kind of file expected and ``detail`` the underlying reader's complaint.
    """

    def __init__(self, path: str | os.PathLike, what: str = "file", detail: object = None) -> None:
        self.path, self.what = Path(path), what
        self.detail = None if detail is None else _one_line(str(detail))
        message = f"{what} {self.path} is truncated or corrupt"
        super().__init__(message + (f" ({self.detail})" if self.detail else ""))

    def __reduce__(self) -> tuple[type, tuple[Path, str, str | None]]:
        """Pickle by the constructor's arguments (the default would pass the message as the path)."""
        return type(self), (self.path, self.what, self.detail)

    @classmethod
    def from_exception(cls, path: str | os.PathLike, what: str, exc: BaseException) -> CorruptFileError:
        """The error for a reader's exception ``exc``, its type and message kept as the detail."""
        return cls(path, what, f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__)


__all__ = ["CorruptFileError"]
