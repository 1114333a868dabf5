"""Resumable units and the worker pool: a run is stages of units (datasets, pre-trainings, downstream
learners), each cached under its key and saved as it goes, so a rerun reuses what is done and a stopped
one resumes; :func:`map_jobs` spreads a stage's units over processes."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from sb3_icvf.data.io import write_json
from sb3_icvf.experiments.framework import cache as caching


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


def stage(log: Callable[[str], None], line: str, t0: float, fn: Callable, jobs: list[tuple], workers: int) -> list[Any]:
    """One stage of a run: ``[line] (seconds since t0)`` in the log, then ``fn`` over ``jobs`` (:func:`map_jobs`)."""
    log(f"{line} ({time.perf_counter() - t0:.0f} s)")
    return map_jobs(fn, jobs, workers)


def worker_threads() -> None:
    """One torch thread per unit (the units run side by side in processes)."""
    import torch as th

    th.set_num_threads(1)


def pretrain_unit(path: Path, steps: int, make: Callable[[], Any]) -> str:
    """Pre-train (or resume, or reuse) one representation checkpointed at ``path``; ``make()`` builds the
    pretrainer. ``fit`` checkpoints every tenth of ``steps``, so a stopped one continues; ``steps=0`` saves
    the initialisation. A ``.done`` file beside it (with its provenance) marks it finished."""
    done = path.with_suffix(".done")
    if done.exists():
        caching.note_reuse(path, json.loads(done.read_text()).get("provenance"))
        return str(path)
    model = make()
    if steps == 0:
        model.save(path)
    else:
        model.fit(steps, checkpoint_path=path, checkpoint_interval=max(1, steps // 10), log_interval=0)
    write_json(done, {"steps": steps, "provenance": caching.provenance()})
    return str(path)


def finished_unit(path: Path, key: str) -> dict[str, Any] | None:
    """The finished unit at ``path`` when its key is ``key`` (reused, with a line if other code made it);
    None when there is none, or (with a line saying so) when it was made under another key."""
    if not path.exists():
        return None
    done = json.loads(path.read_text())
    if done.get("key") == key:
        caching.note_reuse(path, done.get("provenance"))
        return done
    print(caching.stale_unit_line(path, done, key))
    return None


def run_unit(path: Path, key: str, compute: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """A downstream unit: the finished one of the same key at ``path``, else ``compute()`` with the code's
    provenance added, written to ``path``."""
    done = finished_unit(path, key)
    if done is not None:
        return done
    result = {**compute(), "provenance": caching.provenance()}
    write_json(path, result)
    return result


def finished_units(paths: Iterable[Path], runs: Path, *, allow_missing: bool,
                   log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """The finished units at ``paths`` (under ``runs``), whatever their keys, for a report rebuilt from them.
    Missing units are an error, unless ``allow_missing`` (then they are named in the log, and the report
    says how many seeds each cell holds); none at all is always one."""
    found, missing = [], []
    for path in paths:
        if path.exists():
            found.append(json.loads(path.read_text()))
        else:
            missing.append(path.name)
    if missing and not (allow_missing and found):
        raise FileNotFoundError(f"report_only: {len(missing)} units have not run yet in {runs}: {missing[:5]}"
                                + ("" if found else " (none has: no finished units; run the experiment first)"))
    if not found:
        raise FileNotFoundError(f"report_only: no finished units in {runs}; run the experiment first")
    if missing:
        log(f"[report] {len(missing)} units have not run yet and are left out: {', '.join(missing)}")
    return found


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
    model is kept at :func:`final_model_path` with its rows beside it (``*.final.json``), and the partial files
    removed: a finished unit of the same key and steps is not trained again, whichever run folder asks for it.
    Returns the evaluation rows: ``row`` plus ``step``, the metrics ``evaluate(model)`` returns and ``seconds``.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    partial_rows = partial.with_suffix(".json")
    final = final_model_path(partial)  # kept for probes and diagnoses of a finished unit (``Algo.load``)
    final_rows = final.with_suffix(".json")
    if final.exists() and final_rows.exists():
        kept = json.loads(final_rows.read_text())
        if kept.get("key") == key and kept.get("rows") and kept["rows"][-1]["step"] == steps:
            return kept["rows"]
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
    tmp = final.with_name(final.stem + ".tmp.zip")
    tmp.parent.mkdir(parents=True, exist_ok=True)
    model.save(tmp)
    os.replace(tmp, final)
    write_json(final_rows, {"key": key, "rows": rows})  # (atomic) after the model: rows never without it
    partial.unlink(missing_ok=True)
    partial_rows.unlink(missing_ok=True)
    return rows


def train_learner_unit(
    *, algo_cls: type, env: Any, data: Any, extra: dict[str, Any], make_kwargs: Callable[[], dict[str, Any]],
    **unit: Any,
) -> list[dict[str, Any]]:
    """:func:`train_offline_unit` of the SB3 offline learner ``algo_cls`` on ``data``, on the CPU: built with
    ``make_kwargs()`` (policy, seed, policy_kwargs and the algorithm's keywords) and ``extra`` (the
    regulariser's ``passive_dataset`` and ``representation_alpha``, or nothing), or resumed from its partial
    save with the same data. ``unit``: :func:`train_offline_unit`'s other keywords."""

    def build() -> Any:
        return algo_cls(env=env, dataset=data, device="cpu", **make_kwargs(), **extra)

    def resume(partial: Path) -> Any:
        model = algo_cls.load(partial, env=env, device="cpu")
        model.set_dataset(data)
        if extra:
            model.set_passive_dataset(extra["passive_dataset"], extra["representation_alpha"])
        return model

    return train_offline_unit(build=build, resume=resume, **unit)


def freeze_code(cfg: Any) -> Any:
    """Record in ``cfg.code`` the code the run starts with (its provenance; kept where already set)."""
    cfg.code = cfg.code or dict(caching.provenance())
    return cfg


__all__ = ["final_model_path", "finished_unit", "finished_units", "freeze_code", "map_jobs", "pretrain_unit",
           "run_unit", "stage", "train_learner_unit", "train_offline_unit", "worker_threads"]
