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


def _directives() -> list[tuple[str, str]]:
    """Every directive of the prose and of the result READMEs a page includes, with the file it is in."""
    out = []
    for path in sorted((ROOT / "docs" / "experiments" / "_prose").glob("*.md")):
        for match in make_pages.DIRECTIVE.finditer(path.read_text()):
            out.append((path.name, match.group(0)))
            if match.group(1) == "readme":
                readme = ROOT / "docs" / "results" / match.group(2) / "README.md"
                out += [(f"{match.group(2)}/README.md", m.group(0)) for m in make_pages.DIRECTIVE.finditer(readme.read_text())]
    return out


def test_every_directive_resolves() -> None:
    found = _directives()
    assert any(d.startswith("{{v:") for _, d in found) and any(d.startswith("{{csv:") for _, d in found)
    failures = []
    for where, directive in found:
        try:
            make_pages.expand(directive, "../results/")
        except SystemExit as e:
            failures.append(f"{where}: {e.code}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize(("directive", "names"), [
    ("{{v:gridworld/metrics.json:no_such_key}}", ("docs/results/gridworld/metrics.json", "no_such_key")),
    ("{{v:gridworld/no_such_file.json:spearman_vzz}}", ("docs/results/gridworld/no_such_file.json",)),
    ("{{pm:embodiment_swap_state:gripper/no_such_arm}}", ("embodiment_swap_state/summary.json", "gripper/no_such_arm/mean")),
    ("{{csv:embodiment_swap_state/metrics.csv:seed=0,arm=no_such_arm:eval_score}}",
     ("embodiment_swap_state/metrics.csv", "selects 0 rows")),
    ("{{csv:embodiment_swap_state/metrics.csv:seed=0,arm=none:eval_score}}",
     ("embodiment_swap_state/metrics.csv", "selects 2 rows")),
    ("{{csv:embodiment_swap_state/metrics.csv:seed=0,arm=none,step=last:no_such_column}}",
     ("embodiment_swap_state/metrics.csv", "no_such_column")),
    ("{{no_such_kind:x}}", ("unknown directive",)),
])
def test_a_directive_that_does_not_resolve_names_its_file_and_key(directive: str, names: tuple[str, ...]) -> None:
    with pytest.raises(SystemExit) as info:
        make_pages.expand(f"text {directive} text", "../results/")
    message = str(info.value.code)
    assert directive in message
    for name in names:
        assert name in message, message


def test_csv_and_value_formats() -> None:
    last = "{{csv:embodiment_swap_state/metrics.csv:seed=0,arm=none,step=last:eval_score}}"
    assert make_pages.expand(last, "") == "0.073"
    assert make_pages.expand("{{csv:embodiment_swap_state/metrics.csv:seed=0,arm=none,step=last:step:d}}", "") == "5000"
    assert make_pages.expand("{{v:embodiment_swap_state/summary.json:invocations_seconds/0:.0f/60}}", "") == "97"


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
