"""The maze experiment (scripts/maze_icvf.py): the smoke config runs every stage, resumes, and bad
input (unknown dataset or arm, a goal inside a wall, a dataset of another layout) is a clear error."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")

from sb3_icvf.experiments import maze as mx  # noqa: E402
from sb3_icvf.experiments.common import read_metrics  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "zoo_configs" / "experiments" / "antmaze_smoke.yml"


def _smoke(tmp_path: Path, **over: object) -> mx.MazeConfig:
    cfg = mx.MazeConfig.from_yaml(SMOKE)
    cfg.cache_dir = str(tmp_path / "cache")
    for key, value in over.items():
        setattr(cfg, key, value)
    return cfg


def test_smoke_runs_writes_table3_layout_and_resumes(tmp_path: Path) -> None:
    cfg = _smoke(tmp_path)
    out = tmp_path / "out"
    result = mx.run_maze(cfg, out, log=lambda _: None)
    for name in ("config.yaml", "metrics.csv", "table.md", "learning_curves.png", "summary.json"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    for arm in cfg.arms:
        assert summary[f"antmaze-umaze-diverse/{arm}/n_seeds"] == 1
        assert 0.0 <= summary[f"antmaze-umaze-diverse/{arm}/mean"] <= 1.0
    table = (out / "table.md").read_text()
    assert table.splitlines()[0] == "| arm | antmaze-umaze-diverse | antmaze-umaze-diverse (mean over evaluations) |"
    rows = read_metrics(out / "metrics.csv")
    assert {r["arm"] for r in rows} == set(cfg.arms)
    assert sorted({int(r["step"]) for r in rows}) == [20, 40]  # learning curves: every eval_interval
    for r in rows:  # how far from the goal the episodes end and get, in cells of the shortest path
        assert 0.0 <= float(r["min_goal_cells"]) <= float(r["final_goal_cells"]) or float(r["success"]) > 0
    assert "antmaze-umaze-diverse/none/final_goal_cells" in json.loads((out / "summary.json").read_text())
    assert "Cells of the shortest path" in result["table"]
    # every finished unit keeps its model (for probes and diagnoses) and its rows (for another run folder), and no
    # partial files
    from sb3_icvf.algos import IQL

    finals = sorted((tmp_path / "cache" / "iql").glob("*.final.zip"))
    assert len(finals) == len(cfg.arms) * len(cfg.seeds)
    assert all(p.with_suffix(".json").is_file() for p in finals)
    assert not [p for p in (tmp_path / "cache" / "iql").iterdir() if not p.name.endswith((".final.zip", ".final.json"))]
    assert IQL.load(finals[0], device="cpu").num_timesteps == cfg.downstream.steps
    # a second run reuses every cached stage and unit (same keys) and gives the same table
    again = mx.run_maze(cfg, out, log=lambda _: None)
    assert again["table"] == result["table"]
    assert mx.run_maze(cfg, out, log=lambda _: None, report_only=True)["table"] == result["table"]
    assert "curve_mean" in " ".join(json.loads((out / "summary.json").read_text()))
    import yaml

    frozen = yaml.safe_load((out / "config.yaml").read_text())["code"]
    assert set(frozen) == {"commit", "code"}  # the run records its provenance (never part of a key)
    other = mx.MazeConfig.from_dict({**cfg.to_dict(), "code": {**frozen, "code": "0" * 12}})
    assert mx.pretrain_path(other, "antmaze-umaze-diverse", "icvf", 0) == mx.pretrain_path(
        mx.MazeConfig.from_dict({**cfg.to_dict(), "code": frozen}), "antmaze-umaze-diverse", "icvf", 0)
    cfg.seeds = [0, 7]
    with pytest.raises(FileNotFoundError, match="have not run yet"):
        mx.run_maze(cfg, out, log=lambda _: None, report_only=True)
    # a run still going (or stopped) reports what has finished when asked, naming what has not
    logs: list[str] = []
    partial = mx.run_maze(cfg, out, log=logs.append, report_only=True, allow_missing=True)
    assert "(n=1)" in partial["table"] and any("antmaze-umaze-diverse-none-s7.json" in m for m in logs)
    assert partial["summary"]["antmaze-umaze-diverse/none/n_seeds"] == 1
    cfg.seeds = [7]
    with pytest.raises(FileNotFoundError, match="none has"):
        mx.run_maze(cfg, out, log=lambda _: None, report_only=True, allow_missing=True)


def test_labelled_data_relabel_terminates_at_the_goal(tmp_path: Path) -> None:
    cfg = _smoke(tmp_path)
    mx.collect_one(cfg.to_dict(), "antmaze-umaze-diverse")
    sub = mx.labelled_data(cfg, "antmaze-umaze-diverse", "none", seed=0)
    full = mx.labelled_data(cfg, "antmaze-umaze-diverse", "oracle", seed=0)
    assert len(sub) >= cfg.downstream.transitions and len(full) == cfg.data.transitions
    assert set(np.unique(full.rewards)) <= {-1.0, 0.0}
    np.testing.assert_array_equal(full.terminations, full.rewards == 0.0)  # absorbing on arrival
    goal = mx.goal_xy(cfg, mx.TASKS["antmaze-umaze-diverse"])
    batch = full.get(np.flatnonzero(full.terminations))
    assert np.all(np.linalg.norm(batch["next_observations"][:, :2] - goal, axis=1) <= 0.45)


def test_rlv_arm_adds_every_frame_with_inferred_actions_and_the_task_reward(tmp_path: Path) -> None:
    cfg = _smoke(tmp_path)
    mx.collect_one(cfg.to_dict(), "antmaze-umaze-diverse")
    sub = mx.labelled_data(cfg, "antmaze-umaze-diverse", "none", seed=0)
    rlv = mx.labelled_data(cfg, "antmaze-umaze-diverse", "rlv", seed=0)
    full = mx.load_dataset(cfg, "antmaze-umaze-diverse")
    assert len(rlv) == len(sub) + len(full.passive().transition_indices)
    assert set(np.unique(rlv.rewards)) <= {-1.0, 0.0}  # the task's goal reward, relabelled as for the others
    np.testing.assert_array_equal(rlv.terminations, rlv.rewards == 0.0)
    acts = rlv.actions[len(sub):]
    assert np.isfinite(acts).all() and acts.shape[1] == sub.actions.shape[1]
    assert mx.ARMS["rlv"].representation is None  # nothing to pre-train


def test_v_only_placement_puts_phi_in_place_of_v_first_layers(tmp_path: Path) -> None:
    cfg = _smoke(tmp_path)
    cfg_dict = cfg.to_dict()
    mx.collect_one(cfg_dict, "antmaze-umaze-diverse")
    mx.pretrain_one(cfg_dict, "antmaze-umaze-diverse", "icvf", 0)
    kw = mx.policy_kwargs_for(cfg, "antmaze-umaze-diverse", "icvf", 0)
    assert kw["net_arch"] == {"pi": [256, 256], "qf": [256, 256], "vf": []}
    assert kw["share_features_extractor"] is False
    assert "spec" in kw["features_extractor_kwargs"]  # Algo.load works without the checkpoint
    assert mx.policy_kwargs_for(cfg, "antmaze-umaze-diverse", "none", 0) == {"net_arch": [256, 256]}


def test_bad_input_is_named(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown dataset 'antmaze-giant-diverse'.*antmaze-medium-diverse"):
        mx.MazeConfig(datasets=["antmaze-giant-diverse"])
    with pytest.raises(ValueError, match="unknown arm 'rlv_giant'.*icvf_no_intent"):
        mx.MazeConfig(arms=["none", "rlv_giant"])
    with pytest.raises(ValueError, match=r"goal cell of Medium \[0, 0\] lies inside a wall"):
        mx.MazeConfig.from_dict({"datasets": ["antmaze-medium-play"], "downstream": {"goal_cells": {"Medium": [0, 0]}}})
    with pytest.raises(ValueError, match="outside the UMaze maze"):
        mx.MazeConfig.from_dict({"datasets": ["pointmaze-umaze"], "downstream": {"start_cell": [9, 9]}})
    with pytest.raises(ValueError, match="unknown downstream keys"):
        mx.MazeConfig.from_dict({"downstream": {"alfa": 1}})
    with pytest.raises(ValueError, match=r"unknown downstream.iql keys \['expectil'\]: IQL does not take them"):
        mx.MazeConfig.from_dict({"downstream": {"iql": {"expectil": 0.9}}})
    with pytest.raises(ValueError, match=r"downstream.iql sets \['seed'\], which the experiment sets itself"):
        mx.MazeConfig.from_dict({"downstream": {"iql": {"seed": 1}}})
    with pytest.raises(ValueError, match="pretrain settings of method 'icvf'.*hiden_dims"):
        mx.MazeConfig.from_dict({"pretrain": {"icvf": {"hiden_dims": [8]}}})
    with pytest.raises(ValueError, match="unknown methods \\['byol'\\]"):
        mx.MazeConfig.from_dict({"pretrain": {"methods": {"byol": {}}}})
    with pytest.raises(FileNotFoundError, match="not collected yet"):
        mx.load_dataset(_smoke(tmp_path), "antmaze-umaze-diverse")
    from sb3_icvf.data.offline import OfflineDataset

    n = 20
    point_like = OfflineDataset.from_arrays(
        np.zeros((n, 4), np.float32), np.zeros((n, 2), np.float32), np.zeros(n, np.float32),
        np.zeros(n, bool), next_observations=np.zeros((n, 4), np.float32),
    )
    with pytest.raises(ValueError, match=r"do not fit the ant maze env \(29,\)"):
        mx.check_layout(point_like, mx.TASKS["antmaze-medium-diverse"], "that dataset")


def test_evaluation_samples_the_actor_when_asked() -> None:
    """``eval_deterministic: false`` evaluates sampled actions (the mean action's averaged gait can stand still)."""

    class Recorder:
        def __init__(self) -> None:
            self.flags: set[bool] = set()

        def predict(self, obs: np.ndarray, deterministic: bool = False) -> tuple[np.ndarray, None]:
            self.flags.add(deterministic)
            return np.zeros((len(obs), 8), np.float32), None

    for flag in (True, False):
        cfg = mx.MazeConfig.from_dict({"datasets": ["antmaze-umaze-diverse"], "downstream": {"eval_deterministic": flag}})
        model = Recorder()
        result = mx.evaluate(model, cfg, "antmaze-umaze-diverse", episodes=1)
        assert model.flags == {flag}
        assert result["episode_steps"] == mx.EPISODE_STEPS["ant"]["UMaze"]
    with pytest.raises(ValueError, match="eval_deterministic must be true or false"):
        mx.MazeConfig.from_dict({"downstream": {"eval_deterministic": "no"}})


def test_script_rejects_unknown_keys_and_missing_config(tmp_path: Path) -> None:
    from scripts import maze_icvf

    with pytest.raises(SystemExit):
        maze_icvf.main(["--config", str(tmp_path / "missing.yml")])
    with pytest.raises(SystemExit):
        maze_icvf.main(["--config", str(SMOKE), "--set", "downstream.alfa=1"])


@pytest.mark.parametrize("name", ["antmaze_smoke", "antmaze_cpu", "antmaze_paper", "antmaze_dims", "pointmaze_cpu", "pointmaze_umaze_cpu"])
def test_shipped_configs_parse(name: str) -> None:
    cfg = mx.MazeConfig.from_yaml(ROOT / "zoo_configs" / "experiments" / f"{name}.yml")
    assert cfg.name == name


def test_probes_on_the_smoke_config(tmp_path: Path) -> None:
    from scripts import maze_probes

    out, js = tmp_path / "probes", tmp_path / "p.json"
    assert maze_probes.main(["--config", str(SMOKE), "--out", str(out), "--json", str(js), "--states", "600",
                             "--goals", "3", "--decode-steps", "50", "--set", f"cache_dir={tmp_path / 'cache'}"]) == 0
    probes = json.loads(js.read_text())
    for arm in ("raw_state", "random_init", "icvf"):
        assert probes[f"{arm}_value_abs_error"] >= 0.0
        assert 0.0 <= probes[f"{arm}_grad_alignment"] <= 1.0
        assert probes[f"{arm}_decode_xy_rel_error"] >= 0.0
    assert (out / "vzz_antmaze-umaze-diverse_icvf.png").stat().st_size > 5_000
    assert "value_abs_error" in (out / "probes.md").read_text()
    with pytest.raises(SystemExit):
        maze_probes.main(["--config", str(SMOKE), "--goals", "0"])


def test_comparison_methods_are_arms(tmp_path: Path) -> None:
    cfg = _smoke(tmp_path, arms=["vip", "cpc"])
    cfg.pretrain.steps = 5
    cfg_dict = cfg.to_dict()
    mx.collect_one(cfg_dict, "antmaze-umaze-diverse")
    for arm, alpha in (("vip", 10.0), ("cpc", 1.0)):  # the paper's AntMaze alpha per method
        assert mx.arm_setting(cfg.downstream, arm)["alpha"] == alpha
        ckpt = mx.pretrain_one(cfg_dict, "antmaze-umaze-diverse", arm, 0)
        from sb3_icvf.checkpoint import load_checkpoint

        assert load_checkpoint(ckpt)["method"] == arm
        kw = mx.policy_kwargs_for(cfg, "antmaze-umaze-diverse", arm, 0)
        assert kw["features_extractor_kwargs"]["spec"]["method"] == arm
    assert mx.arm_setting(cfg.downstream, "icvf")["alpha"] == 100.0


def test_maze_steps_set_each_maze_apart_and_keep_unit_keys(tmp_path: Path) -> None:
    base = _smoke(tmp_path).to_dict()
    per_maze = mx.MazeConfig.from_dict({**base, "downstream": {**base["downstream"], "maze_steps": {"UMaze": 70}}})
    flat = mx.MazeConfig.from_dict({**base, "downstream": {**base["downstream"], "steps": 70}})
    assert mx.arm_setting(per_maze.downstream, "none", "UMaze")["steps"] == 70
    assert mx.arm_setting(per_maze.downstream, "none", "Large")["steps"] == base["downstream"]["steps"]
    # a unit trained for 70 steps is the same unit whichever way the config said 70
    for arm in ("none", "icvf"):
        assert mx.unit_key(per_maze, "antmaze-umaze-diverse", arm, 0) == mx.unit_key(flat, "antmaze-umaze-diverse", arm, 0)
    assert mx.unit_key(per_maze, "antmaze-umaze-diverse", "none", 0) != mx.unit_key(
        mx.MazeConfig.from_dict(base), "antmaze-umaze-diverse", "none", 0)
    assert "IQL 70 steps" in mx.summarise(per_maze, [])[1]
    two = mx.MazeConfig.from_dict({**per_maze.to_dict(), "datasets": ["antmaze-umaze-diverse", "antmaze-large-diverse"]})
    assert f"antmaze-large-diverse: {base['downstream']['steps']}" in mx.summarise(two, [])[1]
    # an arm's own steps win over its maze's
    arm_first = {**base["downstream"], "maze_steps": {"UMaze": 70}, "arm_settings": {"none": {"steps": 9}}}
    assert mx.arm_setting(mx.DownstreamConfig(**arm_first), "none", "UMaze")["steps"] == 9
    with pytest.raises(ValueError, match="maze of downstream.maze_steps"):
        mx.DownstreamConfig(maze_steps={"Huge": 10})
    with pytest.raises(ValueError, match="positive integer"):
        mx.DownstreamConfig(maze_steps={"Large": 0})
    with pytest.raises(ValueError, match="positive integer"):
        mx.DownstreamConfig(maze_steps={"Large": True})  # YAML's `true` is not a step count


def test_goal_cells_away_counts_cells_of_the_shortest_path() -> None:
    from envs.maze import maze_grid

    grid = maze_grid("UMaze", "point")
    goal = mx.GOAL_CELLS["UMaze"]
    at_goal = grid.cell_to_xy(goal)
    start = grid.cell_to_xy(mx.START_CELL)
    d = mx.goal_cells_away(grid, goal, np.stack([at_goal, start]))
    assert d[0] == 0 and d[1] == grid.distances_from(goal)[mx.START_CELL]
    assert d[1] > 2  # UMaze's path bends around the wall, longer than the straight line
    wall = grid.cell_to_xy((0, 0))  # a wall cell counts as its nearest free cell
    assert np.isfinite(mx.goal_cells_away(grid, goal, wall[None])).all()


def test_actor_probe_reports_weights_and_the_walk(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """scripts/maze_actor_probe.py: the advantage weights on the data and how far the actor walks."""
    from sb3_icvf.algos import IQL
    from sb3_icvf.data.offline import OfflineDataset

    cfg = mx.MazeConfig.from_dict({"datasets": ["antmaze-umaze-diverse"], "seeds": [0]})
    env = mx.make_eval_env(cfg, mx.TASKS["antmaze-umaze-diverse"])
    rng = np.random.default_rng(0)
    n = 64
    data = OfflineDataset.from_arrays(
        rng.normal(size=(n, 29)).astype(np.float32), rng.uniform(-1, 1, (n, 8)).astype(np.float32),
        -np.ones(n, np.float32), np.zeros(n, bool), next_observations=rng.normal(size=(n, 29)).astype(np.float32),
    )
    model = IQL("MlpPolicy", env, dataset=data, seed=0, device="cpu", batch_size=16, temperature=10.0)
    model.learn(5)
    path = tmp_path / "model.zip"
    model.save(path)
    result = mx.actor_probe(model, cfg, "antmaze-umaze-diverse", data, batch=32, episodes=1, steps=10)
    assert 0.0 <= result["weight_share_clipped"] <= result["weight_share_above_1"] <= 1.0
    assert result["weight_mean"] > 0 and result["travel_mean"] >= 0.0 and -1.0 <= result["torso_up_z_mean"] <= 1.0
    assert "travel_sampled_mean" not in result  # the default actor is deterministic: sampling = its mean
    gauss = IQL("MlpPolicy", env, dataset=data, seed=0, device="cpu", batch_size=16, policy_kwargs={"actor": "gaussian"})
    gauss.learn(5)
    both = mx.actor_probe(gauss, cfg, "antmaze-umaze-diverse", data, batch=32, episodes=1, steps=10)
    assert both["travel_sampled_mean"] >= 0.0 and -1.0 <= both["torso_up_z_sampled_mean"] <= 1.0
    assert result["data_abs_action"] == pytest.approx(np.abs(data.actions).mean(), rel=0.5)
    class Empty:
        def __len__(self) -> int:
            return 0

    with pytest.raises(ValueError, match="non-empty"):
        mx.actor_probe(model, cfg, "antmaze-umaze-diverse", Empty())  # type: ignore[arg-type]
    import importlib.util

    spec = importlib.util.spec_from_file_location("maze_actor_probe", ROOT / "scripts" / "maze_actor_probe.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    with pytest.raises(SystemExit):
        script.main(["--config", str(tmp_path / "missing.yaml"), "--model", str(path)])
    config = tmp_path / "config.yaml"
    config.write_text("datasets: [antmaze-umaze-diverse]\n")
    assert script.main(["--config", str(config), "--model", str(path), "--arm", "rlv_giant"]) == 2
    assert "unknown arm 'rlv_giant'" in capsys.readouterr().err
    assert script.main(["--config", str(config), "--model", str(path), "--dataset", "antmaze-giant"]) == 2
    assert "unknown dataset 'antmaze-giant'" in capsys.readouterr().err


def test_pretrain_seed_lets_a_subset_of_seeds_share_the_whole_runs_icvf() -> None:
    whole = mx.MazeConfig.from_dict({"datasets": ["antmaze-umaze-diverse"], "seeds": [0, 1, 2],
                                     "pretrain": {"per_seed": False}})
    path = mx.pretrain_path(whole, "antmaze-umaze-diverse", "icvf", 2)
    assert path == mx.pretrain_path(whole, "antmaze-umaze-diverse", "icvf", 0)  # one shared pre-training
    assert whole.pretrain.run_seeds(whole.seeds) == [0]
    subset = mx.MazeConfig.from_dict({**whole.to_dict(), "seeds": [2]})
    assert mx.pretrain_path(subset, "antmaze-umaze-diverse", "icvf", 2) != path  # the pitfall: its own seed 2
    pinned = mx.MazeConfig.from_dict({**subset.to_dict(), "pretrain": {"per_seed": False, "seed": 0}})
    assert mx.pretrain_path(pinned, "antmaze-umaze-diverse", "icvf", 2) == path
    assert pinned.pretrain.run_seeds(pinned.seeds) == [0]
    per_seed = mx.MazeConfig.from_dict({**whole.to_dict(), "pretrain": {"per_seed": True, "seed": 5}})
    assert per_seed.pretrain.run_seeds([0, 1]) == [0, 1]  # per_seed: every seed pre-trains its own
    for bad in ("0", True, 1.5):
        with pytest.raises(ValueError, match="pretrain.seed"):
            mx.MazeConfig.from_dict({"pretrain": {"seed": bad}})
