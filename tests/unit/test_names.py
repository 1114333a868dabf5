"""One name per concept: the old names still work but warn with the new spelling, the registry lives in
sb3_icvf.methods (re-exported by sb3_icvf.baselines), every public module lists its names in ``__all__``."""

from __future__ import annotations

import importlib
import pkgutil
import re
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import pytest

import sb3_icvf
import sb3_icvf.baselines
import sb3_icvf.extractor
import sb3_icvf.methods
import sb3_icvf.regularizer

ROOT = Path(__file__).resolve().parents[2]

# (module, old name, the object it must be, the new spelling its warning names)
DEPRECATED = [
    ("sb3_icvf", "ICVFFeaturesExtractor", sb3_icvf.extractor.PretrainedFeaturesExtractor,
     "sb3_icvf.PretrainedFeaturesExtractor"),
    ("sb3_icvf", "icvf_policy_kwargs", sb3_icvf.extractor.pretrained_policy_kwargs, "sb3_icvf.pretrained_policy_kwargs"),
    ("sb3_icvf.extractor", "ICVFFeaturesExtractor", sb3_icvf.extractor.PretrainedFeaturesExtractor,
     "sb3_icvf.PretrainedFeaturesExtractor"),
    ("sb3_icvf.extractor", "icvf_policy_kwargs", sb3_icvf.extractor.pretrained_policy_kwargs,
     "sb3_icvf.pretrained_policy_kwargs"),
    ("sb3_icvf.extractor", "icvf_extractor_kwargs", sb3_icvf.extractor.pretrained_extractor_kwargs,
     "sb3_icvf.extractor.pretrained_extractor_kwargs"),
    ("sb3_icvf.regularizer", "ICVFRegularizer", sb3_icvf.regularizer.PretrainRegularizer,
     "sb3_icvf.regularizer.PretrainRegularizer"),
]
REGISTRY = ["DOMAINS", "METHODS", "PAPER_ALPHA", "load_pretrainer", "make_pretrainer", "method_class", "paper_alpha"]
# modules with a module-level __getattr__ (deprecated or re-exported names)
LAZY_MODULES = ["sb3_icvf", "sb3_icvf.extractor", "sb3_icvf.regularizer", "sb3_icvf.baselines",
                "sb3_icvf.extractor_concat"]


def _public_modules() -> list[str]:
    """Every module of the package whose own name does not start with ``_`` (``__main__`` scripts excluded)."""
    names = ["sb3_icvf"]
    for info in pkgutil.walk_packages(sb3_icvf.__path__, "sb3_icvf."):
        if not info.name.rsplit(".", 1)[-1].startswith("_"):
            names.append(info.name)
    return sorted(names)


# cli.py belongs to work in progress elsewhere: its __all__ comes with that work (then drop this mark)


@pytest.mark.parametrize(("module", "old", "obj", "new"), DEPRECATED, ids=[f"{m}.{o}" for m, o, _, _ in DEPRECATED])
def test_deprecated_name_is_the_new_object_and_warns_with_the_new_spelling(module, old, obj, new) -> None:
    mod = importlib.import_module(module)
    match = re.escape(f"{module}.{old} is deprecated; use {new}")
    with pytest.warns(DeprecationWarning, match=match):
        assert getattr(mod, old) is obj
    namespace: dict = {}
    with pytest.warns(DeprecationWarning, match=match):
        exec(f"from {module} import {old} as value", namespace)
    assert namespace["value"] is obj
    new_module, new_name = new.rsplit(".", 1)
    assert vars(importlib.import_module(new_module))[new_name] is obj  # the new spelling is a real definition
    assert old not in mod.__all__  # a star import gives the new names only, without warnings


@pytest.mark.parametrize("module", LAZY_MODULES)
def test_an_unknown_attribute_is_an_attribute_error(module) -> None:
    mod = importlib.import_module(module)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(AttributeError, match=f"module {module!r} has no attribute 'no_such_name'"):
            _ = mod.no_such_name
        assert not hasattr(mod, "no_such_name")


@pytest.mark.parametrize("name", REGISTRY)
def test_the_registry_lives_in_methods_and_baselines_re_exports_it_without_warnings(name) -> None:
    defined = getattr(sb3_icvf.methods, name)
    if callable(defined):
        assert defined.__module__ == "sb3_icvf.methods"
    namespace: dict = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert getattr(sb3_icvf.baselines, name) is defined
        exec(f"from sb3_icvf.baselines import {name} as value", namespace)
    assert namespace["value"] is defined
    assert name in sb3_icvf.methods.__all__ and name in sb3_icvf.baselines.__all__ and name in dir(sb3_icvf.baselines)


def test_methods_registers_the_icvf_and_every_baseline() -> None:
    from sb3_icvf.baselines import APV, CPC, CURL, VIP
    from sb3_icvf.icvf import ICVF

    assert sb3_icvf.methods.METHODS == {"icvf": ICVF, "vip": VIP, "cpc": CPC, "curl": CURL, "apv": APV}
    assert sb3_icvf.METHODS is sb3_icvf.methods.METHODS


FIRST_IMPORTS = ["sb3_icvf", "sb3_icvf.methods", "sb3_icvf.baselines", "sb3_icvf.extractor", "sb3_icvf.regularizer"]


@pytest.mark.slow  # spawns processes or compiles: integration-sized, left to make test
@pytest.mark.parametrize("first", FIRST_IMPORTS)
def test_import_in_any_order_emits_no_deprecation_warning(first) -> None:
    """No import cycle whichever module comes first, and importing (star imports too) never warns."""
    rest = [m for m in ["sb3_icvf.methods", "sb3_icvf.baselines", "sb3_icvf.extractor", "sb3_icvf"] if m != first]
    code = "; ".join([f"import {m}" for m in [first, *rest]]
                     + ["from sb3_icvf import *", "from sb3_icvf.extractor import *", "from sb3_icvf.baselines import *",
                        "from sb3_icvf.methods import *", "from sb3_icvf.regularizer import *"])
    out = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", code], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr


@pytest.mark.parametrize(
    "module",
    _public_modules(),
)
def test_every_public_module_lists_its_names_in_all(module) -> None:
    mod = importlib.import_module(module)
    assert isinstance(getattr(mod, "__all__", None), list | tuple), f"{module} has no __all__"
    assert len(set(mod.__all__)) == len(mod.__all__), f"{module}.__all__ repeats a name"
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # a deprecated name has no place in __all__
        missing = [name for name in mod.__all__ if not hasattr(mod, name)]
    assert missing == [], f"{module}.__all__ names what the module does not have"


def test_the_package_is_typed() -> None:
    assert (Path(sb3_icvf.__file__).parent / "py.typed").is_file()
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "py.typed" in config["tool"]["setuptools"]["package-data"]["sb3_icvf"]
