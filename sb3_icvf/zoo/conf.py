"""The zoo's YAML files: the default config of an algorithm shipped in the package, and the section of a
config for one env id. Both commands read them (``train`` in :mod:`sb3_icvf.zoo.cli`, ``pretrain`` in
:mod:`sb3_icvf.zoo.pretrain`); this module imports neither, so neither imports the other for them."""

from __future__ import annotations

import importlib.resources
import os
from pathlib import Path
from typing import Any

from sb3_icvf.zoo.datasets import ZooConfigError, ZooDataNotFoundError


def default_conf(algo: str) -> str:
    """The path of ``<algo>.yml``, the default config shipped in the package (``sb3_icvf/zoo/configs/``).

    Found through :mod:`importlib.resources`, so it works from an installed wheel as from the source checkout.
    """
    resource = importlib.resources.files("sb3_icvf.zoo") / "configs" / f"{algo}.yml"
    if not resource.is_file():
        shipped = sorted(p.name for p in (importlib.resources.files("sb3_icvf.zoo") / "configs").iterdir())
        raise ZooConfigError(f"no default config {algo}.yml (shipped: {shipped}): pass the config with -conf FILE")
    if not isinstance(resource, os.PathLike):  # e.g. imported from a zip: rl_zoo3 needs a file on disk
        raise ZooConfigError(f"the default {algo}.yml is not a file on disk ({resource}): pass the config with -conf FILE")
    return os.fspath(resource)


def read_section(conf: str | Path, env_id: str) -> dict[str, Any]:
    """The section of a zoo YAML for ``env_id`` (else its ``default`` one), as rl_zoo3 picks it."""
    import yaml

    path = Path(conf)
    if not path.is_file():
        raise ZooDataNotFoundError(f"config file {conf} not found")
    loaded = yaml.safe_load(path.read_text()) or {}
    if not isinstance(loaded, dict):
        raise ZooConfigError(f"{conf} must map env ids to hyperparameter sections, got {type(loaded).__name__}")
    section = loaded.get(env_id, loaded.get("default"))
    if section is None:
        raise ZooConfigError(f"{conf} has no section for {env_id} (and no 'default'); sections: {sorted(loaded)}")
    if not isinstance(section, dict):
        raise ZooConfigError(f"{conf} [{env_id}] must be a mapping of hyperparameters, got {section!r}")
    return dict(section)


__all__ = ["default_conf", "read_section"]
