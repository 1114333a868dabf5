"""The names experiments used to import from here, now in :mod:`sb3_icvf.experiments.framework` (config,
cache, units, report, script): kept importable from this module."""

from __future__ import annotations

from sb3_icvf.experiments.framework.cache import code_version, config_key
from sb3_icvf.experiments.framework.config import (
    PretrainConfig,
    apply_overrides,
    check_keys,
    choice,
    load_config,
    sections_from_dict,
)
from sb3_icvf.experiments.framework.report import (
    arm_colours,
    feature_scale,
    mean_std,
    plot_final_bars,
    plot_learning_curves,
    read_metrics,
    ridge_r2,
    summary_entries,
    write_metrics_csv,
    write_summary,
)
from sb3_icvf.experiments.framework.script import run_experiment_script
from sb3_icvf.experiments.framework.units import (
    _exit_with_parent,
    final_model_path,
    map_jobs,
    train_offline_unit,
)

__all__ = [
    "PretrainConfig",
    "_exit_with_parent",
    "apply_overrides",
    "arm_colours",
    "check_keys",
    "choice",
    "code_version",
    "config_key",
    "feature_scale",
    "final_model_path",
    "load_config",
    "map_jobs",
    "mean_std",
    "plot_final_bars",
    "plot_learning_curves",
    "read_metrics",
    "ridge_r2",
    "run_experiment_script",
    "sections_from_dict",
    "summary_entries",
    "train_offline_unit",
    "write_metrics_csv",
    "write_summary",
]
