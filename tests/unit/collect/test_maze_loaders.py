"""Loaders of the public maze datasets, on tiny files written here in their exact formats."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")
pytest.importorskip("minari")

from envs.maze import MazeGrid, PointWaypointController, register_maze_envs  # noqa: E402
from sb3_icvf.collect.maze_loaders import (  # noqa: E402
    D4RL_DATASETS,
    OGBENCH_DATASETS,
    load_d4rl_maze,
    load_maze_dataset,
    load_ogbench_maze,
    ogbench_grid,
    ogbench_task_goal,
)
from sb3_icvf.data import OfflineDataset, PassiveDataset  # noqa: E402
from sb3_icvf.data.io import write_minari_dataset  # noqa: E402


def _rollout(env_id: str, steps: int, episodes: int, seed: int, **make_kwargs) -> list[dict]:
    """Episodes of dict observations from the real env: a noisy waypoint controller for the point, random
    actions for the ant (both stay in free cells)."""
    register_maze_envs()
    env = gym.make(env_id, continuing_task=True, reset_target=True, **make_kwargs)
    grid = MazeGrid.from_env(env)
    controller = PointWaypointController(grid, seed=seed) if env_id.startswith("Point") else None
    out = []
    obs, _ = env.reset(seed=seed)
    for _ in range(episodes):
        keys = ("observation", "achieved_goal", "desired_goal")
        rows = {k: [obs[k]] for k in keys}
        actions, rewards, qpos = [], [], [env.unwrapped.data.qpos.copy()]
        for _ in range(steps):
            if controller is not None:
                flat = np.concatenate([obs["achieved_goal"], obs["observation"][2:]])
                action = controller(flat, env.unwrapped.goal)
            else:
                action = env.action_space.sample()
            obs, reward, _, _, _ = env.step(action)
            for k in keys:
                rows[k].append(obs[k])
            actions.append(action)
            rewards.append(reward)
            qpos.append(env.unwrapped.data.qpos.copy())
        trunc = np.zeros(steps, dtype=bool)
        trunc[-1] = True
        out.append(
            {
                "observations": {k: np.asarray(v) for k, v in rows.items()},
                "actions": np.asarray(actions, dtype=np.float32),
                "rewards": np.asarray(rewards),
                "terminations": np.zeros(steps, dtype=bool),
                "truncations": trunc,
                "qpos": np.asarray(qpos),
            }
        )
    env.close()
    return out


@pytest.fixture(scope="module")
def point_episodes():
    return _rollout("PointMaze_UMaze-v3", 150, 2, seed=0)


@pytest.fixture(scope="module")
def ant_episodes():
    return _rollout("AntMaze_UMaze-v4", 15, 2, seed=0)


def _write(dataset_id: str, episodes: list[dict], env_or_spaces) -> None:
    write_minari_dataset(
        dataset_id, [{k: v for k, v in ep.items() if k != "qpos"} for ep in episodes], env_or_spaces
    )


# ------------------------------------------------------------------------------------------ Minari


def test_d4rl_pointmaze_flattens_and_keeps_episodes(minari_root, point_episodes):
    _write("D4RL/pointmaze/umaze-v2", point_episodes, "PointMaze_UMaze-v3")
    data = load_d4rl_maze("D4RL/pointmaze/umaze-v2")
    assert isinstance(data, PassiveDataset) and data.obs_shape == (4,)
    expected = np.concatenate([ep["observations"]["observation"] for ep in point_episodes]).astype(np.float32)
    np.testing.assert_array_equal(data.observations, expected)
    assert data.num_episodes == 2 and data.episode_ends[150] and data.episode_ends[-1]
    meta = data.metadata
    assert meta["maze_dataset"]["maze"] == "UMaze" and meta["env_spec_id"] == "PointMaze_UMaze-v3"
    assert MazeGrid.from_dict(meta["maze_grid"]).free_fraction(data.observations[:, :2]) == 1.0
    # the same files through an explicit root
    again = load_d4rl_maze("d4rl/pointmaze/umaze-v2", root=minari_root)
    np.testing.assert_array_equal(again.observations, data.observations)


def test_d4rl_pointmaze_offline_rewards(minari_root, point_episodes):
    _write("D4RL/pointmaze/umaze-v2", point_episodes, "PointMaze_UMaze-v3")
    stored = load_d4rl_maze("D4RL/pointmaze/umaze-v2", kind="offline")
    sparse = load_d4rl_maze("D4RL/pointmaze/umaze-v2", kind="offline", reward="sparse")
    minus = load_d4rl_maze("D4RL/pointmaze/umaze-v2", kind="offline", reward="sparse_minus_one")
    assert isinstance(stored, OfflineDataset) and len(stored) == 300
    assert stored.rewards.sum() > 0, "the controller should reach some goals in 300 steps"
    np.testing.assert_array_equal(stored.rewards, sparse.rewards)  # the env's reward is the recomputed one
    np.testing.assert_array_equal(minus.rewards, sparse.rewards - 1)
    assert not stored.terminations.any() and stored.truncations.sum() == 2
    cut = load_d4rl_maze(
        "D4RL/pointmaze/umaze-v2", kind="offline", reward="sparse_minus_one", terminate_at_goal=True
    )
    assert len(cut) == 300 and cut.terminations.sum() == sparse.rewards.sum()
    assert cut.num_episodes == int((cut.terminations | cut.truncations).sum()) > 2
    a, b = cut.get(np.arange(len(cut))), stored.get(np.arange(len(stored)))
    for key in ("observations", "next_observations", "actions"):
        np.testing.assert_array_equal(a[key], b[key])  # the same transitions, only cut at the goals
    np.testing.assert_array_equal(a["rewards"], minus.rewards)
    assert np.all(cut.episode_ends[cut.transition_rows[cut.terminations] + 1])


def test_d4rl_antmaze_is_29d_qpos_qvel(minari_root, ant_episodes):
    _write("D4RL/antmaze/umaze-v1", ant_episodes, "AntMaze_UMaze-v4")
    data = load_d4rl_maze("D4RL/antmaze/umaze-v1", kind="offline")
    assert data.observation_space.shape == (29,) and data.action_space.shape == (8,)
    qpos = np.concatenate([ep["qpos"] for ep in ant_episodes])
    np.testing.assert_allclose(data.observations[:, :15], qpos, atol=1e-5)
    obs = ant_episodes[0]["observations"]
    np.testing.assert_allclose(
        data.observations[0], np.concatenate([obs["achieved_goal"][0], obs["observation"][0]]), atol=1e-6
    )


def test_d4rl_bad_inputs(minari_root, point_episodes, ant_episodes):
    with pytest.raises(
        ValueError,
        match="unknown Minari D4RL maze dataset 'D4RL/antmaze/giant-v1'; valid: .*D4RL/antmaze/medium-play-v1",
    ):
        load_d4rl_maze("D4RL/antmaze/giant-v1")
    with pytest.raises(FileNotFoundError, match="D4RL/pointmaze/medium-v2"):
        load_d4rl_maze("D4RL/pointmaze/medium-v2")
    with pytest.raises(FileNotFoundError, match="no Minari dataset"):
        load_d4rl_maze("D4RL/pointmaze/medium-v2", root=minari_root)
    # a dataset from another maze than its name says: the env spec names it
    _write("D4RL/pointmaze/medium-v2", point_episodes, "PointMaze_UMaze-v3")
    with pytest.raises(ValueError, match="its env 'PointMaze_UMaze-v3' is not the point in Medium"):
        load_d4rl_maze("D4RL/pointmaze/medium-v2")
    # ... and without an env spec, the positions do
    env = gym.make("PointMaze_UMaze-v3")
    _write("D4RL/pointmaze/large-v2", point_episodes, (env.observation_space, env.action_space))
    with pytest.raises(
        ValueError, match=r"only \d+\.\d% of its \(x, y\) positions lie in free cells of PointMaze_Large-v3"
    ):
        load_d4rl_maze("D4RL/pointmaze/large-v2")
    # the ant with its contact forces (AntMaze-v5's default) is not D4RL's layout
    _write("D4RL/antmaze/medium-play-v1", _rollout("AntMaze_Medium-v5", 3, 1, seed=0), "AntMaze_Medium-v5")
    with pytest.raises(ValueError, match=r"'observation' entry has shape \(105,\), expected \(27,\)"):
        load_d4rl_maze("D4RL/antmaze/medium-play-v1")
    # flat observations are not D4RL's dict layout
    flat = [{**ep, "observations": ep["observations"]["observation"]} for ep in point_episodes]
    box = gym.spaces.Box(-np.inf, np.inf, (4,), np.float64)
    _write("D4RL/pointmaze/open-v2", flat, (box, env.action_space))
    with pytest.raises(ValueError, match="expected dict observations with keys"):
        load_d4rl_maze("D4RL/pointmaze/open-v2")
    with pytest.raises(ValueError, match="unknown kind 'replay'; valid: passive, offline"):
        load_d4rl_maze("D4RL/pointmaze/umaze-v2", kind="replay")
    with pytest.raises(ValueError, match="unknown reward 'dense'"):
        load_d4rl_maze("D4RL/pointmaze/umaze-v2", kind="offline", reward="dense")
    with pytest.raises(ValueError, match="unknown maze dataset 'pointmaze'"):
        load_maze_dataset("pointmaze")
    assert "D4RL/pointmaze/large-dense-v2" in D4RL_DATASETS and len(D4RL_DATASETS) == 14


# ----------------------------------------------------------------------------------------- OGBench


def _ogbench_walk(
    maze: str, cells: list[tuple[int, int]], steps_per_leg: int, dim: int, seed: int = 0
) -> np.ndarray:
    """(T, dim) observations walking straight between cell centres of an OGBench maze, x, y first."""
    grid = ogbench_grid(maze)
    centres = grid.cell_to_xy(np.array(cells))
    t = np.linspace(0, 1, steps_per_leg, endpoint=False)[:, None]
    xy = np.vstack([a + t * (b - a) for a, b in zip(centres[:-1], centres[1:], strict=True)] + [centres[-1:]])
    rest = np.random.default_rng(seed).normal(size=(len(xy), dim - 2))
    return np.hstack([xy, rest]).astype(np.float32)


def _ogbench_file(
    path, trajectories: list[np.ndarray], action_dim: int, *, qpos_dim: int | None = None, **extra
) -> None:
    obs = np.concatenate(trajectories)
    terminals = np.zeros(len(obs), dtype=np.float32)
    terminals[np.cumsum([len(t) for t in trajectories]) - 1] = 1.0
    arrays = {
        "observations": obs,
        "actions": np.random.default_rng(1).uniform(-1, 1, size=(len(obs), action_dim)).astype(np.float32),
        "terminals": terminals,
        **extra,
    }
    if qpos_dim is not None:
        arrays["qpos"] = obs[:, :qpos_dim].astype(np.float64)
        arrays["qvel"] = obs[:, qpos_dim:].astype(np.float64)
    np.savez(path, **arrays)


@pytest.fixture
def antmaze_file(tmp_path):
    path = tmp_path / "antmaze-medium-navigate-v0.npz"
    trajs = [
        _ogbench_walk("medium", [(1, 1), (1, 2), (2, 2), (3, 2), (3, 3)], 10, 29),
        _ogbench_walk("medium", [(6, 6), (5, 6), (4, 6), (4, 5)], 10, 29, seed=1),
    ]
    _ogbench_file(path, trajs, 8, qpos_dim=15)
    return path, trajs


def test_ogbench_antmaze_passive(antmaze_file):
    path, trajs = antmaze_file
    data = load_ogbench_maze(path)
    np.testing.assert_array_equal(data.observations, np.concatenate(trajs))
    assert data.num_episodes == 2 and data.episode_ends[len(trajs[0]) - 1]
    assert len(data.transition_indices) == sum(len(t) - 1 for t in trajs)
    assert data.metadata["maze_frame"] == "ogbench" and data.metadata["maze_dataset"]["body"] == "ant"
    # the "-val" file of the same dataset, and the processed (next_observations) layout, read the same
    obs = np.concatenate(trajs)
    keep = np.ones(len(obs), dtype=bool)
    keep[np.cumsum([len(t) for t in trajs]) - 1] = False
    nxt_idx = np.flatnonzero(keep) + 1
    processed = path.with_name("antmaze-medium-navigate-v0-val.npz")
    term = np.zeros(keep.sum(), dtype=np.float32)
    term[len(trajs[0]) - 2] = term[-1] = 1.0
    np.savez(
        processed,
        observations=obs[keep],
        next_observations=obs[nxt_idx],
        actions=np.zeros((keep.sum(), 8), np.float32),
        terminals=term,
    )
    again = load_ogbench_maze(processed)
    np.testing.assert_array_equal(again.observations, data.observations)
    np.testing.assert_array_equal(again.episode_ends, data.episode_ends)


def test_ogbench_offline_rewards_from_a_task_goal(antmaze_file):
    path, trajs = antmaze_file
    goal = ogbench_task_goal("medium", 1)  # cell (6, 6): the start of the second walk
    np.testing.assert_allclose(goal, (20.0, 20.0))
    data = load_ogbench_maze(path, kind="offline", task=1, reward="sparse_minus_one", terminate_at_goal=False)
    n = sum(len(t) - 1 for t in trajs)
    assert isinstance(data, OfflineDataset) and len(data) == n and data.action_space.shape == (8,)
    nxt = data.get(np.arange(n))["next_observations"][:, :2]
    reached = np.linalg.norm(nxt - goal, axis=1) <= 0.5
    assert 0 < reached.sum() < n
    np.testing.assert_array_equal(data.rewards, reached.astype(np.float32) - 1)
    cut = load_ogbench_maze(path, kind="offline", goal_xy=goal, reward="sparse")
    assert cut.terminations.sum() == reached.sum() and np.all(
        cut.episode_ends[cut.transition_rows[cut.terminations] + 1]
    )


def test_ogbench_pointmaze_is_2d(tmp_path):
    path = tmp_path / "pointmaze-large-stitch-v0.npz"
    _ogbench_file(path, [_ogbench_walk("large", [(1, 1), (1, 2), (1, 3)], 8, 2)], 2, qpos_dim=2)
    data = load_ogbench_maze(path)
    assert data.obs_shape == (2,) and data.metadata["maze_dataset"]["maze"] == "large"


def test_ogbench_bad_inputs(tmp_path, antmaze_file):
    path, trajs = antmaze_file
    with pytest.raises(
        ValueError, match="unknown OGBench maze dataset 'data'; valid: pointmaze-medium-navigate-v0"
    ):
        load_ogbench_maze(tmp_path / "data.npz")
    with pytest.raises(FileNotFoundError, match="no such file"):
        load_ogbench_maze(tmp_path / "antmaze-large-navigate-v0.npz")
    # 27-d ant observations: x, y missing
    short = tmp_path / "antmaze-medium-stitch-v0.npz"
    _ogbench_file(short, [t[:, 2:] for t in trajs], 8)
    with pytest.raises(
        ValueError,
        match=r"must have 29 numbers per row .* got 27 \(27 numbers: the ant's observation without x, y",
    ):
        load_ogbench_maze(short)
    # the wrong maze: medium data read as the giant maze
    with pytest.raises(ValueError, match="positions lie in free cells of ogbench-giant"):
        load_ogbench_maze(path, name="antmaze-giant-navigate-v0")
    # gymnasium-robotics coordinates are another frame
    shifted = tmp_path / "antmaze-large-explore-v0.npz"
    _ogbench_file(shifted, [np.hstack([t[:, :2] * -1 - 2, t[:, 2:]]) for t in trajs], 8)
    with pytest.raises(ValueError, match="another maze or another coordinate frame"):
        load_ogbench_maze(shifted, name="antmaze-medium-explore-v0")
    bad_qpos = tmp_path / "antmaze-large-stitch-v0.npz"
    _ogbench_file(bad_qpos, trajs, 8, qpos_dim=15)
    arrays = dict(np.load(bad_qpos))
    arrays["qpos"] = arrays["qpos"] + 1
    np.savez(bad_qpos, **arrays)
    with pytest.raises(ValueError, match="do not start with 'qpos'"):
        load_ogbench_maze(bad_qpos, name="antmaze-medium-stitch-v0")
    missing = tmp_path / "antmaze-giant-stitch-v0.npz"
    np.savez(missing, observations=np.concatenate(trajs))
    with pytest.raises(KeyError, match=r"lacks \['actions', 'terminals'\]"):
        load_ogbench_maze(missing)
    open_end = tmp_path / "antmaze-giant-explore-v0.npz"
    _ogbench_file(open_end, trajs, 8)
    arrays = dict(np.load(open_end))
    arrays["terminals"][-1] = 0
    np.savez(open_end, **arrays)
    with pytest.raises(ValueError, match="does not end a trajectory"):
        load_ogbench_maze(open_end, name="antmaze-medium-explore-v0")
    with pytest.raises(ValueError, match="needs exactly one of goal_xy"):
        load_ogbench_maze(path, kind="offline")
    with pytest.raises(ValueError, match=r"goal_xy \(8\.0, 0\.0\) is in wall cell \(1, 3\)"):
        load_ogbench_maze(path, kind="offline", goal_xy=(8.0, 0.0))
    with pytest.raises(ValueError, match="task must be an int in 1..5"):
        load_ogbench_maze(path, kind="offline", task=6)
    with pytest.raises(ValueError, match="only make sense with kind='offline'"):
        load_ogbench_maze(path, task=1)
    assert (
        "antmaze-giant-explore-v0" in OGBENCH_DATASETS
        and "pointmaze-giant-explore-v0" not in OGBENCH_DATASETS
    )
