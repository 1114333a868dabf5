"""AntMaze data made with the ant controller: collection, npz and Minari round trips, evaluation, scripts, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from stable_baselines3 import SAC

from envs.maze import MazeGrid, maze_grid
from envs.maze.ant_direction import make_ant_direction_env
from sb3_icvf.collect.ant_controller import AntController, export_actor
from sb3_icvf.collect.antmaze import (
    EVAL_GOAL_CELLS,
    PLAY_TASKS,
    AntMazeCollectConfig,
    collect_antmaze,
    collect_antmaze_episodes,
    evaluate_goal_reaching,
    far_goal_cell,
    load_antmaze_npz,
)
from sb3_icvf.data import OfflineDataset, PassiveDataset
from scripts import eval_ant_controller, make_antmaze_data, render_ant_gif


@pytest.fixture(scope="module")
def controller_path(tmp_path_factory):
    """An untrained (random-weights) controller file: the data path does not depend on its skill."""
    model = SAC(
        "MlpPolicy", make_ant_direction_env(), policy_kwargs={"net_arch": [16, 16]}, seed=0, device="cpu"
    )
    return export_actor(model, tmp_path_factory.mktemp("ctrl") / "ant_controller.pt", info={"config": "test"})


@pytest.fixture(scope="module")
def controller(controller_path):
    return AntController.load(controller_path)


def test_diverse_round_trips_npz_and_minari(tmp_path, minari_root, controller, controller_path):
    cfg = AntMazeCollectConfig(
        maze="medium",
        kind="diverse",
        transitions=1500,
        episode_steps=600,
        noise=0.2,
        seed=3,
        controller=str(controller_path),
    )
    summary = collect_antmaze(
        cfg, npz=tmp_path / "d.npz", minari_id="test/antmaze-medium-diverse-v0", controller=controller
    )
    assert summary["num_transitions"] == 1500
    ds = load_antmaze_npz(tmp_path / "d.npz")
    assert len(ds) == 1500 and ds.observation_space.shape == (29,) and ds.action_space.shape == (8,)
    assert ds.num_episodes >= 3  # 600-step episodes (or shorter when the ant flips)
    meta = ds.metadata
    for key, value in {
        "maze": "Medium",
        "dataset_kind": "diverse",
        "noise": 0.2,
        "seed": 3,
        "env_id": "AntMaze_Medium-v5",
    }.items():
        assert meta[key] == value
    assert meta["controller"] == str(controller_path) and meta["controller_info"]["config"] == "test"
    assert not ds.terminations.any() and ds.truncations.sum() == ds.num_episodes
    assert np.all(np.abs(ds.actions) <= 1.0)
    grid = MazeGrid.from_dict(meta["maze_grid"])
    assert grid.free_fraction(ds.observations[:, :2]) == 1.0  # the ant stays in free cells
    mini = OfflineDataset.from_minari("test/antmaze-medium-diverse-v0")
    np.testing.assert_array_equal(mini.observations, ds.observations)
    np.testing.assert_array_equal(mini.actions, ds.actions)
    assert mini.metadata["dataset_kind"] == "diverse"
    assert len(PassiveDataset.from_npz(tmp_path / "d.npz")) == len(ds.observations)
    with pytest.raises(FileExistsError, match="already exists"):
        collect_antmaze(cfg, npz=tmp_path / "d.npz", controller=controller)


def test_play_starts_at_hand_picked_cells(controller):
    cfg = AntMazeCollectConfig(maze="Large", kind="play", transitions=400, episode_steps=100, seed=1)
    episodes, meta, env = collect_antmaze_episodes(cfg, controller=controller)
    env.close()
    grid = maze_grid("Large", "ant")
    starts = {s for s, _ in PLAY_TASKS["Large"]}
    for ep in episodes:
        assert tuple(int(v) for v in grid.xy_to_cell(ep["observations"][0, :2])) in starts
        assert ep["options"]["goal_cell"] == list(EVAL_GOAL_CELLS["Large"])
    assert meta["play_tasks"] == [[list(s), list(g)] for s, g in PLAY_TASKS["Large"]]
    assert sum(len(ep["rewards"]) for ep in episodes) == 400


def test_play_tasks_are_d4rls_hand_picked_cells():
    from sb3_icvf.collect.antmaze import PLAY_GOAL_CELLS, PLAY_START_CELL

    for maze, goals in PLAY_GOAL_CELLS.items():
        grid = maze_grid(maze, "ant")
        free = set(grid.free_cell_list())
        assert PLAY_START_CELL in free and set(goals) <= free, maze
        assert PLAY_TASKS[maze] == tuple((PLAY_START_CELL, g) for g in goals)
    assert PLAY_GOAL_CELLS["Medium"] == ((2, 6), (5, 1), (6, 5))  # BIG_MAZE's g cells in D4RL


def test_direction_smoothing(controller):
    from envs.maze import WaypointPlanner
    from sb3_icvf.collect.antmaze import drive, make_antmaze_env

    env = make_antmaze_env("UMaze")
    grid = maze_grid("UMaze", "ant")
    runs = {}
    for smoothing in (0.0, 0.9):
        obs, info = env.reset(seed=0, options={"reset_cell": np.array([1, 1]), "goal_cell": np.array([3, 1])})
        planner = WaypointPlanner(grid, info["goal"])
        runs[smoothing] = drive(env, controller, planner, obs, 30, smoothing=smoothing)
    assert runs[0.0]["steps"] == runs[0.9]["steps"] == 30
    # the first step is the same (no earlier direction), later ones differ
    np.testing.assert_allclose(runs[0.0]["actions"][0], runs[0.9]["actions"][0])
    assert not np.allclose(runs[0.0]["actions"][10], runs[0.9]["actions"][10])
    with pytest.raises(ValueError, match="smoothing"):
        drive(env, controller, planner, obs, 3, smoothing=1.0)
    with pytest.raises(ValueError, match="smoothing"):
        AntMazeCollectConfig(smoothing=-0.1).validated()
    env.close()


def test_same_seed_same_data(controller):
    cfg = AntMazeCollectConfig(maze="UMaze", kind="diverse", transitions=120, episode_steps=60, seed=5)
    a, _, env_a = collect_antmaze_episodes(cfg, controller=controller)
    b, _, env_b = collect_antmaze_episodes(cfg, controller=controller)
    env_a.close()
    env_b.close()
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x["observations"], y["observations"])


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"maze": "Giant"}, ValueError, "valid: UMaze, Open, Medium, Large"),
        ({"maze": "Open"}, ValueError, "no AntMaze datasets for maze 'Open'; valid: UMaze, Medium, Large"),
        ({"kind": "expert"}, ValueError, "unknown dataset kind 'expert'; valid: play, diverse"),
        ({"transitions": 0}, ValueError, "transitions must be a positive int"),
        ({"episode_steps": 2.5}, ValueError, "episode_steps must be a positive int"),
        ({"noise": -0.1}, ValueError, "noise must be"),
        ({"noise": float("nan")}, ValueError, "noise must be"),
    ],
)
def test_bad_configs(kwargs, error, match):
    with pytest.raises(error, match=match):
        AntMazeCollectConfig(**kwargs).validated()


def test_bad_outputs_and_layouts(tmp_path, controller):
    cfg = AntMazeCollectConfig(maze="UMaze", transitions=10)
    with pytest.raises(ValueError, match="npz path and/or a Minari dataset id"):
        collect_antmaze(cfg, controller=controller)
    with pytest.raises(ValueError, match="is a directory"):
        collect_antmaze(cfg, npz=tmp_path, controller=controller)
    with pytest.raises(FileNotFoundError, match="ant controller checkpoint not found"):
        collect_antmaze_episodes(AntMazeCollectConfig(transitions=10, controller=str(tmp_path / "none.pt")))
    point = OfflineDataset.from_arrays(
        np.zeros((3, 4), np.float32),
        np.zeros((2, 2), np.float32),
        np.zeros(2),
        np.zeros(2, bool),
        episode_ends=np.array([False, False, True]),
    )
    point.save_npz(tmp_path / "point.npz")
    with pytest.raises(ValueError, match="not the ant's 29-d layout"):
        load_antmaze_npz(tmp_path / "point.npz")


def test_far_goal_and_evaluation(controller):
    grid = maze_grid("Medium", "ant")
    rng = np.random.default_rng(0)
    for start in grid.free_cell_list()[:5]:
        goal = far_goal_cell(grid, start, rng)
        dist = grid.distances_from(start)
        assert dist[goal] >= dist.max() / 2
    r = evaluate_goal_reaching(controller, "UMaze", 2, budget=25)
    assert r["budget"] == 25 and r["episodes"] == 2 and 0.0 <= r["goal_success"] <= 1.0
    with pytest.raises(ValueError, match="episodes must be a positive int"):
        evaluate_goal_reaching(controller, "UMaze", 0)


def test_scripts_smoke(tmp_path, minari_root, controller_path, capsys):
    out = eval_ant_controller.main(
        [
            "--controller",
            str(controller_path),
            "--episodes",
            "1",
            "--budget",
            "20",
            "--mazes",
            "umaze",
            "--json",
            str(tmp_path / "eval.json"),
        ]
    )
    saved = json.loads((tmp_path / "eval.json").read_text())
    assert saved["umaze_goal_success"] == out["umaze_goal_success"] == saved["umaze"]["goal_success"]
    assert saved["umaze"]["budget"] == 20 and "UMaze" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        eval_ant_controller.main(["--controller", str(controller_path), "--mazes", "giant"])
    assert "unknown mazes ['giant']" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        eval_ant_controller.main(["--controller", str(controller_path), "--smoothing", "1.0"])
    assert "--smoothing must be in [0, 1)" in capsys.readouterr().err

    res = make_antmaze_data.main(
        [
            "--mazes",
            "UMaze",
            "--kinds",
            "play",
            "--transitions",
            "150",
            "--episode-steps",
            "75",
            "--controller",
            str(controller_path),
            "--out-dir",
            str(tmp_path / "am"),
            "--minari",
            "--no-progress",
            "--json",
            str(tmp_path / "am.json"),
        ]
    )
    row = res["datasets"][0]
    assert row["num_transitions"] == 150 and row["collect_steps_per_s"] > 0
    assert load_antmaze_npz(tmp_path / "am" / "antmaze-umaze-play.npz").metadata["dataset_kind"] == "play"
    assert OfflineDataset.from_minari("sb3_icvf/antmaze-umaze-play-v0").metadata["maze"] == "UMaze"
    with pytest.raises(SystemExit):
        make_antmaze_data.main(["--mazes", "Giant", "--controller", str(controller_path)])

    summary = render_ant_gif.main(
        [
            "--controller",
            str(controller_path),
            "--maze",
            "UMaze",
            "--renderer",
            "topdown",
            "--steps",
            "12",
            "--every",
            "4",
            "--size",
            "64",
            "--out",
            str(tmp_path / "a.gif"),
        ]
    )
    assert (
        summary["renderer"] == "topdown"
        and summary["frames"] == 3
        and (tmp_path / "a.gif").stat().st_size > 0
    )
    with pytest.raises(ValueError, match="unknown renderer"):
        render_ant_gif.render_episode(AntController.load(controller_path), "UMaze", renderer="vulkan")


def test_flipped_ant_is_not_healthy():
    from sb3_icvf.collect.antmaze import ant_is_healthy, make_antmaze_env

    env = make_antmaze_env("UMaze")
    env.reset(seed=0)
    assert ant_is_healthy(env)
    data = env.unwrapped.ant_env.data
    data.qpos[2] = 1.1  # a hop above Ant-v5's healthy height range is no fall
    assert not env.unwrapped.ant_env.is_healthy and ant_is_healthy(env)
    data.qpos[3:7] = [0.0, 1.0, 0.0, 0.0]  # rolled over by 180 degrees
    data.qpos[2] = 0.3
    assert env.unwrapped.ant_env.is_healthy and not ant_is_healthy(env)
    env.close()
