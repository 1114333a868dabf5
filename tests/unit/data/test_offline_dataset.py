"""Tests for OfflineDataset: both input layouts, batches, npz and Minari round trips, subsets, SB3 bridges, errors."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import sb3_icvf
from sb3_icvf.data import OfflineDataset, PassiveDataset
from sb3_icvf.data.io import write_minari_dataset

LENGTHS = (3, 2, 4)  # steps per episode: 9 transitions over 12 observation rows
ROWS = np.array([0, 1, 2, 4, 5, 7, 8, 9, 10])  # observation row of each transition
FINALS = np.array([3, 6, 11])  # last row of each episode


def _toy(
    lengths: tuple[int, ...] = LENGTHS, *, discrete: bool = False, images: bool = False, seed: int = 0
) -> dict[str, Any]:
    """Row-layout arrays: T + 1 observations per episode; vector rows hold their row index in column 0.

    Episodes alternate terminated / truncated endings; rewards are 0, 1, 2, ... per transition.
    """
    rng = np.random.default_rng(seed)
    n_rows, n = sum(lengths) + len(lengths), sum(lengths)
    if images:
        obs = rng.integers(0, 256, size=(n_rows, 6, 5, 3), dtype=np.uint8)
    else:
        obs = rng.standard_normal((n_rows, 4)).astype(np.float32)
        obs[:, 0] = np.arange(n_rows)
    ends = np.zeros(n_rows, dtype=bool)
    ends[np.cumsum(np.array(lengths) + 1) - 1] = True
    last = np.cumsum(lengths) - 1  # last transition of each episode
    term, trunc = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    term[last[::2]] = True
    trunc[last[1::2]] = True
    actions = rng.integers(0, 2, size=n) if discrete else rng.uniform(-1, 1, size=(n, 2)).astype(np.float32)
    return {
        "observations": obs,
        "episode_ends": ends,
        "actions": actions,
        "rewards": np.arange(n, dtype=np.float32),
        "terminations": term,
        "truncations": trunc,
    }


def _build(d: dict[str, Any], **kw: Any) -> OfflineDataset:
    """OfflineDataset from _toy arrays (episodes derived from the flags)."""
    return OfflineDataset.from_arrays(
        d["observations"], d["actions"], d["rewards"], d["terminations"], d["truncations"], **kw
    )


def _flat(d: dict[str, Any]) -> dict[str, Any]:
    """The same data as flat D4RL-style transitions with separate next observations."""
    rows = np.flatnonzero(~d["episode_ends"])
    return {
        "observations": d["observations"][rows],
        "next_observations": d["observations"][rows + 1],
        **{k: d[k] for k in ("actions", "rewards", "terminations", "truncations")},
    }


# ------------------------------------------------------------------------------------------ layouts


def test_exported_from_the_package() -> None:
    assert sb3_icvf.OfflineDataset is OfflineDataset and "OfflineDataset" in sb3_icvf.__all__


def test_row_layout_keeps_the_frames() -> None:
    d = _toy()
    ds = _build(d)
    assert len(ds) == 9 and ds.num_episodes == 3
    assert ds.observations is d["observations"]  # stored as given
    np.testing.assert_array_equal(ds.transition_rows, ROWS)
    assert ds.transition_rows.dtype == np.int64
    np.testing.assert_array_equal(np.flatnonzero(ds.episode_ends), FINALS)
    assert ds.observation_space == spaces.Box(-np.inf, np.inf, (4,), np.float32)
    assert ds.action_space == spaces.Box(-1, 1, (2,), np.float32)  # inferred: actions fit in [-1, 1]
    assert ds.rewards.dtype == np.float32 and ds.terminations.dtype == bool
    assert not ds.rewards.flags.writeable and not ds.actions.flags.writeable
    # explicit episode_ends, with per-row arrays (episode-ending rows ignored) and the truncations omitted
    per_row = np.full((12, 2), np.nan, dtype=np.float32)
    per_row[ROWS] = d["actions"]
    explicit = OfflineDataset.from_arrays(
        d["observations"], per_row, d["rewards"], d["terminations"], episode_ends=d["episode_ends"]
    )
    np.testing.assert_array_equal(explicit.actions, d["actions"])
    assert not explicit.truncations.any()


def test_action_space_inference() -> None:
    ds = _build(_toy(discrete=True))
    assert ds.action_space == spaces.Discrete(2) and ds.actions.dtype == np.int64
    d = _toy()
    d["actions"] = d["actions"] * np.array([3.0, 1.0], dtype=np.float32)
    wide = _build(d).action_space
    assert isinstance(wide, spaces.Box)
    np.testing.assert_allclose(wide.low, d["actions"].min(axis=0))
    np.testing.assert_allclose(wide.high, d["actions"].max(axis=0))
    given = _build(d, action_space=spaces.Box(-3, 3, (2,), np.float32))
    assert given.action_space.high[0] == 3


def test_flat_layout_rebuilds_the_rows() -> None:
    d = _toy()
    ds = OfflineDataset.from_arrays(**_flat(d))
    np.testing.assert_array_equal(ds.observations, d["observations"])
    np.testing.assert_array_equal(ds.episode_ends, d["episode_ends"])
    np.testing.assert_array_equal(ds.actions, d["actions"])
    # a gap without any flag (cut data: next_obs[t] != obs[t + 1]) starts a new episode, which bootstraps
    flat = _flat(d)
    keep = np.array([0, 2, 3, 4, 5, 6, 7, 8])  # drop transition 1 (row 1 -> 2)
    cut = OfflineDataset.from_arrays(**{k: v[keep] for k, v in flat.items()})
    assert cut.num_episodes == 4 and len(cut) == 8
    np.testing.assert_array_equal(cut.observations[:3, 0], [0, 1, 2])  # row 0, its next obs, then row 2
    assert not cut.terminations[0] and not cut.truncations[0]
    batch = cut.get(np.arange(8))
    np.testing.assert_array_equal(batch["next_observations"], flat["next_observations"][keep])


def test_flat_layout_float64_is_stored_as_float32() -> None:
    flat = {k: (v.astype(np.float64) if "observations" in k else v) for k, v in _flat(_toy()).items()}
    ds = OfflineDataset.from_arrays(**flat)
    assert ds.observations.dtype == np.float32


# ---------------------------------------------------------------------------------------- batches


def test_get_returns_next_rows_and_terminations() -> None:
    d = _toy()
    ds = _build(d)
    t = np.array([2, 0, 4, 8, 3])
    batch = ds.get(t)
    assert set(batch) == {"observations", "actions", "rewards", "next_observations", "dones"}
    np.testing.assert_array_equal(batch["observations"][:, 0], ROWS[t])
    np.testing.assert_array_equal(batch["next_observations"][:, 0], ROWS[t] + 1)
    np.testing.assert_array_equal(batch["actions"], d["actions"][t])
    np.testing.assert_array_equal(batch["rewards"], t.astype(np.float32))
    assert batch["dones"].dtype == np.float32
    np.testing.assert_array_equal(batch["dones"], [1, 0, 0, 1, 0])  # transition 4 is truncated: no done


def test_get_images_are_channel_first() -> None:
    d = _toy(images=True, discrete=True)
    ds = _build(d)
    assert ds.observation_space == spaces.Box(0, 255, (3, 6, 5), np.uint8)
    batch = ds.get(np.array([1, 5]))
    assert batch["observations"].dtype == np.uint8 and batch["observations"].shape == (2, 3, 6, 5)
    np.testing.assert_array_equal(batch["next_observations"], d["observations"][[2, 8]].transpose(0, 3, 1, 2))


def test_passive_shares_the_frames() -> None:
    d = _toy(images=True)
    ds = _build(d)
    frames = ds.passive()
    assert isinstance(frames, PassiveDataset) and frames is ds.passive()
    assert frames.observations is d["observations"] is ds.observations
    assert np.shares_memory(frames.observations, ds.observations)
    np.testing.assert_array_equal(frames.transition_indices, ds.transition_rows)


# -------------------------------------------------------------------------------------------- files


@pytest.mark.parametrize("compress", [False, True])
def test_npz_round_trip(tmp_path, compress: bool) -> None:
    d = _toy(images=True, discrete=True)
    ds = _build(d, action_space=spaces.Discrete(3), metadata={"name": "toy"})
    path = tmp_path / "toy.npz"
    ds.save_npz(path, compress=compress)
    back = OfflineDataset.from_npz(path)
    assert isinstance(back.observations, np.memmap) != compress
    for key in ("observations", "episode_ends", "actions", "rewards", "terminations", "truncations"):
        np.testing.assert_array_equal(getattr(back, key), getattr(ds, key))
    assert back.action_space == spaces.Discrete(3) and back.metadata == {"name": "toy"}
    assert back.passive().image_layout == "hwc"
    assert len(PassiveDataset.from_npz(path)) == 12  # the frames part reads as a PassiveDataset too


def test_npz_box_space_and_d4rl_keys(tmp_path) -> None:
    d = _toy()
    ds = _build(d, action_space=spaces.Box(-2, 2, (2,), np.float32))
    ds.save_npz(tmp_path / "box.npz")
    assert OfflineDataset.from_npz(tmp_path / "box.npz").action_space == ds.action_space
    flat = _flat(d)
    np.savez(
        tmp_path / "d4rl.npz",
        observations=flat["observations"],
        next_observations=flat["next_observations"],
        actions=flat["actions"],
        rewards=flat["rewards"],
        terminals=flat["terminations"],
        timeouts=flat["truncations"],
    )
    d4rl = OfflineDataset.from_npz(tmp_path / "d4rl.npz")
    np.testing.assert_array_equal(d4rl.observations, d["observations"])
    np.testing.assert_array_equal(d4rl.truncations, d["truncations"])
    np.savez(tmp_path / "bad.npz", observations=flat["observations"], actions=flat["actions"])
    with pytest.raises(KeyError, match=r"lacks \['rewards', 'terminations \(or terminals\)'\]"):
        OfflineDataset.from_npz(tmp_path / "bad.npz")



def _minari_episodes(d: dict[str, Any]) -> list[dict[str, np.ndarray]]:
    """Split _toy arrays into Minari episodes."""
    starts, steps = np.r_[0, FINALS[:-1] + 1], np.r_[0, np.cumsum(LENGTHS)]
    return [
        {
            "observations": d["observations"][s : f + 1],
            **{k: d[k][a:b] for k in ("actions", "rewards", "terminations", "truncations")},
        }
        for s, f, a, b in zip(starts, FINALS, steps[:-1], steps[1:], strict=True)
    ]


@pytest.mark.parametrize("discrete", [False, True])
def test_minari_round_trip(minari_root, discrete: bool) -> None:
    d = _toy(discrete=discrete)
    act_space = spaces.Discrete(2) if discrete else spaces.Box(-1, 1, (2,), np.float32)
    obs_space = spaces.Box(-np.inf, np.inf, (4,), np.float32)
    write_minari_dataset("toy/offline-v0", _minari_episodes(d), (obs_space, act_space))
    ds = OfflineDataset.from_minari("toy/offline-v0", metadata={"note": "x"})
    assert ds.action_space == act_space and ds.metadata["minari_dataset_id"] == "toy/offline-v0"
    assert ds.metadata["note"] == "x"
    for key in ("observations", "episode_ends", "actions", "rewards", "terminations", "truncations"):
        np.testing.assert_array_equal(getattr(ds, key), d[key])


# -------------------------------------------------------------------------------------- transforms


def test_subsample_by_episode_keeps_whole_episodes() -> None:
    d = _toy()
    ds = _build(d)
    sub = ds.subsample(4, seed=1)
    assert len(sub) >= 4 and sub.num_episodes < 3
    rows = sub.observations[:, 0].astype(int)  # original row of each kept row
    kept = {
        tuple(rows[a : b + 1])
        for a, b in zip(
            np.r_[0, np.flatnonzero(sub.episode_ends)[:-1] + 1], np.flatnonzero(sub.episode_ends), strict=True
        )
    }
    whole = {tuple(range(a, b + 1)) for a, b in zip(np.r_[0, FINALS[:-1] + 1], FINALS, strict=True)}
    assert kept <= whole  # every kept episode is a whole original one
    np.testing.assert_array_equal(sub.rewards, ds.rewards[np.isin(ROWS, rows)])
    np.testing.assert_array_equal(sub.terminations, ds.terminations[np.isin(ROWS, rows)])
    assert sub.metadata["subsample"] == {"by": "episode", "n_transitions": 4, "seed": 1, "of": 9}
    assert ds.subsample(fraction=1.0).num_episodes == 3
    again = ds.subsample(4, seed=1)
    np.testing.assert_array_equal(again.observations, sub.observations)


def test_subsample_by_transition_keeps_needed_rows_only() -> None:
    d = _toy()
    ds = _build(d)
    sub = ds.subsample(5, by="transition", seed=3)
    assert len(sub) == 5
    chosen = sub.rewards.astype(int)  # reward t marks original transition t
    assert len(set(chosen)) == 5
    batch = sub.get(np.arange(5))
    np.testing.assert_array_equal(batch["observations"][:, 0], ROWS[chosen])
    np.testing.assert_array_equal(batch["next_observations"][:, 0], ROWS[chosen] + 1)
    np.testing.assert_array_equal(sub.terminations, d["terminations"][chosen])
    np.testing.assert_array_equal(sub.truncations, d["truncations"][chosen])
    assert len(sub.observations) == 5 + sub.num_episodes  # one extra row per run of consecutive transitions
    assert len(ds.subsample(fraction=0.5, by="transition")) == 5  # ceil(0.5 * 9)


def test_with_rewards_shares_frames() -> None:
    ds = _build(_toy())
    shifted = ds.with_rewards(shift=-1.0)
    np.testing.assert_array_equal(shifted.rewards, ds.rewards - 1)
    assert shifted.passive() is ds.passive() and shifted.actions is ds.actions
    np.testing.assert_array_equal(ds.rewards, np.arange(9))  # original untouched
    clipped = ds.with_rewards(scale=2.0, shift=1.0, clip=(0.0, 10.0))
    np.testing.assert_array_equal(clipped.rewards, np.minimum(2 * np.arange(9) + 1, 10))
    assert clipped.rewards.dtype == np.float32 and len(clipped) == len(ds)


# ----------------------------------------------------------------------------------------- SB3 bridges


@pytest.mark.parametrize(("discrete", "images"), [(False, False), (True, False), (True, True)])
def test_to_replay_buffer_and_sample(discrete: bool, images: bool) -> None:
    ds = _build(_toy(discrete=discrete, images=images))
    buffer = ds.to_replay_buffer()
    assert buffer.buffer_size == 9 and buffer.full and buffer.pos == 0 and not buffer.optimize_memory_usage
    assert buffer.observations.shape == (9, 1, *ds.observation_space.shape)
    everything = buffer._get_samples(np.arange(9))
    expected = ds.get(np.arange(9))
    np.testing.assert_array_equal(everything.observations.numpy(), expected["observations"])
    np.testing.assert_array_equal(everything.next_observations.numpy(), expected["next_observations"])
    np.testing.assert_array_equal(everything.actions.numpy().reshape(ds.actions.shape), ds.actions)
    np.testing.assert_array_equal(everything.rewards.numpy()[:, 0], expected["rewards"])
    np.testing.assert_array_equal(everything.dones.numpy()[:, 0], expected["dones"])  # truncations bootstrap
    np.testing.assert_array_equal(buffer.timeouts[:, 0], ds.truncations)
    batch = buffer.sample(4)
    assert batch.observations.shape == (4, *ds.observation_space.shape)
    assert batch.actions.shape == (4, 1 if discrete else 2)
    if images:
        assert batch.observations.dtype.is_floating_point is False  # uint8 frames stay uint8


def test_to_replay_buffer_refuses_optimize_memory_usage() -> None:
    ds = _build(_toy())
    with pytest.raises(ValueError, match="optimize_memory_usage=True takes next observations"):
        ds.to_replay_buffer(optimize_memory_usage=True, handle_timeout_termination=False)
    with pytest.raises(ValueError, match="single-env buffer"):
        ds.to_replay_buffer(n_envs=2)


def test_check_spaces_against_envs() -> None:
    cart = _build(_toy(discrete=True))  # (4,) float observations, actions in {0, 1}
    d = _toy()
    d["observations"] = d["observations"][:, :3]
    d["actions"] = d["actions"][:, :1] * 2
    pend = _build(d, action_space=spaces.Box(-2, 2, (1,), np.float32))
    with gym.make("CartPole-v1") as cart_env, gym.make("Pendulum-v1") as pend_env:
        cart.check_spaces(cart_env)
        pend.check_spaces(pend_env)
        pend.check_spaces((pend_env.observation_space, pend_env.action_space))
        with pytest.raises(ValueError, match="observation space mismatch"):
            pend.check_spaces(cart_env)
        with pytest.raises(ValueError, match="action space mismatch: the env has Discrete"):
            pend.check_spaces((pend_env.observation_space, cart_env.action_space))
        with pytest.raises(ValueError, match=r"action space mismatch: action \d+ at transition \d+"):
            cart.check_spaces((cart_env.observation_space, spaces.Discrete(1)))
        narrow = spaces.Box(-0.5, 0.5, (1,), np.float32)
        with pytest.raises(ValueError, match="outside the env's Box"):
            pend.check_spaces((pend_env.observation_space, narrow))
    images = _build(_toy(images=True, discrete=True))
    images.check_spaces((spaces.Box(0, 255, (6, 5, 3), np.uint8), spaces.Discrete(2)))  # HWC env, CHW data
    with pytest.raises(ValueError, match="observation space mismatch"):
        images.check_spaces((spaces.Box(0, 1, (3, 6, 5), np.float32), spaces.Discrete(2)))
    with pytest.raises(TypeError, match="expected an env"):
        images.check_spaces(object())


# ------------------------------------------------------------------------------------------ errors


def _bad(**changes: Any) -> dict[str, Any]:
    """_toy arrays (episodes left to the flags) with some entries replaced."""
    return {**{k: v for k, v in _toy().items() if k != "episode_ends"}, **changes}


def _nan_at(arr: np.ndarray, index: Any) -> np.ndarray:
    out = arr.astype(np.float32)
    out[index] = np.nan
    return out


ONE_STEP = {
    "observations": np.zeros((2, 3), np.float32),
    "actions": np.zeros((1, 1), np.float32),
    "rewards": np.zeros(1),
    "terminations": np.ones(1, bool),
}
D = _toy()


@pytest.mark.parametrize(
    ("kw", "error", "match"),
    [
        (
            {
                "observations": np.zeros((0, 3), np.float32),
                "actions": np.zeros((0, 1)),
                "rewards": np.zeros(0),
                "terminations": np.zeros(0),
            },
            ValueError,
            "empty dataset",
        ),
        ({**ONE_STEP}, ValueError, "one-transition dataset"),
        (
            {
                **ONE_STEP,
                "next_observations": np.ones((1, 3), np.float32),
                "observations": np.zeros((1, 3), np.float32),
            },
            ValueError,
            "one-transition dataset",
        ),
        (
            {
                **ONE_STEP,
                "observations": np.zeros((2, 3), np.float32),
                "episode_ends": np.ones(2, bool),
                "terminations": np.zeros(2, bool),
                "actions": np.zeros((2, 1)),
                "rewards": np.zeros(2),
            },
            ValueError,
            "empty dataset: 0 transitions",
        ),
        (
            _bad(observations=_nan_at(D["observations"], (5, 1))),
            ValueError,
            r"observations contain NaN or Inf \(first at row 5\)",
        ),
        (
            _bad(rewards=_nan_at(D["rewards"], 3)),
            ValueError,
            r"rewards contain NaN or Inf \(first at transition 3",
        ),
        (_bad(actions=D["actions"][:8]), ValueError, "actions has 8 rows but the dataset has 9 transitions"),
        (_bad(terminations=D["terminations"][:5]), ValueError, "terminations has 5 rows but"),
        (
            _bad(observations=D["observations"][:11]),
            ValueError,
            "observations has 11 rows but 9 transitions in 3 episodes",
        ),
        (
            _bad(action_space=spaces.Box(-0.5, 0.5, (2,), np.float32)),
            ValueError,
            "outside the action space bounds",
        ),
        (
            _bad(action_space=spaces.Box(-1, 1, (3,), np.float32)),
            ValueError,
            r"actions have shape \(2,\) per transition",
        ),
        (_bad(action_space=spaces.Discrete(2)), TypeError, "Discrete actions must be integers"),
        (
            _bad(actions=np.full(9, 2), action_space=spaces.Discrete(2)),
            ValueError,
            r"outside the action space Discrete\(2\)",
        ),
        (
            _bad(actions=np.zeros((9, 2), np.int64), action_space=spaces.Discrete(2)),
            ValueError,
            r"shape \(T,\) or \(T, 1\)",
        ),
        (_bad(actions=np.full(9, -1)), ValueError, "negative; pass action_space"),
        (_bad(actions=np.zeros(9, np.float32)), ValueError, "ambiguous"),
        (
            _bad(actions=_nan_at(D["actions"], (4, 0))),
            ValueError,
            r"actions contain NaN or Inf \(first at transition 4\)",
        ),
        (_bad(actions=np.zeros(9, bool)), TypeError, "integers \\(Discrete\\) or floats \\(Box\\)"),
        (_bad(action_space=spaces.MultiBinary(2)), TypeError, "Box or Discrete"),
        (_bad(rewards=np.zeros((9, 2))), ValueError, "rewards must be a 1-D numeric array"),
        (_bad(terminations=np.full(9, 2)), TypeError, "terminations must be boolean-like"),
    ],
)
def test_from_arrays_validation(kw: dict[str, Any], error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        OfflineDataset.from_arrays(**kw)


def test_layout_validation() -> None:
    d, flat = _toy(), _flat(_toy())
    with pytest.raises(ValueError, match="episode_ends and the flags disagree"):
        term = d["terminations"].copy()
        term[0] = True  # transition 0 is terminated but its episode goes on
        OfflineDataset.from_arrays(
            d["observations"], d["actions"], d["rewards"], term, episode_ends=d["episode_ends"]
        )
    with pytest.raises(ValueError, match="not both"):
        OfflineDataset.from_arrays(**flat, episode_ends=d["episode_ends"])
    with pytest.raises(
        ValueError, match=r"next_observations has shape \(9, 3\) but observations has \(9, 4\)"
    ):
        OfflineDataset.from_arrays(**{**flat, "next_observations": flat["next_observations"][:, :3]})
    with pytest.raises(TypeError, match="next_observations has dtype float64"):
        OfflineDataset.from_arrays(**{**flat, "next_observations": flat["next_observations"].astype(float)})
    with pytest.raises(ValueError, match="rewards has 4 rows but the dataset has 9 transitions"):
        OfflineDataset.from_arrays(**{**flat, "rewards": flat["rewards"][:4]})
    with pytest.raises(TypeError, match="integer indices"):
        _build(d).get(np.array([0.0, 1.0]))


def test_transform_validation() -> None:
    ds = _build(_toy())
    with pytest.raises(TypeError, match="unexpected keyword argument 'offset'"):
        ds.with_rewards(offset=1.0)  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="scale must be a finite number"):
        ds.with_rewards(scale=float("nan"))
    with pytest.raises(ValueError, match=r"clip must be a \(low, high\) pair"):
        ds.with_rewards(clip=(1.0, 0.0))
    with pytest.raises(ValueError, match=r"clip must be a \(low, high\) pair"):
        ds.with_rewards(clip=(0.0,))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="overflow float32"):
        ds.with_rewards(scale=1e38)
    with pytest.raises(ValueError, match="exactly one of n_transitions and fraction"):
        ds.subsample()
    with pytest.raises(ValueError, match="exactly one of n_transitions and fraction"):
        ds.subsample(4, fraction=0.5)
    with pytest.raises(ValueError, match=r"2 <= n_transitions <= 9 .* got 10"):
        ds.subsample(10)
    with pytest.raises(ValueError, match="got 1"):
        ds.subsample(1, by="transition")
    with pytest.raises(ValueError, match=r"fraction must be in \(0, 1\]"):
        ds.subsample(fraction=0.0)
    with pytest.raises(ValueError, match="by must be one of"):
        ds.subsample(4, by="step")
