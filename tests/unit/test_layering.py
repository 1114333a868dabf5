"""Data flows one way (env -> dataset -> pretrainer): checked on the source, without importing anything."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def imported_modules(path: Path) -> set[str]:
    """Every absolute module a file imports, at any depth (lazy imports inside functions included)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module is not None:
            names.add(node.module)
    return names


def _offenders(folder: str, banned: str) -> dict[str, list[str]]:
    """Files under ``folder`` (relative to the repository) importing ``banned`` or one of its submodules."""
    found: dict[str, list[str]] = {}
    for path in sorted((ROOT / folder).rglob("*.py")):
        bad = sorted(m for m in imported_modules(path) if m == banned or m.startswith(banned + "."))
        if bad:
            found[str(path.relative_to(ROOT))] = bad
    return found


@pytest.mark.parametrize(
    ("folder", "banned"),
    [("sb3_icvf/data", "envs"), ("envs", "sb3_icvf")],
)
def test_no_upstream_imports(folder, banned):
    assert (ROOT / folder).is_dir()
    assert _offenders(folder, banned) == {}, f"modules under {folder}/ must not import {banned}"


def test_scanner_sees_lazy_imports(tmp_path):
    path = tmp_path / "m.py"
    path.write_text("import os\n\ndef f():\n    from envs.maze import MazeGrid\n    import envs\n")
    assert imported_modules(path) == {"os", "envs.maze", "envs"}
