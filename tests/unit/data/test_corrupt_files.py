"""Every loader, given a truncated (first 1000 bytes) or empty copy of a real file, names the file and says
it is truncated or corrupt (a CorruptFileError), and the command line prints that as one line."""

from __future__ import annotations

import gzip
import pickle
import re
import shutil
import struct
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from sb3_icvf.checkpoint import load_checkpoint
from sb3_icvf.cli import main
from sb3_icvf.data import OfflineDataset, PassiveDataset, io
from sb3_icvf.errors import CorruptFileError
from sb3_icvf.extractor import PretrainedFeaturesExtractor, pretrained_policy_kwargs
from sb3_icvf.icvf import ICVF

KEEP = 1000  # bytes kept of a real file: its beginning, as an interrupted copy or download leaves it


def damaged(path: Path, tmp_path: Path) -> list[Path]:
    """Two damaged copies of ``path``, under the same file name: its first KEEP bytes, and an empty file."""
    data = path.read_bytes()
    assert len(data) > KEEP, f"{path} is too small to be cut: {len(data)} bytes"
    out = []
    for label, content in (("cut", data[:KEEP]), ("empty", b"")):
        target = tmp_path / label / path.name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(content)
        out.append(target)
    return out


def corrupt(target: Path) -> Any:
    """pytest.raises for a CorruptFileError whose message names ``target``."""
    return pytest.raises(CorruptFileError, match=re.escape(str(target)) + r" is truncated or corrupt")


def _offline(n: int = 300) -> OfflineDataset:
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((n, 6)).astype(np.float32)
    ends = np.zeros(n, dtype=bool)
    ends[49::50] = True
    return OfflineDataset.from_arrays(
        obs, rng.standard_normal((n, 2)).astype(np.float32), rng.standard_normal(n).astype(np.float32),
        ends, np.zeros(n, dtype=bool), next_observations=np.roll(obs, -1, axis=0),
    )


# ----------------------------------------------------------------------------------------------- errors


def test_the_error_names_the_file_on_one_line(tmp_path) -> None:
    err = CorruptFileError(tmp_path / "x.npz", "npz file", "first line\nsecond line")
    assert str(err) == f"npz file {tmp_path / 'x.npz'} is truncated or corrupt (first line)"
    assert isinstance(err, ValueError) and err.path == tmp_path / "x.npz"
    again = pickle.loads(pickle.dumps(err))  # crosses process boundaries intact
    assert str(again) == str(err) and again.path == err.path


# -------------------------------------------------------------------------------------------------- npz


@pytest.mark.parametrize("compress", [False, True], ids=["stored", "compressed"])
def test_npz_loaders(tmp_path, compress) -> None:
    real = tmp_path / "data.npz"
    _offline().save_npz(real, compress=compress)
    for bad in damaged(real, tmp_path):
        for read in (
            io.npz_keys,
            lambda p: io.read_npz(p),
            lambda p: io.npz_memmap(p, "observations"),
            PassiveDataset.from_npz,
            OfflineDataset.from_npz,
        ):
            with corrupt(bad):
                read(bad)


def test_npz_with_a_damaged_member(tmp_path) -> None:
    """An intact zip directory over damaged member data is corrupt too, memory-mapped or read."""
    real = tmp_path / "data.npz"
    _offline().save_npz(real)
    data = bytearray(real.read_bytes())
    offset = zipfile.ZipFile(real).getinfo("observations.npy").header_offset
    name_len, extra_len = struct.unpack("<HH", data[offset + 26 : offset + 30])
    start = offset + 30 + name_len + extra_len
    assert data[start : start + 6] == b"\x93NUMPY"
    data[start : start + 6] = b"\x00" * 6  # the .npy magic of the observations
    bad = tmp_path / "bad.npz"
    bad.write_bytes(bytes(data))
    with corrupt(bad):
        PassiveDataset.from_npz(bad)
    with corrupt(bad):
        PassiveDataset.from_npz(bad, mmap=False)


def test_a_plain_npy_is_no_npz(tmp_path) -> None:
    path = tmp_path / "data.npz"
    with open(path, "wb") as f:
        np.save(f, np.zeros(3))
    with pytest.raises(CorruptFileError, match="a single .npy array, not an npz archive"):
        PassiveDataset.from_npz(path)


def test_ogbench_maze_npz(tmp_path) -> None:
    from sb3_icvf.collect.maze_loaders import load_maze_dataset, load_ogbench_maze

    real = tmp_path / "pointmaze-medium-navigate-v0.npz"
    n = 200
    io.save_npz(real, {"observations": np.zeros((n, 2), np.float32), "actions": np.zeros((n, 2), np.float32),
                       "terminals": np.r_[np.zeros(n - 1), 1.0].astype(np.float32)})
    for bad in damaged(real, tmp_path):
        with corrupt(bad):
            load_ogbench_maze(bad)
        with corrupt(bad):
            load_maze_dataset(bad)


def test_zoo_datasets(tmp_path) -> None:
    from sb3_icvf.zoo.datasets import load_offline_dataset, load_passive_dataset

    real = tmp_path / "data.npz"
    _offline().save_npz(real)
    for bad in damaged(real, tmp_path):
        with corrupt(bad):
            load_offline_dataset(str(bad), verbose=0)
        with corrupt(bad):
            load_passive_dataset(str(bad), verbose=0)


# ----------------------------------------------------------------------------------------------- Minari


def _minari_dataset(dataset_id: str, dict_obs: bool = False) -> Path:
    """A real local Minari dataset (hdf5) of three 40-step episodes; returns its data folder."""
    rng = np.random.default_rng(0)
    episodes = []
    for _ in range(3):
        xy = rng.uniform(-0.5, 0.5, (41, 2))
        if dict_obs:
            obs = {"observation": np.c_[xy, np.zeros((41, 2))], "achieved_goal": xy, "desired_goal": xy * 0}
        else:
            obs = rng.standard_normal((41, 3)).astype(np.float32)
        episodes.append({"observations": obs, "actions": rng.uniform(-1, 1, (40, 2)).astype(np.float32),
                         "rewards": np.zeros(40), "terminations": np.zeros(40, bool),
                         "truncations": np.r_[np.zeros(39, bool), True]})
    if dict_obs:
        box = spaces.Box(-np.inf, np.inf, (2,), np.float64)
        obs_space = spaces.Dict({"observation": spaces.Box(-np.inf, np.inf, (4,), np.float64),
                                 "achieved_goal": box, "desired_goal": box})
    else:
        obs_space = spaces.Box(-np.inf, np.inf, (3,), np.float32)
    root = io.write_minari_dataset(dataset_id, episodes, (obs_space, spaces.Box(-1, 1, (2,), np.float32)))
    return root / "data"


@pytest.mark.parametrize("name", ["main_data.hdf5", "metadata.json"])
def test_minari_loaders(minari_root, tmp_path, name) -> None:
    data = _minari_dataset("tests/corrupt-v0")
    real = data / name
    if name == "metadata.json":  # small: keep the first half instead of the first KEEP bytes
        cuts = [real.read_bytes()[: real.stat().st_size // 2], b""]
    else:
        cuts = [real.read_bytes()[:KEEP], b""]
    original = real.read_bytes()
    for content in cuts:
        real.write_bytes(content)
        for read in (PassiveDataset.from_minari, OfflineDataset.from_minari):
            with corrupt(real):
                read("tests/corrupt-v0")  # by id
            with corrupt(real):
                read(data.parent)  # by folder
    real.write_bytes(original)
    assert len(PassiveDataset.from_minari("tests/corrupt-v0")) == 3 * 41


def test_minari_errors_keep_what_is_not_corruption(minari_root) -> None:
    with pytest.raises(FileNotFoundError, match="unknown Minari dataset"):
        PassiveDataset.from_minari("tests/absent-v0")


def test_d4rl_maze_loader(minari_root) -> None:
    pytest.importorskip("gymnasium_robotics")
    from sb3_icvf.collect.maze_loaders import load_d4rl_maze

    data = _minari_dataset("D4RL/pointmaze/umaze-v2", dict_obs=True)
    real = data / "main_data.hdf5"
    real.write_bytes(real.read_bytes()[:KEEP])
    with corrupt(real):
        load_d4rl_maze("D4RL/pointmaze/umaze-v2")


# ------------------------------------------------------------------------------------------ DQN Replay


def test_dqn_replay(tmp_path) -> None:
    from sb3_icvf.data.dqn_replay import REPLAY_ARRAYS, load_dqn_replay, replay_file

    m = 100
    rng = np.random.default_rng(0)
    arrays = {
        "$store$_observation": rng.integers(0, 256, (m, 6, 5), dtype=np.uint8),
        "$store$_action": np.zeros(m, np.int32),
        "$store$_reward": np.zeros(m, np.float32),
        "$store$_terminal": (np.arange(m) % 10 == 9).astype(np.uint8),
        "add_count": np.array(m - 1),
        "invalid_range": np.array([(m - 2 + i) % m for i in range(5)]),
    }
    run = tmp_path / "replay_logs"
    run.mkdir()
    for name in REPLAY_ARRAYS:
        with gzip.open(replay_file(run, name, 0), "wb") as f:
            np.save(f, arrays[name], allow_pickle=False)
    assert len(load_dqn_replay(run, 0, padding=0)) > 0  # the real files load
    real = replay_file(run, "$store$_observation", 0)
    original = real.read_bytes()
    for content in (original[:KEEP], b""):
        real.write_bytes(content)
        with corrupt(real):
            load_dqn_replay(run, 0, padding=0)


# ---------------------------------------------------------------------------------------------- videos


@pytest.fixture
def video_dir(tmp_path) -> Path:
    """Real videos of 40 frames: a.mkv (MJPG: its header first) and b.mp4 (mp4v: its index last)."""
    cv2 = pytest.importorskip("cv2")
    folder = tmp_path / "videos"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for name, fourcc in (("a.mkv", "MJPG"), ("b.mp4", "mp4v")):
        writer = cv2.VideoWriter(str(folder / name), cv2.VideoWriter_fourcc(*fourcc), 30, (96, 72))
        assert writer.isOpened()
        for _ in range(40):
            writer.write(rng.integers(0, 255, (72, 96, 3), dtype=np.uint8))
        writer.release()
    return folder


@pytest.mark.parametrize("video_id", ["a", "b"])
def test_videos(tmp_path, video_dir, video_id) -> None:
    from sb3_icvf.data.videos import CorruptVideoError, VideoSpec, find_video, ingest_videos

    real = find_video(video_dir, video_id)
    for bad in damaged(real, tmp_path):
        with corrupt(bad) as info:
            ingest_videos([VideoSpec(video_id)], bad.parent, strict=True)
        assert isinstance(info.value, CorruptVideoError) and f"video '{video_id}'" in str(info.value)
        shutil.copy(find_video(video_dir, "a" if video_id == "b" else "b"), bad.parent)
        result = ingest_videos([VideoSpec("a"), VideoSpec("b")], bad.parent)  # skipped unless strict
        assert [v for v, _ in result.skipped] == [video_id] and "is truncated or corrupt" in result.skipped[0][1]


def test_a_video_cut_in_the_middle(tmp_path, video_dir) -> None:
    """A file that opens and decodes but ends well before its announced length is truncated: always an error."""
    from sb3_icvf.data.videos import VideoSpec, ingest_videos

    real = video_dir / "a.mkv"
    cut = tmp_path / "cut" / "a.mkv"
    cut.parent.mkdir()
    cut.write_bytes(real.read_bytes()[: real.stat().st_size // 2])
    with pytest.raises(CorruptFileError, match=re.escape(str(cut)) + r" is truncated or corrupt .*announces 40 frames"):
        ingest_videos([VideoSpec("a")], cut.parent)
    assert len(ingest_videos([VideoSpec("a", end_frame=15)], cut.parent).dataset) == 15  # the part asked for is there
    with pytest.raises(CorruptFileError, match="announces 40 frames"):
        ingest_videos([VideoSpec("a", start_frame=30)], cut.parent)


# ------------------------------------------------------------------------------------------ checkpoints


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    obs = np.random.default_rng(0).standard_normal((160, 4)).astype(np.float32)
    ends = np.zeros(len(obs), dtype=bool)
    ends[39::40] = True
    path = tmp_path_factory.mktemp("ckpt") / "icvf.pt"
    ICVF(PassiveDataset.from_arrays(obs, ends), {"hidden_dims": (16, 8), "batch_size": 16}).fit(2).save(path)
    return path


def test_checkpoint_loaders(tmp_path, checkpoint) -> None:
    space = gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)
    for bad in damaged(checkpoint, tmp_path):
        for read in (
            load_checkpoint,
            ICVF.load,
            lambda p: PretrainedFeaturesExtractor(space, checkpoint=str(p)),
            pretrained_policy_kwargs,
        ):
            with corrupt(bad):
                read(bad)


def test_ant_controller(tmp_path) -> None:
    from sb3_icvf.collect.ant_controller import DEFAULT_CONTROLLER_PATH, AntController

    if not DEFAULT_CONTROLLER_PATH.is_file():
        pytest.skip("the shipped controller is not in this checkout")
    for bad in damaged(DEFAULT_CONTROLLER_PATH, tmp_path):
        with corrupt(bad):
            AntController.load(bad)


# --------------------------------------------------------------------------------------------------- CLI


def _one_line_error(capsys, path: Path) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert str(path) in err and "is truncated or corrupt" in err, err
    return err


def test_cli_pretrain_on_a_truncated_npz(tmp_path, capsys) -> None:
    real = tmp_path / "data.npz"
    _offline().save_npz(real)
    for bad in damaged(real, tmp_path):
        assert main(["pretrain", "--data", str(bad), "--out", str(tmp_path / "o.pt"), "--steps", "2"]) != 0
        assert _one_line_error(capsys, bad).startswith("sb3-icvf pretrain: error: npz file")
    assert not (tmp_path / "o.pt").exists()


def test_cli_pretrain_resuming_a_truncated_checkpoint(tmp_path, capsys, checkpoint) -> None:
    real = tmp_path / "data.npz"
    _offline().save_npz(real)
    bad, _ = damaged(checkpoint, tmp_path)
    assert main(["pretrain", "--data", str(real), "--out", str(bad), "--steps", "2"]) != 0
    _one_line_error(capsys, bad)


def test_cli_videos_strict(tmp_path, capsys, video_dir) -> None:
    bad, _ = damaged(video_dir / "b.mp4", tmp_path)
    manifest = tmp_path / "m.yaml"
    manifest.write_text("videos:\n  - {game: Pong, video_id: b}\n")
    args = ["collect", "videos", "--manifest", str(manifest), "--video-dir", str(bad.parent), "--out", str(tmp_path / "v.npz")]
    assert main([*args, "--strict", "--no-progress"]) != 0
    _one_line_error(capsys, bad)
