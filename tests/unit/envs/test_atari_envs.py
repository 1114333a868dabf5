"""The Atari env side: DQN preprocessing (against Gymnasium's wrappers and by hand), RAM controllers, test videos."""

from __future__ import annotations

import numpy as np
import pytest

ale_py = pytest.importorskip("ale_py")
cv2 = pytest.importorskip("cv2")

import gymnasium as gym  # noqa: E402
from gymnasium.wrappers import AtariPreprocessing, FrameStackObservation  # noqa: E402
from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first  # noqa: E402

from envs.atari import GAMES, game_name, make_atari_env  # noqa: E402
from envs.atari.controllers import QbertController, evaluate, make_controller  # noqa: E402
from envs.atari.videos import CORRUPTIONS, game_frame_indices, suggested_frame_skip, write_game_video  # noqa: E402


def _gymnasium_pipeline(game: str, *, sticky: bool, life_loss: bool = False) -> gym.Env:
    """The reference: Gymnasium's AtariPreprocessing + FrameStackObservation on the ALE v5 env."""
    gym.register_envs(ale_py)
    env = gym.make(f"ALE/{game}-v5", frameskip=1, repeat_action_probability=0.25 if sticky else 0.0)
    return FrameStackObservation(AtariPreprocessing(env, terminal_on_life_loss=life_loss), 4)


@pytest.mark.parametrize(
    ("game", "n_actions"), [("Pong", 6), ("Breakout", 4), ("Seaquest", 18), ("Qbert", 6)]
)
def test_spaces_are_what_sb3_cnn_policies_take(game, n_actions):
    env = make_atari_env(game)
    obs, info = env.reset(seed=0)
    assert env.observation_space == gym.spaces.Box(0, 255, (4, 84, 84), np.uint8)
    assert is_image_space(env.observation_space) and is_image_space_channels_first(env.observation_space)
    assert obs.shape == (4, 84, 84) and obs.dtype == np.uint8 and obs.flags.c_contiguous
    assert env.action_space == gym.spaces.Discrete(n_actions)
    assert info["lives"] == env.unwrapped.ale.lives()
    assert env.unwrapped.ale.getRAM().shape == (128,)
    env.close()


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    env = make_atari_env("Pong", noop_max=3)
    with pytest.warns(UserWarning, match="different from the unwrapped"):  # the wrapper is what we check
        check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize(
    ("game", "sticky", "life_loss"),
    [("Pong", False, False), ("Breakout", True, False), ("Breakout", False, True)],
)
def test_matches_gymnasium_atari_preprocessing_and_frame_stack(game, sticky, life_loss):
    """Same seed, same actions: identical stacks, rewards and flags (no-ops, max-pool, resize, sticky actions)."""
    ours = make_atari_env(game, sticky_actions=sticky, terminal_on_life_loss=life_loss)
    ref = _gymnasium_pipeline(game, sticky=sticky, life_loss=life_loss)
    rng = np.random.default_rng(1)
    o1, i1 = ours.reset(seed=7)
    o2, i2 = ref.reset(seed=7)
    np.testing.assert_array_equal(o1, np.asarray(o2))
    assert i1["episode_frame_number"] == i2["episode_frame_number"]
    compared = 0
    for t in range(250):
        action = int(rng.integers(ours.action_space.n))
        o1, r1, te1, tr1, _ = ours.step(action)
        o2, r2, te2, tr2, _ = ref.step(action)
        assert (r1, te1, tr1) == (r2, te2, tr2), f"step {t}"
        if te1 or tr1:
            break
        np.testing.assert_array_equal(o1, np.asarray(o2), err_msg=f"step {t}")
        compared += 1
    assert compared >= (10 if life_loss else 50)
    if life_loss:
        assert te1 and ours.unwrapped.ale.lives() == 4  # stopped at the first lost life
    ours.close()
    ref.close()


def test_max_pool_of_last_two_frames_and_stack_shift_by_hand():
    env = make_atari_env("Breakout", noop_max=0)
    obs, _ = env.reset(seed=0)
    assert all(np.array_equal(obs[0], f) for f in obs)  # a reset fills the stack with its frame
    ale = env.unwrapped.ale
    actions = env.unwrapped.get_action_meanings()
    fire, right = actions.index("FIRE"), actions.index("RIGHT")
    pooled_differs = False
    for t in range(12):
        action = fire if t % 3 == 0 else right
        state = ale.cloneState()
        screens = []
        for _ in range(4):
            ale.act(getattr(ale_py.Action, actions[action]))
            screens.append(ale.getScreenGrayscale())
        expected = cv2.resize(np.maximum(screens[2], screens[3]), (84, 84), interpolation=cv2.INTER_AREA)
        pooled_differs |= not np.array_equal(screens[2], screens[3])
        ale.restoreState(state)
        new, _, _, _, _ = env.step(action)
        np.testing.assert_array_equal(new[-1], expected)  # the newest frame: max of the last two screens
        np.testing.assert_array_equal(new[:-1], obs[1:])  # the others shift by one
        obs = new
    assert pooled_differs  # the ball moved between the pooled screens, so the max mattered
    env.close()


def test_frame_skip_one_frame_is_the_resized_screen_and_noop_starts():
    env = make_atari_env("Pong", frame_skip=1, frame_stack=2, noop_max=0)
    obs, info = env.reset(seed=0)
    assert obs.shape == (2, 84, 84) and info["episode_frame_number"] == 0
    for _ in range(5):
        obs, *_ = env.step(0)
    screen = env.unwrapped.ale.getScreenGrayscale()
    np.testing.assert_array_equal(obs[-1], cv2.resize(screen, (84, 84), interpolation=cv2.INTER_AREA))
    env.close()

    env = make_atari_env("Pong", noop_max=30)
    starts = {env.reset(seed=s)[1]["episode_frame_number"] for s in range(5)}
    assert all(1 <= n <= 30 for n in starts) and len(starts) > 1
    env.close()


def test_seeded_envs_play_identically_and_sticky_actions_change_play():
    def rollout(seed: int, sticky: bool) -> list[np.ndarray]:
        env = make_atari_env("Breakout", seed=seed, sticky_actions=sticky)
        assert env.unwrapped.ale.getFloat("repeat_action_probability") == (0.25 if sticky else 0.0)
        frames = [env.reset()[0]]  # no seed here: the constructor's seed is used
        actions = np.random.default_rng(0).integers(env.action_space.n, size=60)
        frames += [env.step(int(a))[0] for a in actions]
        env.close()
        return frames

    a, b = rollout(3, False), rollout(3, False)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    s1, s2 = rollout(3, True), rollout(3, True)
    assert all(np.array_equal(x, y) for x, y in zip(s1, s2, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, s1, strict=True))


def test_game_names_and_bad_arguments():
    assert [game_name(g) for g in ("pong", "ALE/Breakout-v5", "SeaquestNoFrameskip-v4", "QBERT")] == list(
        GAMES
    )
    with pytest.raises(ValueError, match="Pong, Breakout, Seaquest, Qbert"):
        make_atari_env("Tetris")
    with pytest.raises(ValueError, match="frame_stack"):
        make_atari_env("Pong", frame_stack=0)
    with pytest.raises(ValueError, match="sticky_actions"):
        make_atari_env("Pong", sticky_actions="yes")
    with pytest.raises(ValueError, match="noop_max"):
        make_atari_env("Pong", noop_max=-1)
    env = make_atari_env("Pong")
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="outside the action space"):
        env.step(6)
    env.close()


# ------------------------------------------------------------------------------------------ controllers


def test_pong_controller_beats_random_on_a_capped_episode():
    # deterministic (fixed seeds, no sticky actions); measured: controller -1..1, random -3..-7 in 300 steps
    controller = evaluate("Pong", "controller", episodes=1, max_steps=300, seed=100)
    random = evaluate("Pong", "random", episodes=1, max_steps=300, seed=100)
    assert controller[0] >= random[0] + 2


def test_controllers_actions_and_bad_input():
    env = make_atari_env("Qbert")
    env.reset(seed=0)
    for game in GAMES:
        c = make_controller(game, epsilon=0.0)
        assert 0 <= c.act(np.zeros(128, np.uint8)) < len(c.action_meanings)
    c = make_controller("Qbert", epsilon=1.0, seed=0)
    seen = {c(env) for _ in range(200)}
    assert seen == set(range(env.action_space.n))  # pure noise covers the action set
    with pytest.raises(ValueError, match="epsilon"):
        make_controller("Pong", epsilon=1.5)
    with pytest.raises(ValueError, match="128 uint8"):
        make_controller("Pong").act(np.zeros(64, np.uint8))
    with pytest.raises(ValueError, match="lacks"):
        make_controller("Breakout", action_meanings=("NOOP", "UP"))
    with pytest.raises(ValueError, match="Pong, Breakout"):
        make_controller("Tetris")
    env.close()


def test_qbert_cube_decoding_and_safe_moves():
    c = QbertController(epsilon=0.0, seed=0)
    ram = np.zeros(128, np.uint8)
    for (y, diag), cube in {(25, 5): (0, 0), (53, 4): (1, 0), (53, 6): (1, 1), (81, 5): (2, 1)}.items():
        ram[67], ram[35] = y, diag
        assert c.cube(ram) == cube
    ram[67] = 40  # mid-jump
    assert c.cube(ram) is None and c.choose(ram) == "NOOP"
    ram[67], ram[35] = 25, 5  # the top cube: only the two downward jumps stay on the pyramid
    assert {c.choose(ram) for _ in range(20)} <= {"RIGHT", "DOWN"}


# ------------------------------------------------------------------------------------------ test videos


def test_game_frame_indices_and_frame_skip():
    np.testing.assert_array_equal(game_frame_indices(4, 30, False), [0, 2, 4, 6])
    dup = game_frame_indices(12, 30, True)
    assert (np.diff(dup) == 0).sum() == 2 and dup[-1] <= 24  # 2 of 12 frames repeat, the game keeps its speed
    assert [suggested_frame_skip(f) for f in (15, 30, 60, 25)] == [1, 2, 4, 2]


def test_write_game_video_is_readable_with_expected_frames(tmp_path):
    path = tmp_path / "pong_test.mp4"
    meta = write_game_video(path, "Pong", num_frames=24, size=(128, 96), seed=3)
    assert meta["video_id"] == "pong_test" and meta["corruptions"] == list(CORRUPTIONS)
    x1, y1, x2, y2 = meta["clip_window"]
    assert 0 < x1 < x2 < 128 and 0 < y1 < y2 < 96 and meta["frame_skip"] == 2 and meta["fps"] == 30
    cap = cv2.VideoCapture(str(path))
    assert (cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (128, 96)
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    assert len(frames) == 24 and frames[0].shape == (96, 128, 3)
    video = np.stack(frames).astype(np.float32)
    game, border = video[:, y1 + 2 : y2 - 2, x1 + 2 : x2 - 2], video[:, :, : max(1, x1 - 2)]
    assert (
        border.std(axis=(1, 2)).max() < 4 and game.std(axis=(1, 2)).mean() > 20
    )  # a flat border, the game inside
    assert [p.name for p in tmp_path.iterdir()] == ["pong_test.mp4"]  # no temporary file left

    clean = write_game_video(tmp_path / "clean.avi", "Breakout", num_frames=6, size=(64, 64), corruptions=())
    assert clean["clip_window"] == [0, 0, 64, 64] and clean["codec"] == "XVID"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"path": "v.gif"}, "unsupported video suffix"),
        ({"corruptions": ("color", "sepia")}, "unknown corruptions"),
        ({"size": (100, 51)}, "even ints"),
        ({"fps": 120}, "fps"),
        ({"num_frames": 0}, "num_frames"),
        ({"policy": "expert"}, "controller, random"),
        ({"game": "Tetris"}, "Pong, Breakout"),
    ],
)
def test_write_game_video_bad_input(tmp_path, kwargs, message):
    kwargs = {"path": "v.mp4", **kwargs}
    path = tmp_path / kwargs.pop("path")
    with pytest.raises(ValueError, match=message):
        write_game_video(path, **kwargs)
    assert not any(tmp_path.iterdir())
