"""PointMaze data generation (maze2d recipe), its Minari / npz round trips, the CLI and the two scripts."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")

from envs.maze import MazeGrid  # noqa: E402
from sb3_icvf.collect.maze import (  # noqa: E402
    PointMazeCollectConfig,
    collect_pointmaze,
    collect_pointmaze_stream,
    split_episodes,
)
from sb3_icvf.data import OfflineDataset, PassiveDataset  # noqa: E402


@pytest.fixture(scope="module")
def walk():
    arrays, meta, env = collect_pointmaze_stream(
        PointMazeCollectConfig(maze="UMaze", transitions=2500, episode_steps=1000, seed=3)
    )
    env.close()
    return arrays, meta


def test_walk_is_continuous_in_free_cells_and_reaches_goals(walk):
    arrays, meta = walk
    obs = arrays["observations"]
    assert obs.shape == (2501, 4) and arrays["actions"].shape == (2500, 2)
    grid = MazeGrid.from_dict(meta["maze_grid"])
    assert grid.free_fraction(obs[:, :2]) == 1.0
    assert meta["cells_visited"] == meta["cells_free"] == 7
    # no reset: each step moves the point about the velocity cap (5 m/s per axis, dt 0.01) at most; a reset
    # would jump by cells
    assert np.abs(np.diff(obs[:, :2], axis=0)).max() < 0.06
    assert meta["goals_reached"] == int(arrays["rewards"].sum()) > 10
    assert meta["goals_set"] == meta["goals_reached"] + 1  # a new goal after each arrival
    reached = arrays["rewards"] > 0
    dist = np.linalg.norm(obs[1:, :2] - arrays["goals"][1:], axis=1)
    np.testing.assert_array_equal(reached, dist <= 0.45)
    assert np.all(np.abs(arrays["actions"]) <= 1)
    for key in ("maze", "body", "policy", "noise_std", "seed", "env_id"):
        assert key in meta
    assert (meta["env_id"], meta["body"], meta["noise_std"]) == ("PointMaze_UMaze-v3", "point", 0.5)


def test_walk_is_deterministic(walk):
    again, _, env = collect_pointmaze_stream(
        PointMazeCollectConfig(maze="UMaze", transitions=500, episode_steps=1000, seed=3)
    )
    env.close()
    np.testing.assert_array_equal(again["observations"], walk[0]["observations"][:501])
    other, _, env = collect_pointmaze_stream(PointMazeCollectConfig(maze="UMaze", transitions=500, seed=4))
    env.close()
    assert not np.array_equal(other["observations"], again["observations"])


def test_episodes_share_their_boundary_rows(walk):
    arrays, _ = walk
    eps = split_episodes(arrays, 1000)
    assert [len(e["actions"]) for e in eps] == [1000, 1000, 500]
    for a, b in zip(eps[:-1], eps[1:], strict=True):
        np.testing.assert_array_equal(a["observations"][-1], b["observations"][0])
        assert a["truncations"][-1] and not a["truncations"][:-1].any() and not a["terminations"].any()
        assert len(a["infos"]["goal"]) == len(a["observations"])


def test_minari_and_npz_round_trip(tmp_path, minari_root):
    cfg = PointMazeCollectConfig(maze="medium", transitions=1500, episode_steps=600, seed=1)
    m = collect_pointmaze(cfg, "maze/pointmaze-medium-test-v0", "minari")
    n = collect_pointmaze(cfg, tmp_path / "pm.npz", "npz")
    assert m["num_episodes"] == n["num_episodes"] == 3
    a = OfflineDataset.from_minari("maze/pointmaze-medium-test-v0")
    b = OfflineDataset.from_npz(tmp_path / "pm.npz")
    assert len(a) == len(b) == 1500 and a.num_episodes == 3
    np.testing.assert_array_equal(a.observations, b.observations)
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.rewards, b.rewards)
    np.testing.assert_array_equal(a.truncations, b.truncations)
    assert a.truncations.sum() == 3 and not a.terminations.any()
    for meta in (a.metadata, b.metadata):
        assert meta["maze"] == "Medium" and meta["policy"] == "waypoint-pd" and meta["seed"] == 1
    passive = PassiveDataset.from_npz(tmp_path / "pm.npz")
    assert passive.obs_shape == (4,) and len(passive) == 1503
    import minari

    dataset = minari.load_dataset("maze/pointmaze-medium-test-v0")
    env = dataset.recover_environment()  # the spec carries the flattening wrapper
    assert env.observation_space.shape == (4,)
    a.check_spaces(env)
    env.close()
    episode = next(dataset.iterate_episodes())
    assert episode.infos["goal"].shape == (601, 2)


def test_bad_collect_inputs(tmp_path):
    with pytest.raises(ValueError, match="unknown maze 'Giant'; valid: UMaze, Open, Medium, Large"):
        PointMazeCollectConfig(maze="Giant").validated()
    with pytest.raises(ValueError, match="transitions must be a positive int"):
        PointMazeCollectConfig(transitions=0).validated()
    with pytest.raises(ValueError, match="noise_std must be >= 0"):
        PointMazeCollectConfig(noise_std=-1.0).validated()
    with pytest.raises(ValueError, match="unknown format 'hdf5'; valid: minari, npz"):
        collect_pointmaze(PointMazeCollectConfig(transitions=10), tmp_path / "x.npz", "hdf5")
    (tmp_path / "x.npz").write_bytes(b"")
    with pytest.raises(FileExistsError, match="already exists"):
        collect_pointmaze(PointMazeCollectConfig(transitions=10), tmp_path / "x.npz", "npz")


def test_cli_collect_maze(tmp_path, capsys):
    from sb3_icvf.cli import main

    out = tmp_path / "cli.npz"
    args = [
        "collect",
        "maze",
        "--maze",
        "umaze",
        "--transitions",
        "300",
        "--out",
        str(out),
        "--format",
        "npz",
        "--no-progress",
    ]
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["num_transitions"] == 300 and OfflineDataset.from_npz(out).metadata["maze"] == "UMaze"
    assert main([*args[:3], "Huge", *args[4:], "--overwrite"]) == 2
    assert "unknown maze 'Huge'" in capsys.readouterr().err


def test_make_and_render_scripts(tmp_path, minari_root):
    from scripts.make_maze_data import main as make
    from scripts.render_maze_data import main as render

    made = make(
        [
            "--mazes",
            "umaze",
            "--transitions",
            "800",
            "--episode-steps",
            "400",
            "--out",
            str(tmp_path),
            "--env-steps",
            "200",
            "--no-progress",
            "--json",
            str(tmp_path / "make.json"),
        ]
    )
    row = made["UMaze"]
    assert row["num_transitions"] == 800 and row["num_episodes"] == 2 and row["env_steps_per_second"] > 0
    assert json.loads((tmp_path / "make.json").read_text())["UMaze"]["npz_out"] == row["npz_out"]
    # positions without a maze_grid need --maze and --body
    bare = tmp_path / "bare.npz"
    PassiveDataset.from_arrays(np.array([[0.0, 1.0], [1.0, 1.0], [1.0, 0.0]], np.float32)).save_npz(bare)
    pics = tmp_path / "pics"
    cov = render(
        [
            row["npz_out"],
            "maze/pointmaze-umaze-v0",
            str(bare),
            "--out",
            str(pics),
            "--maze",
            "UMaze",
            "--body",
            "point",
            "--json",
            str(tmp_path / "cov.json"),
        ]
    )
    assert cov[row["npz_out"]]["cells_visited"] == 7 and cov[row["npz_out"]]["unvisited"] == []
    assert cov["maze/pointmaze-umaze-v0"]["counts"] == cov[row["npz_out"]]["counts"]
    assert cov[str(bare)]["cells_visited"] == 3 and (3, 1) in cov[str(bare)]["unvisited"]
    pngs = sorted(p.name for p in pics.iterdir())
    assert pngs == ["bare.png", "maze__pointmaze-umaze-v0.png", "pointmaze-umaze-v0.png"]
    assert all((pics / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    with pytest.raises(ValueError, match="no maze_grid; give --maze and --body"):
        render([str(bare), "--out", str(pics)])
    with pytest.raises(ValueError, match="give both --maze and --body"):
        render([str(bare), "--out", str(pics), "--maze", "UMaze"])


def test_render_draws_ogbench_frames(tmp_path):
    from sb3_icvf.collect.maze_loaders import ogbench_grid
    from scripts.render_maze_data import main as render

    grid = ogbench_grid("medium")
    xy = np.linspace(grid.cell_to_xy((1, 1)), grid.cell_to_xy((1, 2)), 20)
    term = np.zeros(20, np.float32)
    term[-1] = 1
    path = tmp_path / "antmaze-medium-navigate-v0.npz"
    np.savez(
        path,
        observations=np.hstack([xy, np.zeros((20, 27))]).astype(np.float32),
        actions=np.zeros((20, 8), np.float32),
        terminals=term,
    )
    cov = render([str(path), "--out", str(tmp_path / "pics")])[str(path)]
    assert cov["maze"] == "ogbench-medium" and cov["cells_visited"] == 2 and cov["positions"] == 20
    assert (tmp_path / "pics" / "antmaze-medium-navigate-v0.png").is_file()
