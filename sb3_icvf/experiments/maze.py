"""The maze experiment (the paper's Table 3 on AntMaze, and its cheap PointMaze sibling): pre-train on
1M observation-only maze frames, then learn to reach one goal with IQL from a subsample of episodes.

Stages, each cached by the config that makes it and the code version (an interrupted run resumes):

1. **collect**: per dataset, ``data.transitions`` transitions made here (AntMaze: the shipped ant
   controller through the planner's waypoints, ``play`` or ``diverse``; PointMaze: the noisy waypoint
   PD controller), written once as an npz;
2. **pretrain**: per dataset, representation arm and seed, an ICVF on the whole dataset with actions
   and rewards stripped (separate 2 x 256 MLPs for phi, psi and T: the release's state config);
3. **downstream**: per dataset, arm and seed, IQL on whole episodes summing to ``downstream.transitions``
   (the ``oracle``: every transition), rewards relabelled for the evaluation goal (D4RL's goal cell,
   gymnasium-robotics' success radius) in the ``r - 1`` convention with a termination on arrival; the
   representation copied into the first layers of V(s) (``placement: v_only``; Q and actor untouched)
   and finetuned with the ICVF loss as a regulariser (``mode: regularised``, the paper's alpha 100);
   success rate over ``eval_episodes`` episodes from D4RL's start cell, every ``eval_interval`` steps;
4. **report**: metrics CSV, a table laid out like the paper's Table 3 (arms x datasets, mean +- std
   over seeds), learning curves and ``summary.json`` (``{task}/{arm}/mean|std|n_seeds``).

Arms are registry entries (:data:`ARMS`, :func:`register_arm`): comparison methods join by name.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_icvf.data.io import atomic_write, write_json
from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.experiments import cache as caching
from sb3_icvf.experiments.common import PretrainConfig as _PretrainConfig
from sb3_icvf.experiments.common import (
    choice,
    map_jobs,
    plot_learning_curves,
    sections_from_dict,
    summary_entries,
    train_offline_unit,
    write_metrics_csv,
    write_summary,
)

MODES = ("frozen", "finetuned", "regularised")
#: Each stage's cache version: bump one on purpose when a change alters what that stage computes (its
#: cached results are then recomputed); settings are in the keys already.
CACHE_VERSION: dict[str, int] = {"data": 1, "pretrain": 1, "downstream": 1}
PLACEMENTS = ("v_only", "shared")


@dataclass(frozen=True)
class MazeTask:
    """A dataset name's body, maze and (AntMaze) collection kind."""

    body: str
    maze: str
    kind: str | None = None


#: Dataset names (D4RL's spelling without the version) -> what collect makes for them.
TASKS: dict[str, MazeTask] = {
    **{f"antmaze-{m.lower()}-{k}": MazeTask("ant", m, k) for m in ("UMaze", "Medium", "Large") for k in ("play", "diverse")},
    **{f"pointmaze-{m.lower()}": MazeTask("point", m) for m in ("UMaze", "Medium", "Large")},
}
#: The evaluation start cell (D4RL's ``r`` cell) and goal cells (D4RL's antmaze goals in gymnasium-robotics'
#: maps: the corner the paper calls top-right, which gymnasium-robotics draws bottom-right).
START_CELL: tuple[int, int] = (1, 1)
GOAL_CELLS: dict[str, tuple[int, int]] = {"UMaze": (3, 3), "Medium": (6, 6), "Large": (7, 9)}
#: Evaluation episode lengths: D4RL's (antmaze 700 / 1000; maze2d 300 / 600 / 800).
EPISODE_STEPS: dict[str, dict[str, int]] = {
    "ant": {"UMaze": 700, "Medium": 1000, "Large": 1000},
    "point": {"UMaze": 300, "Medium": 600, "Large": 800},
}


@dataclass(frozen=True)
class ArmSpec:
    """One arm: the representation it pre-trains (ICVF config overrides; None: none) and its labels."""

    representation: dict | None  # overrides of the method's config (e.g. {"variant": "no_intent"}); None: none
    #: "subsample" (downstream.transitions of whole episodes), "all", or "rlv" (the subsample plus every
    #: frame of the dataset with actions from RLV's inverse model fitted on the subsample)
    labelled: str = "subsample"
    description: str = ""
    method: str = "icvf"  # the pretrainer (sb3_icvf.methods.METHODS): icvf, vip, cpc, curl, apv


ARMS: dict[str, ArmSpec] = {
    "none": ArmSpec(None, description="IQL from scratch on the labelled subsample"),
    "icvf": ArmSpec({}, description="ICVF (multilinear, many intents) pre-trained on the passive frames"),
    "icvf_no_intent": ArmSpec({"variant": "no_intent"}, description="single-intent ablation (the behaviour's own value)"),
    "icvf_monolithic": ArmSpec({"variant": "monolithic"}, description="V = f(phi(s), s+, z) ablation"),
    "oracle": ArmSpec(None, labelled="all", description="IQL on every transition of the dataset, with labels"),
    # the representation-dimension ablation (the paper's d in {4, 32, 256, 2048}; "icvf" is d = 256)
    **{f"icvf_d{d}": ArmSpec({"hidden_dims": [256, d]}, description=f"ICVF with d = {d}") for d in (4, 32, 2048)},
    # the paper's comparison methods, pre-trained on the same passive frames
    **{m: ArmSpec({}, method=m, description=f"{m} representation") for m in ("vip", "cpc", "curl", "apv")},
    # RLV: no representation; the passive frames join the labelled subsample with inferred actions
    "rlv": ArmSpec(None, labelled="rlv", description="IQL on the subsample plus every frame labelled by RLV"),
}


def register_arm(name: str, spec: ArmSpec) -> None:
    """Add an arm (e.g. a comparison method) that configs can then name in ``arms``."""
    if name in ARMS:
        raise ValueError(f"arm {name!r} is already registered")
    if spec.labelled not in ("subsample", "all", "rlv"):
        raise ValueError(f"bad arm spec {spec}: labelled must be 'subsample', 'all' or 'rlv'")
    ARMS[name] = spec


@dataclass
class DataConfig:
    """What collect makes per dataset: size, episode length, seed and extra collector settings."""

    transitions: int = 1_000_000
    episode_steps: int = 1000
    seed: int = 0
    collect: dict = field(default_factory=dict)  # AntMazeCollectConfig / PointMazeCollectConfig keys

    def __post_init__(self) -> None:
        if int(self.transitions) < 2 or int(self.episode_steps) <= 0:
            raise ValueError("data.transitions must be >= 2 and data.episode_steps positive")


@dataclass
class PretrainConfig(_PretrainConfig):
    """Pre-training settings; the paper's AntMaze length by default."""

    steps: int = 250_000


@dataclass
class DownstreamConfig:
    """IQL's data, settings and evaluation."""

    transitions: int = 250_000
    steps: int = 1_000_000
    eval_interval: int = 100_000
    eval_episodes: int = 50
    eval_seed: int = 10_000_000
    #: evaluate the actor's mean action (True) or sample from it (False; differs only for IQL's Gaussian actor,
    #: ``policy_kwargs={"actor": "gaussian"}``, where an averaged gait can stand still and sampled ones move)
    eval_deterministic: bool = True
    goal_cells: dict = field(default_factory=dict)  # per maze, overriding GOAL_CELLS
    start_cell: list = field(default_factory=lambda: list(START_CELL))
    mode: str = "regularised"
    placement: str = "v_only"
    alpha: float = 100.0
    net_arch: list = field(default_factory=lambda: [256, 256])
    iql: dict = field(default_factory=lambda: {"expectile": 0.9, "temperature": 10.0})
    arm_settings: dict = field(default_factory=dict)  # per arm: mode / placement / alpha / steps
    #: per maze (UMaze, Medium, Large), overriding ``steps``: a larger maze needs more IQL steps for its value to
    #: reach the start, and one run should still cover every dataset (an arm's own ``steps`` wins over both)
    maze_steps: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        choice(self.mode, MODES, "mode")
        choice(self.placement, PLACEMENTS, "placement")
        for arm, over in self.arm_settings.items():
            bad = sorted(set(over) - {"mode", "placement", "alpha", "steps"})
            if bad:
                raise ValueError(f"unknown arm_settings keys {bad} for {arm!r}; valid: alpha, mode, placement, steps")
            if "mode" in over:
                choice(over["mode"], MODES, f"mode of {arm}")
            if "placement" in over:
                choice(over["placement"], PLACEMENTS, f"placement of {arm}")
        if int(self.steps) <= 0 or int(self.eval_interval) <= 0 or int(self.eval_episodes) <= 0:
            raise ValueError("downstream.steps, eval_interval and eval_episodes must be positive")
        for maze, steps in self.maze_steps.items():
            choice(maze, list(GOAL_CELLS), "maze of downstream.maze_steps")
            if isinstance(steps, bool) or not isinstance(steps, int) or steps <= 0:
                raise ValueError(f"downstream.maze_steps[{maze!r}] must be a positive integer, got {steps!r}")
        if int(self.transitions) < 2:
            raise ValueError(f"downstream.transitions must be >= 2, got {self.transitions}")
        if not isinstance(self.eval_deterministic, bool):
            raise ValueError(f"downstream.eval_deterministic must be true or false, got {self.eval_deterministic!r}")


@dataclass
class MazeConfig:
    """The whole experiment; read from YAML with :meth:`from_yaml` (unknown keys are errors)."""

    name: str = "antmaze"
    datasets: list = field(default_factory=lambda: ["antmaze-medium-diverse", "antmaze-large-diverse"])
    seeds: list = field(default_factory=lambda: [0, 1, 2])
    arms: list = field(default_factory=lambda: ["none", "icvf", "oracle"])
    data: DataConfig = field(default_factory=DataConfig)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)
    downstream: DownstreamConfig = field(default_factory=DownstreamConfig)
    cache_dir: str = "results/cache/maze"
    workers: int = 1
    code: dict = field(default_factory=dict)  # provenance recorded when a run starts (never part of a key)

    def __post_init__(self) -> None:
        for name in self.datasets:
            choice(name, list(TASKS), "dataset")
        for arm in self.arms:
            choice(arm, list(ARMS), "arm")
        if not self.seeds or not self.datasets or not self.arms:
            raise ValueError("seeds, datasets and arms must each name at least one entry")
        self.pretrain.check_methods({ARMS[a].method for a in self.arms if ARMS[a].representation is not None})
        for name in self.datasets:  # a goal or start inside a wall is an error now, not after collecting
            task = TASKS[name]
            goal_cell(self, task.maze)
            start_cell(self, task.maze)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> MazeConfig:
        """Build from nested dicts, naming unknown keys at every level."""
        return sections_from_dict(cls, values, {"data": DataConfig, "pretrain": PretrainConfig,
                                                "downstream": DownstreamConfig})

    @classmethod
    def from_yaml(cls, path: str | Path) -> MazeConfig:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"experiment config {path} does not exist")
        return cls.from_dict(yaml.safe_load(path.read_text()) or {})

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# ----------------------------------------------------------------------------------- geometry
def grid_of(task: MazeTask) -> Any:
    """The task's :class:`~envs.maze.MazeGrid` (the env's own map and cell size)."""
    from envs.maze import maze_grid

    return maze_grid(task.maze, task.body)


def _free_cell(maze: str, cell: Any, what: str) -> tuple[int, int]:
    from envs.maze import maze_map

    rows = maze_map(maze)
    r, c = (int(v) for v in cell)
    if not (0 <= r < len(rows) and 0 <= c < len(rows[0])):
        raise ValueError(f"{what} {[r, c]} lies outside the {maze} maze ({len(rows)} x {len(rows[0])} cells)")
    if rows[r][c] == 1:
        raise ValueError(f"{what} {[r, c]} lies inside a wall of the {maze} maze")
    return r, c


def goal_cell(cfg: MazeConfig, maze: str) -> tuple[int, int]:
    """The evaluation goal cell of ``maze`` (config override or :data:`GOAL_CELLS`), checked free."""
    return _free_cell(maze, cfg.downstream.goal_cells.get(maze, GOAL_CELLS[maze]), f"goal cell of {maze}")


def start_cell(cfg: MazeConfig, maze: str) -> tuple[int, int]:
    """The evaluation start cell, checked free."""
    return _free_cell(maze, cfg.downstream.start_cell, f"start cell of {maze}")


# ----------------------------------------------------------------------------------- data
def freeze_code(cfg: MazeConfig) -> MazeConfig:
    """Record in ``cfg.code`` the code the run starts with (its provenance; kept where already set)."""
    cfg.code = cfg.code or dict(caching.provenance())
    return cfg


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
    path.parent.mkdir(parents=True, exist_ok=True)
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
    import torch as th

    from sb3_icvf.methods import make_pretrainer

    th.set_num_threads(1)
    cfg = MazeConfig.from_dict(cfg_dict)
    path = pretrain_path(cfg, name, arm, seed)
    done = path.with_suffix(".done")
    if done.exists():
        caching.note_reuse(path, json.loads(done.read_text()).get("provenance"))
        return str(path)
    passive = load_dataset(cfg, name).passive()
    model = make_pretrainer(ARMS[arm].method, passive, icvf_overrides(cfg, arm), preset=cfg.pretrain.preset,
                            seed=seed, device="cpu")
    interval = max(1, cfg.pretrain.steps // 10)
    model.fit(cfg.pretrain.steps, checkpoint_path=path, checkpoint_interval=interval, log_interval=0)
    write_json(done, {"steps": cfg.pretrain.steps, "provenance": caching.provenance()})
    return str(path)


# ----------------------------------------------------------------------------------- downstream
def arm_setting(cfg: DownstreamConfig, arm: str, maze: str | None = None) -> dict[str, Any]:
    """The arm's mode, placement, alpha and steps on ``maze``: its ``arm_settings`` over the maze's
    ``maze_steps`` over the section's defaults (a comparison method's alpha defaults to the paper's AntMaze
    value for it)."""
    from sb3_icvf.methods import PAPER_ALPHA

    over = cfg.arm_settings.get(arm, {})
    method = ARMS[arm].method
    alpha = cfg.alpha if method == "icvf" else PAPER_ALPHA[method]["antmaze"]
    steps = over.get("steps", cfg.maze_steps.get(maze, cfg.steps) if maze is not None else cfg.steps)
    return {"mode": over.get("mode", cfg.mode), "placement": over.get("placement", cfg.placement),
            "alpha": float(over.get("alpha", alpha)), "steps": int(steps)}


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
    import torch as th

    from sb3_icvf.algos import IQL

    th.set_num_threads(1)
    cfg = MazeConfig.from_dict(cfg_dict)
    path = unit_path(Path(out), name, arm, seed)
    key = unit_key(cfg, name, arm, seed)
    if path.exists():
        done = json.loads(path.read_text())
        if done.get("key") == key:
            caching.note_reuse(path, done.get("provenance"))
            return done
        print(caching.stale_unit_line(path, done, key))
    task = TASKS[name]
    env = make_eval_env(cfg, task)
    data = labelled_data(cfg, name, arm, seed)
    data.check_spaces(env)
    setting = arm_setting(cfg.downstream, arm, task.maze)
    extra: dict[str, Any] = {}
    if ARMS[arm].representation is not None and setting["mode"] == "regularised":
        extra = {"passive_dataset": load_dataset(cfg, name).passive(), "representation_alpha": setting["alpha"]}

    def build() -> Any:
        return IQL("MlpPolicy", env, dataset=data, seed=seed, device="cpu",
                   policy_kwargs=policy_kwargs_for(cfg, name, arm, seed), **cfg.downstream.iql, **extra)

    def resume(partial: Path) -> Any:
        model = IQL.load(partial, env=env, device="cpu")
        model.set_dataset(data)
        if extra:
            model.set_passive_dataset(extra["passive_dataset"], extra["representation_alpha"])
        return model

    rows = train_offline_unit(
        key=key, partial=Path(cfg.cache_dir) / "iql" / f"{name}-{arm}-s{seed}-{key}.zip",
        steps=setting["steps"], eval_interval=int(cfg.downstream.eval_interval), build=build, resume=resume,
        evaluate=lambda m: evaluate(m, cfg, name), row={"task": name, "seed": seed, "arm": arm},
    )
    env.close()
    result = {"key": key, "task": name, "arm": arm, "seed": seed, "setting": setting, "labelled": len(data),
              "final": rows[-1]["success"], "rows": rows, "provenance": caching.provenance()}
    write_json(path, result)
    return result


# ----------------------------------------------------------------------------------- report
def iql_steps(cfg: MazeConfig) -> str:
    """The IQL step count for the report: one number, or one per dataset where ``maze_steps`` sets them apart."""
    per = {n: cfg.downstream.maze_steps.get(TASKS[n].maze, cfg.downstream.steps) for n in cfg.datasets}
    if len(set(per.values())) == 1:
        return str(next(iter(per.values())))
    return "(" + ", ".join(f"{n}: {v}" for n, v in per.items()) + ")"


def summarise(cfg: MazeConfig, results: list[dict[str, Any]]) -> tuple[dict[str, float], str]:
    """``summary.json`` entries and the Table-3 layout: arms as rows, datasets as columns."""
    summary: dict[str, float] = {}
    head = "| arm | " + " | ".join(cfg.datasets) + " | " + " | ".join(f"{n} (mean over evaluations)" for n in cfg.datasets) + " |"
    lines = [head, "|---" * (2 * len(cfg.datasets) + 1) + "|"]
    for arm in cfg.arms:
        cells, curve_cells = [], []
        for name in cfg.datasets:
            units = [r for r in results if r["arm"] == arm and r["task"] == name]
            if not units:
                cells.append("-")
                curve_cells.append("-")
                continue
            entries = summary_entries(name, arm, [r["final"] for r in units])
            summary.update(entries)
            short = f" (n={len(units)})" if len(units) < len(cfg.seeds) else ""  # a report with units missing
            cells.append(f"{entries[f'{name}/{arm}/mean']:.2f} +- {entries[f'{name}/{arm}/std']:.2f}{short}")
            # the area under the learning curve: how fast an arm gets there, where finals saturate
            aucs = [float(np.mean([row["success"] for row in r["rows"]])) for r in units]
            summary[f"{name}/{arm}/curve_mean"] = float(np.mean(aucs))
            summary[f"{name}/{arm}/curve_std"] = float(np.std(aucs))
            curve_cells.append(f"{np.mean(aucs):.2f} +- {np.std(aucs):.2f}")
            for key in ("final_goal_cells", "min_goal_cells"):  # runs from before these metrics lack them
                vals = [r["rows"][-1][key] for r in units if key in r["rows"][-1]]
                if len(vals) == len(units):
                    summary[f"{name}/{arm}/{key}"] = float(np.mean(vals))
                    summary[f"{name}/{arm}/{key}_std"] = float(np.std(vals))
        lines.append(f"| {arm} | " + " | ".join(cells) + " | " + " | ".join(curve_cells) + " |")
    seeds = sorted({r["seed"] for r in results}) or cfg.seeds  # a partial report names the seeds it holds
    note = (f"\nFinal success rate (mean +- std over seeds {seeds}) at the goal cell, {cfg.downstream.eval_episodes} "
            f"episodes from cell {list(cfg.downstream.start_cell)}; pre-training {cfg.pretrain.steps} steps, "
            f"IQL {iql_steps(cfg)} steps on {cfg.downstream.transitions} labelled transitions "
            f"(oracle: all {cfg.data.transitions}).\n")
    dist_lines = []
    if any(f"{n}/{a}/final_goal_cells" in summary for n in cfg.datasets for a in cfg.arms):
        dist_lines = ["", "Cells of the shortest path between the goal and where the final evaluation's episodes end "
                      "(closest approach in brackets); 0 at the goal:", "",
                      "| arm | " + " | ".join(cfg.datasets) + " |", "|---" * (len(cfg.datasets) + 1) + "|"]
        for arm in cfg.arms:
            cells = []
            for n in cfg.datasets:
                k = f"{n}/{arm}/final_goal_cells"
                cells.append(f"{summary[k]:.1f} +- {summary[k + '_std']:.1f} ({summary[f'{n}/{arm}/min_goal_cells']:.1f})"
                             if k in summary else "-")
            dist_lines.append(f"| {arm} | " + " | ".join(cells) + " |")
    return summary, "\n".join(lines) + "\n" + note + "\n".join(dist_lines) + ("\n" if dist_lines else "")


def finished_units(cfg: MazeConfig, out: Path, *, allow_missing: bool = False,
                   log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """The finished units of ``out/runs`` for the config's datasets, arms and seeds, whatever their keys;
    with ``allow_missing``, those that have run (the missing ones are logged, and the table gives each
    cell's n) rather than an error."""
    found, missing = [], []
    for s in cfg.seeds:
        for n in cfg.datasets:
            for a in cfg.arms:
                path = unit_path(out, n, a, s)
                if path.exists():
                    found.append(json.loads(path.read_text()))
                else:
                    missing.append(path.name)
    if missing and not (allow_missing and found):
        raise FileNotFoundError(f"report_only: {len(missing)} units have not run yet in {out / 'runs'}: {missing[:5]}"
                                + ("" if found else " (none has)"))
    if missing:
        log(f"[report] {len(missing)} units have not run yet and are left out: {', '.join(missing)}")
    return found


def run_maze(cfg: MazeConfig, out: str | Path, log: Callable[[str], None] = print, *,
             report_only: bool = False, allow_missing: bool = False) -> dict[str, Any]:
    """Run every stage (reusing cached ones) and write the results folder; returns the summary.

    ``report_only`` rebuilds the report from the finished units in ``out/runs`` without checking their
    cache keys (after a code change elsewhere that would otherwise retrain them); with ``allow_missing``
    also from a run that has not finished every unit yet."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cfg_dict = cfg.to_dict()
    t0 = time.perf_counter()
    if report_only:
        return _report(cfg, out, finished_units(cfg, out, allow_missing=allow_missing, log=log), t0, log,
                       report_only=True)
    cfg_dict = freeze_code(cfg).to_dict()
    with atomic_write(out / "config.yaml") as f:
        f.write(yaml.safe_dump(cfg_dict, sort_keys=False).encode())
    log(f"[collect] {len(cfg.datasets)} datasets of {cfg.data.transitions} transitions")
    map_jobs(collect_one, [(cfg_dict, n) for n in cfg.datasets], cfg.workers)
    reps = [a for a in cfg.arms if ARMS[a].representation is not None]
    seeds = cfg.pretrain.run_seeds(cfg.seeds)
    pre = [(cfg_dict, n, a, s) for n in cfg.datasets for a in reps for s in seeds]
    log(f"[pretrain] {len(pre)} ICVF runs of {cfg.pretrain.steps} steps ({time.perf_counter() - t0:.0f} s)")
    map_jobs(pretrain_one, pre, cfg.workers)
    units = [(cfg_dict, str(out), n, a, s) for s in cfg.seeds for n in cfg.datasets for a in cfg.arms]
    log(f"[downstream] {len(units)} IQL runs ({time.perf_counter() - t0:.0f} s)")
    results = map_jobs(downstream_one, units, cfg.workers)
    return _report(cfg, out, results, t0, log)


def _report(cfg: MazeConfig, out: Path, results: list[dict[str, Any]], t0: float, log: Callable[[str], None],
            *, report_only: bool = False) -> dict[str, Any]:
    """metrics.csv, table.md, learning_curves.png and summary.json from the finished units."""
    rows = [r for res in results for r in res["rows"]]
    write_metrics_csv(rows, out / "metrics.csv")
    summary, table = summarise(cfg, results)
    plot_learning_curves(rows, cfg.arms, out / "learning_curves.png", metric="success", ylabel="success rate",
                         panels=cfg.datasets)
    with atomic_write(out / "table.md") as f:
        f.write(table.encode())
    seconds = write_summary(summary, out, results, t0, report_only=report_only)
    log(f"[report] ({seconds:.0f} s)")
    return {"summary": summary, "table": table}



# ----------------------------------------------------------------------------------- actor diagnosis


def actor_probe(model: Any, cfg: MazeConfig, name: str, data: OfflineDataset, *, batch: int = 8192,
                episodes: int = 4, steps: int = 300, seed: int = 0) -> dict[str, float]:
    """Why an IQL actor does or does not move: its advantage weights on ``data`` and its walk from the start.

    The weights exp(beta (Q - V)) (clipped) say which transitions the actor imitates: their mean, median, the
    share above 1 and at the clip, and the xy speed per step of the transitions they favour (top tenth)
    against all. The walk: ``episodes`` evaluation episodes of ``steps`` mean actions (and, for a Gaussian
    actor, as many of sampled ones: ``*_sampled``) from the start cell, with the xy distance travelled and
    the torso's up-axis z at the end (1 upright, < 0 flipped), which tells an ant standing still from one
    lying on its back.
    """
    import torch as th

    from envs.maze.ant_direction import torso_up_z

    if len(data) < 1:
        raise ValueError("actor_probe needs a non-empty dataset")
    rng = np.random.default_rng(seed)
    got = data.get(rng.integers(0, len(data), int(batch)))
    p = model.policy
    with th.no_grad():
        obs = th.as_tensor(got["observations"], device=model.device)
        act = th.as_tensor(got["actions"], device=model.device)
        adv = (p.q_values(p.q_features(obs), act, target=True).min(0).values - p.value(obs)).cpu().numpy()
        mean = p.actor_mean(obs).cpu().numpy()
    w = np.minimum(np.exp(model.temperature * adv), model.max_weight)
    speed = np.linalg.norm(got["next_observations"][:, :2] - got["observations"][:, :2], axis=1)
    top = w >= np.quantile(w, 0.9)
    out = {"advantage_mean": float(adv.mean()), "weight_mean": float(w.mean()), "weight_median": float(np.median(w)),
           "weight_share_above_1": float((w > 1).mean()), "weight_share_clipped": float((w >= model.max_weight).mean()),
           "speed_all": float(speed.mean()), "speed_top_weights": float(speed[top].mean()),
           "actor_abs_action": float(np.abs(mean).mean()), "data_abs_action": float(np.abs(got["actions"]).mean())}
    task = TASKS[name]
    env = make_eval_env(cfg, task)
    options = {"reset_cell": np.array(start_cell(cfg, task.maze)), "goal_cell": np.array(goal_cell(cfg, task.maze))}
    gaussian = getattr(model.policy, "actor_type", "deterministic") == "gaussian"  # else sampled = mean
    for deterministic, tag in ((True, ""), (False, "_sampled"))[: 2 if gaussian else 1]:
        travel, up = [], []
        for ep in range(int(episodes)):
            o, _ = env.reset(seed=cfg.downstream.eval_seed + ep, options=options)
            start = o[:2].copy()
            for _ in range(int(steps)):
                a, _ = model.predict(o, deterministic=deterministic)
                o, _, term, trunc, _ = env.step(a)
                if term or trunc:
                    break
            travel.append(float(np.linalg.norm(o[:2] - start)))
            if task.body == "ant":
                up.append(float(torso_up_z(o[3:7])))
        out[f"travel{tag}_mean"] = float(np.mean(travel))
        if up:
            out[f"torso_up_z{tag}_mean"] = float(np.mean(up))
    env.close()
    return out


__all__ = ["ARMS", "TASKS", "ArmSpec", "actor_probe", "MazeConfig", "MazeTask", "register_arm", "run_maze"]
