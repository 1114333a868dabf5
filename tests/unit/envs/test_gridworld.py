"""Tests for the rooms gridworld: layout, Gymnasium env, passive data and the exact ICVF forms."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers the gridworld ids)
from envs.gridworld import (
    FOUR_ROOMS,
    GridLayout,
    RoomsGridEnv,
    collect_passive,
    goal_values,
    hitting_icvf,
    one_hot,
    optimal_policy_matrices,
    successor_icvf,
)

GAMMA = 0.9
IDS = ["Gridworld-FourRooms-OneHot-v0", "Gridworld-FourRooms-RowCol-v0"]


@pytest.fixture(scope="module")
def layout() -> GridLayout:
    return GridLayout(FOUR_ROOMS)


@pytest.fixture(scope="module")
def policies(layout: GridLayout) -> np.ndarray:
    return optimal_policy_matrices(layout)


@pytest.fixture(scope="module")
def successor(layout: GridLayout) -> np.ndarray:
    return successor_icvf(layout, GAMMA)


@pytest.fixture(scope="module")
def hitting(layout: GridLayout) -> np.ndarray:
    return hitting_icvf(layout, GAMMA)


def _components(adjacent: np.ndarray, keep: np.ndarray) -> int:
    """Count connected components among the kept states of a symmetric adjacency matrix."""
    unseen = set(np.flatnonzero(keep).tolist())
    count = 0
    while unseen:
        count += 1
        stack = [unseen.pop()]
        while stack:
            for j in np.flatnonzero(adjacent[stack.pop()]).tolist():
                if j in unseen:
                    unseen.remove(j)
                    stack.append(j)
    return count


# ---------------------------------------------------------------- layout


def test_four_rooms_layout(layout: GridLayout) -> None:
    assert layout.n_states == 104
    assert (layout.height, layout.width) == (13, 13)
    assert layout.walls.shape == (13, 13) and layout.walls.dtype == bool
    assert layout.cells.shape == (104, 2)
    assert not layout.walls[layout.cells[:, 0], layout.cells[:, 1]].any()
    for i, (r, c) in enumerate(layout.cells):
        assert layout.index_of(int(r), int(c)) == i
    assert layout.transition_table.shape == (104, 4)
    # Distances: finite, symmetric, zero diagonal, one move changes the distance by at most one.
    d = layout.distances
    assert (d >= 0).all() and (d == d.T).all() and (np.diag(d) == 0).all()
    steps = d[np.arange(104)[:, None], layout.transition_table]
    assert ((steps == 0) | (steps == 1)).all()


def test_four_rooms_has_four_rooms_joined_by_doors(layout: GridLayout) -> None:
    walls = np.pad(layout.walls, 1, constant_values=True)
    r, c = layout.cells[:, 0] + 1, layout.cells[:, 1] + 1
    vertical = walls[r, c - 1] & walls[r, c + 1] & ~walls[r - 1, c] & ~walls[r + 1, c]
    horizontal = walls[r - 1, c] & walls[r + 1, c] & ~walls[r, c - 1] & ~walls[r, c + 1]
    doors = vertical | horizontal
    assert doors.sum() == 4
    adjacent = np.zeros((layout.n_states,) * 2, dtype=bool)
    adjacent[np.arange(layout.n_states)[:, None], layout.transition_table] = True
    assert _components(adjacent, ~doors) == 4
    assert _components(adjacent, np.ones(layout.n_states, dtype=bool)) == 1


def test_transitions_blocked_by_walls() -> None:
    small = GridLayout("####\n#..#\n####")
    assert small.n_states == 2
    # From the left cell: up/down/left are walls, right moves to cell 1.
    assert small.transition_table[0].tolist() == [0, 1, 0, 0]
    assert small.distances.tolist() == [[0, 1], [1, 0]]


def test_edge_cells_without_outer_wall() -> None:
    open_grid = GridLayout("..\n..")
    assert open_grid.n_states == 4
    assert open_grid.transition_table[0].tolist() == [0, 1, 2, 0]
    assert open_grid.distances[0, 3] == 2


@pytest.mark.parametrize(
    ("ascii_map", "message"),
    [
        ("", "empty"),
        ("###\n###", "no free cells"),
        ("#####\n#.#.#\n#####", "disconnected"),
        ("####\n#..\n####", "not rectangular"),
        ("####\n#.x#\n####", "unknown characters"),
    ],
)
def test_bad_maps(ascii_map: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        GridLayout(ascii_map)


def test_index_of_rejects_walls_and_outside(layout: GridLayout) -> None:
    with pytest.raises(ValueError, match="wall"):
        layout.index_of(0, 0)
    with pytest.raises(ValueError, match="outside"):
        layout.index_of(13, 1)


# ---------------------------------------------------------------- env


@pytest.mark.parametrize("env_id", IDS)
def test_check_env(env_id: str) -> None:
    env = gymnasium.make(env_id, render_mode="rgb_array")
    assert env.spec is not None and env.spec.max_episode_steps == 200
    check_env(env.unwrapped)
    env.close()


def test_env_spaces_rewards_and_render(layout: GridLayout) -> None:
    env = RoomsGridEnv(obs_type="onehot", goal=(1, 1), render_mode="rgb_array")
    obs, info = env.reset(seed=3, options={"start": (1, 3)})
    assert obs.dtype == np.float32 and obs.shape == (104,) and obs.sum() == 1.0
    assert info["state"] == layout.index_of(1, 3) and info["goal"] == layout.index_of(1, 1)
    _, reward, terminated, truncated, _ = env.step(3)
    assert (reward, terminated, truncated) == (-1.0, False, False)
    _, reward, terminated, _, _ = env.step(3)
    assert (reward, terminated) == (0.0, True)
    frame = env.render()
    assert frame is not None and frame.dtype == np.uint8 and frame.shape == (13 * 8, 13 * 8, 3)

    rowcol = RoomsGridEnv(obs_type="rowcol")
    obs, info = rowcol.reset(seed=0)
    assert rowcol.goal == layout.index_of(11, 11)
    assert info["state"] != rowcol.goal
    np.testing.assert_allclose(obs * 12, layout.cells[info["state"]], rtol=1e-6)


def test_env_truncates_at_200_steps() -> None:
    env = gymnasium.make(IDS[0])
    env.reset(seed=0, options={"start": (1, 1)})
    for t in range(200):
        _, _, terminated, truncated, _ = env.step(0)  # keep bumping into the top wall
        assert not terminated
        assert truncated == (t == 199)
    env.close()


def test_env_bad_arguments() -> None:
    with pytest.raises(ValueError, match="obs_type"):
        RoomsGridEnv(obs_type="pixels")
    with pytest.raises(ValueError, match="wall"):
        RoomsGridEnv(goal=(0, 0))
    with pytest.raises(ValueError, match="render_mode"):
        RoomsGridEnv(render_mode="human")
    env = RoomsGridEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="invalid action"):
        env.step(4)


# ---------------------------------------------------------------- passive data


def test_collect_passive(layout: GridLayout) -> None:
    states, ends = collect_passive(layout, 10_050, noise=0.3, episode_length=100, seed=1)
    assert states.shape == ends.shape == (10_050,)
    assert states.dtype == np.int64 and ends.dtype == bool
    assert states.min() >= 0 and states.max() < layout.n_states
    assert np.flatnonzero(ends).tolist() == [*range(99, 10_000, 100), 10_049]
    step = layout.distances[states[:-1], states[1:]]
    assert (step[~ends[:-1]] <= 1).all()
    assert len(np.unique(states)) == layout.n_states
    again, _ = collect_passive(layout, 10_050, noise=0.3, episode_length=100, seed=1)
    np.testing.assert_array_equal(states, again)


def test_collect_passive_noiseless_walks_shortest_paths(layout: GridLayout) -> None:
    states, ends = collect_passive(layout, 2_000, noise=0.0, episode_length=50, seed=0)
    step = layout.distances[states[:-1], states[1:]]
    assert (step[~ends[:-1]] == 1).all()  # never bumps into a wall or stays put


def test_collect_passive_random_walk_pursues_no_goal(layout: GridLayout) -> None:
    walk, ends = collect_passive(layout, 20_000, episode_length=100, seed=0, behaviour="random_walk")
    goals, _ = collect_passive(layout, 20_000, noise=0.0, episode_length=100, seed=0)
    stay = lambda s, e: float(np.mean(s[:-1][~e[:-1]] == s[1:][~e[:-1]]))  # noqa: E731
    assert stay(walk, ends) > 0.1 > stay(goals, ends)  # uniform actions bump into walls; goal-seekers never do
    step = layout.distances[walk[:-1], walk[1:]]
    assert (step[~ends[:-1]] <= 1).all()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_transitions": 10, "behaviour": "tour"}, "unknown behaviour 'tour'"),
        ({"n_transitions": 0}, "n_transitions"),
        ({"n_transitions": -5}, "n_transitions"),
        ({"n_transitions": 10, "noise": -0.1}, "noise"),
        ({"n_transitions": 10, "noise": 1.5}, "noise"),
        ({"n_transitions": 10, "episode_length": 0}, "episode_length"),
    ],
)
def test_collect_passive_bad_inputs(layout: GridLayout, kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        collect_passive(layout, **kwargs)


def test_one_hot() -> None:
    out = one_hot(np.array([0, 2, 1]), 3)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, np.eye(3, dtype=np.float32)[[0, 2, 1]])
    with pytest.raises(ValueError, match="state indices"):
        one_hot(np.array([3]), 3)


# ---------------------------------------------------------------- exact ICVFs


def test_policy_matrices(layout: GridLayout, policies: np.ndarray) -> None:
    n = layout.n_states
    assert policies.shape == (n, n, n)
    np.testing.assert_allclose(policies.sum(axis=2), 1.0)
    assert (policies >= 0).all()
    idx = np.arange(n)
    np.testing.assert_array_equal(policies[idx, idx], np.eye(n))
    # Off the goal, all probability mass moves one step closer to z.
    z, s, s_next = np.nonzero(policies)
    off_goal = s != z
    d = layout.distances
    assert (d[s_next[off_goal], z[off_goal]] == d[s[off_goal], z[off_goal]] - 1).all()


def test_successor_form(layout: GridLayout, policies: np.ndarray, successor: np.ndarray) -> None:
    n = layout.n_states
    np.testing.assert_allclose(successor, np.eye(n) + GAMMA * policies @ successor, atol=1e-10)
    np.testing.assert_allclose(successor.sum(axis=2), 1.0 / (1.0 - GAMMA))
    assert (successor >= -1e-12).all()


def test_hitting_form(
    layout: GridLayout, policies: np.ndarray, successor: np.ndarray, hitting: np.ndarray
) -> None:
    n = layout.n_states
    idx = np.arange(n)
    assert hitting.shape == (n, n, n)
    np.testing.assert_allclose(hitting[:, idx, idx], 0.0, atol=1e-12)
    # Bellman equation: H = -1 + gamma * E[H(s')] except H = 0 where s == s+.
    backup = -1.0 + GAMMA * policies @ hitting
    backup[:, idx, idx] = 0.0
    np.testing.assert_allclose(hitting, backup, atol=1e-10)
    # First-passage identity with the successor form, and the fast path.
    ratio = successor / np.diagonal(successor, axis1=1, axis2=2)[:, None, :]
    np.testing.assert_allclose(hitting, -(1.0 - ratio) / (1.0 - GAMMA), atol=1e-10)
    np.testing.assert_allclose(hitting_icvf(layout, GAMMA, method="successor"), hitting, atol=1e-10)
    # Under P_z the agent is absorbed at z, so from z no other cell is ever reached.
    never = hitting[idx, idx, :].copy()
    never[idx, idx] = -1.0 / (1.0 - GAMMA)
    np.testing.assert_allclose(never, -1.0 / (1.0 - GAMMA), atol=1e-10)
    assert (hitting <= 1e-12).all() and (hitting >= -1.0 / (1.0 - GAMMA) - 1e-10).all()


def test_goal_values(layout: GridLayout, hitting: np.ndarray) -> None:
    idx = np.arange(layout.n_states)
    values = goal_values(layout, GAMMA)
    assert values.shape == (layout.n_states, layout.n_states)
    np.testing.assert_allclose(values, hitting[idx, :, idx], atol=1e-10)
    np.testing.assert_allclose(goal_values(layout, GAMMA, goals=np.array([5, 7])), values[[5, 7]])


def test_exact_bad_inputs(layout: GridLayout) -> None:
    for fn in (successor_icvf, hitting_icvf, goal_values):
        with pytest.raises(ValueError, match="gamma"):
            fn(layout, 1.0)
        with pytest.raises(ValueError, match="gamma"):
            fn(layout, -0.1)
    with pytest.raises(ValueError, match="method"):
        hitting_icvf(layout, GAMMA, method="magic")
