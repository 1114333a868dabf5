"""Sphinx configuration: MyST Markdown pages, autodoc from the docstrings, built offline with -W -n."""

from __future__ import annotations

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]  # the package itself is imported from its (editable) install
os.environ.setdefault("OMP_NUM_THREADS", "1")

import sb3_icvf  # noqa: E402  (after the thread default)

project = "sb3-icvf"
author = "sb3-icvf contributors"
copyright = "2026, sb3-icvf contributors"
release = version = sb3_icvf.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
# docs/results/ holds the experiments' data (their READMEs are read by make_pages.py, not built as pages);
# docs/experiments/_prose/ holds the hand-written prose the generated pages include
exclude_patterns = ["_build", "results", "experiments/_prose", "Thumbs.db", ".DS_Store"]

myst_enable_extensions = ["colon_fence", "deflist", "dollarmath"]
myst_heading_anchors = 3

html_theme = "furo"
html_title = f"sb3-icvf {release}"

# --- autodoc: the docstrings are the reference; signatures without annotations (the annotations name
# torch / numpy / gymnasium / SB3 types that no offline inventory resolves), parameters from the docstrings
autodoc_typehints = "none"
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_mock_imports: list[str] = []
autosummary_generate = False
autodoc_inherit_docstrings = False  # torch's / gymnasium's docstrings of forward, step, ... are theirs, not ours

# --- nitpicky (-n): every cross-reference must resolve. No network at build time, so no intersphinx: the
# third-party packages' objects are ignored by their package prefix, and nothing else.
nitpicky = True
THIRD_PARTY = ("torch", "th", "np", "numpy", "gym", "gymnasium", "stable_baselines3", "sb3_contrib", "minari",
               "h5py", "pymunk", "cv2", "ale_py", "gymnasium_robotics", "mujoco", "rl_zoo3", "yaml", "optuna",
               "matplotlib", "collections", "typing", "pathlib", "os", "dataclasses", "enum", "abc")
nitpick_ignore_regex = [(r"py:.*", rf"({'|'.join(THIRD_PARTY)})(\..*)?")]
# docstrings that name private helpers or arguments as cross-references (reported, not edited here)
nitpick_ignore = [
    ("py:func", "rows_for_transitions"),
    ("py:func", "_luma_capture"),
    ("py:attr", "np_random_seed"),
    ("py:func", "timeout_s"),
]

# Gymnasium-style docstrings (markdown headings, Google sections) in these objects are shown as written
VERBATIM_DOCSTRINGS = ("envs.gridworld.env.RoomsGridEnv", "envs.sweep.env.SweepToTopEnv")


def _verbatim(app, what, name, obj, options, lines):
    qualname = f"{getattr(obj, '__module__', '')}.{getattr(obj, '__qualname__', '')}"
    if qualname.startswith(VERBATIM_DOCSTRINGS) and lines:
        lines[:] = ["::", ""] + ["    " + line for line in lines] + [""]


def _keep_public_data(app, what, name, obj, skip, options):
    """Module constants listed in ``__all__`` are documented even without a ``#:`` comment."""
    import inspect

    if what == "module" and not (inspect.isclass(obj) or inspect.isroutine(obj) or inspect.ismodule(obj)):
        return False
    return None


def _resolve_short_names(app, env, node, contnode):
    """Resolve a py reference written by its short or partial name (``PassiveDataset``,
    ``data.PassiveDataset``) when exactly one documented object ends with it; otherwise leave it to -n."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "").lstrip(".~")
    if not target or not re.fullmatch(r"[\w.]+", target):
        return None
    domain = env.get_domain("py")
    matches = sorted({name for name, _obj in domain.objects.items() if name == target or name.endswith("." + target)})
    if len(matches) > 1:  # prefer the shortest (package-level) spelling when all are the same object re-exported
        shortest = min(matches, key=len)
        if all(m.split(".")[-1] == shortest.split(".")[-1] for m in matches):
            matches = [shortest]
    if len(matches) != 1:
        return _undocumented_project_object(target, contnode)
    from sphinx.util.nodes import make_refnode

    entry = domain.objects[matches[0]]
    return make_refnode(app.builder, node["refdoc"], entry.docname, entry.node_id, contnode, matches[0])


def _undocumented_project_object(target, contnode):
    """A reference to an object of this project that exists but has no entry of its own in the reference
    (a private base class, a submodule documented through its package) is shown as code, not as a link.
    A name that does not exist still fails the build. (The API test checks that every public name has an
    entry.)"""
    import importlib

    if not target.startswith(("sb3_icvf.", "envs.")):
        return None
    parts = target.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for attr in parts[cut:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        return contnode
    return None


def setup(app):
    app.connect("missing-reference", _resolve_short_names)
    app.connect("autodoc-process-docstring", _verbatim)
    app.connect("autodoc-skip-member", _keep_public_data)
