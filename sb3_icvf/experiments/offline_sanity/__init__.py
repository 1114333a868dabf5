"""Learning checks for the offline learners on real tasks with scripted, noisy behaviour data: CQL QR-DQN on
CartPole-v1, IQL on Pendulum-v1 (:mod:`.tasks`), and CQLSAC on the same Pendulum data (:mod:`.cqlsac`). Each
task collects a dataset, trains offline, and compares the learned policy's return with the behaviour's.

:class:`OfflineSanityConfig` is the experiment's config (the tasks to run, and the sizes of each check:
``sanity`` and ``cqlsac``); :func:`run_offline_sanity` runs it and writes ``config.json``, ``metrics.json``
and ``summary.json``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_icvf.data.io import write_json
from sb3_icvf.experiments.framework.config import Sections, choice
from sb3_icvf.experiments.offline_sanity.cqlsac import CQLSAC_TASK, CQLSACSanity, run_cqlsac_sanity
from sb3_icvf.experiments.offline_sanity.tasks import (
    Policy,
    SanityConfig,
    cartpole_controller,
    collect,
    pendulum_controller,
    run_sanity,
)

TASKS = ("cartpole", "pendulum", "pendulum_cqlsac")


@dataclass
class OfflineSanityConfig(Sections):
    """The tasks to run and the sizes of each check (``smoke()``: the test-suite sizes)."""

    SECTIONS = {"sanity": SanityConfig, "cqlsac": CQLSACSanity}

    name: str = "offline_sanity"
    tasks: list = field(default_factory=lambda: list(TASKS))
    sanity: SanityConfig = field(default_factory=SanityConfig)
    cqlsac: CQLSACSanity = field(default_factory=CQLSACSanity)

    def __post_init__(self) -> None:
        for task in self.tasks:
            choice(task, TASKS, "offline sanity task")
        if isinstance(self.sanity.tasks, list):
            self.sanity.tasks = tuple(self.sanity.tasks)
        if isinstance(self.cqlsac.net_arch, list):
            self.cqlsac.net_arch = tuple(self.cqlsac.net_arch)

    @classmethod
    def smoke(cls, tasks: list[str] | None = None) -> OfflineSanityConfig:
        return cls(tasks=list(tasks or TASKS), sanity=SanityConfig.smoke(), cqlsac=CQLSACSanity.smoke())


def _table(tasks: list[str], res: dict[str, float]) -> str:
    lines = [f"{'task':<16}{'behaviour':>12}{'learned':>12}"]
    lines += [f"{t:<16}{res[f'{t}_behaviour_return']:>12.1f}{res[f'{t}_learned_return']:>12.1f}" for t in tasks]
    return "\n".join(lines)


def run_offline_sanity(cfg: OfflineSanityConfig, out: str | Path | None = None, log: Callable[[str], None] = print,
                       *, report_only: bool = False) -> dict[str, Any]:
    """Run the config's tasks; with ``out``, write ``config.json``, ``metrics.json`` and ``summary.json`` (the
    metrics) there. Returns ``{"summary": metrics, "table": behaviour and learned return per task}``."""
    if report_only:
        raise ValueError("the offline sanity checks have no report-only mode")
    tasks = list(cfg.tasks)
    cfg.sanity.tasks = tuple(t for t in tasks if t != CQLSAC_TASK)
    res = run_sanity(cfg.sanity, None) if cfg.sanity.tasks else {}
    if CQLSAC_TASK in tasks:
        res.update(run_cqlsac_sanity(cfg.cqlsac))
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        config = {**dataclasses.asdict(cfg.sanity), "tasks": tasks}
        if CQLSAC_TASK in tasks:
            config[CQLSAC_TASK] = dataclasses.asdict(cfg.cqlsac)
        write_json(out / "config.json", config)
        write_json(out / "metrics.json", res)
        write_json(out / "summary.json", res)
    return {"summary": res, "table": _table(tasks, res)}


__all__ = ["CQLSAC_TASK", "TASKS", "CQLSACSanity", "OfflineSanityConfig", "Policy", "SanityConfig",
           "cartpole_controller", "collect", "pendulum_controller", "run_cqlsac_sanity", "run_offline_sanity",
           "run_sanity"]
