"""Smoke runs of the scripts and the CLI: small configs, real training, real checks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sb3_icvf.cli import main as cli_main
from sb3_icvf.data import PassiveDataset

GRIDWORLD_SMOKE = ["--set", "steps=1500", "--set", "n_transitions=20000", "--set", "workers=1"]


def test_gridworld_smoke_learned_beats_random(tmp_path, capsys):
    out = tmp_path / "grid"
    assert cli_main(["experiment", "run", "gridworld", "--out", str(out), *GRIDWORLD_SMOKE]) == 0
    assert "| spearman_vzz |" in capsys.readouterr().out
    res = json.loads((out / "summary.json").read_text())
    for key in (
        "spearman_vzz",
        "probe_rel_error",
        "probe_rel_error_svd",
        "probe_rel_error_random",
        "probe_rel_error_no_intent",
        "probe_rel_error_random_walk",
        "probe_rel_error_no_intent_random_walk",
        "steps",
        "seconds",
    ):
        assert key in res
    assert res["steps"] == 1500
    # a few hundred steps already make phi far more predictive of goal values than random init
    assert res["probe_rel_error"] < res["probe_rel_error_random"] - 0.2
    assert res["spearman_vzz"] > 0.2
    assert res["probe_rel_error_svd"] < 0.1
    assert (out / "gridworld_icvf.png").stat().st_size > 10_000


def test_the_old_gridworld_command_says_what_replaced_it(tmp_path, capsys, monkeypatch):
    from sb3_icvf.experiments.gridworld import GridworldConfig

    calls = []
    monkeypatch.setattr("sb3_icvf.experiments.gridworld.run_gridworld",
                        lambda cfg, out: calls.append(cfg) or {"seconds": 0.0, **dict.fromkeys(
                            ("spearman_vzz", "probe_rel_error", "probe_rel_error_svd", "probe_rel_error_random",
                             "probe_rel_error_no_intent"), 0.5)})
    assert cli_main(["gridworld", "--smoke", "--steps", "7", "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert captured.err.strip() == ("sb3-icvf gridworld is deprecated; use sb3-icvf experiment run gridworld "
                                    "[--config FILE] [--set steps=N] [--out DIR]")
    assert calls == [GridworldConfig(**{**vars(GridworldConfig.smoke()), "steps": 7})]
    assert json.loads(captured.out.strip().splitlines()[-1])["spearman_vzz"] == 0.5


def test_bench_smoke(tmp_path):
    from scripts.bench_pretrain import main

    out = tmp_path / "bench.json"
    res = main(["--smoke", "--json", str(out)])
    data = json.loads(out.read_text())
    for key in ("gemm_gflops", "state_steps_per_s", "state_utilisation", "image_steps_per_s", "image_utilisation"):
        assert data[key] > 0
        assert data[key] == res[key]
    for method in ("vip", "cpc", "curl", "apv"):  # the comparison methods on the same two configs
        assert data[f"{method}_state_steps_per_s"] > 0 and data[f"{method}_image_steps_per_s"] > 0


def test_bench_mixed_precision_check_on_cpu(tmp_path):
    from scripts.bench_pretrain import main

    res = main(["--smoke", "--methods", "", "--device", "cpu", "--mixed-precision-check", "state"])
    assert res["device"] == "cpu" and "state_gpu_peak_mib" not in res  # GPU figures only on a GPU
    for key in ("fp32_steps_per_s", "bf16_steps_per_s", "fp32_final_loss", "bf16_final_loss"):
        assert res[f"state_{key}"] > 0
    assert res["state_bf16_loss_rel_diff"] < 0.1  # bf16 autocast trains the same loss
    assert "image_bf16_final_loss" not in res


def _npz(tmp_path):
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((600, 5)).astype(np.float32)
    ends = np.zeros(600, dtype=bool)
    ends[99::100] = True
    path = tmp_path / "data.npz"
    PassiveDataset.from_arrays(obs, ends).save_npz(path)
    return path


def test_cli_pretrain_and_resume(tmp_path, capsys):
    data = _npz(tmp_path)
    ckpt = tmp_path / "icvf.pt"
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("hidden_dims: [16, 8]\nbatch_size: 32\n")
    args = ["pretrain", "--data", str(data), "--out", str(ckpt), "--config", str(cfg), "--log-interval", "10"]
    assert cli_main([*args, "--steps", "20", "--set", "learning_rate=1e-3"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["steps"] == 20
    assert cli_main([*args, "--steps", "30", "--set", "learning_rate=1e-3"]) == 0  # resumes at 20
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["steps"] == 30


@pytest.mark.parametrize("method", ["vip", "cpc", "curl", "apv"])
def test_cli_pretrain_another_method(tmp_path, capsys, method):
    from sb3_icvf.methods import load_pretrainer

    data = _npz(tmp_path)
    ckpt = tmp_path / f"{method}.pt"
    args = ["pretrain", "--method", method, "--data", str(data), "--out", str(ckpt), "--log-interval", "0",
            "--set", "hidden_dims=[16,8]", "--set", "batch_size=16"]
    assert cli_main([*args, "--steps", "3"]) == 0
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert line["method"] == method and line["steps"] == 3 and line["features_dim"] == 8
    loaded = load_pretrainer(ckpt, device="cpu")
    assert type(loaded).METHOD == method  # noqa: SIM300
    assert cli_main([*args, "--steps", "5"]) == 0  # resumes its own checkpoint
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["steps"] == 5
    # resuming another method's checkpoint is an error that names both
    code = cli_main(["pretrain", "--data", str(data), "--out", str(ckpt), "--steps", "6", "--log-interval", "0",
                     "--set", "hidden_dims=[16,8]", "--set", "batch_size=16"])
    assert code == 2
    err = capsys.readouterr().err
    assert method in err and "icvf" in err.lower()
    assert cli_main([*args, "--steps", "6", "--shard"]) == 2
    assert "--shard" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # an unknown method: argparse lists the valid ones
        cli_main(["pretrain", "--method", "byol", "--data", str(data), "--out", str(ckpt), "--steps", "1"])
    assert "invalid choice: 'byol' (choose from 'apv', 'cpc', 'curl', 'icvf', 'vip')" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--set", "hidden_dim=4"], "unknown ICVF config keys"),
        (["--set", "novalue"], "key=value"),
        (["--config", "missing.yaml"], "config file not found"),
    ],
)
def test_cli_bad_input(tmp_path, capsys, extra, message):
    data = _npz(tmp_path)
    code = cli_main(["pretrain", "--data", str(data), "--out", str(tmp_path / "x.pt"), "--steps", "5", *extra])
    assert code == 2
    assert message in capsys.readouterr().err


def test_cli_missing_dataset(tmp_path, capsys):
    code = cli_main(["pretrain", "--data", str(tmp_path / "nope.npz"), "--out", str(tmp_path / "x.pt"), "--steps", "5"])
    assert code == 2
    assert "nope.npz" in capsys.readouterr().err


def test_bench_cuda_without_a_gpu_is_a_clear_error(capsys):
    import torch as th

    from scripts.bench_pretrain import main

    if th.cuda.is_available():
        pytest.skip("a GPU is present")
    with pytest.raises(SystemExit):
        main(["--smoke", "--device", "cuda", "--methods", ""])
    assert "no CUDA device is visible" in capsys.readouterr().err


def test_representation_spread_script(tmp_path, capsys):
    """A fresh and a trained checkpoint of two methods: every row has its steps and spread, ICVF rows V's range."""
    from scripts.representation_spread import main as spread_main

    data = _npz(tmp_path)
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("hidden_dims: [16, 8]\nbatch_size: 32\n")
    ckpts = []
    for method, steps in (("icvf", 10), ("vip", 5)):
        ckpts.append(tmp_path / f"{method}.pt")
        assert cli_main(["pretrain", "--method", method, "--data", str(data), "--out", str(ckpts[-1]),
                         "--config", str(cfg), "--steps", str(steps)]) == 0
    out = tmp_path / "spread.json"
    rows = spread_main(["--data", str(data), *map(str, ckpts), "--frames", "40", "--json", str(out)])
    assert json.loads(out.read_text()) == rows
    icvf, vip = rows[str(ckpts[0])], rows[str(ckpts[1])]
    assert (icvf["steps"], vip["steps"]) == (10, 5)
    assert icvf["feature_spread"] > 0 and vip["feature_spread"] > 0
    assert icvf["vzz_range"] >= 0 and "vzz_range" not in vip
    with pytest.raises(SystemExit):
        spread_main(["--data", str(tmp_path / "missing.npz"), str(ckpts[0])])
    assert "does not exist" in capsys.readouterr().err


def test_bench_step_parts_smoke(tmp_path):
    from scripts.bench_step_parts import PARTS, main

    out = tmp_path / "parts.json"
    res = main(["--smoke", "--json", str(out)])
    data = json.loads(out.read_text())
    assert data == pytest.approx(res)
    assert sum(data[f"{p}_share"] for p in PARTS) == pytest.approx(1.0)
    assert all(data[f"{p}_ms"] > 0 for p in PARTS) and data["pad"] == 4
