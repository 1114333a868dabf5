"""Tests for PassiveDataset: layouts, episode indexing, npz and Minari round trips, validation errors."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from gymnasium import spaces

from sb3_icvf.data import PassiveDataset
from sb3_icvf.data.io import npz_memmap, write_minari_dataset

ENDS = np.array([0, 0, 1, 0, 1, 0, 0, 1], dtype=bool)  # episodes [0..2], [3..4], [5..7]


def _frames(n: int = 8, h: int = 6, w: int = 5, c: int = 3, seed: int = 0) -> np.ndarray:
    """Random uint8 HWC frames."""
    return np.random.default_rng(seed).integers(0, 256, size=(n, h, w, c), dtype=np.uint8)


def _vectors(n: int = 8, d: int = 4, seed: int = 0) -> np.ndarray:
    """Random float32 vectors."""
    return np.random.default_rng(seed).standard_normal((n, d)).astype(np.float32)


# ------------------------------------------------------------------------------------------ layouts


def test_vectors_from_arrays() -> None:
    x = _vectors()
    ds = PassiveDataset.from_arrays(x, ENDS)
    assert ds.observations is x
    assert ds.image_layout is None
    assert ds.observation_space == spaces.Box(-np.inf, np.inf, (4,), np.float32)
    assert ds.obs_shape == (4,)
    batch = ds.get(np.array([7, 0, 3]))
    assert batch.dtype == np.float32
    np.testing.assert_array_equal(batch, x[[7, 0, 3]])
    assert len(ds) == 8 and ds.num_episodes == 3


def test_float64_is_converted_once_and_float16_kept() -> None:
    x = _vectors().astype(np.float64)
    ds = PassiveDataset(x, ENDS)
    assert ds.observations.dtype == np.float32
    half = PassiveDataset(x.astype(np.float16), ENDS)
    assert half.observations.dtype == np.float16 and half.get([1]).dtype == np.float32


def test_hwc_images_get_chw_without_copy() -> None:
    x = _frames()
    ds = PassiveDataset.from_arrays(x, ENDS)
    assert ds.image_layout == "hwc"
    assert ds.observations is x
    assert ds.observation_space == spaces.Box(0, 255, (3, 6, 5), np.uint8)
    batch = ds.get(np.array([2, 5]))
    assert batch.dtype == np.uint8 and batch.shape == (2, 3, 6, 5)
    assert not np.shares_memory(batch, x)  # a view of the gathered batch, never of the stored frames
    assert batch.base is not None and batch.base.flags.c_contiguous  # channels-last memory, as convs prefer
    np.testing.assert_array_equal(batch, x[[2, 5]].transpose(0, 3, 1, 2))


def test_chw_images_and_frame_stacks() -> None:
    x = _frames().transpose(0, 3, 1, 2).copy()  # (N, 3, 6, 5)
    ds = PassiveDataset(x, ENDS)
    assert ds.image_layout == "chw" and ds.observations is x and ds.obs_shape == (3, 6, 5)
    np.testing.assert_array_equal(ds.get([4]), x[[4]])
    stacked = np.zeros((8, 12, 40, 40), dtype=np.uint8)  # 4 stacked RGB frames
    assert PassiveDataset(stacked, ENDS).image_layout == "chw"
    stacked_hwc = np.zeros((8, 40, 40, 12), dtype=np.uint8)
    assert PassiveDataset(stacked_hwc, ENDS).obs_shape == (12, 40, 40)


def test_explicit_layout_overrides_detection() -> None:
    x = np.zeros((8, 3, 6, 3), dtype=np.uint8)  # auto picks the last axis
    assert PassiveDataset(x, ENDS).image_layout == "hwc"
    ds = PassiveDataset(x, ENDS, image_layout="chw")
    assert ds.image_layout == "chw" and ds.obs_shape == (3, 6, 3)


def test_grayscale_is_a_channel_first_view() -> None:
    x = np.random.default_rng(1).integers(0, 256, size=(8, 6, 5), dtype=np.uint8)
    ds = PassiveDataset(x, ENDS)
    assert ds.image_layout == "chw" and ds.obs_shape == (1, 6, 5)
    assert np.shares_memory(ds.observations, x)
    np.testing.assert_array_equal(ds.get([3])[0, 0], x[3])


def test_uint8_vectors_are_cast_on_get() -> None:
    x = np.arange(16, dtype=np.uint8).reshape(8, 2)
    ds = PassiveDataset(x, ENDS)
    assert ds.image_layout is None and ds.observations is x
    assert ds.observation_space.dtype == np.float32
    np.testing.assert_array_equal(ds.get([1]), [[2.0, 3.0]])
    flat = PassiveDataset(_frames(), ENDS, image_layout=None)
    assert flat.image_layout is None and flat.obs_shape == (6, 5, 3)


def test_observation_space_override() -> None:
    space = spaces.Box(-1.0, 1.0, (4,), np.float32)
    ds = PassiveDataset(_vectors(), ENDS, observation_space=space)
    assert ds.observation_space is space
    with pytest.raises(ValueError, match="does not match"):
        PassiveDataset(_vectors(), ENDS, observation_space=spaces.Box(-1.0, 1.0, (3,), np.float32))


# ------------------------------------------------------------------------------------ episode index


def test_episode_last_and_transitions() -> None:
    ds = PassiveDataset(_vectors(), ENDS)
    np.testing.assert_array_equal(ds.episode_last, [2, 2, 2, 4, 4, 7, 7, 7])
    np.testing.assert_array_equal(ds.transition_indices, [0, 1, 3, 5, 6])
    assert ds.episode_last.dtype == np.int64 and ds.transition_indices.dtype == np.int64
    assert ds.episode_last is ds.episode_last  # cached


def test_last_row_always_ends_an_episode() -> None:
    ends = np.array([0, 1, 0, 0], dtype=np.int64)
    ds = PassiveDataset(_vectors(4), ends)
    assert ds.episode_ends.dtype == bool and ds.episode_ends[-1]
    assert ends[-1] == 0  # the caller's array is untouched
    assert ds.num_episodes == 2
    np.testing.assert_array_equal(ds.episode_last, [1, 1, 3, 3])


def test_terminals_and_truncations_are_combined() -> None:
    term = np.array([0, 0, 1, 0, 0, 0, 0, 0])
    trunc = np.array([0, 0, 0, 0, 1, 0, 0, 0])
    ds = PassiveDataset.from_arrays(_vectors(), terminals=term, truncations=trunc)
    np.testing.assert_array_equal(ds.episode_ends, ENDS)  # last row set although no flag marks it
    single = PassiveDataset.from_arrays(_vectors())
    assert single.num_episodes == 1
    with pytest.raises(ValueError, match="not both"):
        PassiveDataset.from_arrays(_vectors(), ENDS, terminals=term)


def test_head_truncates_and_ends_the_last_row() -> None:
    ds = PassiveDataset(_frames(), ENDS, sources=np.zeros(8, int), source_names=["a"])
    h = ds.head(4)
    assert len(h) == 4 and h.episode_ends[-1] and np.shares_memory(h.observations, ds.observations)
    np.testing.assert_array_equal(h.episode_last, [2, 2, 2, 3])
    assert h.source_names == ["a"] and h.image_layout == "hwc"


# ----------------------------------------------------------------------------------------------- npz


@pytest.mark.parametrize("compress", [False, True])
def test_npz_round_trip(tmp_path, compress: bool) -> None:
    x = _frames()
    ds = PassiveDataset(
        x,
        ENDS,
        sources=np.array([0, 0, 0, 1, 1, 1, 1, 1]),
        source_names=["a", "b"],
        metadata={"env": "toy", "tags": {"x"}},
    )
    path = tmp_path / "data.npz"
    ds.save_npz(path, compress=compress)
    assert [p.name for p in tmp_path.iterdir()] == ["data.npz"]  # no temporary left behind
    with zipfile.ZipFile(path) as zf:
        assert (zf.getinfo("observations.npy").compress_type == zipfile.ZIP_DEFLATED) == compress
    back = PassiveDataset.from_npz(path)
    assert isinstance(back.observations, np.memmap) != compress
    np.testing.assert_array_equal(back.observations, x)
    np.testing.assert_array_equal(back.episode_ends, ENDS)
    np.testing.assert_array_equal(back.sources, ds.sources)
    assert back.source_names == ["a", "b"] and back.image_layout == "hwc"
    assert back.metadata == {"env": "toy", "tags": ["x"]}
    np.testing.assert_array_equal(back.get([1, 6]), ds.get([1, 6]))
    assert type(back.get([1, 6])) is np.ndarray


def test_npz_memmap_vectors_and_space_override(tmp_path) -> None:
    x = _vectors(8, 3)
    space = spaces.Box(-5.0, 5.0, (3,), np.float32)
    path = tmp_path / "vec.npz"
    PassiveDataset(x, ENDS, observation_space=space).save_npz(path)
    back = PassiveDataset.from_npz(path)
    assert isinstance(back.observations, np.memmap) and back.image_layout is None
    assert back.observation_space == space
    np.testing.assert_array_equal(back.get(np.arange(8)), x)
    loaded = PassiveDataset.from_npz(path, mmap=False)
    assert not isinstance(loaded.observations, np.memmap)


def test_npz_foreign_keys(tmp_path) -> None:
    x = _vectors()
    path = tmp_path / "d4rl.npz"
    np.savez(
        path,
        observations=x,
        terminals=ENDS & (np.arange(8) < 3),
        timeouts=ENDS & (np.arange(8) >= 3),
        actions=np.zeros((8, 2)),
    )
    ds = PassiveDataset.from_npz(path)
    np.testing.assert_array_equal(ds.episode_ends, ENDS)
    np.savez(tmp_path / "dones.npz", frames=x, dones=ENDS.astype(np.float32))
    ds = PassiveDataset.from_npz(tmp_path / "dones.npz", obs_key="frames")
    np.testing.assert_array_equal(ds.episode_ends, ENDS)
    assert npz_memmap(tmp_path / "dones.npz", "frames") is not None


def test_npz_save_overwrites_its_own_memmap(tmp_path) -> None:
    path = tmp_path / "d.npz"
    PassiveDataset(_vectors(), ENDS).save_npz(path)
    ds = PassiveDataset.from_npz(path)
    ds.head(5).save_npz(path)
    assert len(PassiveDataset.from_npz(path)) == 5


def test_npz_errors(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        PassiveDataset.from_npz(tmp_path / "missing.npz")
    np.savez(tmp_path / "bad.npz", obs=_vectors(), episode_ends=ENDS)
    with pytest.raises(KeyError, match=r"keys present: \['obs', 'episode_ends'\]"):
        PassiveDataset.from_npz(tmp_path / "bad.npz")
    np.savez(tmp_path / "noends.npz", observations=_vectors())
    with pytest.raises(KeyError, match="no episode boundaries"):
        PassiveDataset.from_npz(tmp_path / "noends.npz")


# -------------------------------------------------------------------------------------------- Minari


def _episodes(lengths, obs_fn, n_actions: int = 2, seed: int = 0) -> list[dict]:
    """Whole-episode dicts with T + 1 observations and T of everything else."""
    rng = np.random.default_rng(seed)
    out = []
    for t in lengths:
        out.append(
            {
                "observations": obs_fn(t + 1, rng),
                "actions": rng.integers(0, n_actions, size=t),
                "rewards": rng.standard_normal(t),
                "terminations": np.eye(t, dtype=bool)[-1],
                "truncations": np.zeros(t, dtype=bool),
            }
        )
    return out



def test_minari_image_round_trip(minari_root) -> None:
    space = spaces.Box(0, 255, (32, 32, 3), np.uint8)
    eps = _episodes([3, 5], lambda n, rng: rng.integers(0, 256, size=(n, 32, 32, 3), dtype=np.uint8))
    path = write_minari_dataset("toy/images-v0", eps, (space, spaces.Discrete(2)), {"author": "tests"})
    assert path.is_dir() and path.is_relative_to(minari_root)
    ds = PassiveDataset.from_minari("toy/images-v0")
    assert len(ds) == 4 + 6 and ds.num_episodes == 2 and ds.image_layout == "hwc"
    np.testing.assert_array_equal(
        ds.observations, np.concatenate([e["observations"] for e in eps])
    )  # lossless
    np.testing.assert_array_equal(np.flatnonzero(ds.episode_ends), [3, 9])
    np.testing.assert_array_equal(ds.transition_indices, [0, 1, 2, 4, 5, 6, 7, 8])
    assert ds.metadata["minari_dataset_id"] == "toy/images-v0" and ds.metadata["env_spec_id"] is None
    assert ds.metadata["minari"]["author"] == ["tests"]
    by_path = PassiveDataset.from_minari(path)
    np.testing.assert_array_equal(by_path.observations, ds.observations)
    with pytest.raises(FileExistsError):
        write_minari_dataset("toy/images-v0", eps, (space, spaces.Discrete(2)))


def test_minari_env_spec_and_float64(minari_root) -> None:
    eps = _episodes([4, 2, 3], lambda n, rng: rng.standard_normal((n, 4)))
    write_minari_dataset("cartpole-test-v0", eps, "CartPole-v1")
    ds = PassiveDataset.from_minari("cartpole-test-v0", metadata={"note": "x"})
    assert ds.metadata["env_spec_id"] == "CartPole-v1" and ds.metadata["note"] == "x"
    assert ds.observations.dtype == np.float32 and len(ds) == 12
    np.testing.assert_allclose(ds.get(np.arange(5)), eps[0]["observations"], rtol=1e-6)


def test_minari_dict_observations(minari_root) -> None:
    space = spaces.Dict({"pixels": spaces.Box(0, 255, (8, 8, 3), np.uint8), "state": spaces.Box(-1, 1, (2,))})

    def obs_fn(n, rng):
        return {
            "pixels": rng.integers(0, 256, size=(n, 8, 8, 3), dtype=np.uint8),
            "state": rng.uniform(-1, 1, size=(n, 2)).astype(np.float32),
        }

    eps = _episodes([2, 3], obs_fn)
    write_minari_dataset("dict-v0", eps, (space, spaces.Discrete(2)))
    with pytest.raises(ValueError, match=r"pass obs_key, one of \['pixels', 'state'\]"):
        PassiveDataset.from_minari("dict-v0")
    with pytest.raises(KeyError, match="'depth'"):
        PassiveDataset.from_minari("dict-v0", obs_key="depth")
    ds = PassiveDataset.from_minari("dict-v0", obs_key="state")
    np.testing.assert_array_equal(ds.observations[:3], eps[0]["observations"]["state"])
    assert ds.metadata["obs_key"] == "state"


def test_minari_errors(minari_root) -> None:
    with pytest.raises(FileNotFoundError, match="unknown Minari dataset 'nope-v0'"):
        PassiveDataset.from_minari("nope-v0")
    with pytest.raises(FileNotFoundError, match="no Minari dataset directory"):
        PassiveDataset.from_minari(minari_root / "nowhere")
    bad = _episodes([3], lambda n, rng: rng.standard_normal((n - 1, 4)))  # T observations only
    with pytest.raises(ValueError, match="T \\+ 1 observations"):
        write_minari_dataset("bad-v0", bad, "CartPole-v1")
    assert not (minari_root / "bad-v0").exists()


# ------------------------------------------------------------------------------------------- concat


def test_concatenate_labels_sources() -> None:
    a = PassiveDataset(_frames(8, seed=1), ENDS)
    b = PassiveDataset(_frames(4, seed=2).transpose(0, 3, 1, 2), np.array([0, 1, 0, 1]))  # CHW storage
    both = PassiveDataset.concatenate([a, b], names=["arm", "hand"])
    assert len(both) == 12 and both.num_episodes == 5 and both.source_names == ["arm", "hand"]
    np.testing.assert_array_equal(both.sources, [0] * 8 + [1] * 4)
    assert both.sources.dtype == np.int16
    np.testing.assert_array_equal(
        both.get(np.arange(12)), np.concatenate([a.get(np.arange(8)), b.get(np.arange(4))])
    )
    np.testing.assert_array_equal(both.episode_last[6:], [7, 7, 9, 9, 11, 11])

    default = PassiveDataset.concatenate([a, b])
    assert default.source_names == ["0", "1"]
    nested = PassiveDataset.concatenate([both, a], names=["mix", "solo"])
    assert nested.source_names == ["mix/arm", "mix/hand", "solo"]
    np.testing.assert_array_equal(nested.sources, [0] * 8 + [1] * 4 + [2] * 8)
    merged = PassiveDataset.concatenate([both, both])
    assert merged.source_names == ["arm", "hand"] and len(merged) == 24


def test_concatenate_rejects_mismatched_spaces() -> None:
    a = PassiveDataset(_frames(8, h=6), ENDS)
    b = PassiveDataset(_frames(8, h=7), ENDS)
    with pytest.raises(ValueError, match="dataset 'wide' has observation_space"):
        PassiveDataset.concatenate([a, b], names=["tall", "wide"])
    with pytest.raises(ValueError, match="2 names for 1 datasets"):
        PassiveDataset.concatenate([a], names=["x", "y"])


# --------------------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("obs", "ends", "kw", "error", "match"),
    [
        (np.zeros((0, 3), np.float32), np.zeros(0, bool), {}, ValueError, "empty dataset"),
        (np.zeros(5, np.float32), np.zeros(5, bool), {}, ValueError, "at least 2 dimensions"),
        (np.zeros((4, 2), bool), np.zeros(4, bool), {}, TypeError, "dtype bool"),
        (np.zeros((4, 2), np.int64), np.zeros(4, bool), {}, TypeError, "dtype int64"),
        (np.zeros((4, 2), object), np.zeros(4, bool), {}, TypeError, "dtype object"),
        (
            np.zeros((100, 2), np.float32),
            np.zeros(99, bool),
            {},
            ValueError,
            "episode_ends has 99 rows but observations has 100",
        ),
        (np.zeros((4, 2), np.float32), np.array([0, 2, 0, 1]), {}, TypeError, "boolean-like"),
        (np.zeros((4, 2), np.float32), np.array(["a", "b", "c", "d"]), {}, TypeError, "boolean-like"),
        (np.zeros((4, 2), np.float32), np.zeros((4, 1), bool), {}, ValueError, "one-dimensional"),
        (
            np.zeros((4, 2), np.float32),
            np.zeros(4, bool),
            {"sources": np.zeros(3, int)},
            ValueError,
            "sources has shape",
        ),
        (
            np.zeros((4, 2), np.float32),
            np.zeros(4, bool),
            {"sources": np.zeros(4)},
            TypeError,
            "integer labels",
        ),
        (
            np.zeros((4, 2), np.float32),
            np.zeros(4, bool),
            {"sources": np.array([0, 1, 2, 0]), "source_names": ["a", "b"]},
            ValueError,
            "2 source names",
        ),
        (
            np.zeros((4, 2), np.float32),
            np.zeros(4, bool),
            {"source_names": ["a", "b"]},
            ValueError,
            "no sources",
        ),
        (
            np.zeros((4, 20, 20, 20), np.uint8),
            np.zeros(4, bool),
            {},
            ValueError,
            r"cannot find the channel axis of images of shape \(20, 20, 20\)",
        ),
        (np.zeros((4, 2, 2, 2, 2), np.uint8), np.zeros(4, bool), {}, ValueError, "image_layout=None"),
        (np.zeros((4, 2), np.float32), np.zeros(4, bool), {"image_layout": "chw"}, ValueError, "needs uint8"),
        (
            np.zeros((4, 2), np.float32),
            np.zeros(4, bool),
            {"image_layout": "nhwc"},
            ValueError,
            "image_layout must",
        ),
    ],
)
def test_validation_errors(obs, ends, kw, error, match) -> None:
    with pytest.raises(error, match=match):
        PassiveDataset(obs, ends, **kw)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_rows_are_reported(bad, monkeypatch) -> None:
    import sb3_icvf.data.passive as passive

    monkeypatch.setattr(passive, "_FINITE_CHECK_BYTES", 16)  # force several chunks
    x = np.zeros((10, 3), np.float32)
    x[6, 1] = bad
    x[8, 0] = bad
    with pytest.raises(ValueError, match="first at row 6"):
        PassiveDataset(x, np.zeros(10, bool))
    assert len(PassiveDataset(x, np.zeros(10, bool), check_finite=False)) == 10
