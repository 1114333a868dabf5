"""SweepToTop's state_layout option: one 17-float State vector for every body, and its collection flag."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers the ids)
from envs.sweep import EMBODIMENT_NAMES, STATE_LAYOUTS, env_id
from envs.sweep.env import NO_FINGERS_OPENING, SHARED_STATE_DIM, SweepToTopEnv
from sb3_icvf.cli import main as cli_main
from sb3_icvf.collect import SweepCollectConfig, make_sweep_env
from sb3_icvf.data import OfflineDataset


def _rollout(env: gym.Env, steps: int, seed: int = 0) -> np.ndarray:
    """Observations of a seeded reset and `steps` fixed random actions."""
    rng = np.random.default_rng(seed)
    obs = [env.reset(seed=seed)[0]]
    for _ in range(steps):
        obs.append(env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))[0])
    return np.stack(obs)


@pytest.mark.parametrize("layout", STATE_LAYOUTS)
@pytest.mark.parametrize("embodiment", EMBODIMENT_NAMES)
def test_checker_passes_for_every_layout_and_body(embodiment, layout):
    env = SweepToTopEnv(embodiment, state_layout=layout)
    check_env(env, skip_render_check=True)
    native = 17 if embodiment == "Gripper" else 16
    assert env.observation_space.shape == ((SHARED_STATE_DIM,) if layout == "shared" else (native,))
    env.close()


@pytest.mark.parametrize("embodiment", EMBODIMENT_NAMES)
def test_shared_extends_native_with_one_meaning_per_slot(embodiment):
    native, shared = SweepToTopEnv(embodiment), SweepToTopEnv(embodiment, state_layout="shared")
    a, b = _rollout(native, 12), _rollout(shared, 12)
    np.testing.assert_array_equal(b[:, :16], a[:, :16])  # the same physics, the same first 16 slots
    assert b.dtype == np.float32 and b.shape[1] == SHARED_STATE_DIM
    assert all(shared.observation_space.contains(o) for o in b)
    if embodiment == "Gripper":
        np.testing.assert_array_equal(b, a)  # the Gripper's vector is unchanged
    else:
        assert np.all(b[:, 16] == NO_FINGERS_OPENING)
    low, high = shared.observation_space.low, shared.observation_space.high
    assert (low[16], high[16]) == (0.0, 1.0)
    np.testing.assert_array_equal(low[:16], native.observation_space.low[:16])
    np.testing.assert_array_equal(high[:16], native.observation_space.high[:16])


def test_stick_constant_is_the_grippers_open_reading():
    env = SweepToTopEnv("Gripper", state_layout="shared")
    obs, _ = env.reset(seed=0)
    assert obs[16] == NO_FINGERS_OPENING == 1.0  # fingers open at reset
    for _ in range(4):
        obs = env.step(np.array([0.0, 0.0, 1.0], np.float32))[0]
    assert obs[16] < 0.5  # and the slot does move when the Gripper closes


def test_all_bodies_share_one_space():
    first, *rest = (SweepToTopEnv(e, state_layout="shared").observation_space for e in EMBODIMENT_NAMES)
    assert all(space == first for space in rest)


def test_layout_through_gym_make_and_validation():
    env = gym.make(env_id("Longstick", "State", "Allo", "TestLayout"), state_layout="SHARED")
    assert env.unwrapped.state_layout == "shared" and env.observation_space.shape == (17,)
    assert env.reset(seed=1)[0][16] == NO_FINGERS_OPENING
    env.close()
    with pytest.raises(ValueError, match="unknown state layout 'padded'; valid: native, shared"):
        SweepToTopEnv("Shortstick", state_layout="padded")
    with pytest.raises(ValueError, match="valid: native, shared"):
        SweepToTopEnv("Shortstick", state_layout=None)  # type: ignore[arg-type]


def test_pixels_accept_and_ignore_the_layout():
    make = {
        layout: gym.make(env_id("Shortstick", "Pixels", "Allo", "Demo"), state_layout=layout)
        for layout in STATE_LAYOUTS
    }
    assert make["native"].observation_space == make["shared"].observation_space
    np.testing.assert_array_equal(_rollout(make["native"], 2), _rollout(make["shared"], 2))
    for env in make.values():
        env.close()


def test_collect_config_validates_and_passes_the_layout():
    cfg = SweepCollectConfig(embodiment="Mediumstick", state_layout="Shared").validated()
    assert cfg.state_layout == "shared"
    env = make_sweep_env(cfg)
    assert env.observation_space.shape == (17,)
    env.close()
    assert SweepCollectConfig().validated().state_layout == "native"
    with pytest.raises(ValueError, match="unknown state layout 'wide'; valid: native, shared"):
        SweepCollectConfig(state_layout="wide").validated()


def test_collect_cli_records_the_layout(tmp_path, capsys):
    out = tmp_path / "d.npz"
    base = ["collect", "sweep", "--episodes", "1", "--no-progress", "--format", "npz", "--policy", "random"]
    args = [*base, "--embodiment", "Longstick", "--variant", "Demo", "--state-layout", "shared"]
    assert cli_main([*args, "--out", str(out)]) == 0
    data = OfflineDataset.from_npz(out)
    assert data.observations.shape[1] == 17 and np.all(data.observations[:, 16] == NO_FINGERS_OPENING)
    assert data.metadata["state_layout"] == "shared"

    assert cli_main([*base, "--variant", "Demo", "--out", str(tmp_path / "n.npz")]) == 0
    native = OfflineDataset.from_npz(tmp_path / "n.npz")
    assert native.observations.shape[1] == 16 and native.metadata["state_layout"] == "native"

    assert cli_main([*base, "--state-layout", "wide", "--out", str(tmp_path / "x.npz")]) == 2
    assert "unknown state layout 'wide'" in capsys.readouterr().err
