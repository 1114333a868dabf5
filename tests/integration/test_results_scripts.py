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


def test_atari_pretraining_curve_from_a_changed_init_measures_resumes_and_redraws(tmp_path: Path) -> None:
    """make_init.py changes a checkpoint's settings at step 0 (same initialisation); curve.py trains it to each
    target, measures the probes, resumes from the checkpoint and redraws; bad changes are named."""
    import gymnasium as gym
    import numpy as np
    import torch as th

    from sb3_icvf.data.offline import OfflineDataset
    from sb3_icvf.data.passive import PassiveDataset
    from sb3_icvf.icvf import ICVF

    folder = ROOT / "docs/results/atari_pretraining_curve"
    rng = np.random.default_rng(0)
    n, episode = 240, 60
    obs = np.cumsum(rng.standard_normal((n, 3)).astype(np.float32) * 0.1, axis=0)
    ends = np.zeros(n, dtype=bool)
    ends[episode - 1 :: episode] = True
    passive = tmp_path / "passive.npz"
    PassiveDataset.from_arrays(obs, ends).save_npz(passive)
    actions = (obs[:, 0] > np.median(obs[:, 0])).astype(np.int64)  # a rule of the frame, for the probe to read
    probe = tmp_path / "probe.npz"
    OfflineDataset.from_arrays(obs, actions, np.zeros(n, np.float32), np.zeros(n, bool), episode_ends=ends,
                               action_space=gym.spaces.Discrete(2)).save_npz(probe)
    scout = tmp_path / "scout.pt"
    ICVF(PassiveDataset.from_npz(passive), {"hidden_dims": (16, 8), "batch_size": 16}, seed=3).fit(4).save(scout)
    init = tmp_path / "init.pt"
    run = lambda *a, **kw: subprocess.run([sys.executable, *map(str, a)], cwd=ROOT, capture_output=True,  # noqa: E731
                                          text=True, **kw)
    made = run(folder / "make_init.py", scout, passive, init, "layer_norm=true", "goal_mode=atari")
    assert made.returncode == 0, made.stderr
    start = ICVF.load(init)
    assert start.num_timesteps == 0 and start.config.layer_norm and start.config.goal_mode == "atari"
    fresh = ICVF(PassiveDataset.from_npz(passive), {"hidden_dims": (16, 8)}, seed=3)  # the scout at step 0
    th.testing.assert_close(start.network.phi.weight0, fresh.network.phi.weight0, atol=0, rtol=0)
    bad = run(folder / "make_init.py", scout, passive, tmp_path / "x.pt", "layer_nrom=true")
    assert bad.returncode != 0 and "unknown ICVF setting 'layer_nrom'" in bad.stderr
    out = tmp_path / "curve"
    base = [folder / "curve.py", "--passive", passive, "--probe", probe, "--checkpoint", init, "--out", out,
            "--window", 20]
    assert run(*base, "--targets", 5).returncode == 0
    done = run(*base, "--targets", 5, 10)  # resumes at 5 steps
    assert done.returncode == 0, done.stderr
    rows = json.loads((out / "curve.json").read_text())
    assert [r["steps"] for r in rows] == [0, 5, 10] and rows[2]["train_seconds"] >= rows[1]["train_seconds"]
    assert 0.0 <= rows[-1]["action_probe"] <= 1.0 and rows[-1]["vzz_argmax_offset"] <= 10
    assert ICVF.load(init).num_timesteps == 10 and "untimed_steps" not in rows[-1]
    ahead = ICVF.load(init, dataset=PassiveDataset.from_npz(passive))  # a stopped invocation's last checkpoint
    ahead.fit(total_steps=13, checkpoint_path=init)
    assert run(*base, "--targets", 15).returncode == 0
    rows = json.loads((out / "curve.json").read_text())
    assert rows[-1]["steps"] == 15 and rows[-1]["untimed_steps"] == 3 and "untimed_steps" not in rows[1]
    assert "(+3 steps untimed)" in (out / "table.md").read_text()
    assert (out / "curve.csv").read_text().splitlines()[0].endswith(",untimed_steps")
    (out / "curve.png").unlink()
    assert run(folder / "curve.py", "--passive", passive, "--probe", probe, "--checkpoint", init, "--out", out,
               "--targets", 10, "--plot-only").returncode == 0
    assert (out / "curve.png").is_file() and (out / "table.md").read_text().count("\n") == 6
    floor = run(folder / "majority.py", f"Toy={probe}", "--out", tmp_path / "majority.json")  # the probe's floor
    assert floor.returncode == 0, floor.stderr
    toy = json.loads((tmp_path / "majority.json").read_text())["Toy"]
    assert 0 < toy["majority_accuracy"] <= 1 and abs(sum(toy["test_action_shares"]) - 1) < 1e-9


def test_constant_floor_scores_constant_actions_and_a_units_constant_twin(tmp_path: Path) -> None:
    """constant_floor.py: constant actions on the swap's evaluation episodes, and a unit beside its own mean
    action held constant (an untrained IQL here), into one JSON with the best constant action; a missing model
    is named."""
    from sb3_icvf.algos import IQL
    from sb3_icvf.experiments import embodiment_swap as es

    config = ROOT / "zoo_configs/experiments/embodiment_swap_smoke.yml"
    sets = ["--set", "downstream.eval_episodes=2"]
    cfg = es.SwapConfig.from_yaml(config)
    unit = tmp_path / "unit.zip"
    IQL("MlpPolicy", es.make_env(cfg.data), seed=0, device="cpu").save(unit)
    script = ROOT / "docs/results/embodiment_swap_pixels_headroom/constant_floor.py"
    run = subprocess.run([sys.executable, str(script), "--config", str(config), *sets, "--speeds", "0", "1",
                          "--unit", f"untrained={unit}", "--json", str(tmp_path / "floor.json")],
                         cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    out = json.loads((tmp_path / "floor.json").read_text())
    labels = [r["label"] for r in out["rows"]]
    assert labels == ["constant", "constant", "untrained", "untrained (its mean action, held)"]
    assert out["best_constant"]["eval_score"] == max(r["eval_score"] for r in out["rows"][:2])
    assert all(0 <= r["eval_score"] <= 1 for r in out["rows"]) and len(out["rows"][2]["action_std"]) == 3
    missing = subprocess.run([sys.executable, str(script), "--config", str(config), *sets, "--speeds",
                              "--unit", f"x={tmp_path / 'nope.zip'}", "--json", str(tmp_path / "f.json")],
                             cwd=tmp_path, capture_output=True, text=True)
    assert missing.returncode != 0 and "--unit x: no model at" in missing.stderr


def test_closed_loop_follows_the_expert_on_its_states_and_on_the_units_own(tmp_path: Path) -> None:
    """closed_loop.py: a unit's actions against the expert's on the expert's states and on its own rollouts (an
    untrained IQL here: a correlation in [-1, 1] or None per dimension, a gap per dimension); a missing model is
    named."""
    from sb3_icvf.algos import IQL
    from sb3_icvf.experiments import embodiment_swap as es

    config = ROOT / "zoo_configs/experiments/embodiment_swap_smoke.yml"
    cfg = es.SwapConfig.from_yaml(config)
    unit = tmp_path / "unit.zip"
    IQL("MlpPolicy", es.make_env(cfg.data), seed=0, device="cpu").save(unit)
    script = ROOT / "docs/results/embodiment_swap_pixels_headroom/closed_loop.py"
    run = subprocess.run([sys.executable, str(script), "--config", str(config), "--episodes", "1",
                          "--unit", f"untrained={unit}", "--json", str(tmp_path / "loop.json")],
                         cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    out = json.loads((tmp_path / "loop.json").read_text())
    assert out["episodes"] == 1 and 0 <= out["expert_score"] <= 1
    unit_out = out["units"]["untrained"]
    assert 0 <= unit_out["own_score"] <= 1 and unit_out["own_steps"] > 0
    for part in ("expert_states", "own_states"):
        dims = len(unit_out[part]["corr"])
        assert dims == len(unit_out[part]["mean_abs_gap"]) == cfg_action_dims(cfg)
        assert all(c is None or -1 <= c <= 1 for c in unit_out[part]["corr"])
        assert all(g >= 0 for g in unit_out[part]["mean_abs_gap"])
    missing = subprocess.run([sys.executable, str(script), "--config", "embodiment_swap_smoke", "--unit",  # a name
                              f"x={tmp_path / 'nope.zip'}", "--json", str(tmp_path / "f.json")],
                             cwd=tmp_path, capture_output=True, text=True)
    assert missing.returncode != 0 and "--unit x: no model at" in missing.stderr


def cfg_action_dims(cfg: object) -> int:
    """The swap's Gripper action size (speed, turn, fingers)."""
    from sb3_icvf.experiments import embodiment_swap as es

    return int(es.make_env(cfg.data).action_space.shape[0])


def test_headroom_collect_rows_tests_the_oracle_against_the_frame_blind_floor(tmp_path: Path) -> None:
    """collect_rows.py: the scout table and summary from unit records; with --floor, each evaluated unit's
    constant twin in the table and whether the oracle clears the best frame-blind score."""
    def unit(name: str, scores: list[float]) -> str:
        rows = [{"seed": 100, "step": 100 * (i + 1), "eval_score": v, "eval_score_std": 0.1, "seconds": 1.0 + i}
                for i, v in enumerate(scores)]
        (tmp_path / name).write_text(json.dumps({"rows": rows}))
        return str(tmp_path / name)

    floor = tmp_path / "floor.json"
    floor.write_text(json.dumps({"rows": [
        {"label": "constant", "eval_score": 0.2, "action": [1, 0, -1]},
        {"label": "v/oracle", "eval_score": 0.37, "action_std": [0, 0, 0]},
        {"label": "v/oracle (its mean action, held)", "eval_score": 0.37, "action": [0.3, 0, -1]}]}))
    script = ROOT / "docs/results/embodiment_swap_pixels_headroom/collect_rows.py"
    run = subprocess.run([sys.executable, str(script), str(tmp_path / "out"), f"v:none:IQL:{unit('n.json', [0, 0.01])}",
                          f"v:oracle:IQL:{unit('o.json', [0.1, 0.37])}", "--floor", str(floor)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    summary = json.loads((tmp_path / "out/summary.json").read_text())
    assert summary["v/oracle_at_least_3x_none"] and not summary["v/oracle_at_least_0.5"]
    assert summary["frame_blind_floor"] == 0.37 and summary["v/oracle_above_frame_blind_floor"] is False
    table = (tmp_path / "out/table.md").read_text().splitlines()
    assert table[0].endswith("frame-blind twin |") and table[3].endswith("| 0.370 |") and table[2].endswith("| - |")
