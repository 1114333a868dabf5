"""Scripts that made committed results folders, run on the smoke configs (their output shape, resume, redraw)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_pixels_pretraining_curve_trains_probes_resumes_and_redraws(tmp_path: Path) -> None:
    script = ROOT / "docs/results/pixels_pretraining_curve/curve.py"
    out, ckpt = tmp_path / "run", tmp_path / "ck.pt"
    base = [sys.executable, str(script), "--config", "embodiment_swap_smoke", "--set",
            f"cache_dir={tmp_path / 'cache'}", "--probe-steps", "10", "--checkpoint", str(ckpt), "--out", str(out)]
    subprocess.run([*base, "--targets", "10"], check=True, cwd=ROOT, capture_output=True)
    subprocess.run([*base, "--targets", "10", "20"], check=True, cwd=ROOT, capture_output=True)  # resumes at 10
    state = json.loads((out / "curve.json").read_text())
    assert [r["steps"] for r in state["rows"]] == [10, 20]
    assert state["arm"] == "icvf_cross" and state["rows"][1]["train_seconds"] >= state["rows"][0]["train_seconds"]
    assert -1.0 <= state["rows"][0]["value_head_r2_standardised"] <= 1.0
    (out / "curve.png").unlink()
    subprocess.run([sys.executable, str(script), "--out", str(out), "--plot-only"], check=True, cwd=ROOT)
    assert (out / "curve.png").is_file() and (out / "table.md").read_text().count("\n") == 4
    bad = subprocess.run([*base, "--targets", "10", "--arm", "none"], cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode != 0 and "pre-trains nothing" in bad.stderr


def test_value_head_probe_needs_vs_head() -> None:
    import pytest

    from sb3_icvf.experiments import embodiment_swap as es

    cfg = es.SwapConfig.from_dict({"arms": ["none"], "downstream": {
        "algo": "cqlsac", "net_arch": {"pi": [8], "qf": [8]}}})
    with pytest.raises(ValueError, match="no vf entry"):
        es.value_head_layers(cfg)
    iql = es.SwapConfig.from_dict({"arms": ["none"], "downstream": {"net_arch": {"pi": [8], "qf": [8], "vf": [4, 5]}}})
    assert es.value_head_layers(iql) == (4, 5)
