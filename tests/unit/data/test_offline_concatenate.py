"""OfflineDataset.concatenate: episodes kept whole, frames stored once, transitions and npz round trips."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from gymnasium import spaces

from sb3_icvf.data import OfflineDataset, PassiveDataset


def _toy(
    lengths: tuple[int, ...],
    *,
    seed: int = 0,
    discrete: bool = False,
    images: bool = False,
    frame_stack: int = 1,
    dim: int = 4,
    metadata: dict[str, Any] | None = None,
) -> OfflineDataset:
    """A small row-layout dataset: T + 1 random observations per episode, alternating end flags."""
    rng = np.random.default_rng(seed)
    n_rows, n = sum(lengths) + len(lengths), sum(lengths)
    if images:
        obs = rng.integers(0, 256, size=(n_rows, 6, 5, 3), dtype=np.uint8)
    else:
        obs = rng.standard_normal((n_rows, dim)).astype(np.float32)
    ends = np.zeros(n_rows, dtype=bool)
    ends[np.cumsum(np.array(lengths) + 1) - 1] = True
    last = np.cumsum(lengths) - 1
    term, trunc = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    term[last[::2]] = True
    trunc[last[1::2]] = True
    actions = rng.integers(0, 3, size=n) if discrete else rng.uniform(-1, 1, size=(n, 2)).astype(np.float32)
    return OfflineDataset.from_arrays(
        obs,
        actions,
        rng.standard_normal(n).astype(np.float32),
        term,
        trunc,
        episode_ends=ends,
        action_space=spaces.Discrete(3) if discrete else spaces.Box(-1, 1, (2,), np.float32),
        frame_stack=frame_stack,
        metadata=metadata,
    )


def _assert_passive_equal(a: PassiveDataset, b: PassiveDataset) -> None:
    """Two passive datasets hold the same frames, boundaries, labels, stacking, space and metadata."""
    np.testing.assert_array_equal(np.asarray(a.observations), np.asarray(b.observations))
    np.testing.assert_array_equal(a.episode_ends, b.episode_ends)
    np.testing.assert_array_equal(a.transition_indices, b.transition_indices)
    np.testing.assert_array_equal(a.sources, b.sources)
    assert a.source_names == b.source_names
    assert (a.context is None) == (b.context is None)
    if a.context is not None:
        np.testing.assert_array_equal(a.context, b.context)
    assert a.frame_stack == b.frame_stack and a.image_layout == b.image_layout
    assert a.observation_space == b.observation_space
    assert a.metadata == b.metadata


def _assert_batches_equal(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    """Two `get` batches are identical key by key."""
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


@pytest.mark.parametrize(
    "kw",
    [{}, {"discrete": True}, {"images": True}, {"frame_stack": 3}, {"images": True, "frame_stack": 2}],
    ids=["vector", "discrete", "images", "stacked", "stacked-images"],
)
def test_concatenate_matches_inputs(kw):
    parts = [
        _toy((3, 2), seed=0, metadata={"policy": "expert"}, **kw),
        _toy((4,), seed=1, metadata={"policy": "noisy"}, **kw),
        _toy((1, 2, 2), seed=2, **kw),
    ]
    names = ["expert", "noisy", "random"]
    cat = OfflineDataset.concatenate(parts, names=names)

    assert len(cat) == sum(len(p) for p in parts)
    assert cat.num_episodes == sum(p.num_episodes for p in parts)
    assert len(cat.observations) == sum(len(p.observations) for p in parts)  # frames once, no stacks
    assert cat.observations.shape[1:] == parts[0].observations.shape[1:]
    assert cat.frame_stack == parts[0].frame_stack
    assert cat.action_space == parts[0].action_space
    assert cat.observation_space == parts[0].observation_space
    _assert_passive_equal(cat.passive(), PassiveDataset.concatenate([p.passive() for p in parts], names))
    assert cat.metadata["concatenated"][0] == {"name": "expert", "metadata": {"policy": "expert"}}
    assert cat.passive().source_names == names

    offset = 0
    for i, part in enumerate(parts):
        t = np.arange(len(part))
        _assert_batches_equal(cat.get(t + offset), part.get(t))
        for key in ("actions", "rewards", "terminations", "truncations"):
            np.testing.assert_array_equal(getattr(cat, key)[offset : offset + len(part)], getattr(part, key))
        assert np.all(cat.passive().sources[cat.transition_rows[t + offset]] == i)
        offset += len(part)
    for arr in (cat.actions, cat.rewards, cat.terminations, cat.truncations):
        assert not arr.flags.writeable


def test_concatenate_npz_round_trip(tmp_path):
    parts = [_toy((3, 2), seed=0, frame_stack=2), _toy((2, 3), seed=1, frame_stack=2)]
    cat = OfflineDataset.concatenate(parts)
    path = tmp_path / "mixed.npz"
    cat.save_npz(path)
    back = OfflineDataset.from_npz(path)
    assert len(back) == len(cat) and back.action_space == cat.action_space
    _assert_passive_equal(back.passive(), cat.passive())
    t = np.arange(len(cat))
    _assert_batches_equal(back.get(t), cat.get(t))
    np.testing.assert_array_equal(back.truncations, cat.truncations)
    _assert_passive_equal(PassiveDataset.from_npz(path), cat.passive())


def test_concatenate_keeps_subsampled_context_rows():
    """Transition-subsampled stacked data (context rows) joins without gaining or losing transitions."""
    stacked = _toy((6, 5, 7), seed=3, frame_stack=3)
    sub = stacked.subsample(5, by="transition", seed=1)
    assert sub.passive().context is not None
    other = _toy((3,), seed=4, frame_stack=3)
    cat = OfflineDataset.concatenate([sub, other])
    assert len(cat) == len(sub) + len(other)
    _assert_batches_equal(cat.get(np.arange(len(sub))), sub.get(np.arange(len(sub))))
    _assert_batches_equal(cat.get(len(sub) + np.arange(len(other))), other.get(np.arange(len(other))))


def test_concatenate_single_and_default_names():
    part = _toy((2, 2))
    cat = OfflineDataset.concatenate((part,))
    assert len(cat) == len(part) and cat.passive().source_names == ["0"]
    assert OfflineDataset.concatenate([part, part]).passive().source_names == ["0", "1"]


@pytest.mark.parametrize(
    ("other", "message"),
    [
        (lambda: _toy((2, 2), dim=5), r"dataset '1' has observation shape \(5,\).*dataset '0' has \(4,\)"),
        (lambda: _toy((2, 2), images=True), r"dataset '1' has observation shape"),
        (lambda: _toy((2, 2), frame_stack=2), r"dataset '1' has observation shape \(8,\)"),
        (lambda: _toy((2, 2), discrete=True), r"dataset '1' has action space Discrete\(3\).*a Box"),
    ],
    ids=["shape", "images", "stack-shape", "action-type"],
)
def test_concatenate_rejects_mismatches(other, message):
    with pytest.raises(ValueError, match=message):
        OfflineDataset.concatenate([_toy((2, 2)), other()])


def test_concatenate_rejects_frame_stack_and_action_details():
    # the same stacked observation shape from different frame sizes and stack depths
    a, b = _toy((2, 2), dim=4, frame_stack=2), _toy((2, 2), dim=2, frame_stack=4)
    assert a.observation_space == b.observation_space
    with pytest.raises(ValueError, match=r"dataset 'b' has frame_stack=4, but dataset 'a' has frame_stack=2"):
        OfflineDataset.concatenate([a, b], names=["a", "b"])

    box = _toy((2, 2))
    wide = OfflineDataset(
        box.passive(),
        box.actions,
        box.rewards,
        box.terminations,
        box.truncations,
        action_space=spaces.Box(-2, 2, (2,), np.float32),
    )
    with pytest.raises(ValueError, match=r"dataset '1' has action space .*the bounds differ"):
        OfflineDataset.concatenate([box, wide])
    more = _toy((2, 2), discrete=True)
    four = OfflineDataset(
        more.passive(),
        more.actions,
        more.rewards,
        more.terminations,
        more.truncations,
        action_space=spaces.Discrete(4),
    )
    with pytest.raises(ValueError, match=r"dataset '1' has action n 4 .*dataset '0' has 3"):
        OfflineDataset.concatenate([more, four])


def test_concatenate_rejects_bad_arguments():
    with pytest.raises(ValueError, match="at least one dataset"):
        OfflineDataset.concatenate([])
    part = _toy((2, 2))
    with pytest.raises(ValueError, match="got 1 names for 2 datasets"):
        OfflineDataset.concatenate([part, part], names=["a"])
    with pytest.raises(TypeError, match="dataset '1' is a PassiveDataset"):
        OfflineDataset.concatenate([part, part.passive()])
