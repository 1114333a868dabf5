"""Reports: the metrics CSV, learning curves, bars of the finals, tables, ``summary.json``
(``{task}/{arm}/mean|std|n_seeds`` and the run's times), ridge probes, and the run skeleton that ties a
run's stages to its report (:func:`run_experiment`)."""

from __future__ import annotations

import csv
import io
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_icvf.data.io import atomic_write, write_json
from sb3_icvf.probes import feature_scale

Log = Callable[[str], None]


def write_metrics_csv(rows: list[dict[str, Any]], path: Path) -> None:
    """All evaluation rows as one CSV (atomic)."""
    fields = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=fields)
    writer.writeheader()
    writer.writerows(rows)
    with atomic_write(path) as f:
        f.write(buf.getvalue().encode())


def read_metrics(path: str | Path) -> list[dict[str, str]]:
    """The rows of a metrics CSV (for tests and notebooks)."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def write_text(path: Path, text: str) -> None:
    """A text file written atomically (a table, a config)."""
    with atomic_write(path) as f:
        f.write(text.encode())


def write_config_yaml(out: Path, cfg_dict: dict[str, Any]) -> None:
    """The run's resolved config as ``out/config.yaml``."""
    import yaml

    write_text(out / "config.yaml", yaml.safe_dump(cfg_dict, sort_keys=False))


def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and (population) std of a list of finals."""
    return float(np.mean(values)), float(np.std(values))


def summary_entries(task: str, arm: str, finals: Sequence[float]) -> dict[str, float]:
    """The shared ``summary.json`` keys ``{task}/{arm}/mean|std|n_seeds``."""
    m, sd = mean_std(finals)
    return {f"{task}/{arm}/mean": m, f"{task}/{arm}/std": sd, f"{task}/{arm}/n_seeds": len(finals)}


def markdown_table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """The lines of a markdown table."""
    return ["| " + " | ".join(head) + " |", "|---" * len(head) + "|", *("| " + " | ".join(r) + " |" for r in rows)]


def arms_by_tasks(results: list[dict[str, Any]], arms: Sequence[str], tasks: Sequence[str], heads: Sequence[str], *,
                  metric: str, digits: int, curve_std: bool = False,
                  seeds: int | None = None) -> tuple[dict[str, float], list[str]]:
    """``summary.json`` entries and the table of arms (rows) by tasks (columns): the mean +- std over seeds of
    each unit's ``final``, then of the mean ``metric`` over its evaluations (the area under its learning
    curve: how fast an arm gets there, where finals saturate; ``curve_std`` also in the summary). A cell of
    fewer units than ``seeds`` says its n (a report with units missing)."""
    summary: dict[str, float] = {}
    lines = markdown_table(["arm", *heads, *(f"{h} (mean over evaluations)" for h in heads)], [])
    for arm in arms:
        cells, curve_cells = [], []
        for task in tasks:
            units = [r for r in results if r["arm"] == arm and r["task"] == task]
            if not units:
                cells.append("-")
                curve_cells.append("-")
                continue
            entries = summary_entries(task, arm, [r["final"] for r in units])
            summary.update(entries)
            short = f" (n={len(units)})" if seeds is not None and len(units) < seeds else ""
            cells.append(f"{entries[f'{task}/{arm}/mean']:.{digits}f} +- {entries[f'{task}/{arm}/std']:.{digits}f}{short}")
            aucs = [float(np.mean([row[metric] for row in r["rows"]])) for r in units]
            summary[f"{task}/{arm}/curve_mean"] = float(np.mean(aucs))
            if curve_std:
                summary[f"{task}/{arm}/curve_std"] = float(np.std(aucs))
            curve_cells.append(f"{np.mean(aucs):.{digits}f} +- {np.std(aucs):.{digits}f}")
        lines.append(f"| {arm} | " + " | ".join(cells) + " | " + " | ".join(curve_cells) + " |")
    return summary, lines


def arm_colours(arms: Sequence[str]) -> dict[str, Any]:
    """One distinct colour per arm (tab10, or tab20 past ten arms), the same in every plot of a run."""
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if len(arms) <= 10 else "tab20"]
    return {a: cmap(i % cmap.N) for i, a in enumerate(arms)}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: Path) -> None:
    """A figure as a PNG (atomic), then closed."""
    fig.tight_layout()
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=110)
    _pyplot().close(fig)


def plot_learning_curves(
    rows: list[dict[str, Any]],
    arms: Sequence[str],
    path: Path,
    *,
    metric: str,
    ylabel: str,
    panels: Sequence[str] | None = None,
    panel_key: str = "task",
    ylim: tuple[float, float] | None = (0.0, 1.0),
) -> None:
    """Mean +- std over seeds of ``metric`` against gradient steps, one line per arm, one panel per task."""
    plt = _pyplot()
    panels = list(panels) if panels else [None]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4), squeeze=False)
    colours = arm_colours(arms)
    for ax, panel in zip(axes[0], panels, strict=True):
        sel = [r for r in rows if panel is None or r.get(panel_key) == panel]
        for arm in arms:
            steps = sorted({r["step"] for r in sel if r["arm"] == arm})
            if not steps:
                continue
            vals = [[r[metric] for r in sel if r["arm"] == arm and r["step"] == s] for s in steps]
            m = np.array([np.mean(v) for v in vals])
            sd = np.array([np.std(v) for v in vals])
            ax.plot(steps, m, marker="o", label=arm, color=colours[arm])
            ax.fill_between(steps, m - sd, m + sd, alpha=0.15, color=colours[arm])
        ax.set_xlabel("gradient steps")
        ax.set_ylabel(ylabel)
        if panel is not None:
            ax.set_title(panel)
        if ylim is not None:
            ax.set_ylim(*ylim)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    save_figure(fig, path)


def plot_final_bars(
    finals: dict[str, list[float]],
    path: Path,
    *,
    ylabel: str,
    title: str = "",
    ylim: tuple[float, float] | None = (0.0, 1.0),
) -> None:
    """Bars of the mean final score per arm (in the given order), std error bars and one dot per seed."""
    plt = _pyplot()
    arms = [a for a, v in finals.items() if v]
    colours = arm_colours(list(finals))
    fig, ax = plt.subplots(figsize=(max(5.0, 0.75 * len(arms) + 1.5), 4))
    x = np.arange(len(arms))
    means = [float(np.mean(finals[a])) for a in arms]
    stds = [float(np.std(finals[a])) for a in arms]
    ax.bar(x, means, yerr=stds, capsize=3, color=[colours[a] for a in arms], alpha=0.85)
    for i, a in enumerate(arms):
        ax.scatter(np.full(len(finals[a]), i) + np.linspace(-0.15, 0.15, len(finals[a])), finals[a],
                   color="k", s=10, zorder=3)
        ax.text(i, means[i] + stds[i] + 0.01, f"{means[i]:.2f}", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(x, arms, rotation=40, ha="right", fontsize=8)
    ax.set_ylabel(ylabel)
    if title:  # wrapped to the figure's width, so a long title on a narrow figure is not cut off
        import textwrap

        width = max(30, int(fig.get_figwidth() * 11))
        ax.set_title("\n".join(textwrap.wrap(title, width)), fontsize=9)
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.grid(axis="y", alpha=0.3)
    save_figure(fig, path)


def plot_vzz_panels(panels: Sequence[tuple[str, Any, np.ndarray, Sequence[int]]], path: Path, *, xlabel: str,
                    width: float, height: float, extra: Callable[[Any], None] | None = None, legend: int = 8,
                    grid: bool = False) -> None:
    """V(s_t, z, z) along a trajectory for a few intentions z = s_t (``picks``), one panel per
    ``(title, ICVF, trajectory, picks)``; ``extra`` draws one more panel after them."""
    plt = _pyplot()
    n = len(panels) + (extra is not None)
    fig, axes = plt.subplots(1, n, figsize=(width * n, height), squeeze=False)
    for ax, (title, model, traj, picks) in zip(axes[0], panels, strict=False):
        for t in picks:
            z = np.repeat(traj[t : t + 1], len(traj), axis=0)
            ax.plot(model.value(traj, z, z), label=f"z = s_{t}")
            ax.axvline(t, color="grey", lw=0.5, ls=":")
        ax.set_title(title)
        ax.set_xlabel(xlabel)
        ax.legend(fontsize=legend)
        if grid:
            ax.grid(alpha=0.3)
    if extra is not None:
        extra(axes[0][-1])
    save_figure(fig, path)


def write_summary(summary: dict[str, Any], out: Path, results: list[dict[str, Any]], t0: float, *,
                  report_only: bool = False) -> float:
    """Add the wall time and the units' summed time to ``summary`` and write ``out/summary.json``; a report
    rebuilt with ``report_only`` keeps the run's own ``seconds`` (its time goes to ``report_seconds``).
    Returns this call's seconds since ``t0``."""
    seconds = round(time.perf_counter() - t0, 1)
    previous = out / "summary.json"
    if report_only and previous.is_file():
        summary["seconds"] = json.loads(previous.read_text()).get("seconds", seconds)
        summary["report_seconds"] = seconds
    else:
        summary["seconds"] = seconds
    summary["unit_seconds"] = round(sum(r["rows"][-1]["seconds"] for r in results), 1)
    write_json(out / "summary.json", summary)
    return seconds


def metrics_rows(results: list[dict[str, Any]], out: Path) -> list[dict[str, Any]]:
    """Every unit's evaluation rows, in order, also written to ``out/metrics.csv``."""
    rows = [r for res in results for r in res["rows"]]
    write_metrics_csv(rows, out / "metrics.csv")
    return rows


def finish_report(out: Path, results: list[dict[str, Any]], t0: float, log: Log, summary: dict[str, Any], table: str,
                  *, report_only: bool = False, **extra: Any) -> dict[str, Any]:
    """``out/table.md`` and ``out/summary.json``; returns the run's result (summary, table, ``extra``)."""
    write_text(out / "table.md", table)
    seconds = write_summary(summary, out, results, t0, report_only=report_only)
    log(f"[report] ({seconds:.0f} s)")
    return {"summary": summary, "table": table, **extra}


def run_experiment(cfg: Any, out: str | Path, log: Log, *, report_only: bool,
                   finished: Callable[[Path], list[dict[str, Any]]],
                   stages: Callable[[dict[str, Any], Path, float], list[dict[str, Any]]],
                   report: Callable[..., dict[str, Any]], freeze: bool = False) -> dict[str, Any]:
    """A run's skeleton: the results folder, then either the report of the units ``finished(out)`` holds
    (``report_only``: no training, cache keys not checked) or the config written to ``config.yaml`` (with
    the code's provenance when ``freeze``), the ``stages(cfg_dict, out, t0)`` giving the downstream units'
    results, and ``report(cfg, out, results, t0, log, report_only=...)``."""
    from sb3_icvf.experiments.framework.units import freeze_code

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if report_only:
        return report(cfg, out, finished(out), t0, log, report_only=True)
    cfg_dict = (freeze_code(cfg) if freeze else cfg).to_dict()
    write_config_yaml(out, cfg_dict)
    return report(cfg, out, stages(cfg_dict, out, t0), t0, log)


def ridge_r2(x: np.ndarray, targets: dict[str, np.ndarray], test: np.ndarray, lam: float = 1.0) -> dict[str, float]:
    """Held-out R^2 of ridge probes (standardised features) of each target; columns averaged."""
    x = np.asarray(x, dtype=np.float64)
    mu, sd = feature_scale(x[~test])
    design = np.c_[(x - mu) / sd, np.ones(len(x))]
    a = design[~test]
    gram = a.T @ a + lam * np.eye(a.shape[1])
    out = {}
    for name, y in targets.items():
        coef = np.linalg.solve(gram, a.T @ y[~test])
        resid = design[test] @ coef - y[test]
        out[name] = float(np.mean(1.0 - resid.var(axis=0) / y[test].var(axis=0)))
    return out


__all__ = ["arm_colours", "arms_by_tasks", "feature_scale", "finish_report", "markdown_table", "mean_std",
           "metrics_rows", "plot_final_bars", "plot_learning_curves", "plot_vzz_panels", "read_metrics",
           "ridge_r2", "run_experiment", "save_figure", "summary_entries", "write_config_yaml",
           "write_metrics_csv", "write_summary", "write_text"]
