"""Collecting SweepToTop data from the CLI into npz and Minari files, reading it back, and the pictures script."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_icvf.cli import main as cli_main
from sb3_icvf.collect import SweepCollectConfig, collect_sweep_episodes
from sb3_icvf.data import OfflineDataset, PassiveDataset

pytest.importorskip("pymunk")

EPISODES = 2


def _collect(*extra: str) -> int:
    return cli_main(["collect", "sweep", "--episodes", str(EPISODES), "--no-progress", *extra])



def _check_metadata(meta: dict, obs: str, policy: str) -> None:
    assert meta["env_id"] == f"SweepToTop-Shortstick-{obs}-Allo-TestLayout-v0"
    assert meta["embodiment"] == "Shortstick"
    assert meta["policy"] == policy
    assert meta["seed"] == 3
    assert meta["episodes"] == EPISODES


@pytest.mark.parametrize("obs", ["State", "Pixels"])
@pytest.mark.parametrize("fmt", ["npz", "minari"])
def test_collect_round_trip(tmp_path, minari_root, obs, fmt):
    policy = "noisy" if obs == "State" else "expert"
    out = str(tmp_path / "d.npz") if fmt == "npz" else f"sweep/test-{obs.lower()}-v0"
    args = ["--embodiment", "shortstick", "--obs", obs.lower(), "--policy", policy, "--seed", "3"]
    assert _collect(*args, "--out", out, "--format", fmt) == 0
    if fmt == "minari":
        assert (minari_root / out / "data" / "metadata.json").is_file()
        offline, passive = OfflineDataset.from_minari(out), PassiveDataset.from_minari(out)
    else:
        offline, passive = OfflineDataset.from_npz(out), PassiveDataset.from_npz(out)

    steps = 100 * EPISODES  # Shortstick episodes are truncated after 100 steps
    assert len(offline) == steps and offline.num_episodes == EPISODES
    assert len(passive.observations) == steps + EPISODES
    assert offline.actions.shape == (steps, 2) and offline.truncations.sum() == EPISODES
    for meta in (offline.metadata, passive.metadata):
        _check_metadata(meta, obs, policy)

    # the stored observations are exactly what the env produced (frames uint8, lossless)
    cfg = SweepCollectConfig(obs=obs, policy=policy, episodes=EPISODES, seed=3)
    episodes, _, env = collect_sweep_episodes(cfg)
    env.close()
    expected = np.concatenate([ep["observations"] for ep in episodes])
    stored = np.asarray(passive.observations)
    assert stored.dtype == (np.uint8 if obs == "Pixels" else np.float32)
    np.testing.assert_array_equal(stored, expected)
    np.testing.assert_array_equal(offline.actions, np.concatenate([ep["actions"] for ep in episodes]))
    if obs == "Pixels":
        assert stored.shape[1:] == (64, 64, 3) and stored.std() > 10


def test_collect_refuses_existing_output_unless_overwrite(tmp_path, minari_root, capsys):
    out = str(tmp_path / "d.npz")
    assert _collect("--out", out, "--format", "npz", "--policy", "random") == 0
    assert _collect("--out", out, "--format", "npz") == 2
    assert "already exists" in capsys.readouterr().err
    assert _collect("--out", out, "--format", "npz", "--overwrite", "--seed", "7") == 0
    assert OfflineDataset.from_npz(out).metadata["seed"] == 7

    assert _collect("--out", "sweep/again-v0", "--policy", "random") == 0
    assert _collect("--out", "sweep/again-v0") == 2
    assert "already exists" in capsys.readouterr().err
    assert _collect("--out", "sweep/again-v0", "--overwrite", "--seed", "5") == 0
    assert OfflineDataset.from_minari("sweep/again-v0").metadata["seed"] == 5


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        ("--embodiment", "tank", "Gripper, Shortstick, Mediumstick, Longstick"),
        ("--obs", "depth", "Pixels, State"),
        ("--policy", "clever", "expert, noisy, random"),
        ("--format", "csv", "minari, npz"),
        ("--variant", "Hard", "TestLayout"),
        ("--episodes", "0", "positive"),
        ("--episodes", "-3", "positive"),
    ],
)
def test_collect_bad_input(tmp_path, minari_root, capsys, flag, value, message):
    out = tmp_path / "bad.npz"
    assert (
        cli_main(["collect", "sweep", "--episodes", "1", "--out", str(out), "--format", "npz", flag, value])
        == 2
    )
    err = capsys.readouterr().err
    assert "error" in err and message in err
    assert not out.exists()


def test_collect_bad_minari_id(minari_root, capsys):
    assert _collect("--out", "not a valid id!") == 2
    assert "Minari dataset id" in capsys.readouterr().err


def test_render_sweep_smoke(tmp_path):
    from PIL import Image

    from scripts.render_sweep import main

    written = main(["--out", str(tmp_path), "--max-steps", "5", "--gif-size", "64"])
    for size in (384, 64):
        img = np.asarray(Image.open(tmp_path / f"embodiments_{size}.png").convert("RGB"))
        assert img.shape[0] >= size and img.shape[1] >= 4 * size
        assert img.std() > 10  # not blank
    for name in ("gripper", "shortstick", "mediumstick", "longstick"):
        gif = Image.open(tmp_path / f"expert_{name}.gif")
        assert gif.size == (64, 64) and gif.n_frames >= 2
    assert len(written) == 6
