"""``.npy`` dataset folders: chunked writes, memory-mapped reads, atomicity, Minari streamed in."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from sb3_icvf.data import PassiveDataset
from sb3_icvf.data import io as data_io
from sb3_icvf.data.npy_folder import (
    NpyFolderWriter,
    is_npy_folder,
    load_npy_folder,
    minari_to_npy_folder,
    save_npy_folder,
)


def _frames(n: int = 50) -> PassiveDataset:
    frames = np.random.default_rng(0).integers(0, 256, size=(n, 8, 8), dtype=np.uint8)
    ends = np.zeros(n, dtype=bool)
    ends[9::10] = True
    return PassiveDataset.from_arrays(frames, ends, frame_stack=4, metadata={"game": "pong"})


def test_chunked_write_round_trips_and_reads_memory_mapped(tmp_path) -> None:
    ds = _frames()
    path = save_npy_folder(ds, tmp_path / "pong", chunk_rows=7)
    assert is_npy_folder(path) and [p.name for p in tmp_path.iterdir()] == ["pong"]  # no temp folder left
    back = load_npy_folder(path)
    assert isinstance(back.observations, np.memmap) and not back.observations.flags.writeable
    assert back.observation_space == ds.observation_space and back.frame_stack == 4
    assert back.metadata == {"game": "pong"}
    rows = np.arange(len(ds))
    np.testing.assert_array_equal(back.get(rows), ds.get(rows))
    np.testing.assert_array_equal(back.episode_ends, ds.episode_ends)
    vectors = PassiveDataset.from_arrays(np.random.default_rng(1).standard_normal((30, 5)), np.zeros(30, dtype=bool))
    again = load_npy_folder(save_npy_folder(vectors, tmp_path / "vec", chunk_rows=4))
    assert again.image_layout is None and again.observations.dtype == np.float32
    np.testing.assert_array_equal(again.observations, vectors.observations)
    shard = back.rows(20, 40)  # a shard of whole episodes stays a view of the file
    assert isinstance(shard.observations, np.memmap) and len(shard) == 20


def test_writer_streams_appends_and_is_atomic(tmp_path) -> None:
    path = tmp_path / "stream"
    with NpyFolderWriter(path) as writer:
        for i in range(3):
            writer.append(np.full((4, 2), i, dtype=np.float64), [False, False, False, i == 2])
        assert not path.exists()
        writer.close()
    ds = load_npy_folder(path)
    assert ds.observations.dtype == np.float32 and len(ds) == 12 and ds.num_episodes == 1
    with pytest.raises(FileExistsError, match="exists"):
        NpyFolderWriter(path)
    with pytest.raises(ValueError, match="chunk of"), NpyFolderWriter(tmp_path / "bad") as writer:
        writer.append(np.zeros((2, 3), np.float32), [False, True])
        writer.append(np.zeros((2, 4), np.float32), [False, True])
    assert not (tmp_path / "bad").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["stream"]
    with pytest.raises(FileNotFoundError, match="no npy dataset folder"):
        load_npy_folder(tmp_path / "missing")


def test_minari_streams_into_a_folder_equal_to_the_in_memory_reader(minari_root, tmp_path) -> None:
    rng = np.random.default_rng(0)
    episodes = [
        {
            "observations": rng.standard_normal((t + 1, 3)).astype(np.float32),
            "actions": rng.standard_normal((t, 1)).astype(np.float32),
            "rewards": np.zeros(t),
            "terminations": np.zeros(t, dtype=bool),
            "truncations": np.eye(1, t, t - 1, dtype=bool)[0],
        }
        for t in (5, 8, 3)
    ]
    box = spaces.Box(-np.inf, np.inf, (3,), np.float32)
    data_io.write_minari_dataset("test/npyfolder-v0", episodes, (box, spaces.Box(-1, 1, (1,), np.float32)))
    path = minari_to_npy_folder("test/npyfolder-v0", tmp_path / "m")
    ds, ref = load_npy_folder(path), PassiveDataset.from_minari("test/npyfolder-v0")
    np.testing.assert_array_equal(ds.observations, ref.observations)
    np.testing.assert_array_equal(ds.episode_ends, ref.episode_ends)
    assert ds.metadata["minari_dataset_id"] == "test/npyfolder-v0"
