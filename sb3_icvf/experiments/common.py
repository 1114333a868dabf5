"""Pieces every experiment shares: config checks, cache keys (from :mod:`sb3_icvf.experiments.cache`), a process
pool, a resumable offline-learner unit, the metrics CSV, learning curves and ``summary.json`` rows.

Each experiment module (``embodiment_swap``, ``maze``, ...) keeps only what is its own: its data, its
arms, its evaluation and its report layout.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sb3_icvf.data.io import atomic_write, write_json
from sb3_icvf.experiments.cache import code_version, config_key
from sb3_icvf.probes import feature_scale


@dataclass
class PretrainConfig:
    """Pre-training settings: a preset, overrides of each method's config, and the step count."""

    preset: str = "state"
    steps: int = 20_000
    icvf: dict = field(default_factory=dict)  # the ICVF's config overrides
    #: the comparison methods' config overrides, by method name (vip, cpc, curl, apv): e.g. {vip: {gamma: 0.98}}
    methods: dict = field(default_factory=dict)
    per_seed: bool = True  # one pre-training per downstream seed (else one run's serves every seed)
    seed: int | None = None  # with per_seed false, the one pre-training's seed (None: the first downstream seed)

    def __post_init__(self) -> None:
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, int)):
            raise ValueError(f"pretrain.seed must be an int or null, got {self.seed!r}")
        from sb3_icvf.methods import METHODS

        if not isinstance(self.methods, dict):
            raise ValueError(f"pretrain.methods must map method names to settings, got {self.methods!r}")
        if "icvf" in self.methods:
            raise ValueError("pretrain.methods.icvf: the ICVF's settings go in pretrain.icvf")
        bad = sorted(set(self.methods) - set(METHODS))
        if bad:
            raise ValueError(f"unknown methods {bad} in pretrain.methods; valid: {sorted(set(METHODS) - {'icvf'})}")
        for name, over in [("icvf", self.icvf), *self.methods.items()]:
            if not isinstance(over, dict):
                raise ValueError(f"pretrain settings of {name} must be a mapping, got {over!r}")

    def method_settings(self, method: str) -> dict[str, Any]:
        """The config overrides of ``method``: ``icvf`` for the ICVF, ``methods[method]`` for the others."""
        return dict(self.icvf if method == "icvf" else self.methods.get(method, {}))

    def check_methods(self, used: Any, overrides: Callable[[str], dict[str, Any]] | None = None) -> None:
        """Errors when a config loads, not mid-run: settings a method's config does not take, for every method
        an arm pre-trains with and every method the section names (a subset of arms may leave some unused).
        ``overrides(method)`` gives the full override dict the experiment passes (default: :meth:`method_settings`)."""
        from sb3_icvf.methods import method_class

        named = set(self.methods) | ({"icvf"} if self.icvf else set())
        for method in sorted(set(used) | named):
            try:
                method_class(method).resolve_config((overrides or self.method_settings)(method), preset=self.preset)
            except (TypeError, ValueError) as err:
                raise ValueError(f"pretrain settings of method {method!r}: {err}") from None

    def run_seed(self, seed: int, seeds: list[int]) -> int:
        """The pre-training seed that serves downstream ``seed``: its own, or the one shared run's.

        Name ``seed`` to run a subset of a config's seeds (``--set seeds=[2]``) against the shared checkpoint
        of the whole run; without it, the subset's first seed would pre-train a second one."""
        if self.per_seed:
            return int(seed)
        return int(seeds[0] if self.seed is None else self.seed)

    def run_seeds(self, seeds: list[int]) -> list[int]:
        """The pre-training seeds a run over downstream ``seeds`` needs, in order."""
        return sorted({self.run_seed(s, seeds) for s in seeds})


def run_experiment_script(
    argv: list[str] | None, doc: str, config_cls: Any, run: Callable[..., dict[str, Any]], outputs: str,
    *, report_only: bool = False, allow_missing: bool = False, json_key: str | None = None,
) -> int:
    """The thin scripts' shared entry: ``--config``, ``--out``, ``--workers``, ``--set`` (and ``--report-only``,
    with ``allow_missing`` also ``--allow-missing``; with ``json_key``, ``--json PATH`` also writes that entry
    of the run's result, e.g. its probes)."""
    import argparse

    import yaml

    parser = argparse.ArgumentParser(description=doc.split("\n")[0])
    parser.add_argument("--config", required=True, help="experiment YAML (zoo_configs/experiments/*.yml)")
    parser.add_argument("--out", default=None, help="results folder (default results/<name>)")
    parser.add_argument("--workers", type=int, default=None, help="parallel processes (overrides the config)")
    if report_only:
        parser.add_argument("--report-only", action="store_true",
                            help="rebuild the report from the finished units in OUT/runs (no training)")
    if report_only and allow_missing:
        parser.add_argument("--allow-missing", action="store_true",
                            help="with --report-only: report the units that have finished, listing the others")
    if json_key:
        parser.add_argument("--json", default=None, metavar="PATH", help=f"also write the run's {json_key} here")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config entry")
    args = parser.parse_args(argv)
    path = Path(args.config)
    if not path.is_file():
        parser.error(f"config {path} does not exist")
    try:
        cfg = config_cls.from_dict(apply_overrides(yaml.safe_load(path.read_text()) or {}, args.set))
    except ValueError as err:
        parser.error(str(err))
    if args.workers is not None:
        cfg.workers = args.workers
    out = args.out or f"results/{cfg.name}"
    kwargs = {"report_only": True} if getattr(args, "report_only", False) else {}
    if getattr(args, "allow_missing", False):
        if not kwargs:
            parser.error("--allow-missing needs --report-only")
        kwargs["allow_missing"] = True
    result = run(cfg, out, **kwargs)
    if json_key and args.json:
        write_json(Path(args.json), result[json_key])
    print(result["table"])
    print(f"results in {out}/ ({outputs})")
    return 0


def check_keys(values: dict[str, Any], cls: type, where: str) -> None:
    """A ValueError naming keys of ``values`` that are not fields of the dataclass ``cls``."""
    valid = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(values) - set(valid))
    if unknown:
        raise ValueError(f"unknown {where} keys {unknown}; valid keys: {valid}")


def choice(value: str, valid: Sequence[str], what: str) -> str:
    """``value`` if it is one of ``valid``, else a ValueError listing them."""
    if value not in valid:
        raise ValueError(f"unknown {what} {value!r}; valid: {', '.join(valid)}")
    return value


def apply_overrides(values: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Set ``a.b=value`` entries (values parsed as YAML) in a nested config dict; unknown keys fail later."""
    import yaml

    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set needs KEY=VALUE, got {item!r}")
        *parents, leaf = key.split(".")
        node = values
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ValueError(f"--set {key}: {p!r} is not a section")
        node[leaf] = yaml.safe_load(raw)
    return values


def sections_from_dict(cls: type, values: dict[str, Any], parts: dict[str, type]) -> Any:
    """Build the dataclass ``cls`` from nested dicts, its ``parts`` sections as their own dataclasses."""
    values = dict(values)
    check_keys(values, cls, "experiment config")
    for key, sub in parts.items():
        if key in values:
            section = dict(values[key] or {})
            check_keys(section, sub, key)
            values[key] = sub(**section)
    return cls(**values)


def _exit_with_parent(parent_pid: int, poll_s: float = 1.0) -> None:
    """Pool-worker initializer: end this worker once its parent is gone (killed by a signal, say).

    A parent stopped by SIGTERM or SIGKILL runs no cleanup, and its spawned workers would go on computing
    (and writing to the cache) unseen; a daemon thread polling the parent's pid stops them within
    ``poll_s`` seconds. Units save atomically at every evaluation, so a rerun resumes from the last one.
    """
    import threading

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def map_jobs(fn: Callable, jobs: list[tuple], workers: int) -> list[Any]:
    """``[fn(*job) for job in jobs]``, in ``workers`` spawned processes when more than one (each ends
    with its parent, so a killed run leaves no workers behind)."""
    if workers <= 1 or len(jobs) <= 1:
        return [fn(*j) for j in jobs]
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                             initializer=_exit_with_parent, initargs=(os.getpid(),)) as pool:
        return list(pool.map(fn, *zip(*jobs, strict=True)))


def final_model_path(partial: Path) -> Path:
    """Where :func:`train_offline_unit` keeps a finished unit's model: beside its partial zip, ``*.final.zip``."""
    return partial.with_name(partial.stem + ".final.zip")


def train_offline_unit(
    *,
    key: str,
    partial: Path,
    steps: int,
    eval_interval: int,
    build: Callable[[], Any],
    resume: Callable[[Path], Any],
    evaluate: Callable[[Any], dict[str, float]],
    row: dict[str, Any],
) -> list[dict[str, Any]]:
    """Train an SB3 offline learner for ``steps`` gradient steps, evaluating every ``eval_interval``.

    The model is saved atomically to ``partial`` (a .zip, with the rows beside it as .json) at every
    evaluation, so a stopped unit resumes from its last one (``resume(partial)`` reloads it); the finished
    model is kept at :func:`final_model_path` and the partial files removed. Returns
    the evaluation rows: ``row`` plus ``step``, the metrics ``evaluate(model)`` returns and ``seconds``.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    partial_rows = partial.with_suffix(".json")
    rows: list[dict[str, Any]] = []
    if partial.exists() and partial_rows.exists() and json.loads(partial_rows.read_text()).get("key") == key:
        model = resume(partial)
        rows = json.loads(partial_rows.read_text())["rows"]
    else:
        model = build()
    t0 = time.perf_counter() - (rows[-1]["seconds"] if rows else 0.0)

    def record(model: Any) -> None:
        rows.append({**row, "step": int(model.num_timesteps), **evaluate(model),
                     "seconds": round(time.perf_counter() - t0, 1)})

    class _Eval(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % eval_interval == 0 or self.num_timesteps == steps:
                record(self.model)
                if self.num_timesteps < steps:
                    tmp = partial.with_name(partial.stem + ".tmp.zip")
                    tmp.parent.mkdir(parents=True, exist_ok=True)
                    self.model.save(tmp)
                    os.replace(tmp, partial)
                    write_json(partial_rows, {"key": key, "rows": rows})
            return True

    remaining = steps - model.num_timesteps
    if remaining > 0:
        model.learn(remaining, callback=_Eval(), reset_num_timesteps=False)
    if not rows or rows[-1]["step"] != steps:
        record(model)
    final = final_model_path(partial)  # kept for probes and diagnoses of a finished unit (``Algo.load``)
    tmp = final.with_name(final.stem + ".tmp.zip")
    tmp.parent.mkdir(parents=True, exist_ok=True)
    model.save(tmp)
    os.replace(tmp, final)
    partial.unlink(missing_ok=True)
    partial_rows.unlink(missing_ok=True)
    return rows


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


def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and (population) std of a list of finals."""
    return float(np.mean(values)), float(np.std(values))


def summary_entries(task: str, arm: str, finals: Sequence[float]) -> dict[str, float]:
    """The shared ``summary.json`` keys ``{task}/{arm}/mean|std|n_seeds``."""
    m, sd = mean_std(finals)
    return {f"{task}/{arm}/mean": m, f"{task}/{arm}/std": sd, f"{task}/{arm}/n_seeds": len(finals)}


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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    fig.tight_layout()
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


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


def arm_colours(arms: Sequence[str]) -> dict[str, Any]:
    """One distinct colour per arm (tab10, or tab20 past ten arms), the same in every plot of a run."""
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if len(arms) <= 10 else "tab20"]
    return {a: cmap(i % cmap.N) for i, a in enumerate(arms)}


def plot_final_bars(
    finals: dict[str, list[float]],
    path: Path,
    *,
    ylabel: str,
    title: str = "",
    ylim: tuple[float, float] | None = (0.0, 1.0),
) -> None:
    """Bars of the mean final score per arm (in the given order), std error bars and one dot per seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    fig.tight_layout()
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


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


__all__ = [
    "PretrainConfig",
    "apply_overrides",
    "check_keys",
    "choice",
    "code_version",
    "config_key",
    "arm_colours",
    "feature_scale",
    "map_jobs",
    "plot_final_bars",
    "plot_learning_curves",
    "read_metrics",
    "run_experiment_script",
    "ridge_r2",
    "sections_from_dict",
    "summary_entries",
    "train_offline_unit",
    "write_metrics_csv",
    "write_summary",
]
