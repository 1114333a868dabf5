"""envs.maze: the flat observation wrapper, the grid (BFS, planner, geodesics, V*) and their errors."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from envs.maze import (  # noqa: E402
    CELL_SIZES,
    MAZES,
    MazeGrid,
    PointWaypointController,
    WaypointPlanner,
    flatten_maze_observation,
    make_maze_env,
    maze_env_id,
    maze_grid,
    pd_action,
)

# a hand-checked map: a loop-free corridor and one isolated free cell at (3, 3)
HAND_MAP = [
    [1, 1, 1, 1, 1, 1],
    [1, 0, 0, 0, 0, 1],
    [1, 0, 1, 1, 0, 1],
    [1, 0, 1, 0, 1, 1],
    [1, 1, 1, 1, 1, 1],
]


@pytest.fixture(scope="module")
def point_env():
    env = make_maze_env("point", "UMaze")
    yield env
    env.close()


@pytest.fixture(scope="module")
def ant_env():
    env = make_maze_env("ant", "UMaze")
    yield env
    env.close()


# ----------------------------------------------------------------------------------------- wrapper


@pytest.mark.parametrize("body, dim", [("point", 4), ("ant", 29)])
def test_flat_layout_is_qpos_then_qvel_with_xy_first(body, dim, point_env, ant_env):
    env = point_env if body == "point" else ant_env
    assert env.observation_space.shape == (dim,) and env.observation_space.dtype == np.float32
    obs, info = env.reset(seed=3)
    for _ in range(3):
        obs, _, _, _, info = env.step(env.action_space.sample())
        data = env.unwrapped.data
        np.testing.assert_allclose(obs, np.concatenate([data.qpos, data.qvel]), rtol=0, atol=1e-5)
        np.testing.assert_allclose(obs[:2], data.qpos[:2], atol=1e-5)
        np.testing.assert_array_equal(info["goal"], env.unwrapped.goal)
    np.testing.assert_array_equal(env.get_wrapper_attr("goal"), env.unwrapped.goal)


@pytest.mark.parametrize("body", ["point", "ant"])
def test_check_env(body, point_env, ant_env):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # wrapped-env and infinite-bounds notices
        check_env(point_env if body == "point" else ant_env, skip_render_check=True)


def test_sparse_rewards_and_r_minus_one():
    for reward, at_goal, away in (("sparse", 1.0, 0.0), ("sparse_minus_one", 0.0, -1.0)):
        env = make_maze_env("point", "umaze", reward=reward)
        obs, _ = env.reset(seed=0)
        _, r_away, term_away, _, _ = env.step(np.zeros(2, dtype=np.float32))
        base = env.unwrapped
        base.goal = base.data.qpos[:2].copy()  # put the goal where the point is
        _, r_goal, term_goal, _, info = env.step(np.zeros(2, dtype=np.float32))
        assert (r_away, r_goal) == (away, at_goal)
        assert not term_away and term_goal and info["success"]
        env.close()


def test_env_ids_and_names():
    assert maze_env_id("point", "umaze") == "PointMaze_UMaze-v3"
    assert maze_env_id("Ant", "LARGE") == "AntMaze_Large-v5"
    assert set(MAZES) >= {"UMaze", "Medium", "Large"}
    with pytest.raises(ValueError, match="unknown maze 'huge'; valid: UMaze, Open, Medium, Large"):
        make_maze_env("point", "huge")
    with pytest.raises(ValueError, match="unknown body 'humanoid'; valid: point, ant"):
        make_maze_env("humanoid", "UMaze")
    with pytest.raises(ValueError, match="unknown reward 'shaped'; valid: sparse, sparse_minus_one, dense"):
        make_maze_env("point", "UMaze", reward="shaped")


def test_reward_type_keyword_is_refused():
    with pytest.raises(ValueError, match="pass reward= .* not reward_type='dense'"):
        make_maze_env("point", "UMaze", reward_type="dense")


def test_ant_contact_forces_are_refused():
    with pytest.raises(ValueError, match="include_cfrc_ext_in_observation=False"):
        make_maze_env("ant", "UMaze", include_cfrc_ext_in_observation=True)


def test_flatten_batch_and_errors():
    batch = {
        "observation": np.ones((5, 27)),
        "achieved_goal": np.zeros((5, 2)),
        "desired_goal": np.zeros((5, 2)),
    }
    flat = flatten_maze_observation(batch, "ant")
    assert flat.shape == (5, 29) and flat.dtype == np.float32 and np.all(flat[:, :2] == 0)
    with pytest.raises(ValueError, match="'observation' entry must have 4 numbers"):
        flatten_maze_observation(batch, "point")
    with pytest.raises(KeyError, match="lacks \\['achieved_goal'\\]"):
        flatten_maze_observation({"observation": np.ones(27)}, "ant")


# -------------------------------------------------------------------------------------------- grid


def test_grid_matches_env_frame(point_env, ant_env):
    for body, env in (("point", point_env), ("ant", ant_env)):
        grid = MazeGrid.from_env(env)
        named = maze_grid("UMaze", body)
        assert grid.cell_size == CELL_SIZES[body] == env.unwrapped.maze.maze_size_scaling
        np.testing.assert_array_equal(grid.walls, named.walls)
        np.testing.assert_allclose(grid.cell00_xy, named.cell00_xy)
        maze = env.unwrapped.maze
        for cell in grid.free_cells:
            np.testing.assert_allclose(grid.cell_to_xy(cell), maze.cell_rowcol_to_xy(cell))
        pts = np.random.default_rng(0).uniform(-2.4, 2.4, size=(50, 2)) * grid.cell_size
        np.testing.assert_array_equal(grid.xy_to_cell(pts), [maze.cell_xy_to_rowcol(p) for p in pts])


def test_bfs_on_a_hand_checked_map():
    grid = MazeGrid(HAND_MAP, 1.0)
    expected = np.array(
        [
            [-1, -1, -1, -1, -1, -1],
            [-1, 0, 1, 2, 3, -1],
            [-1, 1, -1, -1, 4, -1],
            [-1, 2, -1, -1, -1, -1],
            [-1, -1, -1, -1, -1, -1],
        ]
    )
    np.testing.assert_array_equal(grid.distances_from((1, 1)), expected)
    assert grid.distances_from((1, 1)) is grid.distances_from((1, 1))  # cached
    assert grid.shortest_path((3, 1), (2, 4)) == [(3, 1), (2, 1), (1, 1), (1, 2), (1, 3), (1, 4), (2, 4)]
    assert grid.shortest_path((1, 2), (1, 2)) == [(1, 2)]
    assert grid.next_cell((1, 4), (3, 1)) == (1, 3)
    with pytest.raises(ValueError, match="cannot be reached"):
        grid.shortest_path((3, 3), (1, 1))
    assert grid.distances_from((3, 3))[1, 1] == -1
    goal = grid.cell_to_xy((2, 4)) + 0.1
    wps = grid.waypoints(grid.cell_to_xy((1, 1)), goal)
    np.testing.assert_allclose(
        wps, [grid.cell_to_xy((1, 2)), grid.cell_to_xy((1, 3)), grid.cell_to_xy((1, 4)), goal]
    )
    here = grid.cell_to_xy((1, 2))
    np.testing.assert_allclose(grid.waypoints(here - 0.2, here + 0.2), [here + 0.2])


def test_geodesic_and_optimal_value_hand_checked():
    grid = maze_grid("UMaze", "point")
    goal = grid.cell_to_xy((1, 1))
    # straight along the top corridor: 2 cells
    assert grid.geodesic_distance(grid.cell_to_xy((1, 3)), goal) == pytest.approx(2.0)
    # around the U: 4 straight half/whole cells + two 90-degree turns of sqrt(2)/2 each
    assert grid.geodesic_distance(grid.cell_to_xy((3, 1)), goal) == pytest.approx(4 + math.sqrt(2))
    # same cell: the straight line
    assert grid.geodesic_distance(goal + 0.3, goal) == pytest.approx(0.3 * math.sqrt(2))
    speed, gamma = 0.04, 0.99
    v = grid.optimal_value(grid.cell_to_xy((1, 3)), goal, speed=speed, gamma=gamma)
    assert v == pytest.approx(-(1 - gamma ** (2.0 / speed)) / (1 - gamma))
    assert grid.optimal_value(goal, goal, speed=speed, gamma=gamma) == 0.0
    assert grid.optimal_value(grid.cell_to_xy((1, 3)), goal, speed=0.5, gamma=1.0) == pytest.approx(-4.0)
    assert grid.optimal_value(
        grid.cell_to_xy((1, 3)), goal, speed=0.5, gamma=1.0, radius=0.5
    ) == pytest.approx(-3.0)


def test_optimal_value_is_monotone_along_a_path():
    grid = maze_grid("Large", "ant")
    start, goal = grid.cell_to_xy((7, 1)), grid.cell_to_xy((1, 10)) + 0.3
    polyline = np.vstack([start, grid.waypoints(start, goal)])
    t = np.linspace(0, 1, 25, endpoint=False)[:, None]
    pts = np.vstack(
        [a + t * (b - a) for a, b in zip(polyline[:-1], polyline[1:], strict=True)] + [goal[None]]
    )
    values = grid.optimal_value(pts, goal, speed=0.5, gamma=0.99)
    assert values[-1] == 0.0 and np.all(values[:-1] < 0)
    assert np.all(np.diff(values) > 0), "V* must increase towards the goal along the planned path"
    dist = grid.geodesic_distance(pts, goal)
    assert np.all(np.diff(dist) < 0)
    # the planned path is no shorter than the geodesic, and not much longer
    path_len = np.sum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))
    assert dist[0] <= path_len + 1e-9 and path_len < 1.2 * dist[0]


def test_grid_bad_inputs():
    grid = maze_grid("UMaze", "point")
    wall_xy = grid.cell_to_xy((2, 1))
    with pytest.raises(ValueError, match=r"goal_xy .* is in wall cell \(2, 1\)"):
        grid.waypoints(grid.cell_to_xy((1, 1)), wall_xy)
    with pytest.raises(ValueError, match=r"goal_xy .* in wall cell \(2, 1\)"):
        WaypointPlanner(grid, wall_xy)
    with pytest.raises(ValueError, match=r"goal cell \(2, 1\) is inside a wall; free cells: \[\(1, 1\)"):
        grid.distances_from((2, 1))
    with pytest.raises(ValueError, match="outside the 5x5 maze map"):
        grid.shortest_path((1, 1), (7, 7))
    with pytest.raises(ValueError, match="outside the map"):
        grid.optimal_value(grid.cell_to_xy((1, 1)), (40.0, 0.0), speed=1.0, gamma=0.9)
    with pytest.raises(ValueError, match="must be finite"):
        grid.geodesic_distance([np.nan, 0.0], grid.cell_to_xy((1, 1)))
    with pytest.raises(ValueError, match=r"xy\[1\] .* is not in a free cell"):
        grid.geodesic_distance([grid.cell_to_xy((1, 1)), wall_xy], grid.cell_to_xy((1, 1)))
    with pytest.raises(ValueError, match="shape \\(2,\\) or \\(n, 2\\)"):
        grid.xy_to_cell(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="speed must be > 0"):
        grid.optimal_value(grid.cell_to_xy((1, 1)), grid.cell_to_xy((1, 2)), speed=0.0, gamma=0.9)
    with pytest.raises(ValueError, match="gamma must be in \\(0, 1\\]"):
        grid.optimal_value(grid.cell_to_xy((1, 1)), grid.cell_to_xy((1, 2)), speed=1.0, gamma=1.5)
    with pytest.raises(ValueError, match="radius must be in"):
        WaypointPlanner(grid, grid.cell_to_xy((1, 1)), radius=0.7)
    with pytest.raises(ValueError, match="rectangular"):
        MazeGrid([[1, 1], [1]], 1.0)
    with pytest.raises(ValueError, match="unknown entries \\['x'\\]"):
        MazeGrid([[1, "x"], [1, 0]], 1.0)
    with pytest.raises(ValueError, match="no free cell"):
        MazeGrid([[1, 1]], 1.0)
    with pytest.raises(ValueError, match="cell_size must be a positive"):
        MazeGrid(HAND_MAP, -1.0)
    with pytest.raises(KeyError, match="lacks \\['cell_size'"):
        MazeGrid.from_dict({"maze_map": HAND_MAP})
    with pytest.raises(ValueError, match="point observations must be"):
        pd_action(np.zeros(3), np.zeros(2))


def test_grid_round_trips_through_a_dict():
    grid = MazeGrid(HAND_MAP, 4.0, cell00_xy=(-4, -4), row_sign=1, name="hand")
    back = MazeGrid.from_dict(grid.to_dict())
    np.testing.assert_array_equal(back.walls, grid.walls)
    assert (back.cell_size, back.row_sign, back.name) == (4.0, 1, "hand")
    np.testing.assert_allclose(back.cell_to_xy((2, 3)), (8.0, 4.0))
    np.testing.assert_array_equal(back.xy_to_cell((8.9, 5.9)), (2, 3))


# ----------------------------------------------------------------------------------------- planner


@pytest.mark.parametrize("noise_std, limit", [(0.0, 400), (0.5, 1000)])
def test_planner_reaches_the_far_end_of_the_umaze(noise_std, limit):
    env = make_maze_env("point", "UMaze", continuing_task=False, max_episode_steps=limit)
    grid = MazeGrid.from_env(env)
    controller = PointWaypointController(grid, noise_std=noise_std, seed=1)
    obs, info = env.reset(seed=2, options={"reset_cell": np.array([3, 1]), "goal_cell": np.array([1, 1])})
    assert grid.geodesic_distance(obs[:2], info["goal"]) > 3.5  # the far end of the U
    reached_at = None
    for t in range(limit):
        obs, _, terminated, truncated, _ = env.step(controller(obs, env.unwrapped.goal))
        if terminated:
            reached_at = t
        if terminated or truncated:
            break
    env.close()
    assert reached_at is not None, f"the point did not reach the goal in {limit} steps (noise {noise_std})"


def test_planner_advances_within_radius_and_replans_when_pushed_off():
    grid = maze_grid("UMaze", "point")
    goal = grid.cell_to_xy((3, 1)) + np.array([0.2, -0.1])
    planner = WaypointPlanner(grid, goal)
    centre = grid.cell_to_xy
    np.testing.assert_allclose(planner.next_waypoint(centre((1, 1)) + 0.3), centre((1, 2)))
    np.testing.assert_allclose(
        planner.next_waypoint(centre((1, 2)) + 0.2), centre((1, 2))
    )  # not yet within 0.1
    np.testing.assert_allclose(planner.next_waypoint(centre((1, 2)) + 0.05), centre((1, 3)))  # advances
    assert planner.replans == 0
    np.testing.assert_allclose(planner.next_waypoint(centre((3, 3))), centre((3, 2)))  # pushed off: re-plans
    assert planner.replans == 1
    np.testing.assert_allclose(planner.next_waypoint(centre((3, 2)) + 0.02), goal)  # next to the goal's cell
    np.testing.assert_allclose(planner.next_waypoint(goal + 0.1), goal)
    with pytest.raises(ValueError, match=r"position .* is in wall cell \(2, 2\)"):
        planner.next_waypoint(centre((2, 2)))
    planner.set_goal(centre((1, 3)))
    np.testing.assert_allclose(planner.next_waypoint(centre((3, 3))), centre((2, 3)))
