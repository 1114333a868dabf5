"""The maze experiment's stages, each cached by the settings that make it and the stage's
:data:`CACHE_VERSION`: **collect** (per dataset, the maze's transitions, written once as an npz),
**pretrain** (per dataset, representation arm and seed, on the whole dataset with actions and rewards
stripped) and **downstream** (per dataset, arm and seed, IQL on whole episodes relabelled for the evaluation
goal, its success rate from the start cell every ``eval_interval`` steps)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.experiments.framework import cache as caching
from sb3_icvf.experiments.framework.units import pretrain_unit, run_unit, train_learner_unit, worker_threads
from sb3_icvf.experiments.maze.arms import ARMS, EPISODE_STEPS, TASKS, MazeTask, arm_setting
from sb3_icvf.experiments.maze.config import MazeConfig, goal_cell, grid_of, start_cell

#: Each stage's cache version: bump one on purpose when a change alters what that stage computes (its
#: cached results are then recomputed); settings are in the keys already.
CACHE_VERSION: dict[str, int] = {"data": 1, "pretrain": 1, "downstream": 1}


def collect_spec(cfg: MazeConfig, name: str) -> dict[str, Any]:
    """The collector's keyword arguments for dataset ``name``."""
    task, d = TASKS[name], cfg.data
    spec: dict[str, Any] = {"maze": task.maze, "transitions": int(d.transitions),
                            "episode_steps": int(d.episode_steps), "seed": int(d.seed), **d.collect}
    if task.body == "ant":
        spec["kind"] = task.kind
    return spec


def data_path(cfg: MazeConfig, name: str) -> Path:
    key = caching.cache_key("data", CACHE_VERSION["data"], {"spec": collect_spec(cfg, name), "body": TASKS[name].body})
    return Path(cfg.cache_dir) / "data" / f"{name}-{key}.npz"


def collect_one(cfg_dict: dict[str, Any], name: str) -> str:
    """Collect (or reuse) dataset ``name``; the npz is written atomically, so a partial one never counts."""
    cfg = MazeConfig.from_dict(cfg_dict)
    path = data_path(cfg, name)
    if caching.reuse_file(path):
        return str(path)
    spec = collect_spec(cfg, name)
    if TASKS[name].body == "ant":
        from sb3_icvf.collect.antmaze import AntMazeCollectConfig, collect_antmaze

        collect_antmaze(AntMazeCollectConfig(**spec), npz=path)
    else:
        from sb3_icvf.collect.maze import PointMazeCollectConfig, collect_pointmaze

        collect_pointmaze(PointMazeCollectConfig(**spec), path, "npz")
    caching.record_provenance(path)
    return str(path)


def load_dataset(cfg: MazeConfig, name: str) -> OfflineDataset:
    """Dataset ``name`` from the cache, checked against the env's observation and action spaces."""
    path = data_path(cfg, name)
    if not path.exists():
        raise FileNotFoundError(f"dataset {name} is not collected yet ({path}): run the collect stage")
    data = OfflineDataset.from_npz(path)
    check_layout(data, TASKS[name], name)
    return data


def check_layout(data: OfflineDataset, task: MazeTask, what: str) -> None:
    """A clear error when a dataset does not fit the maze env (another body, layout or action space)."""
    from envs.maze import OBS_DIMS

    dim = OBS_DIMS[task.body]
    shape = tuple(data.observation_space.shape)
    if shape != (dim,):
        raise ValueError(f"{what}: observations of shape {shape} do not fit the {task.body} maze env ({dim},)")
    act = data.action_space
    want = 8 if task.body == "ant" else 2
    if getattr(act, "shape", None) != (want,):
        raise ValueError(f"{what}: actions of shape {getattr(act, 'shape', act)} do not fit the {task.body} ({want},)")


def relabel_for_goal(data: OfflineDataset, goal_xy: np.ndarray, radius: float) -> OfflineDataset:
    """Rewards ``1[reached] - 1`` for the goal, terminating on arrival (episodes are cut there)."""
    batch = data.get(np.arange(len(data)))
    success = np.linalg.norm(batch["next_observations"][:, :2] - goal_xy, axis=1) <= radius
    return OfflineDataset.from_arrays(
        batch["observations"], batch["actions"], success.astype(np.float32) - 1.0, success,
        data.truncations & ~success, next_observations=batch["next_observations"],
        action_space=data.action_space,
        metadata={**data.metadata, "relabelled": {"goal_xy": [float(v) for v in goal_xy], "radius": radius}},
    )


def goal_xy(cfg: MazeConfig, task: MazeTask) -> np.ndarray:
    return np.asarray(grid_of(task).cell_to_xy(goal_cell(cfg, task.maze)), dtype=np.float64)


def labelled_data(cfg: MazeConfig, name: str, arm: str, seed: int) -> OfflineDataset:
    """The arm's labelled data: whole random episodes (or all), relabelled for the evaluation goal."""
    from envs.maze import GOAL_RADIUS

    task = TASKS[name]
    full = load_dataset(cfg, name)
    data = full
    if ARMS[arm].labelled in ("subsample", "rlv") and cfg.downstream.transitions < len(full):
        data = full.subsample(int(cfg.downstream.transitions), by="episode", seed=seed)
    if ARMS[arm].labelled == "rlv":  # the task's own reward below, so only the inverse model is fitted
        from sb3_icvf.rlv import fit_inverse_model, relabel

        inverse = fit_inverse_model(data, seed=seed, device="cpu")
        data = OfflineDataset.concatenate([data, relabel(full.passive(), inverse, 0.0)], names=["labelled", "relabelled"])
    return relabel_for_goal(data, goal_xy(cfg, task), GOAL_RADIUS)


# ----------------------------------------------------------------------------------- pretraining
def icvf_overrides(cfg: MazeConfig, arm: str) -> dict[str, Any]:
    """The arm's pretrainer config: ``pretrain.icvf`` for the ICVF arms, then the arm's own overrides."""
    return {**cfg.pretrain.method_settings(ARMS[arm].method), **(ARMS[arm].representation or {})}


def pretrain_path(cfg: MazeConfig, name: str, arm: str, seed: int) -> Path:
    seed = cfg.pretrain.run_seed(seed, cfg.seeds)
    key = caching.cache_key("pretrain", CACHE_VERSION["pretrain"], {
        "data": data_path(cfg, name).name, "preset": cfg.pretrain.preset, "steps": cfg.pretrain.steps,
        "config": icvf_overrides(cfg, arm), "seed": seed, "method": ARMS[arm].method,
    })
    return Path(cfg.cache_dir) / "icvf" / f"{name}-{arm}-s{seed}-{key}.pt"


def pretrain_one(cfg_dict: dict[str, Any], name: str, arm: str, seed: int) -> str:
    """Pre-train (or resume, or reuse) one arm's ICVF on dataset ``name``; returns the checkpoint path."""
    from sb3_icvf.methods import make_pretrainer

    worker_threads()
    cfg = MazeConfig.from_dict(cfg_dict)
    return pretrain_unit(pretrain_path(cfg, name, arm, seed), cfg.pretrain.steps, lambda: make_pretrainer(
        ARMS[arm].method, load_dataset(cfg, name).passive(), icvf_overrides(cfg, arm), preset=cfg.pretrain.preset,
        seed=seed, device="cpu"))


# ----------------------------------------------------------------------------------- downstream
def make_eval_env(cfg: MazeConfig, task: MazeTask) -> Any:
    """The evaluation env: ends on arrival at the goal (``r - 1`` rewards), D4RL's episode length."""
    from envs.maze import make_maze_env

    return make_maze_env(task.body, task.maze, reward="sparse_minus_one", continuing_task=False,
                         max_episode_steps=EPISODE_STEPS[task.body][task.maze])


def goal_cells_away(grid: Any, goal: tuple[int, int], xy: np.ndarray) -> np.ndarray:
    """Path length in cells (BFS through free cells) from each position's cell to the goal cell; a position
    whose cell is a wall or off the map (the body's edge against a wall) counts as its nearest free cell's."""
    dist = grid.distances_from(goal).astype(np.float64)
    dist[dist < 0] = np.inf
    cells = grid.xy_to_cell(np.asarray(xy, dtype=np.float64).reshape(-1, 2))
    rows = np.clip(cells[:, 0], 0, dist.shape[0] - 1)
    cols = np.clip(cells[:, 1], 0, dist.shape[1] - 1)
    out = dist[rows, cols]
    bad = ~np.isfinite(out)
    if bad.any():  # the nearest free cell of each stray position
        free = np.argwhere(np.isfinite(dist))
        near = np.abs(free[None, :, :] - np.stack([rows[bad], cols[bad]], 1)[:, None, :]).sum(-1).argmin(1)
        out[bad] = dist[free[near, 0], free[near, 1]]
    return out


def evaluate(model: Any, cfg: MazeConfig, name: str, episodes: int | None = None) -> dict[str, float]:
    """Success rate, mean steps, and how far (in cells of the maze's shortest path) the episodes end from the
    goal and get closest to it, over the evaluation episodes stepped in lockstep. The distances grade
    policies that do not reach the goal yet, where success is 0 for every arm."""
    task = TASKS[name]
    n = int(episodes or cfg.downstream.eval_episodes)
    goal = goal_cell(cfg, task.maze)
    grid = grid_of(task)
    options = {"reset_cell": np.array(start_cell(cfg, task.maze)), "goal_cell": np.array(goal)}
    envs_ = [make_eval_env(cfg, task) for _ in range(n)]
    obs = np.stack([e.reset(seed=cfg.downstream.eval_seed + i, options=options)[0] for i, e in enumerate(envs_)])
    success = np.zeros(n, dtype=bool)
    length = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    closest = goal_cells_away(grid, goal, obs[:, :2])
    final = closest.copy()
    while alive.any():
        actions, _ = model.predict(obs, deterministic=bool(cfg.downstream.eval_deterministic))
        stepped = np.flatnonzero(alive)
        for i in stepped:
            o, _, term, trunc, info = envs_[i].step(actions[i])
            obs[i] = o
            length[i] += 1
            success[i] |= bool(info.get("success", term))
            alive[i] = not (term or trunc)
        away = np.where(success[stepped], 0.0, goal_cells_away(grid, goal, obs[stepped, :2]))
        final[stepped] = away
        closest[stepped] = np.minimum(closest[stepped], away)
    for e in envs_:
        e.close()
    return {"success": float(success.mean()), "episode_steps": float(length.mean()),
            "final_goal_cells": float(final.mean()), "min_goal_cells": float(closest.mean())}


def unit_path(out: Path, name: str, arm: str, seed: int) -> Path:
    return out / "runs" / f"{name}-{arm}-s{seed}.json"


def unit_key(cfg: MazeConfig, name: str, arm: str, seed: int) -> str:
    ckpt = pretrain_path(cfg, name, arm, seed).name if ARMS[arm].representation is not None else None
    setting = arm_setting(cfg.downstream, arm, TASKS[name].maze)
    # the key holds the steps this unit trains, not the table they came from: a unit of a run with
    # ``steps: 50000`` is the same unit as one of ``maze_steps: {Large: 50000}`` and is reused
    d = caching.meaningful(cfg.downstream, maze_steps=None, arm_settings=setting,
                   steps=cfg.downstream.maze_steps.get(TASKS[name].maze, cfg.downstream.steps))
    d.pop("maze_steps")
    return caching.cache_key("downstream", CACHE_VERSION["downstream"], {
        "downstream": d, "data": data_path(cfg, name).name, "ckpt": ckpt, "arm": caching.meaningful(ARMS[arm]), "seed": seed,
    })


def policy_kwargs_for(cfg: MazeConfig, name: str, arm: str, seed: int) -> dict[str, Any]:
    """The IQL policy's kwargs: the representation as V's first layers (or every net's, ``shared``)."""
    from sb3_icvf.extractor import pretrained_policy_kwargs
    from sb3_icvf.methods import load_pretrainer

    arch = [int(h) for h in cfg.downstream.net_arch]
    if ARMS[arm].representation is None:
        return {"net_arch": arch}
    setting = arm_setting(cfg.downstream, arm, TASKS[name].maze)
    ckpt = pretrain_path(cfg, name, arm, seed)
    depth = len(load_pretrainer(ckpt, device="cpu").config.hidden_dims)
    # phi(s) takes the place of V's first `depth` layers: V = head(phi(s)) keeps V's depth
    net_arch = {"pi": arch, "qf": arch, "vf": arch[depth:]} if setting["placement"] == "v_only" else arch
    return pretrained_policy_kwargs(ckpt, freeze=setting["mode"] == "frozen", net_arch=net_arch,
                              share_features_extractor=setting["placement"] == "shared")


def downstream_one(cfg_dict: dict[str, Any], out: str, name: str, arm: str, seed: int) -> dict[str, Any]:
    """Train and evaluate one (dataset, arm, seed); reuses a finished unit of the same key."""
    from sb3_icvf.algos import IQL

    worker_threads()
    cfg = MazeConfig.from_dict(cfg_dict)
    key = unit_key(cfg, name, arm, seed)

    def compute() -> dict[str, Any]:
        task = TASKS[name]
        env = make_eval_env(cfg, task)
        data = labelled_data(cfg, name, arm, seed)
        data.check_spaces(env)
        setting = arm_setting(cfg.downstream, arm, task.maze)
        extra: dict[str, Any] = {}
        if ARMS[arm].representation is not None and setting["mode"] == "regularised":
            extra = {"passive_dataset": load_dataset(cfg, name).passive(), "representation_alpha": setting["alpha"]}
        rows = train_learner_unit(
            algo_cls=IQL, env=env, data=data, extra=extra,
            make_kwargs=lambda: {"policy": "MlpPolicy", "seed": seed,
                                 "policy_kwargs": policy_kwargs_for(cfg, name, arm, seed), **cfg.downstream.iql},
            key=key, partial=Path(cfg.cache_dir) / "iql" / f"{name}-{arm}-s{seed}-{key}.zip",
            steps=setting["steps"], eval_interval=int(cfg.downstream.eval_interval),
            evaluate=lambda m: evaluate(m, cfg, name), row={"task": name, "seed": seed, "arm": arm},
        )
        env.close()
        return {"key": key, "task": name, "arm": arm, "seed": seed, "setting": setting, "labelled": len(data),
                "final": rows[-1]["success"], "rows": rows}

    return run_unit(unit_path(Path(out), name, arm, seed), key, compute)


__all__ = [
    "CACHE_VERSION", "check_layout", "collect_one", "collect_spec", "data_path", "downstream_one", "evaluate",
    "goal_cells_away", "goal_xy", "icvf_overrides", "labelled_data", "load_dataset", "make_eval_env",
    "policy_kwargs_for", "pretrain_one", "pretrain_path", "relabel_for_goal", "unit_key", "unit_path"
]
