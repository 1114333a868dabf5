"""The maze experiment's report and run: the table laid out like the paper's Table 3 (arms x datasets, mean
+- std over seeds, then the mean over evaluations), how far from the goal the episodes end, learning curves
and ``summary.json``; :func:`run_maze` runs every stage first."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sb3_icvf.experiments.framework import units
from sb3_icvf.experiments.framework.report import (
    arms_by_tasks,
    finish_report,
    markdown_table,
    metrics_rows,
    plot_learning_curves,
    run_experiment,
)
from sb3_icvf.experiments.maze.arms import ARMS, TASKS
from sb3_icvf.experiments.maze.config import MazeConfig
from sb3_icvf.experiments.maze.stages import collect_one, downstream_one, pretrain_one, unit_path


def iql_steps(cfg: MazeConfig) -> str:
    """The IQL step count for the report: one number, or one per dataset where ``maze_steps`` sets them apart."""
    per = {n: cfg.downstream.maze_steps.get(TASKS[n].maze, cfg.downstream.steps) for n in cfg.datasets}
    if len(set(per.values())) == 1:
        return str(next(iter(per.values())))
    return "(" + ", ".join(f"{n}: {v}" for n, v in per.items()) + ")"


def _goal_distances(cfg: MazeConfig, results: list[dict[str, Any]], summary: dict[str, float]) -> list[str]:
    """How far from the goal the final evaluation's episodes end (closest approach in brackets), into
    ``summary``; the table's lines (none for runs from before these metrics)."""
    for arm in cfg.arms:
        for name in cfg.datasets:
            found = [r for r in results if r["arm"] == arm and r["task"] == name]
            for key in ("final_goal_cells", "min_goal_cells"):  # runs from before these metrics lack them
                vals = [r["rows"][-1][key] for r in found if key in r["rows"][-1]]
                if found and len(vals) == len(found):
                    summary[f"{name}/{arm}/{key}"] = float(np.mean(vals))
                    summary[f"{name}/{arm}/{key}_std"] = float(np.std(vals))
    if not any(f"{n}/{a}/final_goal_cells" in summary for n in cfg.datasets for a in cfg.arms):
        return []
    rows = []
    for arm in cfg.arms:
        cells = []
        for n in cfg.datasets:
            k = f"{n}/{arm}/final_goal_cells"
            cells.append(f"{summary[k]:.1f} +- {summary[k + '_std']:.1f} ({summary[f'{n}/{arm}/min_goal_cells']:.1f})"
                         if k in summary else "-")
        rows.append([arm, *cells])
    return ["", "Cells of the shortest path between the goal and where the final evaluation's episodes end "
            "(closest approach in brackets); 0 at the goal:", "", *markdown_table(["arm", *cfg.datasets], rows)]


def summarise(cfg: MazeConfig, results: list[dict[str, Any]]) -> tuple[dict[str, float], str]:
    """``summary.json`` entries and the Table-3 layout: arms as rows, datasets as columns."""
    summary, lines = arms_by_tasks(results, cfg.arms, cfg.datasets, cfg.datasets, metric="success", digits=2,
                                   curve_std=True, seeds=len(cfg.seeds))
    dist_lines = _goal_distances(cfg, results, summary)
    seeds = sorted({r["seed"] for r in results}) or cfg.seeds  # a partial report names the seeds it holds
    note = (f"\nFinal success rate (mean +- std over seeds {seeds}) at the goal cell, {cfg.downstream.eval_episodes} "
            f"episodes from cell {list(cfg.downstream.start_cell)}; pre-training {cfg.pretrain.steps} steps, "
            f"IQL {iql_steps(cfg)} steps on {cfg.downstream.transitions} labelled transitions "
            f"(oracle: all {cfg.data.transitions}).\n")
    return summary, "\n".join(lines) + "\n" + note + "\n".join(dist_lines) + ("\n" if dist_lines else "")


def finished_units(cfg: MazeConfig, out: Path, *, allow_missing: bool = False,
                   log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """The finished units of ``out/runs`` for the config's datasets, arms and seeds, whatever their keys;
    with ``allow_missing``, those that have run (the missing ones are logged, and the table gives each
    cell's n) rather than an error."""
    paths = [unit_path(out, n, a, s) for s in cfg.seeds for n in cfg.datasets for a in cfg.arms]
    return units.finished_units(paths, out / "runs", allow_missing=allow_missing, log=log)


def _stages(cfg: MazeConfig, cfg_dict: dict[str, Any], out: Path, t0: float,
            log: Callable[[str], None]) -> list[dict[str, Any]]:
    """collect, pretrain, downstream: the downstream units' results."""
    log(f"[collect] {len(cfg.datasets)} datasets of {cfg.data.transitions} transitions")
    units.map_jobs(collect_one, [(cfg_dict, n) for n in cfg.datasets], cfg.workers)
    reps = [a for a in cfg.arms if ARMS[a].representation is not None]
    seeds = cfg.pretrain.run_seeds(cfg.seeds)
    pre = [(cfg_dict, n, a, s) for n in cfg.datasets for a in reps for s in seeds]
    units.stage(log, f"[pretrain] {len(pre)} ICVF runs of {cfg.pretrain.steps} steps", t0, pretrain_one, pre,
                cfg.workers)
    jobs = [(cfg_dict, str(out), n, a, s) for s in cfg.seeds for n in cfg.datasets for a in cfg.arms]
    return units.stage(log, f"[downstream] {len(jobs)} IQL runs", t0, downstream_one, jobs, cfg.workers)


def run_maze(cfg: MazeConfig, out: str | Path, log: Callable[[str], None] = print, *,
             report_only: bool = False, allow_missing: bool = False) -> dict[str, Any]:
    """Run every stage (reusing cached ones) and write the results folder; returns the summary.

    ``report_only`` rebuilds the report from the finished units in ``out/runs`` without checking their
    cache keys (after a code change elsewhere that would otherwise retrain them); with ``allow_missing``
    also from a run that has not finished every unit yet."""
    return run_experiment(cfg, out, log, report_only=report_only, freeze=True,
                          finished=lambda o: finished_units(cfg, o, allow_missing=allow_missing, log=log),
                          stages=lambda d, o, t0: _stages(cfg, d, o, t0, log), report=_report)


def _report(cfg: MazeConfig, out: Path, results: list[dict[str, Any]], t0: float, log: Callable[[str], None],
            *, report_only: bool = False) -> dict[str, Any]:
    """metrics.csv, table.md, learning_curves.png and summary.json from the finished units."""
    rows = metrics_rows(results, out)
    summary, table = summarise(cfg, results)
    plot_learning_curves(rows, cfg.arms, out / "learning_curves.png", metric="success", ylabel="success rate",
                         panels=cfg.datasets)
    return finish_report(out, results, t0, log, summary, table, report_only=report_only)


__all__ = [
    "finished_units", "iql_steps", "run_maze", "summarise"
]
