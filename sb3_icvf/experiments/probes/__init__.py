"""Probes of what a run's representations and trained units hold: ``sb3-icvf probe KIND`` (``sb3-icvf probe
list`` names them). Each kind is a module here with ``SUMMARY``, ``add_arguments(parser)`` and
``run(args, parser)``; the experiment code they read (checkpoints, units, configs) stays with its experiment.

A probe module imports nothing heavy at import time, so listing the probes (and ``sb3-icvf --help``) stays fast.
"""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path
from types import ModuleType
from typing import Any

#: probe kind -> its module (imported on first use)
PROBES: dict[str, str] = {
    "maze": "sb3_icvf.experiments.probes.maze",
    "maze_actor": "sb3_icvf.experiments.probes.maze_actor",
    "representation_spread": "sb3_icvf.experiments.probes.representation_spread",
    "trained_unit": "sb3_icvf.experiments.probes.trained_unit",
    "value_head": "sb3_icvf.experiments.probes.value_head",
}


def get_probe(kind: str) -> ModuleType:
    """The module of probe ``kind``; a ValueError naming it and listing the valid kinds otherwise."""
    if kind not in PROBES:
        raise ValueError(f"unknown probe {kind!r}; valid: {', '.join(PROBES)}")
    return importlib.import_module(PROBES[kind])


def describe_probes() -> str:
    """One line per probe kind: its name and what it asks."""
    width = max(map(len, PROBES))
    return "\n".join(f"{kind:<{width}}  {get_probe(kind).SUMMARY}" for kind in PROBES)


def probe_parser(kind: str, prog: str | None = None) -> argparse.ArgumentParser:
    """The argument parser of probe ``kind`` (``prog`` defaults to ``sb3-icvf probe KIND``)."""
    module = get_probe(kind)
    parser = argparse.ArgumentParser(prog=prog or f"sb3-icvf probe {kind}", description=module.__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    module.add_arguments(parser)
    return parser


def run_probe(kind: str, argv: list[str] | None = None, *, prog: str | None = None) -> Any:
    """Parse ``argv`` for probe ``kind`` and run it; returns what the probe computed (its values, by name).

    A bad command line or input ends in argparse's error (exit status 2); an error the probe raises
    (ValueError, FileNotFoundError, ...) propagates: ``sb3-icvf probe`` prints it on one line, exit status 2."""
    parser = probe_parser(kind, prog)
    return get_probe(kind).run(parser.parse_args(argv), parser)


def config_path(name: str, parser: argparse.ArgumentParser) -> Path:
    """The experiment config ``name`` (a path, or a name under ``zoo_configs/experiments/``, as
    ``sb3-icvf experiment run`` takes it); argparse's error when there is none."""
    from sb3_icvf.cli import resolve_experiment_config

    try:
        return resolve_experiment_config(name)
    except FileNotFoundError as err:
        parser.error(str(err))


def load_experiment_config(cls: type, path: str | Path, overrides: list[str]) -> Any:
    """The experiment config ``cls`` of the YAML at ``path`` with the ``--set KEY=VALUE`` overrides applied
    (the experiments' own loader: one ``--set`` syntax everywhere)."""
    from sb3_icvf.experiments.framework.config import load_config

    return load_config(cls, path, overrides)


def add_config_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    """``--config`` and ``--set``, as every experiment command takes them."""
    parser.add_argument("--config", required=True, help=f"{what}: a path, or a name under zoo_configs/experiments/")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config entry (dotted keys, YAML values; repeatable)")


__all__ = [
    "PROBES",
    "add_config_arguments",
    "config_path",
    "describe_probes",
    "get_probe",
    "load_experiment_config",
    "probe_parser",
    "run_probe",
]
