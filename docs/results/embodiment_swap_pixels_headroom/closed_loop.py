"""Does a unit's actor fail on the expert's states or on its own? For each finished unit: how its deterministic
action follows the data's expert on expert states it never trained on (the expert's own episodes on the
evaluation seeds), and on the states its own rollouts reach (the same seeds, every step labelled by what the
expert would do there). A policy that copies the expert on the expert's states and not on its own drifts off
the data's states (covariate shift): the failing link is then coverage, not what the encoder reads.

Usage: ``python closed_loop.py --config CONFIG [--set KEY=VALUE ...] [--episodes 10] --unit LABEL=MODEL.zip
[...] --json OUT.json``. Per unit and action dimension: the correlation with the expert's action and the mean
absolute gap, on the expert's states (``expert_states``) and on the unit's own (``own_states``, with how often it
stalls where the expert drives: ``stall_share``), with both rollouts' mean ``eval_score``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from sb3_icvf.collect.sweep import make_policy
from sb3_icvf.data.io import write_json
from sb3_icvf.experiments import embodiment_swap as es
from sb3_icvf.experiments.framework.config import load_config
from sb3_icvf.experiments.probes import config_path


def rollouts(env: Any, cfg: Any, episodes: int,
             model: Any | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[float]]:
    """``episodes`` episodes on the evaluation seeds, driven by ``model`` (None: by the data's expert). Returns the
    visited observations, the model's actions there (the expert's when ``model`` is None), the expert's label of
    every visited state and the episodes' final scores."""
    expert_name = cfg.data.experts.get(es.TARGET, "expert")
    seen, played, labels, scores = [], [], [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=cfg.downstream.eval_seed + i)
        expert = make_policy(expert_name, env, seed=i)  # reads the env's state; a fresh plan per episode
        done, info = False, {}
        while not done:
            label = np.asarray(expert(obs), dtype=np.float32)
            action = label if model is None else model.predict(obs[None], deterministic=True)[0][0]
            seen.append(obs)
            labels.append(label)
            played.append(np.asarray(action, dtype=np.float32))
            obs, _, term, trunc, info = env.step(action)
            done = term or trunc
        scores.append(float(info["eval_score"]))
    return np.stack(seen), np.stack(played), np.stack(labels), scores


def follow(actions: np.ndarray, labels: np.ndarray) -> dict[str, list[float | None]]:
    """Per action dimension: correlation with the expert's label (None where either is constant), mean |gap|."""
    corr = [float(np.corrcoef(actions[:, d], labels[:, d])[0, 1])
            if actions[:, d].std() > 1e-8 and labels[:, d].std() > 1e-8 else None for d in range(labels.shape[1])]
    return {"corr": corr, "mean_abs_gap": np.abs(actions - labels).mean(0).tolist()}


def stalls(actions: np.ndarray, labels: np.ndarray) -> dict[str, float]:
    """How often the unit stands still where the expert would drive: the share of steps with speed (dimension 0)
    below 0.1 in size while the expert's label is above 0.3, and how often the two drive opposite ways (both above
    0.1). A clone that averages the expert's forwards and backwards stalls between them."""
    played, wanted = np.abs(actions[:, 0]), np.abs(labels[:, 0])
    opposite = (np.sign(actions[:, 0]) != np.sign(labels[:, 0])) & (played > 0.1) & (wanted > 0.1)
    return {"stall_share": float(np.mean((played < 0.1) & (wanted > 0.3))), "opposite_share": float(np.mean(opposite))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--unit", action="append", default=[], metavar="LABEL=MODEL.zip", required=True)
    parser.add_argument("--json", required=True)
    args = parser.parse_args(argv)
    if args.episodes <= 0:
        parser.error(f"--episodes must be positive, got {args.episodes}")
    th.set_num_threads(1)
    cfg = load_config(es.SwapConfig, config_path(args.config, parser), args.overrides)  # a path or a config name
    units = {}
    for item in args.unit:
        label, _, path = item.partition("=")
        if not Path(path).is_file():
            parser.error(f"--unit {label}: no model at {path}")
        units[label] = Path(path)
    env = es.make_env(cfg.data)
    states, _, labels, expert_scores = rollouts(env, cfg, args.episodes, None)
    out: dict[str, Any] = {"config": args.config, "overrides": args.overrides, "episodes": args.episodes,
                           "expert_score": float(np.mean(expert_scores)), "units": {}}
    from sb3_icvf.algos import CQLSAC, IQL

    for label, path in units.items():
        model = (CQLSAC if "cqlsac" in path.parent.name else IQL).load(path, env=env, device="cpu")
        model.policy.set_training_mode(False)
        on_expert = model.predict(states, deterministic=True)[0]
        _, own, own_labels, own_scores = rollouts(env, cfg, args.episodes, model)
        out["units"][label] = {"expert_states": follow(on_expert, labels), "own_states": {**follow(own, own_labels), **stalls(own, own_labels)},
                               "own_score": float(np.mean(own_scores)), "own_steps": len(own)}
        print(label, json.dumps(out["units"][label]), flush=True)
    env.close()
    write_json(Path(args.json), out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
