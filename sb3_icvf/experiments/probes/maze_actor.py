"""Why a maze IQL actor does or does not move (see ``sb3_icvf.experiments.maze.actor_probe``): its advantage
weights on the arm's labelled data and its walk from the start cell. Usage:
``sb3-icvf probe maze_actor --config RUN/config.yaml --model MODEL.zip [--dataset NAME] [--arm oracle]
[--seed 100] [--json PATH] [--set KEY=VALUE]`` (the model: a unit's checkpoint, saved at each evaluation)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from sb3_icvf.experiments.probes import add_config_arguments, config_path, load_experiment_config

SUMMARY = "maze: a trained IQL actor's advantage weights on its labelled data and its walk from the start"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser, "the run's config.yaml (or a maze experiment YAML)")
    parser.add_argument("--model", required=True, help="a saved IQL model (.zip)")
    parser.add_argument("--dataset", default=None, help="dataset name (default: the config's first)")
    parser.add_argument("--arm", default="oracle", help="whose labelled data the weights are computed on")
    parser.add_argument("--seed", type=int, default=100, help="the unit's seed (picks its subsample)")
    parser.add_argument("--json", default=None, help="also write the numbers here")


def run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> dict[str, Any]:
    """The probe's numbers; an unknown dataset or arm is a ValueError (one line, exit status 2)."""
    from sb3_icvf.algos import IQL
    from sb3_icvf.data.io import write_json
    from sb3_icvf.experiments.maze import ARMS, TASKS, MazeConfig, actor_probe, labelled_data, make_eval_env

    path = config_path(args.config, parser)
    if not Path(args.model).is_file():
        parser.error(f"model {args.model} does not exist")
    cfg = load_experiment_config(MazeConfig, path, args.set)
    name = args.dataset or cfg.datasets[0]
    if name not in TASKS:
        raise ValueError(f"unknown dataset {name!r}; valid: {', '.join(sorted(TASKS))}")
    if args.arm not in ARMS:
        raise ValueError(f"unknown arm {args.arm!r}; valid: {', '.join(sorted(ARMS))}")
    model = IQL.load(args.model, env=make_eval_env(cfg, TASKS[name]), device="cpu")
    result = actor_probe(model, cfg, name, labelled_data(cfg, name, args.arm, args.seed))
    print(json.dumps(result, indent=2))
    if args.json:
        write_json(Path(args.json), result)
    return result


__all__ = ["SUMMARY", "add_arguments", "run"]
