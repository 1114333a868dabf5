"""What a new user meets in ``sb3-icvf pretrain``: threads, --help, --overwrite, resuming, --set errors, foreign files."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch as th

from sb3_icvf.checkpoint import is_sb3_model_zip, load_checkpoint
from sb3_icvf.cli import build_parser, main, parse_set_items
from sb3_icvf.data import PassiveDataset
from sb3_icvf.icvf import ICVF

SMALL = ["--set", "hidden_dims=[16,8]", "--set", "batch_size=32", "--set", "ensemble_size=1"]
ROOT = Path(__file__).resolve().parents[2]


def _npz(tmp_path: Path, rows: int = 300) -> Path:
    """A tiny passive dataset: float32 5-vectors, episodes of 50 rows."""
    obs = np.random.default_rng(0).standard_normal((rows, 5)).astype(np.float32)
    path = tmp_path / "data.npz"
    PassiveDataset.from_arrays(obs, np.arange(rows) % 50 == 49).save_npz(path)
    return path


def _run(tmp_path: Path, *extra: str, out: str = "icvf.pt") -> int:
    """``sb3-icvf pretrain`` on the tiny dataset, checkpointing to ``tmp_path / out``."""
    args = ["pretrain", "--data", str(_npz(tmp_path)), "--out", str(tmp_path / out), "--log-interval", "0"]
    return main([*args, *extra])


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    """The single stderr line of a failed command (no traceback)."""
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith("sb3-icvf pretrain: error: "), err
    return err


def _summary(capsys: pytest.CaptureFixture[str]) -> dict:
    """The JSON line a successful ``pretrain`` prints last."""
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


# ----------------------------------------------------------------------------- 1. threads
def test_one_torch_thread_by_default(tmp_path, capsys, monkeypatch):
    calls: list[int] = []
    monkeypatch.setattr(th, "set_num_threads", calls.append)
    assert build_parser().parse_args(["pretrain", "--data", "d", "--out", "o", "--steps", "1"]).num_threads == 1
    assert _run(tmp_path, "--steps", "2", *SMALL) == 0
    assert calls == [1]
    assert _run(tmp_path, "--steps", "2", "--num-threads", "3") == 0  # finished: returned at once, threads set first
    assert _run(tmp_path, "--steps", "2", "--num-threads", "-1") == 0  # torch's default: left alone
    assert calls == [1, 3]


# ----------------------------------------------------------------------------- 2. --help
def test_help_describes_the_data_format_and_resuming(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["pretrain", "--help"])
    text = capsys.readouterr().out
    for words in (
        "observations   (N, ...) float32", "uint8 images: (N, C, H, W) channel-first", "(N, H, W) grayscale",
        "int64", "episode_ends   (N,) bool", "True at the last row of each episode", "dones", "timeouts",
        ".npy folder", "observations.npy and episode_ends.npy", "Minari dataset", "--obs-key",
        "--set hidden_dims=[64,64]", "--overwrite", "--steps or more", "left unchanged", "--num-threads 1",
        "memory-mapped",
    ):
        assert words in text, words
    assert "learning_rate, adam_eps, batch_size" in text  # the ICVF's keys are listed


def test_the_format_the_help_gives_trains(tmp_path, capsys):
    """The epilog's own example: float32 observations and a bool per row, True at each episode's last row."""
    np.savez(tmp_path / "data.npz", episode_ends=np.arange(300) % 100 == 99,
             observations=np.random.randn(300, 4).astype(np.float32))
    assert main(["pretrain", "--data", str(tmp_path / "data.npz"), "--out", str(tmp_path / "icvf.pt"), "--steps", "2",
                 "--log-interval", "0", *SMALL]) == 0
    assert _summary(capsys)["steps"] == 2


# ----------------------------------------------------------------------------- 3. --overwrite, finished runs
def test_a_finished_checkpoint_is_left_unchanged(tmp_path, capsys):
    ckpt = tmp_path / "icvf.pt"
    assert _run(tmp_path, "--steps", "3", *SMALL) == 0
    capsys.readouterr()
    before = ckpt.read_bytes()
    assert _run(tmp_path, "--steps", "3") == 0
    captured = capsys.readouterr()
    assert ckpt.read_bytes() == before
    note = captured.err.strip().splitlines()
    assert len(note) == 1 and "already trained for 3 steps" in note[0] and "left unchanged" in note[0], note
    assert "--steps above 3" in note[0] and "--overwrite" in note[0]
    line = json.loads(captured.out.strip().splitlines()[-1])
    assert line == {"checkpoint": str(ckpt), "method": "icvf", "steps": 3, "features_dim": 8, "unchanged": True}


def test_overwrite_trains_afresh(tmp_path, capsys):
    ckpt = tmp_path / "icvf.pt"
    assert _run(tmp_path, "--steps", "3", *SMALL) == 0
    assert _run(tmp_path, "--steps", "2", "--overwrite", "--set", "hidden_dims=[16,4]", "--set", "batch_size=16") == 0
    assert _summary(capsys) == {"checkpoint": str(ckpt), "method": "icvf", "steps": 2, "features_dim": 4}
    saved = load_checkpoint(ckpt)
    assert saved["num_timesteps"] == 2 and saved["config"]["hidden_dims"] == [16, 4]
    ckpt.write_bytes(b"not a checkpoint")  # --overwrite replaces any file, without reading it
    assert _run(tmp_path, "--steps", "2", "--overwrite", *SMALL) == 0
    assert load_checkpoint(ckpt)["num_timesteps"] == 2


# ----------------------------------------------------------------------------- 4. resume keeps the config
def test_resume_takes_the_checkpoints_config(tmp_path, capsys):
    ckpt = tmp_path / "icvf.pt"
    assert _run(tmp_path, "--steps", "3", *SMALL, "--set", "learning_rate=1e-3") == 0
    assert _run(tmp_path, "--steps", "5") == 0  # no --set repeated
    assert _summary(capsys)["steps"] == 5
    config = load_checkpoint(ckpt)["config"]
    assert config["hidden_dims"] == [16, 8] and config["learning_rate"] == 1e-3 and config["batch_size"] == 32
    assert _run(tmp_path, "--steps", "6", "--set", "hidden_dims=[16,8]") == 0  # agreeing keys are fine
    assert _summary(capsys)["steps"] == 6


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--set", "learning_rate=2e-3"], ["learning_rate=0.002 (the checkpoint has 0.001)", "--overwrite"]),
        (["--set", "hidden_dims=[16,16]"], ["hidden_dims=[16, 16] (the checkpoint has [16, 8])"]),
        (["--preset", "image"], ["encoder='impala' (the checkpoint has 'mlp')"]),
        (["--set", "batch_size=16"], ["batch_size differs", "global batch of 32", "this run's is 16"]),
        (["--method", "vip"], ["holds a 'icvf' checkpoint, not 'vip'", "--method icvf"]),
    ],
)
def test_resume_with_a_conflicting_setting_names_it(tmp_path, capsys, extra, words):
    assert _run(tmp_path, "--steps", "2", *SMALL, "--set", "learning_rate=1e-3") == 0
    capsys.readouterr()
    before = (tmp_path / "icvf.pt").read_bytes()
    assert _run(tmp_path, "--steps", "4", *extra) == 2
    err = _one_line_error(capsys)
    for word in words:
        assert word in err, err
    assert (tmp_path / "icvf.pt").read_bytes() == before


# ----------------------------------------------------------------------------- 5. --set errors
@pytest.mark.parametrize(
    ("item", "words"),
    [
        ("novalue", ["--set expects key=value, got 'novalue'", "--set hidden_dims=[64,64]"]),
        ("=3", ["--set expects key=value"]),
        ("hidden_dims=[64,64", ["--set hidden_dims=[64,64:", "hidden_dims does not parse", "--set hidden_dims=[64,64]"]),
        ("hidden_dims=64", ["hidden_dims is a list of integers", "--set hidden_dims=[64,64]"]),
        ("hidden_dim=4", ["unknown ICVF config keys ['hidden_dim']", "did you mean 'hidden_dims'", "valid keys: ['encoder'"]),
        ("final_activation=maybe", ["final_activation is true or false, got 'maybe'"]),
        ("augmentation={pad:4}", ["augmentation needs a space after each colon", "augmentation={pad: 4}"]),
        ("augmentation=4", ["augmentation is a mapping"]),
        ("learning_rate=abc", ["'learning_rate' must be a float, got 'abc'"]),
    ],
)
def test_set_errors_name_the_key(tmp_path, capsys, item, words):
    assert _run(tmp_path, "--steps", "2", "--set", item) == 2
    err = _one_line_error(capsys)
    for word in words:
        assert word in err, err
    assert not (tmp_path / "icvf.pt").exists()


def test_set_values():
    from sb3_icvf.baselines import VIP

    values = parse_set_items(["hidden_dims=[64,64]", "learning_rate=1e-3", "mixed_precision=no", "min_q=false",
                              "augmentation={pad: 4}", "encoder = nature"], ICVF)
    assert values == {"hidden_dims": [64, 64], "learning_rate": "1e-3", "mixed_precision": "no", "min_q": False,
                      "augmentation": {"pad": 4}, "encoder": "nature"}
    assert ICVF.resolve_config(values).learning_rate == 1e-3
    with pytest.raises(ValueError, match=r"unknown VIP config keys \['expectile'\]"):
        parse_set_items(["expectile=0.9"], VIP)


# ----------------------------------------------------------------------------- 7. an SB3 zip is no checkpoint
@pytest.fixture()
def sb3_zip(tmp_path) -> Path:
    """A model zip written by SB3's save (PPO on CartPole, never trained)."""
    from stable_baselines3 import PPO

    path = tmp_path / "ppo.zip"
    PPO("MlpPolicy", "CartPole-v1", n_steps=16, batch_size=16, policy_kwargs={"net_arch": [8]}).save(path)
    return path


def test_an_sb3_zip_is_named_as_such(tmp_path, capsys, sb3_zip):
    import gymnasium as gym

    from sb3_icvf.extractor import PretrainedFeaturesExtractor, pretrained_policy_kwargs

    said = "is not an sb3-icvf checkpoint (it is an SB3 model zip"
    with pytest.raises(ValueError, match=re.escape(said)):
        load_checkpoint(sb3_zip)
    with pytest.raises(ValueError, match=re.escape(said)):
        PretrainedFeaturesExtractor(gym.spaces.Box(-1, 1, (4,)), checkpoint=str(sb3_zip))
    with pytest.raises(ValueError, match=re.escape(said)):
        pretrained_policy_kwargs(sb3_zip)
    assert _run(tmp_path, "--steps", "2", out=sb3_zip.name) == 2  # resuming it
    err = _one_line_error(capsys)
    assert said in err and str(sb3_zip) in err and "--overwrite" in err
    assert _run(tmp_path, "--steps", "2", *SMALL, out="icvf.pt") == 0
    assert is_sb3_model_zip(sb3_zip) and not is_sb3_model_zip(tmp_path / "icvf.pt")  # torch.save files are zips too


# ----------------------------------------------------------------------------- 8. observation dtypes
@pytest.mark.parametrize("dtype", [np.int64, np.int32, np.bool_])
def test_integer_observations_say_what_to_cast_to(tmp_path, capsys, dtype):
    path = tmp_path / "ints.npz"
    np.savez(path, observations=np.zeros((100, 3), dtype=dtype), episode_ends=np.arange(100) % 10 == 9)
    assert main(["pretrain", "--data", str(path), "--out", str(tmp_path / "o.pt"), "--steps", "2"]) == 2
    err = _one_line_error(capsys)
    for word in (str(path), f"got dtype {np.dtype(dtype)}", "observations.astype(np.float32)", "np.uint8"):
        assert word in err, err


# ----------------------------------------------------------------------------- 9. make demo
def test_make_demo_ends_with_what_the_smoke_scores_mean():
    text = (ROOT / "Makefile").read_text()
    recipe = text.split("\ndemo:", 1)[1].split("\n\n", 1)[0].splitlines()[1:]
    assert recipe[0].strip().startswith("$(BIN)/sb3-icvf experiment run embodiment_swap --config ")
    assert recipe[-1].strip().startswith("@echo ")
    assert "noise" in recipe[-1] and "docs/results/embodiment_swap_state/" in recipe[-1]
    assert (ROOT / "docs" / "results" / "embodiment_swap_state" / "table.md").is_file()
