"""Loaders for the public maze datasets, into :class:`PassiveDataset` / :class:`OfflineDataset`.

**Minari (D4RL).** ``D4RL/pointmaze/{umaze,open,medium,large}[-dense]-v2`` (from ``PointMaze_*-v3``) and
``D4RL/antmaze/{umaze,umaze-diverse,medium-play,medium-diverse,large-play,large-diverse}-v1`` (from
``AntMaze_*-v4``), read from a local Minari root (``root`` or ``MINARI_DATASETS_PATH``; nothing is ever
downloaded). Their observations are dicts (``observation``, ``achieved_goal``, ``desired_goal``), flattened
exactly like :class:`envs.maze.FlattenMazeObservation`: 4-d ``(x, y, vx, vy)`` for the point, 29-d
``achieved_goal`` + 27-d ``observation`` (``qpos`` 15 then ``qvel`` 14) for the ant. Each episode's T + 1
observations and T steps are kept as stored; coordinates are gymnasium-robotics' (map centred on 0).

**OGBench.** ``{point,ant}maze-{medium,large,giant}-{navigate,stitch}-v0`` (and ``antmaze-*-explore-v0``)
``.npz`` files (train or ``-val``): ``observations``, ``actions``, ``terminals`` and optionally ``qpos``,
``qvel``, one row per observation: a trajectory of T steps has T + 1 rows and ``terminals`` is 1 on its last
row (it marks the end of the trajectory, not reaching a goal; that row's action is unused). A file already
processed into transitions (with ``next_observations``, ``terminals`` on each trajectory's last transition)
is read too. OGBench's mazes are its own: a 4-unit cell for both bodies, cell (row, col) centred at
``(4 col - 4, 4 row - 4)`` (rows go *up* in y: the mirror image of gymnasium-robotics' layout), its own ant
model and a kinematic point whose observation is its position only (2-d). The data keep OGBench's frame and
dimensions; :func:`ogbench_grid` is the matching :class:`~envs.maze.MazeGrid` (BFS, V*).

Checks: a name must be known (the error lists the valid ones); the observation layout must be the body's
(e.g. 27-d ant observations without x, y are refused); at least 99% of the (x, y) positions must lie in free
cells of the named maze (data of another maze, or another frame, fail); a Minari dataset's env must be the
named maze. Every loaded dataset's ``metadata`` holds ``maze_dataset`` (name, source, body, maze, env) and
``maze_grid`` (:meth:`MazeGrid.to_dict`), which ``scripts/render_maze_data.py`` draws.

Offline datasets need rewards. ``reward="stored"`` keeps a Minari file's; ``"sparse"`` (1 when the next
position is within the goal radius, else 0) or ``"sparse_minus_one"`` (IQL's ``r - 1``) recompute them from
positions and goals: Minari's per-step ``desired_goal`` (radius 0.45), or for OGBench (which stores none)
``goal_xy`` / an OGBench evaluation ``task`` 1-5 (radius 0.5 ant, 1.0 point, OGBench's). With
``terminate_at_goal`` reaching the goal terminates the transition (and the episode is cut there).
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_icvf.data import io
from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.data.passive import PassiveDataset

KINDS = ("passive", "offline")
REWARDS = ("stored", "sparse", "sparse_minus_one")
#: Minimum fraction of positions in free cells for data to count as belonging to a maze.
MIN_FREE_FRACTION = 0.99
#: Goal radius of gymnasium-robotics (Minari D4RL data) and of OGBench, per body.
GOAL_RADII = {"minari": {"point": 0.45, "ant": 0.45}, "ogbench": {"point": 1.0, "ant": 0.5}}


@dataclass(frozen=True)
class MazeDatasetInfo:
    """What a public maze dataset is: its name, where it comes from, body, maze and generating env."""

    name: str
    source: str  # "minari" or "ogbench"
    body: str  # "point" or "ant"
    maze: str  # gymnasium-robotics name (UMaze, Open, Medium, Large) or OGBench's (medium, large, giant)
    env_id: str


def _d4rl_table() -> dict[str, MazeDatasetInfo]:
    """The Minari D4RL maze datasets (name -> info)."""
    table: dict[str, MazeDatasetInfo] = {}
    for maze, key in (("UMaze", "umaze"), ("Open", "open"), ("Medium", "medium"), ("Large", "large")):
        for dense in ("", "-dense"):
            name = f"D4RL/pointmaze/{key}{dense}-v2"
            env = f"PointMaze_{maze}{'Dense' if dense else ''}-v3"
            table[name] = MazeDatasetInfo(name, "minari", "point", maze, env)
    for key, maze, env in (
        ("umaze", "UMaze", "AntMaze_UMaze-v4"),
        ("umaze-diverse", "UMaze", "AntMaze_UMaze-v4"),
        ("medium-play", "Medium", "AntMaze_Medium-v4"),
        ("medium-diverse", "Medium", "AntMaze_Medium_Diverse_GR-v4"),
        ("large-play", "Large", "AntMaze_Large-v4"),
        ("large-diverse", "Large", "AntMaze_Large_Diverse_GR-v4"),
    ):
        name = f"D4RL/antmaze/{key}-v1"
        table[name] = MazeDatasetInfo(name, "minari", "ant", maze, env)
    return table


OGBENCH_MAZES = ("medium", "large", "giant")
#: OGBench's giant maze (its medium and large maps are gymnasium-robotics' Medium and Large).
OGBENCH_GIANT_MAP = [
    [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1],
    [1, 0, 1, 0, 0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 1],
    [1, 0, 1, 0, 1, 1, 0, 1, 0, 1, 0, 0, 1, 1, 0, 1],
    [1, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1],
    [1, 0, 1, 1, 1, 0, 1, 1, 1, 1, 1, 1, 0, 1, 0, 1],
    [1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 1],
    [1, 1, 1, 0, 1, 0, 1, 0, 0, 1, 0, 1, 0, 1, 1, 1],
    [1, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1],
    [1, 0, 1, 0, 1, 0, 1, 1, 1, 1, 1, 1, 0, 1, 0, 1],
    [1, 0, 1, 1, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1],
    [1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 1],
    [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1],
]
#: OGBench's five evaluation goals per maze, as (row, col) cells (its ``set_tasks``).
OGBENCH_TASK_GOALS: dict[str, list[tuple[int, int]]] = {
    "medium": [(6, 6), (1, 6), (4, 2), (6, 1), (1, 1)],
    "large": [(7, 10), (7, 1), (1, 10), (5, 4), (5, 4)],
    "giant": [(10, 14), (10, 1), (1, 1), (5, 12), (3, 8)],
}
#: Observation length of OGBench's bodies: the ant's qpos (15) + qvel (14); the point's position.
OGBENCH_OBS_DIMS = {"point": 2, "ant": 29}
_OGBENCH_QPOS_DIMS = {"point": 2, "ant": 15}


def _ogbench_table() -> dict[str, MazeDatasetInfo]:
    """The OGBench maze datasets (name -> info)."""
    table: dict[str, MazeDatasetInfo] = {}
    for body, prefix, kinds in (
        ("point", "pointmaze", ("navigate", "stitch")),
        ("ant", "antmaze", ("navigate", "stitch", "explore")),
    ):
        for maze in OGBENCH_MAZES:
            for kind in kinds:
                name = f"{prefix}-{maze}-{kind}-v0"
                table[name] = MazeDatasetInfo(name, "ogbench", body, maze, f"{prefix}-{maze}-v0")
    return table


D4RL_DATASETS: dict[str, MazeDatasetInfo] = _d4rl_table()
OGBENCH_DATASETS: dict[str, MazeDatasetInfo] = _ogbench_table()


def _choose(value: str, valid: Sequence[str], what: str) -> str:
    """``value`` if it is one of ``valid`` (case-insensitive), else a ValueError listing them."""
    for name in valid:
        if str(value).lower() == name.lower():
            return name
    raise ValueError(f"unknown {what} {value!r}; valid: {', '.join(valid)}")


def d4rl_dataset_info(name: str) -> MazeDatasetInfo:
    """The info of a Minari D4RL maze dataset; ValueError listing the valid names otherwise."""
    return D4RL_DATASETS[_choose(name, list(D4RL_DATASETS), "Minari D4RL maze dataset")]


def ogbench_dataset_info(name: str) -> MazeDatasetInfo:
    """The info of an OGBench maze dataset name (a file name: ``.npz`` and ``-val`` are dropped)."""
    stem = Path(str(name)).name
    stem = stem[: -len(".npz")] if stem.endswith(".npz") else stem
    stem = stem[: -len("-val")] if stem.endswith("-val") else stem
    return OGBENCH_DATASETS[_choose(stem, list(OGBENCH_DATASETS), "OGBench maze dataset")]


def ogbench_grid(maze: str) -> Any:
    """The :class:`~envs.maze.MazeGrid` of an OGBench maze, in OGBench's frame (4-unit cells, rows up)."""
    from envs.maze import MazeGrid, maze_map

    maze = _choose(maze, OGBENCH_MAZES, "OGBench maze")
    layout = OGBENCH_GIANT_MAP if maze == "giant" else maze_map(maze.capitalize())
    return MazeGrid(layout, 4.0, cell00_xy=(-4.0, -4.0), row_sign=1, name=f"ogbench-{maze}")


def ogbench_task_goal(maze: str, task: int) -> np.ndarray:
    """The (x, y) of OGBench evaluation task ``task`` (1-5) of ``maze`` (the centre of its goal cell)."""
    maze = _choose(maze, OGBENCH_MAZES, "OGBench maze")
    goals = OGBENCH_TASK_GOALS[maze]
    if isinstance(task, bool) or not isinstance(task, int | np.integer) or not 1 <= task <= len(goals):
        raise ValueError(f"task must be an int in 1..{len(goals)}, got {task!r}")
    return ogbench_grid(maze).cell_to_xy(np.array(goals[task - 1]))


# ---------------------------------------------------------------------------------------------- checks


def check_positions(xy: np.ndarray, grid: Any, what: str, *, min_free: float = MIN_FREE_FRACTION) -> float:
    """Raise ValueError when fewer than ``min_free`` of the (x, y) positions lie in free cells of ``grid``."""
    frac = grid.free_fraction(xy)
    if frac < min_free:
        lo, hi = np.min(xy, axis=0), np.max(xy, axis=0)
        raise ValueError(
            f"{what}: only {100 * frac:.1f}% of its (x, y) positions lie in free cells of {grid.name} "
            f"(need {100 * min_free:.0f}%); positions span x {lo[0]:.2f}..{hi[0]:.2f}, y {lo[1]:.2f}..{hi[1]:.2f}: "
            "data of another maze or another coordinate frame"
        )
    return frac


_SPEC_RE = re.compile(r"^(Point|Ant)Maze_(UMaze|Open|Medium|Large)")


def _check_env_spec(spec_id: str | None, info: MazeDatasetInfo) -> None:
    """ValueError when a Minari dataset's env spec names another body or maze than ``info``."""
    if spec_id is None:
        return
    match = _SPEC_RE.match(spec_id)
    if match is None:
        raise ValueError(
            f"{info.name}: its env {spec_id!r} is not a gymnasium-robotics maze (expected {info.env_id})"
        )
    body = "point" if match.group(1) == "Point" else "ant"
    if body != info.body or match.group(2) != info.maze:
        raise ValueError(
            f"{info.name}: its env {spec_id!r} is not the {info.body} in {info.maze} (expected {info.env_id})"
        )


def _success(next_xy: np.ndarray, goal_xy: np.ndarray, radius: float) -> np.ndarray:
    """Whether each next position is within ``radius`` of its goal (goal (2,) or per row)."""
    return np.linalg.norm(next_xy - goal_xy, axis=-1) <= radius


def _metadata(info: MazeDatasetInfo, grid: Any, extra: dict[str, Any]) -> dict[str, Any]:
    """The metadata of a loaded maze dataset."""
    frame = "ogbench" if info.source == "ogbench" else "gymnasium-robotics"
    return {**extra, "maze_dataset": asdict(info), "maze_grid": grid.to_dict(), "maze_frame": frame}


def _build(
    rows: np.ndarray,
    ends: np.ndarray,
    *,
    kind: str,
    metadata: dict[str, Any],
    actions: np.ndarray | None = None,
    rewards: np.ndarray | None = None,
    terminations: np.ndarray | None = None,
    truncations: np.ndarray | None = None,
    action_space: spaces.Box | None = None,
) -> PassiveDataset | OfflineDataset:
    """The passive or offline dataset of observation rows (T + 1 per episode) and per-transition arrays."""
    if kind == "passive":
        return PassiveDataset(rows, ends, metadata=metadata)
    assert actions is not None and rewards is not None and terminations is not None
    frames = PassiveDataset(rows, ends, metadata=metadata)
    trans = frames.transition_indices
    truncs = np.zeros(len(trans), dtype=bool) if truncations is None else truncations
    ends_inside = terminations & ~frames.episode_ends[trans + 1]
    if not ends_inside.any():
        return OfflineDataset(frames, actions, rewards, terminations, truncs, action_space=action_space)
    # goal-reaching terminations inside episodes: cut the episodes there (the flat layout does it)
    return OfflineDataset.from_arrays(
        rows[trans],
        actions,
        rewards,
        terminations,
        truncs | frames.episode_ends[trans + 1],
        next_observations=rows[trans + 1],
        action_space=action_space,
        metadata=metadata,
    )


def _rewards(success: np.ndarray, reward: str, stored: np.ndarray | None, name: str) -> np.ndarray:
    """Per-transition rewards under convention ``reward``."""
    if reward == "stored":
        if stored is None:
            raise ValueError(
                f"{name} stores no rewards: pass reward='sparse' or 'sparse_minus_one' (and a goal)"
            )
        return stored.astype(np.float32)
    return success.astype(np.float32) - (1.0 if reward == "sparse_minus_one" else 0.0)


# ---------------------------------------------------------------------------------------------- Minari


def _open_minari_dataset(name: str, root: str | os.PathLike | None) -> Any:
    """Open the local Minari dataset ``name`` under ``root`` (or MINARI_DATASETS_PATH); never downloads."""
    if root is None:
        return io.open_minari(name)
    path = Path(root) / name
    if not path.is_dir():
        raise FileNotFoundError(f"no Minari dataset {name!r} under {Path(root)} (expected the folder {path})")
    return io.open_minari(path)


def load_d4rl_maze(
    name: str,
    *,
    root: str | os.PathLike | None = None,
    kind: str = "passive",
    reward: str = "stored",
    terminate_at_goal: bool = False,
) -> PassiveDataset | OfflineDataset:
    """Load a Minari D4RL PointMaze / AntMaze dataset (see the module docstring) from a local Minari root.

    ``kind="passive"`` keeps observations and episode ends; ``"offline"`` adds actions, rewards (``reward``)
    and the stored terminations / truncations (plus goal terminations with ``terminate_at_goal``).
    """
    info = d4rl_dataset_info(name)
    kind = _choose(kind, KINDS, "kind")
    reward = _choose(reward, REWARDS, "reward")
    dataset = _open_minari_dataset(info.name, root)
    space = dataset.observation_space
    from envs.maze import RAW_OBS_DIMS, flatten_maze_observation, maze_grid

    keys = ("observation", "achieved_goal", "desired_goal")
    if not isinstance(space, spaces.Dict) or any(k not in space.spaces for k in keys):
        raise ValueError(f"{info.name}: expected dict observations with keys {list(keys)}, got {space}")
    raw_dim = space["observation"].shape
    if raw_dim != (RAW_OBS_DIMS[info.body],):
        raise ValueError(
            f"{info.name}: the {info.body}'s 'observation' entry has shape {raw_dim}, expected "
            f"({RAW_OBS_DIMS[info.body]},) (the layout of {info.env_id})"
        )
    spec = dataset.env_spec
    _check_env_spec(spec.id if spec is not None else None, info)
    if dataset.total_episodes == 0:
        raise ValueError(f"{info.name}: the dataset has no episodes")

    parts: dict[str, list[np.ndarray]] = {
        k: [] for k in ("rows", "goals", "actions", "rewards", "terms", "truncs")
    }
    for episode in io.minari_episodes(dataset):
        obs = {k: np.asarray(episode.observations[k]) for k in keys}
        steps = len(episode.rewards)
        if any(len(v) != steps + 1 for v in obs.values()):
            raise ValueError(
                f"{info.name}: episode {episode.id} has {len(obs['observation'])} observations for {steps} steps"
            )
        flat = flatten_maze_observation(obs, info.body)
        if info.body == "point" and not np.allclose(
            obs["observation"][:, :2], obs["achieved_goal"], atol=1e-6
        ):
            raise ValueError(
                f"{info.name}: episode {episode.id}'s 'observation' does not start with its 'achieved_goal' (x, y): "
                "not PointMaze's layout"
            )
        parts["rows"].append(flat)
        parts["goals"].append(obs["desired_goal"][1:])
        parts["actions"].append(np.asarray(episode.actions, dtype=np.float32))
        parts["rewards"].append(np.asarray(episode.rewards, dtype=np.float32))
        parts["terms"].append(np.asarray(episode.terminations, dtype=bool))
        parts["truncs"].append(np.asarray(episode.truncations, dtype=bool))
    rows = np.concatenate(parts["rows"])
    if not np.isfinite(rows).all():
        raise ValueError(f"{info.name}: observations contain NaN or Inf")
    ends = np.zeros(len(rows), dtype=bool)
    ends[np.cumsum([len(r) for r in parts["rows"]]) - 1] = True
    grid = maze_grid(info.maze, info.body)
    check_positions(rows[:, :2], grid, info.name)
    meta = _metadata(
        info,
        grid,
        {
            "source": "minari",
            "minari_dataset_id": dataset.id,
            "env_spec_id": spec.id if spec is not None else None,
        },
    )
    if kind == "passive":
        return _build(rows, ends, kind=kind, metadata=meta)

    next_xy = np.concatenate([r[1:, :2] for r in parts["rows"]])
    success = _success(next_xy, np.concatenate(parts["goals"]), GOAL_RADII["minari"][info.body])
    terms = np.concatenate(parts["terms"])
    if terminate_at_goal:
        terms = terms | success
    meta["rewards"] = reward
    meta["terminate_at_goal"] = bool(terminate_at_goal)
    return _build(
        rows,
        ends,
        kind=kind,
        metadata=meta,
        actions=np.concatenate(parts["actions"]),
        rewards=_rewards(success, reward, np.concatenate(parts["rewards"]), info.name),
        terminations=terms,
        truncations=np.concatenate(parts["truncs"]),
        action_space=dataset.action_space,
    )


# --------------------------------------------------------------------------------------------- OGBench


def _ogbench_rows(
    arrays: dict[str, np.ndarray], path: Path
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """(rows, episode_ends, per-row actions, per-row qpos or None) of a raw or processed OGBench file."""
    obs = np.asarray(arrays["observations"])
    actions = np.asarray(arrays["actions"])
    term = np.asarray(arrays["terminals"])
    n = len(obs)
    if obs.ndim != 2 or n == 0:
        raise ValueError(f"{path}: 'observations' must have shape (N, D) with N > 0, got {obs.shape}")
    for key, arr in (("actions", actions), ("terminals", term)):
        if len(arr) != n:
            raise ValueError(f"{path}: '{key}' has {len(arr)} rows but 'observations' has {n}")
    if term.ndim != 1 or not np.all((term == 0) | (term == 1)):
        raise ValueError(f"{path}: 'terminals' must be a 0/1 vector (1 on each trajectory's last row)")
    flags = term.astype(bool)
    qpos = np.asarray(arrays["qpos"]) if "qpos" in arrays else None
    if "next_observations" not in arrays:
        if not flags[-1]:
            raise ValueError(
                f"{path}: the last row's 'terminals' is 0: it does not end a trajectory (truncated file?)"
            )
        return obs, flags, actions, qpos
    nxt = np.asarray(arrays["next_observations"])
    if nxt.shape != obs.shape:
        raise ValueError(
            f"{path}: 'next_observations' has shape {nxt.shape} but 'observations' has {obs.shape}"
        )
    cut = flags.copy()
    cut[:-1] |= ~np.all(nxt[:-1] == obs[1:], axis=1)
    cut[-1] = True
    episode = np.concatenate([[0], np.cumsum(cut[:-1])])
    pos = np.arange(n) + episode
    finals = pos[cut] + 1
    rows = np.empty((n + len(finals), obs.shape[1]), dtype=obs.dtype)
    rows[pos], rows[finals] = obs, nxt[cut]
    ends = np.zeros(len(rows), dtype=bool)
    ends[finals] = True
    acts = np.zeros((len(rows), *actions.shape[1:]), dtype=actions.dtype)
    acts[pos] = actions
    if qpos is not None:
        qpos = None  # per-transition qpos cannot be checked against the final next observations
    return rows, ends, acts, qpos


def load_ogbench_maze(
    path: str | os.PathLike,
    *,
    name: str | None = None,
    kind: str = "passive",
    goal_xy: Sequence[float] | None = None,
    task: int | None = None,
    reward: str = "sparse",
    terminate_at_goal: bool = True,
) -> PassiveDataset | OfflineDataset:
    """Load an OGBench PointMaze / AntMaze ``.npz`` (see the module docstring), in OGBench's frame.

    ``name`` defaults to the file name (``antmaze-large-navigate-v0.npz``, ``...-val.npz``). ``kind="offline"``
    needs a goal, ``goal_xy`` or ``task`` (1-5), for its sparse rewards (``reward``); ``terminate_at_goal``
    ends a transition that reaches the goal (the OGBench single-task convention, and IQL's).
    """
    path = Path(path)
    info = ogbench_dataset_info(name if name is not None else path.name)
    kind = _choose(kind, KINDS, "kind")
    keys = io.npz_keys(path)
    missing = [k for k in ("observations", "actions", "terminals") if k not in keys]
    if missing:
        raise KeyError(
            f"{path} lacks {missing} (an OGBench dataset has observations, actions, terminals); keys present: {keys}"
        )
    wanted = [
        "observations",
        "actions",
        "terminals",
        *(k for k in ("next_observations", "qpos") if k in keys),
    ]
    rows, ends, actions, qpos = _ogbench_rows(io.read_npz(path, wanted), path)
    dim = OGBENCH_OBS_DIMS[info.body]
    if rows.shape[1] != dim:
        hint = (
            " (27 numbers: the ant's observation without x, y; OGBench's starts with them)"
            if rows.shape[1] == 27
            else ""
        )
        raise ValueError(
            f"{path}: {info.name} observations must have {dim} numbers per row (OGBench's {info.body}: "
            f"{'qpos 15 incl. x, y + qvel 14' if info.body == 'ant' else 'x, y'}), got {rows.shape[1]}{hint}"
        )
    if rows.dtype.kind != "f" or not np.isfinite(rows).all():
        raise ValueError(f"{path}: observations must be finite floats (dtype {rows.dtype})")
    qdim = _OGBENCH_QPOS_DIMS[info.body]
    if qpos is not None and (
        qpos.shape != (len(rows), qdim) or not np.allclose(rows[:, :qdim], qpos, atol=1e-5)
    ):
        raise ValueError(
            f"{path}: 'observations' do not start with 'qpos' (shape {qpos.shape}): not OGBench's {info.body} layout"
        )
    grid = ogbench_grid(info.maze)
    check_positions(rows[:, :2], grid, f"{path} ({info.name})")
    meta = _metadata(info, grid, {"source": "ogbench", "path": str(path)})
    if kind == "passive":
        if goal_xy is not None or task is not None:
            raise ValueError("goal_xy / task only make sense with kind='offline'")
        return _build(rows, ends, kind=kind, metadata=meta)

    reward = _choose(reward, REWARDS[1:], "reward (OGBench stores none)")
    if (goal_xy is None) == (task is None):
        raise ValueError(
            "kind='offline' needs exactly one of goal_xy (x, y in OGBench's frame) and task (1-5)"
        )
    goal = ogbench_task_goal(info.maze, task) if task is not None else np.asarray(goal_xy, dtype=np.float64)
    grid.require_free(goal, "goal_xy")  # a goal inside a wall or outside the maze is an error
    frames_rows = np.flatnonzero(~ends)
    success = _success(rows[frames_rows + 1, :2].astype(np.float64), goal, GOAL_RADII["ogbench"][info.body])
    meta.update(
        goal_xy=[float(goal[0]), float(goal[1])],
        task=task,
        rewards=reward,
        terminate_at_goal=bool(terminate_at_goal),
    )
    acts = actions[frames_rows].astype(np.float32)
    return _build(
        rows,
        ends,
        kind=kind,
        metadata=meta,
        actions=acts,
        rewards=_rewards(success, reward, None, info.name),
        terminations=success if terminate_at_goal else np.zeros(len(success), dtype=bool),
        action_space=spaces.Box(-1.0, 1.0, acts.shape[1:], dtype=np.float32),
    )


def load_maze_dataset(source: str | os.PathLike, **kwargs: Any) -> PassiveDataset | OfflineDataset:
    """Dispatch on the name: a Minari ``D4RL/...`` id goes to :func:`load_d4rl_maze`, an ``.npz`` path to
    :func:`load_ogbench_maze`; anything else is a ValueError listing the valid names."""
    text = str(source)
    if text.lower().startswith("d4rl/"):
        return load_d4rl_maze(text, **kwargs)
    if text.endswith(".npz"):
        return load_ogbench_maze(source, **kwargs)
    raise ValueError(
        f"unknown maze dataset {text!r}: give a Minari id ({', '.join(D4RL_DATASETS)}) or an OGBench .npz file "
        f"({', '.join(OGBENCH_DATASETS)})"
    )


__all__ = [
    "D4RL_DATASETS",
    "GOAL_RADII",
    "KINDS",
    "MIN_FREE_FRACTION",
    "OGBENCH_DATASETS",
    "OGBENCH_GIANT_MAP",
    "OGBENCH_MAZES",
    "OGBENCH_OBS_DIMS",
    "OGBENCH_TASK_GOALS",
    "REWARDS",
    "MazeDatasetInfo",
    "check_positions",
    "d4rl_dataset_info",
    "load_d4rl_maze",
    "load_maze_dataset",
    "load_ogbench_maze",
    "ogbench_dataset_info",
    "ogbench_grid",
    "ogbench_task_goal",
]
