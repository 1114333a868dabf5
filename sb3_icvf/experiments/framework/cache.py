"""Cache keys from what a stage computes, not from the bytes of the code that computes it.

A cached file (a dataset, a checkpoint, a finished unit) is named by :func:`cache_key`: a hash of its stage,
that stage's ``CACHE_VERSION`` (an integer each experiment bumps on purpose when the stage's computation
changes) and its resolved settings with default values dropped (:func:`meaningful`), so a new option that
keeps its default keeps every old key, and an edited comment changes none. The code that made a file is
recorded beside it (:func:`provenance`: the git commit and a hash of the package sources) and compared on
reuse: a file made by other code is reused with one line saying so (:func:`note_reuse`), never recomputed
silently nor silently trusted.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sb3_icvf.data.io import write_json

#: the packages whose sources a provenance record hashes
PROVENANCE_PACKAGES = ("sb3_icvf", "envs")


def config_key(obj: Any) -> str:
    """A short stable hash of a JSON-able object (cache file names)."""
    return hashlib.sha1(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:12]


def _field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


#: dataclass fields that document and never compute (left out of every key)
NOT_MEANING = ("description",)


def meaningful(value: Any, **replace: Any) -> Any:
    """``value`` as a JSON-able tree with every dataclass field at its default dropped (recursively).

    ``replace`` sets top-level entries after dropping (e.g. an arm's resolved settings); they are always kept.
    A field added later with a default therefore leaves the keys of everything cached before it unchanged.
    Fields named in ``NOT_MEANING`` (descriptions) are left out.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {}
        for f in dataclasses.fields(value):
            v = getattr(value, f.name)
            if f.name in replace or f.name in NOT_MEANING or v == _field_default(f):
                continue
            out[f.name] = meaningful(v)
        out.update(replace)
        return out
    if replace:
        raise TypeError(f"replace= needs a dataclass, got {type(value).__name__}")
    if isinstance(value, dict):
        return {str(k): meaningful(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [meaningful(v) for v in value]
    return value


def cache_key(stage: str, version: int, spec: Any) -> str:
    """The key of one cached result of ``stage`` at ``version`` computed from ``spec`` (see the module doc)."""
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise ValueError(f"CACHE_VERSION of stage {stage!r} must be a positive int, got {version!r}")
    return config_key({"stage": stage, "version": version, "spec": meaningful(spec)})


def code_version(*modules: str) -> str:
    """A hash of the source files of ``modules`` (packages hash every .py file under them): provenance only."""
    import importlib

    digest = hashlib.sha1()
    for name in modules:
        mod = importlib.import_module(name)
        path = Path(mod.__file__)  # type: ignore[arg-type]
        files = sorted(path.parent.rglob("*.py")) if path.name == "__init__.py" else [path]
        for f in files:
            digest.update(f.read_bytes())
    return digest.hexdigest()[:12]


@functools.cache
def _git_commit() -> str | None:
    root = Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return (out.stdout.strip() or None) if out.returncode == 0 else None


@functools.cache
def provenance() -> dict[str, str | None]:
    """What code this process runs: the git commit (None outside a checkout) and the sources' hash."""
    return {"commit": _git_commit(), "code": code_version(*PROVENANCE_PACKAGES)}


def provenance_path(path: str | Path) -> Path:
    """The provenance record beside a cached file."""
    path = Path(path)
    return path.with_name(path.name + ".provenance.json")


def record_provenance(path: str | Path, **extra: Any) -> None:
    """Write this process's :func:`provenance` (and ``extra``) beside the cached file ``path``, atomically."""
    write_json(provenance_path(path), {**provenance(), **extra})


_noted: set[str] = set()


def note_reuse(what: str | Path, recorded: dict[str, Any] | None, log: Callable[[str], None] = print) -> bool:
    """One line (once per file and process) when a cached result about to be reused was made by other code.

    ``recorded`` is its provenance record (None: made before records were kept). Returns True when the line
    was written. The result is still reused: its key says its settings and stage version match.
    """
    current = provenance()
    if recorded is not None and recorded.get("code") == current["code"]:
        return False
    name = str(what)
    if name in _noted:
        return False
    _noted.add(name)
    made = ("before provenance was recorded" if recorded is None
            else f"by other code (commit {recorded.get('commit')}, sources {recorded.get('code')})")
    log(f"note: reusing {Path(name).name}, made {made}; now commit {current['commit']}, sources "
        f"{current['code']}. Its key matches; bump the stage's CACHE_VERSION if the change alters results.")
    return True


def reuse_file(path: str | Path, log: Callable[[str], None] = print) -> bool:
    """True when the cached file ``path`` exists (noting reuse across code versions, see :func:`note_reuse`);
    False, with its folder made ready for the caller's write, when it does not."""
    path = Path(path)
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        return False
    record = provenance_path(path)
    note_reuse(path, json.loads(record.read_text()) if record.is_file() else None, log)
    return True


def stale_unit_line(path: Path, found: dict[str, Any], key: str) -> str:
    """The line that says why a finished unit's file is not reused (another key: other settings or version)."""
    return (f"note: {path.name} was made under key {found.get('key')} (other settings, or an older cache "
            f"version); this run's key is {key}: recomputing it")


__all__ = ["cache_key", "code_version", "config_key", "meaningful", "note_reuse", "provenance",
           "provenance_path", "record_provenance", "reuse_file", "stale_unit_line"]
