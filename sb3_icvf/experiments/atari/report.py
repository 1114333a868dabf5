"""The Atari experiment's report and run: the table (arms x games, mean +- std over seeds, then the mean over
evaluations; the labelled data's player; the action probe and feature spread), learning curves, V(s, z, z),
``probes.json`` and ``summary.json``; :func:`run_atari` runs every stage first."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_icvf.data.io import write_json
from sb3_icvf.experiments.atari.arms import ARMS
from sb3_icvf.experiments.atari.config import AtariConfig
from sb3_icvf.experiments.atari.probes import action_probes, plot_vzz
from sb3_icvf.experiments.atari.stages import (
    downstream_one,
    labelled_path,
    make_data,
    pretrain_one,
    unit_path,
)
from sb3_icvf.experiments.framework import units
from sb3_icvf.experiments.framework.report import (
    arms_by_tasks,
    finish_report,
    metrics_rows,
    plot_learning_curves,
    run_experiment,
)


def behaviour_return(path: Path) -> float | None:
    """The mean episode return a collected dataset's metadata records (None for data without it, e.g. replay)."""
    if not path.is_file():
        return None
    with np.load(path) as z:  # reads only the metadata entry, not the frames
        if "metadata" not in z.files:
            return None
        value = json.loads(str(z["metadata"])).get("mean_return")
    return None if value is None else float(value)


def summarise(cfg: AtariConfig, results: list[dict[str, Any]], probes: dict[str, Any]) -> tuple[dict[str, float], str]:
    """``summary.json`` entries and the table: arms as rows, games as columns, then the action probe."""
    games = [g.lower() for g in cfg.games]
    summary, lines = arms_by_tasks(results, cfg.arms, games, cfg.games, metric="return", digits=1)
    behaviour = {g: behaviour_return(labelled_path(cfg, g)) for g in cfg.games}
    if any(v is not None for v in behaviour.values()):  # what the learner's data scored: the bar to clear
        for g, v in behaviour.items():
            if v is not None:
                summary[f"{g.lower()}/behaviour/mean"] = v
        cells = [("-" if v is None else f"{v:.1f}") for v in behaviour.values()]
        lines.append(f"| labelled data's player (epsilon {cfg.labelled.epsilon}) | " + " | ".join(cells)
                     + " |" + " |" * len(games))
    d = cfg.downstream
    note = (f"\nFinal mean return over {d.eval_episodes} episodes (sticky actions: {d.sticky_actions}, at most "
            f"{d.max_episode_steps} agent steps), mean +- std over seeds {cfg.seeds}; pre-training "
            f"{cfg.pretrain.steps} steps on the videos; CQL QR-DQN {d.steps} steps on "
            f"{cfg.labelled.transitions} labelled transitions."
            + (" The labelled data's player: the mean return of its whole collected episodes (no sticky actions, "
               "no cap)." if any(v is not None for v in behaviour.values()) else "") + "\n")
    names = sorted({k.split("/")[1].removesuffix("_action_probe_accuracy") for k in probes
                    if "/" in k and k.endswith("_action_probe_accuracy")})
    probe_lines = ["", "Action probe (held-out accuracy of a linear head on frozen features predicting the "
                   "controller's action at epsilon 0):", "",
                   "| features | " + " | ".join(cfg.games) + " |", "|---" * (len(games) + 1) + "|"]
    for name in [*names, "majority_class"]:
        key = "majority_class_accuracy" if name == "majority_class" else f"{name}_action_probe_accuracy"
        probe_lines.append(f"| {name} | " + " | ".join(
            f"{probes[f'{g}/{key}']:.3f}" if f"{g}/{key}" in probes else "-" for g in games) + " |")
    if any(k.endswith("_feature_spread") for k in probes):
        probe_lines += ["", "Feature spread (mean over features of their std over the probe states, over the mean "
                        "|phi|; near 0: phi is almost one constant vector):", "",
                        "| features | " + " | ".join(cfg.games) + " |", "|---" * (len(games) + 1) + "|"]
        for name in names:
            key = f"{name}_feature_spread"
            probe_lines.append(f"| {name} | " + " | ".join(
                f"{probes[f'{g}/{key}']:.2e}" if f"{g}/{key}" in probes else "-" for g in games) + " |")
    return summary, "\n".join(lines) + "\n" + note + "\n".join(probe_lines) + "\n"


def finished_units(cfg: AtariConfig, out: Path) -> list[dict[str, Any]]:
    """The finished units of ``out/runs`` for the config's games, arms and seeds, whatever their keys."""
    paths = [unit_path(out, g, a, s) for s in cfg.seeds for g in cfg.games for a in cfg.arms]
    return units.finished_units(paths, out / "runs", allow_missing=False)


def _finished(cfg: AtariConfig, out: Path) -> list[dict[str, Any]]:
    """:func:`finished_units`, with the run's own code hashes in ``cfg.code`` (they name its checkpoints, which
    the probes read)."""
    saved = out / "config.yaml"
    if not cfg.code and saved.is_file():
        cfg.code = dict((yaml.safe_load(saved.read_text()) or {}).get("code") or {})
    return finished_units(cfg, out)


def _stages(cfg: AtariConfig, cfg_dict: dict[str, Any], out: Path, t0: float,
            log: Callable[[str], None]) -> list[dict[str, Any]]:
    """data, pretrain (the random init too), downstream: the downstream units' results."""
    log(f"[data] {len(cfg.games)} games")
    units.map_jobs(make_data, [(cfg_dict, g) for g in cfg.games], cfg.workers)
    seeds = sorted({cfg.pretrain.run_seed(s, cfg.seeds) for s in cfg.seeds})
    methods = sorted({ARMS[a].method for a in cfg.arms if ARMS[a].method is not None})
    pre = [(cfg_dict, g, "icvf", s, 0) for g in cfg.games for s in seeds]  # the random init (none, probes)
    pre += [(cfg_dict, g, m, s, int(cfg.pretrain.steps)) for g in cfg.games for m in methods for s in seeds]
    units.stage(log, f"[pretrain] {len(pre)} runs", t0, pretrain_one, pre, cfg.workers)
    jobs = [(cfg_dict, str(out), g, a, s) for s in cfg.seeds for g in cfg.games for a in cfg.arms]
    return units.stage(log, f"[downstream] {len(jobs)} CQL QR-DQN runs", t0, downstream_one, jobs, cfg.workers)


def run_atari(cfg: AtariConfig, out: str | Path, log: Callable[[str], None] = print, *,
              report_only: bool = False) -> dict[str, Any]:
    """Run every stage (reusing cached ones) and write the results folder; returns the summary and probes."""
    return run_experiment(cfg, out, log, report_only=report_only, freeze=True,
                          finished=lambda o: _finished(cfg, o),
                          stages=lambda d, o, t0: _stages(cfg, d, o, t0, log), report=_report)


def _report(cfg: AtariConfig, out: Path, results: list[dict[str, Any]], t0: float,
            log: Callable[[str], None], report_only: bool = False) -> dict[str, Any]:
    """metrics.csv, table.md, learning_curves.png, vzz_probe_episode.png, probes.json and summary.json."""
    rows = metrics_rows(results, out)
    probes = action_probes(cfg, results)
    write_json(out / "probes.json", probes)
    summary, table = summarise(cfg, results, probes)
    plot_learning_curves(rows, cfg.arms, out / "learning_curves.png", metric="return", ylabel="mean return",
                         panels=[g.lower() for g in cfg.games], ylim=None)
    if any(ARMS[a].method == "icvf" for a in cfg.arms):
        plot_vzz(cfg, out / "vzz_probe_episode.png")
    return finish_report(out, results, t0, log, summary, table, report_only=report_only, probes=probes)


__all__ = [
    "behaviour_return", "finished_units", "run_atari", "summarise"
]
