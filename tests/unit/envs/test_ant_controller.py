"""The ant direction env, the controller file (export, load, act) and its training script's smoke config."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch as th

from envs.maze.ant_direction import (
    ANT_OBS_DIM,
    CONTROLLER_OBS_DIM,
    AntDirectionEnv,
    controller_observation,
    make_ant_direction_env,
)
from sb3_icvf.collect.ant_controller import DEFAULT_CONTROLLER_PATH, AntController, export_actor
from scripts import train_ant_controller


def test_direction_env_observation_and_reward():
    env = make_ant_direction_env(resample_interval=3, max_episode_steps=20)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (CONTROLLER_OBS_DIM,) and env.observation_space.shape == (CONTROLLER_OBS_DIM,)
    ant_obs = env.unwrapped._get_obs()
    np.testing.assert_allclose(obs[:27], ant_obs[2:])  # x, y dropped; the rest of qpos + qvel kept
    np.testing.assert_allclose(obs[27:], controller_observation(ant_obs, env.direction)[27:])
    np.testing.assert_allclose(np.linalg.norm(obs[27:]), 1.0)
    directions = []
    for _ in range(6):
        obs, reward, _, _, info = env.step(env.action_space.sample())
        expected = (
            info["velocity"] @ info["direction"]
            + info["reward_survive"]
            + info["reward_ctrl"]
            + info["reward_contact"]
        )
        assert reward == pytest.approx(expected)
        directions.append(tuple(info["direction"]))
    assert directions[0] == directions[2] and directions[2] != directions[3]  # resampled every 3 steps


def test_flip_ends_the_episode_and_tilt_is_penalised():
    env = make_ant_direction_env(
        max_episode_steps=50, flip_threshold=0.3, upright_weight=0.5, healthy_z_max=None
    )
    env.reset(seed=0)
    ant = env.unwrapped
    assert ant._healthy_z_range == (0.2, float("inf"))  # a hop is no fall
    action = np.zeros(8, dtype=np.float32)
    _, reward, terminated, _, info = env.step(action)
    assert not terminated and not info["flipped"] and info["up_z"] > 0.9
    expected = (
        info["velocity"] @ info["direction"]
        + info["reward_survive"]
        + info["reward_ctrl"]
        + info["reward_contact"]
        - 0.5 * (1.0 - info["up_z"])
    )
    assert reward == pytest.approx(expected)
    qpos, qvel = ant.data.qpos.copy(), ant.data.qvel.copy()
    qpos[3:7] = [np.cos(np.pi / 2), np.sin(np.pi / 2), 0.0, 0.0]  # rolled 180 degrees about x: on its back
    qpos[2] = 0.5
    ant.set_state(qpos, qvel)
    _, reward, terminated, _, info = env.step(action)
    assert terminated and info["flipped"] and info["up_z"] < 0.3
    # no healthy bonus on the step that ends it, and the full tilt penalty
    assert reward == pytest.approx(
        info["velocity"] @ info["direction"]
        + info["reward_ctrl"]
        + info["reward_contact"]
        - 0.5 * (1.0 - info["up_z"])
    )
    plain = make_ant_direction_env(max_episode_steps=50)
    plain.reset(seed=0)
    plain.unwrapped.set_state(qpos, qvel)
    # without flip_threshold only Ant-v5's height test applies: an ant on its back lives on
    assert not plain.step(action)[2]


def test_speed_reward_cap():
    capped = make_ant_direction_env(max_episode_steps=50, max_speed_reward=0.01)
    capped.reset(seed=3)
    capped.action_space.seed(3)
    seen_capped = False
    for _ in range(20):
        _, reward, terminated, _, info = capped.step(capped.action_space.sample())
        progress = info["velocity"] @ info["direction"]
        seen_capped |= progress > 0.01
        rest = info["reward_survive"] + info["reward_ctrl"] + info["reward_contact"]
        assert reward == pytest.approx(min(progress, 0.01) + rest)
        if terminated:
            break
    assert seen_capped
    with pytest.raises(ValueError, match="max_speed_reward"):
        make_ant_direction_env(max_speed_reward=0.0)


def test_direction_env_rejects_other_ants():
    import gymnasium as gym

    with pytest.raises(ValueError, match="29-d observation"):
        AntDirectionEnv(gym.make("Ant-v5"))  # 105-d: contact forces, no x, y
    with pytest.raises(ValueError, match="resample_interval"):
        make_ant_direction_env(resample_interval=0)
    with pytest.raises(ValueError, match="flip_threshold"):
        make_ant_direction_env(flip_threshold=1.5)
    with pytest.raises(ValueError, match="upright_weight"):
        make_ant_direction_env(upright_weight=-1.0)
    with pytest.raises(ValueError, match="healthy_z_max"):
        make_ant_direction_env(healthy_z_max=0.1)


def test_controller_observation_checks():
    obs = np.arange(ANT_OBS_DIM, dtype=float)
    obs[3:7] = [1.0, 0.0, 0.0, 0.0]  # torso facing +x: heading frame = world frame
    out = controller_observation(obs, np.array([3.0, 4.0]))
    np.testing.assert_allclose(out[-2:], [0.6, 0.8])
    np.testing.assert_allclose(out[:-2], obs[2:])
    obs[3:7] = [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]  # yawed by +90 degrees
    np.testing.assert_allclose(controller_observation(obs, np.array([0.0, 2.0]))[-2:], [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(
        controller_observation(obs, np.array([1.0, 0.0]))[-2:], [0.0, -1.0], atol=1e-12
    )
    assert controller_observation(np.stack([obs, obs]), np.ones((2, 2))).shape == (2, CONTROLLER_OBS_DIM)
    with pytest.raises(ValueError, match=r"shape \(29,\)"):
        controller_observation(np.zeros(27), np.ones(2))
    with pytest.raises(ValueError, match="direction must have shape"):
        controller_observation(obs, np.ones(3))
    with pytest.raises(ValueError, match="NaN"):
        controller_observation(np.full(ANT_OBS_DIM, np.nan), np.ones(2))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """The smoke config trained, then resumed for a few more steps."""
    out = tmp_path_factory.mktemp("ant")
    assert train_ant_controller.main(["--config", "smoke", "--out", str(out), "--keep-actors"]) == 0
    first = json.loads((out / "ckpt" / "state.json").read_text())["num_timesteps"]
    assert (
        train_ant_controller.main(
            ["--config", "smoke", "--out", str(out), "--resume", "--total-timesteps", "400"]
        )
        == 0
    )
    return out, first


def test_smoke_training_checkpoints_and_resumes(trained):
    out, first = trained
    assert first == train_ant_controller.CONFIGS["smoke"]["total_timesteps"]
    assert json.loads((out / "ckpt" / "state.json").read_text())["num_timesteps"] == 400
    assert (out / "ckpt" / "replay_buffer.pkl").is_file()
    assert not [p for p in (out / "ckpt").iterdir() if ".tmp" in p.name]
    controller = AntController.load(out / "ant_controller.pt")
    assert controller.info["train_steps"] == 400 and controller.info["config"] == "smoke"
    assert controller.info["flip_threshold"] == train_ant_controller.CONFIGS["smoke"]["flip_threshold"]
    kept = sorted(p.name for p in (out / "actors").iterdir())  # --keep-actors on the first run only
    assert kept == ["ant_controller_0000150.pt", "ant_controller_0000300.pt"]
    assert AntController.load(out / "actors" / kept[0]).info["train_steps"] == 150


def test_resume_with_other_episode_end_settings_is_refused(trained, capsys):
    out, _ = trained
    with pytest.raises(SystemExit):
        train_ant_controller.main(
            ["--config", "smoke", "--out", str(out), "--resume", "--set", "flip_threshold=0.0"]
        )
    assert "cannot be rewritten exactly for flip_threshold 0.3 -> 0.0 (looser)" in capsys.readouterr().err


def test_set_overrides_are_checked(tmp_path, capsys):
    for bad, message in (
        ("nokey=1", "expected KEY=VALUE"),
        ("upright_weight=abc", "not a number"),
        ("checkpoint_every=1.5", "not a whole number"),
        ("total_timesteps=none", "can be none"),
    ):
        with pytest.raises(SystemExit):
            train_ant_controller.main(["--config", "smoke", "--out", str(tmp_path), "--set", bad])
        assert message in capsys.readouterr().err


def test_resume_without_checkpoint_fails(tmp_path, capsys):
    with pytest.raises(SystemExit):
        train_ant_controller.main(["--config", "smoke", "--out", str(tmp_path), "--resume"])
    assert "no checkpoint" in capsys.readouterr().err


def test_exported_actor_matches_sb3(trained):
    from stable_baselines3 import SAC

    out, _ = trained
    model = SAC.load(out / "ckpt" / "model.zip", device="cpu")
    controller = AntController.load(out / "ant_controller.pt")
    rng = np.random.default_rng(0)
    ant_obs = rng.normal(size=(5, ANT_OBS_DIM))
    direction = rng.normal(size=(5, 2))
    expected, _ = model.predict(controller_observation(ant_obs, direction), deterministic=True)
    np.testing.assert_allclose(controller.act(ant_obs, direction), expected, atol=1e-5)
    single = controller.act(ant_obs[0], direction[0])
    assert single.shape == (controller.action_dim,) == (8,)
    # act_towards steers along waypoint - xy, whatever the distance
    waypoint = ant_obs[0, :2] + 7.0 * direction[0]
    np.testing.assert_allclose(controller.act_towards(ant_obs[0], waypoint), single, atol=1e-6)
    with pytest.raises(ValueError, match="waypoint must have shape"):
        controller.act_towards(ant_obs[0], np.zeros(3))
    with pytest.raises(ValueError, match="observation space"):
        export_actor(SAC("MlpPolicy", "Pendulum-v1", device="cpu"), out / "bad.pt")


def test_load_errors(tmp_path, trained):
    out, _ = trained
    with pytest.raises(FileNotFoundError, match="not found"):
        AntController.load(tmp_path / "missing.pt")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="ant controller file .*garbage.pt is truncated or corrupt"):
        AntController.load(garbage)
    payload = th.load(out / "ant_controller.pt", weights_only=True)
    foreign = tmp_path / "foreign.pt"
    th.save({**payload, "format": "something-else"}, foreign)
    with pytest.raises(ValueError, match="not an ant controller file"):
        AntController.load(foreign)
    other_space = tmp_path / "other_space.pt"
    th.save({**payload, "obs_dim": 31, "observation_layout": "ant29+goal"}, other_space)
    with pytest.raises(ValueError, match="another observation space"):
        AntController.load(other_space)


@pytest.mark.skipif(not DEFAULT_CONTROLLER_PATH.is_file(), reason="shipped weights not present")
def test_shipped_weights_load_and_are_small():
    controller = AntController.load()
    assert DEFAULT_CONTROLLER_PATH.stat().st_size < 600_000
    assert controller.act(np.zeros(ANT_OBS_DIM), np.array([1.0, 0.0])).shape == (8,)
    assert controller.info["config"] == "full"


def test_relabel_rewards_matches_the_env_reward():
    from stable_baselines3.common.buffers import ReplayBuffer

    envs = {w: make_ant_direction_env(ctrl_cost_weight=w, healthy_reward=2 * w) for w in (0.5, 0.1)}
    buffer = ReplayBuffer(8, envs[0.5].observation_space, envs[0.5].action_space, device="cpu")
    rewards = {}
    for w, env in envs.items():
        obs, _ = env.reset(seed=0)
        env.action_space.seed(0)
        rewards[w] = []
        for _ in range(5):
            action = env.action_space.sample()
            nxt, r, term, trunc, info = env.step(action)
            rewards[w].append(r)
            if w == 0.5:
                buffer.add(obs, nxt, action, np.array([r]), np.array([term]), [info])
            obs = nxt
    # a terminated transition (the ant fell): Ant-v5 pays no healthy bonus on it, so only the control cost changes
    zeros = np.zeros(CONTROLLER_OBS_DIM)
    buffer.add(zeros, zeros, np.full(8, 0.5), np.array([-3.0]), np.array([True]), [{}])
    old = {"ctrl_cost_weight": 0.5, "healthy_reward": 1.0}
    new = {"ctrl_cost_weight": 0.1, "healthy_reward": 0.2}
    assert train_ant_controller.relabel_rewards(buffer, old, old) == 0
    assert train_ant_controller.relabel_rewards(buffer, old, new) == 6
    np.testing.assert_allclose(buffer.rewards[:5, 0], rewards[0.1], rtol=1e-5, atol=1e-5)
    assert buffer.rewards[5, 0] == pytest.approx(-3.0 + 0.4 * 8 * 0.25)


def test_relabel_episode_ends_matches_the_new_env():
    from stable_baselines3.common.buffers import ReplayBuffer

    settings = {
        "old": {
            "flip_threshold": None,
            "upright_weight": 0.0,
            "max_speed_reward": None,
            "healthy_z_max": 1.0,
        },
        "new": {
            "flip_threshold": 0.3,
            "upright_weight": 0.5,
            "max_speed_reward": None,
            "healthy_z_max": None,
        },
    }
    envs = {k: make_ant_direction_env(max_episode_steps=50, **v) for k, v in settings.items()}
    buffer = ReplayBuffer(16, envs["old"].observation_space, envs["old"].action_space, device="cpu")
    expected = {"rewards": [], "dones": []}
    for env in envs.values():
        env.reset(seed=0)
        env.action_space.seed(0)
    rolled = None
    for t in range(6):
        action = envs["old"].action_space.sample()
        if t == 3:  # put both ants on their backs
            for env in envs.values():
                ant = env.unwrapped
                if rolled is None:
                    rolled = ant.data.qpos.copy(), ant.data.qvel.copy()
                    rolled[0][3:7] = [0.0, 1.0, 0.0, 0.0]
                    rolled[0][2] = 0.5
                ant.set_state(*rolled)
        outs = {k: env.step(action) for k, env in envs.items()}
        nxt, r, term, _, info = outs["old"]
        buffer.add(np.zeros_like(nxt), nxt, action, np.array([r]), np.array([term]), [info])
        expected["rewards"].append(outs["new"][1])
        expected["dones"].append(outs["new"][2])
    assert not any(expected["dones"][:3]) and expected["dones"][3]  # the new env ends it on the roll
    changed = train_ant_controller.relabel_episode_ends(
        buffer, settings["old"], {**settings["new"], "healthy_reward": 1.0}
    )
    assert changed == 6
    np.testing.assert_allclose(buffer.rewards[:6, 0], expected["rewards"], rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(buffer.dones[:6, 0].astype(bool), expected["dones"])
    for bad, match in (
        ({**settings["new"], "flip_threshold": 0.0}, "looser"),
        ({**settings["new"], "max_speed_reward": 1.0}, "max_speed_reward"),
        ({**settings["new"], "healthy_z_max": 0.9}, "lower"),
    ):
        with pytest.raises(ValueError, match=match):
            train_ant_controller.relabel_episode_ends(buffer, settings["new"], {**bad, "healthy_reward": 1.0})


def test_init_from_another_run(trained, tmp_path, capsys):
    out, _ = trained
    target = tmp_path / "warm"
    assert (
        train_ant_controller.main(
            [
                "--config",
                "smoke",
                "--out",
                str(target),
                "--init-from",
                str(out / "ckpt"),
                "--total-timesteps",
                "500",
            ]
        )
        == 0
    )
    state = json.loads((target / "ckpt" / "state.json").read_text())
    assert state["num_timesteps"] == 500 and state["init_from"]["num_timesteps"] == 400
    assert AntController.load(target / "ant_controller.pt").info["init_from"]["dir"] == str(out / "ckpt")
    with pytest.raises(SystemExit):
        train_ant_controller.main(
            ["--config", "smoke", "--out", str(target), "--init-from", str(tmp_path / "none")]
        )
    assert "no checkpoint" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        train_ant_controller.main(
            ["--config", "smoke", "--out", str(target), "--resume", "--init-from", str(out / "ckpt")]
        )
    assert "give one" in capsys.readouterr().err
