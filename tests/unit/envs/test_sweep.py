"""SweepToTop (x-magical rebuilt on pymunk 7): ids, determinism, state, layouts, dynamics, rendering, errors."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers the ids)
from envs.sweep import ENV_IDS, EPISODE_STEPS, SweepToTopEnv, render_scene
from envs.sweep.entities import SHAPE_TYPES, PhysicsParams
from envs.sweep.env import LAYOUT_XS
from envs.sweep.style import COLOR_NAMES

EMBODIMENTS = ("Gripper", "Shortstick", "Mediumstick", "Longstick")


def _fwd_turn(n: int, dof: int) -> np.ndarray:
    """Full speed ahead, turning 0.05 for 10 steps then -0.3 for 10; the gripper closes/opens every 7."""
    a = np.zeros((n, dof))
    a[:, 0] = 1.0
    a[:, 1] = np.where((np.arange(n) // 10) % 2 == 0, 0.05, -0.3)
    if dof == 3:
        a[:, 2] = np.where((np.arange(n) // 7) % 2 == 0, 1.0, -1.0)
    return a


# -- registration and the checker -------------------------------------------------------------------


def test_ids_follow_the_xmagical_scheme():
    assert len(ENV_IDS) == 4 * 2 * 2 * 6
    for emb in EMBODIMENTS:
        for variant in ("Demo", "TestLayout"):
            for obs in ("Pixels", "State"):
                for view in ("Allo", "Ego"):
                    name = f"SweepToTop-{emb}-{obs}-{view}-{variant}-v0"
                    assert name in gym.registry
                    assert gym.spec(name).max_episode_steps == (50 if emb == "Longstick" else 100)
    assert EPISODE_STEPS == {"Gripper": 100, "Shortstick": 100, "Mediumstick": 100, "Longstick": 50}
    from envs.sweep.embodiments import EMBODIMENTS as CLASSES

    assert tuple(CLASSES) == EMBODIMENTS
    assert {name: cls.EPISODE_STEPS for name, cls in CLASSES.items()} == EPISODE_STEPS
    assert CLASSES["Gripper"].DOF == 3 and all(CLASSES[e].DOF == 2 for e in EMBODIMENTS[1:])


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_every_id_passes_the_checker(env_id):
    env = gym.make(f"envs:{env_id}")
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize(
    "env_id", ["SweepToTop-Gripper-Pixels-Ego-TestAll-v0", "SweepToTop-Longstick-State-Allo-Demo-v0"]
)
def test_render_check(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8


def test_time_limit_and_eval_score():
    env = gym.make("SweepToTop-Longstick-State-Allo-Demo-v0")
    env.reset(seed=0)
    for t in range(50):
        _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        assert not terminated and truncated == (t == 49)
        assert info["eval_score"] == 0.0
    direct = SweepToTopEnv("Gripper")  # built directly, the class truncates by itself
    direct.reset(seed=0)
    assert [direct.step(np.zeros(3))[3] for _ in range(100)][-2:] == [False, True]
    assert not SweepToTopEnv("Gripper", max_episode_steps=None).max_episode_steps


def test_envs_does_not_import_sb3_icvf():
    code = (
        "import sys, gymnasium as gym; import envs; "
        "gym.make('SweepToTop-Gripper-Pixels-Allo-Demo-v0').reset(seed=0); "
        "assert 'sb3_icvf' not in sys.modules, 'envs imported sb3_icvf'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# -- determinism ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("emb", EMBODIMENTS)
def test_same_seed_same_actions_same_observations(emb):
    a, b = SweepToTopEnv(emb, "Pixels", "Ego", "TestAll"), SweepToTopEnv(emb, "Pixels", "Ego", "TestAll")
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    np.testing.assert_array_equal(oa, ob)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(30, a.action_space.shape[0]))
    for act in actions:  # interleaved stepping: the two worlds share nothing
        ra, rb = a.step(act), b.step(act)
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1:] == rb[1:]
        np.testing.assert_array_equal(a.state(), b.state())


def test_reset_continues_the_seeded_stream():
    env = SweepToTopEnv("Shortstick", variant="TestLayout")
    first = [env.reset(seed=11)[0], env.reset()[0], env.reset()[0]]
    again = [env.reset(seed=11)[0], env.reset()[0], env.reset()[0]]
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first[0], first[1])


# -- the state vector and the layouts -------------------------------------------------------------------


@pytest.mark.parametrize("emb", EMBODIMENTS)
def test_state_vector_at_the_start(emb):
    env = SweepToTopEnv(emb, "State", variant="Demo")
    obs, info = env.reset(seed=0)
    assert obs.shape == ((17,) if emb == "Gripper" else (16,)) and obs.dtype == np.float32
    assert env.observation_space.contains(obs)
    np.testing.assert_allclose(obs[:2], [0.0, -0.6], atol=1e-7)  # robot
    np.testing.assert_allclose(obs[2:8], [-0.5, 0.0, 0.0, 0.0, 0.5, 0.0], atol=1e-7)  # debris
    np.testing.assert_allclose(obs[8:10], [1.0, 0.0], atol=1e-7)  # facing +y
    d_max = 2 * np.sqrt(2)
    np.testing.assert_allclose(obs[10:13], np.hypot([-0.5, 0.0, 0.5], 0.6) / d_max, rtol=1e-6)
    np.testing.assert_allclose(obs[13:16], [1 / d_max] * 3, rtol=1e-6)
    if emb == "Gripper":
        assert obs[16] == pytest.approx(1.0)  # fingers start open
    assert info["eval_score"] == 0.0


def test_test_layout_distribution():
    env = SweepToTopEnv("Shortstick", variant="TestLayout")
    env.reset(seed=0)
    ys, xs = [], []
    for _ in range(300):
        obs, _ = env.reset()
        pos = obs[2:8].reshape(3, 2)
        assert np.all(pos[:, 1] == pos[0, 1])  # one shared y
        assert len(set(pos[:, 0].round(6))) == 3  # distinct x
        assert set(pos[:, 0].round(6)) <= set(LAYOUT_XS.astype(np.float32).round(6))
        ys.append(pos[0, 1])
        xs.extend(pos[:, 0].round(2))
    ys = np.array(ys)
    assert ys.min() >= -0.1 and ys.max() <= 0.5
    assert abs(ys.mean() - 0.2) < 0.03 and abs(ys.std() - 0.6 / np.sqrt(12)) < 0.02  # U(-0.1, 0.5)
    counts = {x: xs.count(x) for x in set(xs)}
    assert len(counts) == 4 and min(counts.values()) > 150  # each x used by ~3/4 of the episodes


def test_seeded_layouts_match_the_original():
    # (x, y) of the three debris after `env.seed(s); env.reset()` in x-magical 0.0.4's TestLayout.
    recorded = {
        0: [0.16, 0.2292881, 0.64, 0.2292881, -0.8, 0.2292881],
        1: [0.16, 0.1502132, -0.32, 0.1502132, 0.64, 0.1502132],
        7: [-0.8, -0.0542150, 0.64, -0.0542150, 0.16, -0.0542150],
    }
    env = SweepToTopEnv("Mediumstick", variant="TestLayout")
    for seed, positions in recorded.items():
        np.testing.assert_allclose(env.reset(seed=seed)[0][2:8], positions, atol=1e-6)


def test_other_variants_draw_from_their_sets():
    shapes, colors = set(), set()
    for seed in range(40):
        env = SweepToTopEnv("Gripper", variant="TestAll")
        env.reset(seed=seed)
        world = env.world
        shapes |= {d.shape_type for d in world.debris}
        colors |= {d.color for d in world.debris} | {world.goal.color}
        for name, (lo, hi) in PhysicsParams.RANGES.items():
            assert lo <= getattr(world.physics, name) <= hi
    assert shapes == set(SHAPE_TYPES) and colors == set(COLOR_NAMES)
    demo = SweepToTopEnv("Gripper", variant="Demo")
    demo.reset(seed=0)
    assert demo.world.physics == PhysicsParams()


# -- dynamics --------------------------------------------------------------------------------------------

# State after 20 steps of `_fwd_turn` from the Demo start, recorded from x-magical 0.0.4 (pymunk 5.6).
RECORDED_FWD_TURN_20 = {
    "Gripper": [-0.730452, -0.904181, -0.617618, 0.034530, 0.0, 0.0, 0.5, 0.0,
                0.241011, 0.970522, 0.334273, 0.410960, 0.539856, 0.341345, 0.353553, 0.353553, 0.000902],
    "Shortstick": [-0.945162, -0.506839, -0.569385, 0.025550, 0.0, 0.0, 0.5, 0.0,
                   0.991007, 0.133811, 0.230393, 0.379180, 0.541454, 0.344520, 0.353553, 0.353553],
    "Mediumstick": [-0.933020, -0.380462, -0.991982, -0.073943, -0.027353, 0.109501, 0.5, 0.0,
                    0.437651, 0.899145, 0.110358, 0.364057, 0.524202, 0.379696, 0.314839, 0.353553],
    "Longstick": [-0.754614, 0.128796, -0.918083, 0.183799, -0.799255, 0.490498, -0.649141, 0.875631,
                  0.386595, 0.922249, 0.060979, 0.128851, 0.266666, 0.288570, 0.180136, 0.043971],
}  # fmt: skip


@pytest.mark.parametrize("emb", EMBODIMENTS)
def test_dynamics_follow_the_original(emb):
    env = SweepToTopEnv(emb, variant="Demo")
    env.reset(seed=0)
    actions = _fwd_turn(21, env.action_space.shape[0])
    for a in actions[:20]:
        obs, reward, *_ = env.step(a)
    np.testing.assert_allclose(obs, RECORDED_FWD_TURN_20[emb], atol=2e-5)
    assert reward == 0.0
    # In the original the Longstick's first debris lands on step 21.
    assert env.step(actions[20])[1] == (1 / 3 if emb == "Longstick" else 0.0)


def test_longstick_straight_up_sweeps_the_demo_layout():
    env = gym.make("SweepToTop-Longstick-State-Allo-Demo-v0")
    env.reset(seed=0)
    rewards, truncated, info = [], False, {}
    while not truncated:
        _, r, _, truncated, info = env.step(np.array([1.0, 0.0], np.float32))
        rewards.append(r)
    assert len(rewards) == 50 and info["eval_score"] > 0
    assert info["eval_score"] == 1.0 and rewards.index(1.0) == 13  # all three at step 14, as the original


def test_speed_and_turn_rates():
    env = SweepToTopEnv("Gripper")
    env.reset(seed=0)
    ys = [env.step([1.0, 0.0, 0.0])[0][1] for _ in range(5)]
    assert ys[4] - ys[2] == pytest.approx(0.2, abs=0.01)  # 0.1 per step once at full speed
    angles = []
    for _ in range(5):
        env.step([0.0, 1.0, 0.0])
        angles.append(env.world.robot.pose[2])
    assert np.diff(angles).mean() == pytest.approx(0.3, abs=0.03)  # saturates near 0.3 rad/step


def test_actions_outside_the_box_are_clipped():
    results = []
    for action in ([1.0, 1.0], [5.0, 7.0], [0.8, 1.5]):
        env = SweepToTopEnv("Shortstick")
        env.reset(seed=0)
        for _ in range(5):
            obs = env.step(action)[0]
        results.append(obs)
    np.testing.assert_array_equal(results[0], results[1])
    np.testing.assert_array_equal(results[0], results[2])


def test_gripper_fingers_close_and_open():
    env = SweepToTopEnv("Gripper")
    env.reset(seed=0)
    for _ in range(5):
        obs = env.step([0.0, 0.0, 1.0])[0]
    assert obs[16] < 0.05
    for _ in range(5):
        obs = env.step([0.0, 0.0, -1.0])[0]
    assert obs[16] > 0.95


# -- rewards ---------------------------------------------------------------------------------------------


def test_reward_is_the_fraction_of_debris_in_the_goal():
    env = SweepToTopEnv("Mediumstick")
    env.reset(seed=0)
    env.world.place_debris(0, (-0.5, 0.96))
    _, reward, _, _, info = env.step([0.0, 0.0])
    assert reward == pytest.approx(1 / 3) and info["eval_score"] == pytest.approx(1 / 3)
    env.world.place_debris(1, (0.0, 0.96))
    env.world.place_debris(2, (0.9, 0.96))
    _, reward, _, _, info = env.step([0.0, 0.0])
    assert reward == 1.0 and info["eval_score"] == 1.0
    env.world.place_debris(2, (0.9, 0.8))  # pokes out below the goal box
    assert env.step([0.0, 0.0])[1] == pytest.approx(2 / 3)


def test_dense_reward():
    env = SweepToTopEnv("Shortstick", dense_reward=True)
    env.reset(seed=0)
    assert env.step([0.0, 0.0])[1] == pytest.approx(-1.0, abs=1e-6)  # all three at y = 0
    env.world.place_debris(0, (-0.5, 0.5))
    env.world.place_debris(1, (0.0, 0.95))
    env.world.place_debris(2, (0.5, 0.95))
    _, reward, _, _, info = env.step([0.0, 0.0])
    assert reward == pytest.approx(-0.5 / 3, abs=1e-4) and info["eval_score"] == pytest.approx(2 / 3)


# -- rendering -------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("size", "shape"),
    [(64, (64, 64, 3)), (384, (384, 384, 3)), (100, (100, 100, 3)), ((48, 80), (48, 80, 3))],
)
def test_pixel_observation_sizes(size, shape):
    env = SweepToTopEnv("Gripper", "Pixels", render_size=size, render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    assert obs.shape == shape and obs.dtype == np.uint8 and env.observation_space.contains(obs)
    obs = env.step(env.action_space.sample())[0]
    assert env.observation_space.contains(obs)
    np.testing.assert_array_equal(env.render(), obs)


def test_native_frame_looks_like_the_original():
    env = SweepToTopEnv("Shortstick", "Pixels", render_size=384)
    frame, _ = env.reset(seed=0)
    colours = {tuple(c) for c in frame.reshape(-1, 3)}
    assert len(colours) == 8  # no anti-aliasing at the native size
    assert {(231, 231, 234), (255, 255, 255), (250, 190, 209), (245, 129, 165), (243, 94, 141)} <= colours
    assert tuple(frame[30, 192]) == (250, 190, 209)  # the goal fills the top ~62 rows
    assert tuple(frame[382, 192]) == (231, 231, 234) and tuple(frame[192, 1]) == (231, 231, 234)  # border
    assert tuple(frame[192, 4]) == (162, 163, 175)  # the arena's outline
    assert tuple(frame[192, 192]) == (245, 129, 165)  # the middle debris


def test_state_mode_renders_only_when_asked():
    env = SweepToTopEnv("Longstick", "State", "Ego", render_size=(40, 60), render_mode="rgb_array")
    env.reset(seed=0)
    assert env._last_frame is None
    frame = env.render()
    assert frame.shape == (40, 60, 3) and frame.dtype == np.uint8
    # Egocentric: the robot sits at 15% of the height from the bottom, centred.
    assert tuple(frame[int(40 * 0.85), 30]) != (255, 255, 255)
    with pytest.warns(UserWarning, match="render_mode"):
        assert SweepToTopEnv("Longstick").render() is None  # no render_mode


def test_views_differ_and_follow_the_robot():
    allo, ego = SweepToTopEnv("Gripper", "Pixels", "Allo"), SweepToTopEnv("Gripper", "Pixels", "Ego")
    a0, e0 = allo.reset(seed=0)[0], ego.reset(seed=0)[0]
    assert not np.array_equal(a0, e0)
    for _ in range(4):
        a1, e1 = allo.step([1.0, 0.0, 0.0])[0], ego.step([1.0, 0.0, 0.0])[0]
    scene = ego.world.scene()
    np.testing.assert_array_equal(render_scene(scene, 64, "ego"), e1)
    assert not np.array_equal(a0, a1)


@pytest.mark.parametrize("view", ["allo", "ego"])
def test_batched_drawing_equals_drawing_each_part_on_its_own(view):
    """The renderer's block-matrix transform and reused buffers draw exactly what one part at a time does."""
    import cv2

    from envs.sweep import render as R

    env = SweepToTopEnv("Gripper", "Pixels", render_size=384)
    env.reset(seed=1)
    for _ in range(5):
        env.step([0.8, 0.5, 1.0])
    scene = env.world.scene()
    h = w = 384
    cam = R._allo_camera(scene.arena_size, h, w) if view == "allo" else R._ego_camera(
        scene.arena_size, scene.camera, h, w)
    expected = R._blank(h, w).copy()
    for layer in (scene.background, scene.foreground):
        for part, (x, y, a) in zip(layer.geometry.parts, layer.poses, strict=True):
            c, s = np.cos(a), np.sin(a)
            world = part.vertices @ np.array([[c, s], [-s, c]]) + (x, y)
            pts = np.rint(world @ cam[:, :2].T + cam[:, 2]).astype(np.int32)
            cv2.fillPoly(expected, [pts], part.fill)
            if part.outline is not None:
                for shift in [(0, 0), (1, 0), (0, 1)]:  # 2 px at the native size
                    cv2.polylines(expected, [pts + shift], True, part.outline, 1)
    got = R.render_scene(scene, 384, view)
    # Equal but for the pixels where a float rounding of a vertex differs (a vertex exactly on .5).
    assert (got != expected).any(axis=-1).mean() < 1e-3


# -- bad input -------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("emb", "action", "match"),
    [
        ("Shortstick", [0.0, 0.0, 0.0], r"shape \(2,\)"),
        ("Gripper", [0.0, 0.0], r"shape \(3,\)"),
        ("Shortstick", [[0.0, 0.0]], r"shape \(2,\)"),
        ("Shortstick", [np.nan, 0.0], "finite"),
        ("Gripper", [0.0, np.inf, 0.0], "finite"),
        ("Shortstick", ["fast", "left"], "numeric"),
    ],
)
def test_bad_actions_raise(emb, action, match):
    env = SweepToTopEnv(emb)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"embodiment": "Tripod"}, "Gripper, Shortstick, Mediumstick, Longstick"),
        ({"variant": "TestJitter"}, "Demo, TestLayout, TestShape, TestColor, TestDynamics, TestAll"),
        ({"obs_type": "Depth"}, "Pixels, State"),
        ({"view_mode": "Top"}, "Allo, Ego"),
        ({"render_size": 0}, "positive"),
        ({"render_size": -64}, "positive"),
        ({"render_size": (64, 0)}, "positive"),
        ({"render_size": "big"}, "int or a"),
        ({"render_mode": "human"}, "rgb_array"),
        ({"max_episode_steps": 0}, "positive"),
    ],
)
def test_bad_constructor_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SweepToTopEnv(**kwargs)


def test_names_are_case_insensitive_and_bad_render_sizes_raise_in_the_renderer():
    env = SweepToTopEnv("longstick", "pixels", "ego", "testlayout")
    assert (env.embodiment, env.obs_type, env.view_mode, env.variant) == (
        "Longstick",
        "Pixels",
        "Ego",
        "TestLayout",
    )
    env.reset(seed=0)
    with pytest.raises(ValueError, match="positive"):
        render_scene(env.world.scene(), 0)
    with pytest.raises(ValueError, match="allo, ego"):
        render_scene(env.world.scene(), 64, "side")


def test_bench_script_smoke(tmp_path):
    import json

    from scripts.bench_envs import main

    out = tmp_path / "bench.json"
    res = main(["--steps", "20", "--repeats", "1", "--json", str(out)])
    assert json.loads(out.read_text()) == pytest.approx(res)
    for emb in EMBODIMENTS:
        key = emb.lower()
        for suffix in ("state_steps_per_s", "pixels64_steps_per_s", "physics_steps_per_s"):
            assert res[f"{key}_{suffix}"] > 0
        assert res[f"{key}_state_ratio_vs_physics"] == pytest.approx(
            res[f"{key}_state_steps_per_s"] / res[f"{key}_physics_steps_per_s"]
        )
        assert res[f"{key}_pixels64_ratio_vs_state"] == pytest.approx(
            res[f"{key}_pixels64_steps_per_s"] / res[f"{key}_state_steps_per_s"]
        )
