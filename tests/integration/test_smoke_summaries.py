"""Behaviour kept across refactors: each experiment's smoke run, through the registry, gives the
``summary.json`` values stored in ``tests/data/smoke_summaries/`` (made by the code before the experiments
moved onto one framework). Times and provenance are left out; floats must agree to 1% (:data:`REL`): the stored
copies were made on one CPU, and on another the float32 rounding of training moves some results by up to 0.7%
(seen: the gridworld's random-walk rank correlations, Pendulum's learned return), while a change of behaviour
moves them further, or changes a count or a key, which must match exactly.

The CQLSAC smoke runs shrunk by :data:`CQLSAC_OVERRIDES` (its full size takes minutes on one core); the
stored copy was made at the same sizes.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from sb3_icvf.experiments import get_experiment
from sb3_icvf.experiments.framework.config import load_config

ROOT = Path(__file__).resolve().parents[2]
STORED = ROOT / "tests" / "data" / "smoke_summaries"
CONFIGS = ROOT / "zoo_configs" / "experiments"
CQLSAC_OVERRIDES = ["seeds=[0]", "downstream.steps=200", "downstream.eval_interval=100",
                    "downstream.arm_settings.bc_expert.steps=200"]
#: (stored name, experiment, smoke config file or None for the config class's ``smoke()``, overrides)
SMOKES = [
    ("embodiment_swap_smoke", "embodiment_swap", "embodiment_swap_smoke.yml", []),
    ("embodiment_swap_cqlsac_smoke", "embodiment_swap", "embodiment_swap_cqlsac_smoke.yml", CQLSAC_OVERRIDES),
    ("antmaze_smoke", "maze", "antmaze_smoke.yml", []),
    ("atari_smoke", "atari", "atari_smoke.yml", []),
    ("gridworld_smoke", "gridworld", None, []),
    ("offline_sanity_smoke", "offline_sanity", None, []),
]


def timing_or_provenance(key: str) -> bool:
    """Keys whose values are wall times (or rates of them) or the code's provenance: never reproducible."""
    return "seconds" in key or key.endswith("steps_per_s") or key in ("code", "provenance", "commit")


#: relative (and absolute) tolerance of a stored float
REL = 1e-2


def assert_same_values(got: dict[str, Any], want: dict[str, Any], rel: float = REL) -> None:
    """The same keys (times and provenance left out) and values; floats to ``rel``, NaN equal to NaN."""
    got = {k: v for k, v in got.items() if not timing_or_provenance(k)}
    want = {k: v for k, v in want.items() if not timing_or_provenance(k)}
    assert sorted(got) == sorted(want), f"keys differ: {sorted(set(got) ^ set(want))}"
    bad = {}
    for key, w in want.items():
        g = got[key]
        if isinstance(w, float) or isinstance(g, float):
            same = (math.isnan(w) and math.isnan(g)) or math.isclose(g, w, rel_tol=rel, abs_tol=rel)
        else:
            same = g == w
        if not same:
            bad[key] = (g, w)
    assert not bad, f"values differ (got, stored): {bad}"


@pytest.mark.parametrize(("stored", "name", "config", "overrides"), SMOKES, ids=[s[0] for s in SMOKES])
def test_smoke_summary_matches_the_stored_copy(tmp_path: Path, stored: str, name: str, config: str | None,
                                               overrides: list[str]) -> None:
    import torch

    torch.set_num_threads(1)
    exp = get_experiment(name)
    if config is None:
        cfg = exp.config_cls.smoke()
    else:
        assert config == exp.smoke_config or name == "embodiment_swap"
        cfg = load_config(exp.config_cls, CONFIGS / config, [*overrides, f"cache_dir={tmp_path / 'cache'}"])
    out = tmp_path / "out"
    result = exp.run(cfg, out, log=lambda _: None)
    written = json.loads((out / "summary.json").read_text())
    assert_same_values(written, result["summary"], rel=0.0)
    assert_same_values(written, json.loads((STORED / f"{stored}.json").read_text()))


def test_the_comparison_ignores_times_and_catches_changes() -> None:
    stored = {"a/mean": 0.5, "n": 2, "seconds": 3.0, "unit_seconds": 1.0, "steps_per_s": 9.0}
    assert_same_values({"a/mean": 0.5 + 1e-12, "n": 2, "seconds": 7.0}, stored)
    with pytest.raises(AssertionError, match="values differ"):
        assert_same_values({"a/mean": 0.51, "n": 2}, stored)
    with pytest.raises(AssertionError, match="keys differ"):
        assert_same_values({"a/mean": 0.5}, stored)
