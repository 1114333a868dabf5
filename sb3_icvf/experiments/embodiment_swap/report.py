"""The embodiment swap's report and run: the table of final eval_scores per arm, learning curves, bars,
V(s, z, z), the linear probes and ``summary.json``; :func:`run_embodiment_swap` runs every stage first."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from sb3_icvf.data.io import write_json
from sb3_icvf.experiments.embodiment_swap.arms import ARMS, EMBODIMENTS, TARGET, TASK, pretrains
from sb3_icvf.experiments.embodiment_swap.config import SwapConfig
from sb3_icvf.experiments.embodiment_swap.probes import plot_vzz, run_probes
from sb3_icvf.experiments.embodiment_swap.stages import (
    collect_one,
    collect_specs,
    downstream_one,
    pretrain_one,
    pretrain_path,
    unit_path,
)
from sb3_icvf.experiments.framework import units
from sb3_icvf.experiments.framework.report import (
    finish_report,
    metrics_rows,
    plot_final_bars,
    plot_learning_curves,
    run_experiment,
    summary_entries,
)


def plot_curves(rows: list[dict[str, Any]], arms: Sequence[str], path: Path) -> None:
    """Mean +- std over seeds of eval_score against gradient steps, one line per arm."""
    plot_learning_curves(rows, arms, path, metric="eval_score", ylabel="eval_score (TestLayout)")


def summarise(results: list[dict[str, Any]], arms: Sequence[str]) -> tuple[dict[str, float], str]:
    """``summary.json`` entries and the markdown table (mean +- std of the final eval_score per arm)."""
    summary: dict[str, float] = {}
    lines = ["| arm | final eval_score (mean +- std over seeds) | seeds | labelled transitions | gradient steps | mode |",
             "|---|---|---|---|---|---|"]
    for arm in arms:
        finals = [r["final"] for r in results if r["arm"] == arm]
        if not finals:
            continue
        summary.update(summary_entries(TASK, arm, finals))
        m, sd = summary[f"{TASK}/{arm}/mean"], summary[f"{TASK}/{arm}/std"]
        first = next(r for r in results if r["arm"] == arm)
        mode = f"{first['setting']['mode']}, {first['setting']['placement']}" if pretrains(arm) else "-"
        mode += ", [s, phi(s)]" if first["setting"].get("raw_state") else ""
        if ARMS[arm].learner == "rlv":
            mode = f"RLV: + {first.get('relabelled', 0)} relabelled passive transitions"
        if first.get("algo") == "cqlsac":  # (units from before algo existed are IQL's)
            mode = f"CQLSAC; {mode}" if mode != "-" else "CQLSAC"
        steps = first["setting"].get("steps", first["rows"][-1]["step"])
        lines.append(f"| {arm} | {m:.3f} +- {sd:.3f} | {len(finals)} | {first['labelled']} | {steps} | {mode} |")
    return summary, "\n".join(lines) + "\n"


def finished_units(cfg: SwapConfig, out: Path, log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """The finished units of ``out/runs`` for the config's arms and seeds, whatever their keys; missing ones
    are named in the log (a stopped run's report then says, per arm, how many seeds it holds)."""
    paths = [unit_path(out, a, s) for s in cfg.seeds for a in cfg.arms]
    return units.finished_units(paths, out / "runs", allow_missing=True, log=log)


def _stages(cfg: SwapConfig, cfg_dict: dict[str, Any], out: Path, t0: float,
            log: Callable[[str], None]) -> list[dict[str, Any]]:
    """collect, pretrain, downstream: the downstream units' results."""
    bodies = sorted({TARGET, *(b for a in cfg.arms for b in (ARMS[a].passive or ()))}, key=EMBODIMENTS.index)
    specs = [s for b in bodies for s in collect_specs(cfg.data, b)]
    log(f"[collect] {len(specs)} datasets ({', '.join(bodies)})")
    units.map_jobs(collect_one, [(Path(cfg.cache_dir), s) for s in specs], cfg.workers)
    pre = [(a, s) for a in cfg.arms if pretrains(a) for s in cfg.pretrain.run_seeds(cfg.seeds)]
    pre = list({pretrain_path(cfg, a, s): (a, s) for a, s in pre}.values())  # variants share a pre-training
    units.stage(log, f"[pretrain] {len(pre)} pre-training runs of {cfg.pretrain.steps} steps", t0,
                pretrain_one, [(cfg_dict, a, s) for a, s in pre], cfg.workers)
    jobs = [(cfg_dict, str(out), a, s) for s in cfg.seeds for a in cfg.arms]
    return units.stage(log, f"[downstream] {len(jobs)} runs of {cfg.downstream.steps} steps", t0,
                       downstream_one, jobs, cfg.workers)


def run_embodiment_swap(cfg: SwapConfig, out: str | Path, log: Callable[[str], None] = print, *,
                        report_only: bool = False) -> dict[str, Any]:
    """Run every stage (reusing cached ones) and write the results folder; returns the summary.

    ``report_only`` rebuilds the report from the units finished in ``out/runs`` (no training, cache keys
    not checked), e.g. for a run stopped before its last seed."""
    return run_experiment(cfg, out, log, report_only=report_only,
                          finished=lambda o: finished_units(cfg, o, log),
                          stages=lambda d, o, t0: _stages(cfg, d, o, t0, log), report=_report)


def _report(cfg: SwapConfig, out: Path, results: list[dict[str, Any]], t0: float, log: Callable[[str], None],
            *, report_only: bool = False) -> dict[str, Any]:
    """metrics.csv, table.md, learning curves, V(s, z, z) along an expert episode, probes, summary.json."""
    rows = metrics_rows(results, out)
    summary, table = summarise(results, cfg.arms)
    ckpts = {a: str(pretrain_path(cfg, a, cfg.seeds[0])) for a in cfg.arms if pretrains(a) and not ARMS[a].pretrain_from}
    ckpts = {a: c for a, c in ckpts.items() if Path(c).exists()}
    plot_curves(rows, cfg.arms, out / "learning_curves.png")
    finals = {a: [r["final"] for r in results if r["arm"] == a] for a in cfg.arms}
    seeds = sorted({r["seed"] for r in results})
    plot_final_bars(finals, out / "final_scores.png", ylabel="final eval_score (TestLayout)",
                    title=f"{cfg.name}: mean final eval_score, seeds {seeds} (dots: one per seed)")
    probes: dict[str, float] = {}
    if ckpts:
        icvf_ckpts = {a: c for a, c in ckpts.items() if ARMS[a].method == "icvf"}  # the ones with a V(s, z, z)
        if icvf_ckpts:
            plot_vzz(cfg, icvf_ckpts, out / "vzz_expert_episode.png")
        probes = run_probes(cfg, ckpts)
        write_json(out / "probes.json", probes)
        names = [t for t in ("return", "debris_to_goal", "robot_xy", "heading", "debris_xy")
                 if any(k.endswith(f"_{t}_r2") for k in probes)]
        table += "\nLinear probes (held-out R^2, ridge on standardised features; Gripper data; seed-"
        table += f"{cfg.pretrain.run_seed(cfg.seeds[0], cfg.seeds)} representations):\n\n| features | " + " | ".join(f"{t} R^2" for t in names) + " |\n"
        table += "|---" * (len(names) + 1) + "|\n"
        for fname in dict.fromkeys(k[: -len("_return_r2")] for k in probes if k.endswith("_return_r2")):
            vals = [probes.get(f"{fname}_{t}_r2", float("nan")) for t in names]
            table += f"| {fname} | " + " | ".join(f"{v:.3f}" for v in vals) + " |\n"
    return finish_report(out, results, t0, log, summary, table, report_only=report_only, probes=probes)


__all__ = [
    "finished_units", "plot_curves", "run_embodiment_swap", "summarise"
]
