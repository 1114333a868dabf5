"""What an experiment is to the command line: the :class:`Experiment` protocol, and :class:`ExperimentSpec`,
the lazy entry the registry (:data:`sb3_icvf.experiments.EXPERIMENTS`) holds for each experiment package.

An experiment has a registry name, a one-line question, a config class (``from_dict`` / ``to_dict``), the
files a run writes, its smoke config under ``zoo_configs/experiments/`` (or ``""``), whether it can rebuild
its report from finished units (``report_only``), and :meth:`Experiment.run`. A spec imports its package
only when its config class or its run is asked for, so listing the experiments imports no torch.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Experiment(Protocol):
    """One experiment, as the command line and the tests see it."""

    name: str  #: registry name, e.g. "embodiment_swap"
    summary: str  #: one line: what it asks
    config_cls: type  #: its config dataclass (``from_dict`` / ``to_dict``)
    outputs: str  #: the files a run writes, comma-separated
    smoke_config: str  #: file name of its smoke config under zoo_configs/experiments/ ("" if none)
    report_only: bool  #: whether ``run(..., report_only=True)`` (rebuild the report from finished units) works

    def run(self, cfg: Any, out: Path, *, report_only: bool = False) -> dict:
        """Run (resumably: finished stages and units are reused), write the outputs under ``out``; returns the
        run's result: ``{"summary": <the summary.json values>, "table": <markdown>, ...}``."""
        ...


@dataclass(frozen=True)
class ExperimentSpec:
    """An :class:`Experiment` whose package is imported on first use: ``module`` holds ``config`` (the
    config class's name) and ``runner`` (the run function's name: ``runner(cfg, out, log=..., report_only=...)``)."""

    name: str
    summary: str
    module: str
    config: str
    runner: str
    outputs: str
    smoke_config: str = ""
    report_only: bool = False
    #: whether a report-only run can leave out units that have not run (``allow_missing=True``)
    partial_reports: bool = False

    def _module(self) -> Any:
        return importlib.import_module(self.module)

    @property
    def config_cls(self) -> type:
        return getattr(self._module(), self.config)

    def run(self, cfg: Any, out: Path, *, report_only: bool = False, log: Any = print,
            allow_missing: bool = False) -> dict:
        if report_only and not self.report_only:
            raise ValueError(f"experiment {self.name!r} has no report-only mode")
        if allow_missing and not (report_only and self.partial_reports):
            raise ValueError(f"experiment {self.name!r} cannot report a partial run (allow_missing needs "
                             "report_only and an experiment whose report takes missing units)")
        fn = getattr(self._module(), self.runner)
        kwargs: dict[str, Any] = {"report_only": True} if report_only else {}
        if allow_missing:
            kwargs["allow_missing"] = True
        return fn(cfg, Path(out), log=log, **kwargs)


__all__ = ["Experiment", "ExperimentSpec"]
