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
    [("sb3_icvf/data", "envs"), ("envs", "sb3_icvf"),
     # the trainer's parts know no method: methods build on them, never the reverse
     ("sb3_icvf/pretrain", "sb3_icvf.icvf"), ("sb3_icvf/pretrain", "sb3_icvf.baselines"),
     ("sb3_icvf/pretrain", "sb3_icvf.methods"), ("sb3_icvf/pretrain", "sb3_icvf.experiments"),
     ("sb3_icvf/pretrain", "sb3_icvf.extractor"), ("sb3_icvf/pretrain", "sb3_icvf.algos")],
)
def test_no_upstream_imports(folder, banned):
    assert (ROOT / folder).is_dir()
    assert _offenders(folder, banned) == {}, f"modules under {folder}/ must not import {banned}"


def test_scanner_sees_lazy_imports(tmp_path):
    path = tmp_path / "m.py"
    path.write_text("import os\n\ndef f():\n    from envs.maze import MazeGrid\n    import envs\n")
    assert imported_modules(path) == {"os", "envs.maze", "envs"}


EXPERIMENTS_DIR = ROOT / "sb3_icvf" / "experiments"
#: the experiment packages and modules (what the framework must never import)
EXPERIMENT_PACKAGES = sorted(
    p.stem for p in EXPERIMENTS_DIR.iterdir()
    if p.name not in ("framework", "probes", "__init__.py", "common.py", "cache.py", "__pycache__")
    and (p.suffix == ".py" or (p / "__init__.py").is_file())
)
#: modules outside sb3_icvf/experiments that may import it: the command line (it runs them), and the zoo's
#: datasets, which reuse the offline sanity checks' scripted controllers
EXPERIMENT_USERS = {"sb3_icvf/cli.py": "sb3_icvf.experiments", "sb3_icvf/zoo/datasets.py": "sb3_icvf.experiments"}


def test_the_experiment_packages_are_found() -> None:
    assert {"embodiment_swap", "maze", "atari", "gridworld", "offline_sanity"} <= set(EXPERIMENT_PACKAGES)


@pytest.mark.parametrize("package", EXPERIMENT_PACKAGES)
def test_the_framework_imports_no_experiment(package: str) -> None:
    banned = f"sb3_icvf.experiments.{package}"
    assert _offenders("sb3_icvf/experiments/framework", banned) == {}, f"the framework must not import {banned}"


@pytest.mark.parametrize("package", [p for p in EXPERIMENT_PACKAGES if (EXPERIMENTS_DIR / p).is_dir()])
def test_experiment_packages_import_no_other_experiment(package: str) -> None:
    """An experiment package builds on the framework (and on the library below it), never on another one."""
    for other in EXPERIMENT_PACKAGES:
        if other != package:
            banned = f"sb3_icvf.experiments.{other}"
            assert _offenders(f"sb3_icvf/experiments/{package}", banned) == {}, f"{package} imports {banned}"


def test_the_library_below_experiments_imports_none() -> None:
    found = {}
    for path in sorted((ROOT / "sb3_icvf").rglob("*.py")):
        rel = str(path.relative_to(ROOT))
        if rel.startswith("sb3_icvf/experiments/"):
            continue
        bad = sorted(m for m in imported_modules(path) if m.startswith("sb3_icvf.experiments")
                     and not (rel in EXPERIMENT_USERS and (m + ".").startswith(EXPERIMENT_USERS[rel] + ".")))
        if bad:
            found[rel] = bad
    assert found == {}, "only the command line (and the zoo's controllers) may import sb3_icvf.experiments"
