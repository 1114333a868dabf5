"""Smoke runs of the offline-learner scripts: real (tiny) collection, training, evaluation and timing."""

from __future__ import annotations

import json
import math

SANITY_KEYS = (
    "cartpole_behaviour_return",
    "cartpole_learned_return",
    "pendulum_behaviour_return",
    "pendulum_learned_return",
)
BENCH_KEYS = (
    "iql_steps_per_s",
    "sac_steps_per_s",
    "iql_ratio_vs_sb3_sac",
    "cql_qrdqn_steps_per_s",
    "qrdqn_steps_per_s",
    "cql_qrdqn_ratio_vs_sb3_qrdqn",
)


def test_offline_sanity_smoke(tmp_path):
    from scripts.offline_sanity import main

    out = tmp_path / "sanity.json"
    res = main(["--smoke", "--json", str(out), "--out", str(tmp_path / "run")])
    data = json.loads(out.read_text())
    for key in SANITY_KEYS:
        assert key in data and math.isfinite(data[key])
        assert data[key] == res[key]
    # CartPole returns count balanced steps (1..500); Pendulum's are -16.3..0 per step over 200 steps
    for key in SANITY_KEYS[:2]:
        assert 1.0 <= data[key] <= 500.0
    for key in SANITY_KEYS[2:]:
        assert -16.3 * 200 <= data[key] <= 0.0
    assert json.loads((tmp_path / "run" / "metrics.json").read_text()) == res
    assert json.loads((tmp_path / "run" / "config.json").read_text())["cartpole_steps"] == 300


def test_bench_offline_smoke(tmp_path):
    from scripts.bench_offline import main

    out = tmp_path / "bench.json"
    res = main(["--smoke", "--json", str(out)])
    data = json.loads(out.read_text())
    assert set(data) == set(BENCH_KEYS)
    for key in BENCH_KEYS:
        assert math.isfinite(data[key]) and data[key] > 0
        assert data[key] == res[key]
    assert data["iql_ratio_vs_sb3_sac"] == data["iql_steps_per_s"] / data["sac_steps_per_s"]
    assert data["cql_qrdqn_ratio_vs_sb3_qrdqn"] == data["cql_qrdqn_steps_per_s"] / data["qrdqn_steps_per_s"]
