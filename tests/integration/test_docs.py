"""The documentation: generated pages current, the Sphinx build clean under -W -n, the API reference complete.

The build is offline (no intersphinx) and takes under a minute on one thread.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("make_pages", ROOT / "docs" / "make_pages.py")
make_pages = importlib.util.module_from_spec(_spec)
sys.modules["make_pages"] = make_pages  # (its dataclasses look their module up there)
_spec.loader.exec_module(make_pages)

pytest.importorskip("sphinx")
pytest.importorskip("myst_parser")


def test_generated_pages_are_current() -> None:
    result = subprocess.run([sys.executable, str(ROOT / "docs" / "make_pages.py"), "--check"], cwd=ROOT,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_result_folder_is_cited_by_a_page() -> None:
    pages = {name: (ROOT / "docs" / "experiments" / f"{name}.md").read_text() for name in make_pages.PAGES}
    for folder in sorted(p.name for p in (ROOT / "docs" / "results").iterdir() if p.is_dir()):
        citing = [name for name, text in pages.items() if f"results/{folder}/" in text]
        assert citing, f"docs/results/{folder}/ is cited by no page"


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("html")
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    result = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-n", "--keep-going", "-q", "-b", "html",
                             str(ROOT / "docs"), str(out)], cwd=ROOT, env=env, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, result.stderr[-6000:]
    return out


def test_docs_build_without_warnings(built: Path) -> None:
    assert (built / "index.html").is_file()
    for page in ("guide/data", "algos/iql", "methods/icvf", "experiments/embodiment_swap", "api/index", "changelog",
                 "architecture", "scaling"):
        assert (built / f"{page}.html").is_file(), page


def test_every_public_class_and_function_has_a_documented_entry(built: Path) -> None:
    from sphinx.util.inventory import InventoryFile

    with open(built / "objects.inv", "rb") as f:
        inventory = InventoryFile.load(f, "", os.path.join)
    data = getattr(inventory, "data", inventory)  # Sphinx 9 returns the mapping itself
    documented = {name for kind, entries in data.items() if kind.startswith("py:") for name in entries}
    modules = ["sb3_icvf"] + [m for spec in make_pages.API_PAGES.values() for m, _ in spec[2]]
    missing, undocstringed = [], []
    for module_name in modules:
        module = importlib.import_module(module_name)
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)):
                continue
            if not (obj.__doc__ or "").strip():
                undocstringed.append(f"{module_name}.{name}")
            if not any(entry.rsplit(".", 1)[-1] == name for entry in documented):
                missing.append(f"{module_name}.{name}")
    assert not missing, f"public names without an entry in the API reference: {missing}"
    assert not undocstringed, f"public names without a docstring: {undocstringed}"
