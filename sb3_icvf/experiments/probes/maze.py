"""Probes of each maze arm's frozen phi(s) (the paper's AntMaze appendix): value probe against the exact
V*, state decoding and V(s, z, z) heatmaps; see ``sb3_icvf.experiments.maze.probes``. Usage:
``sb3-icvf probe maze --config zoo_configs/experiments/antmaze_cpu.yml [--out DIR] [--json PATH]
[--goals 10] [--states 20000] [--set KEY=VALUE]``."""

from __future__ import annotations

import argparse
from pathlib import Path

from sb3_icvf.experiments.probes import add_config_arguments, config_path, load_experiment_config

SUMMARY = "maze: each arm's frozen phi(s) against the exact V*, state decoding, V(s, z, z) heatmaps"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser, "maze experiment YAML")
    parser.add_argument("--out", default=None, help="folder for probes.md, probes.json and heatmaps (default results/<name>)")
    parser.add_argument("--json", default=None, help="also write the probe values here")
    parser.add_argument("--goals", type=int, default=10, help="random goals of the value probe (>= 1)")
    parser.add_argument("--states", type=int, default=20_000, help="dataset states probed (a fifth held out)")
    parser.add_argument("--decode-steps", type=int, default=3000, help="gradient steps of the state decoder")


def run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> dict[str, float]:
    from sb3_icvf.data.io import write_json
    from sb3_icvf.experiments.maze import MazeConfig, run_maze_probes

    path = config_path(args.config, parser)
    if args.goals < 1 or args.states < 10:
        parser.error("--goals must be >= 1 and --states >= 10")
    try:
        cfg = load_experiment_config(MazeConfig, path, args.set)
        out = args.out or f"results/{cfg.name}"
        result = run_maze_probes(cfg, out, goals=args.goals, states=args.states, decode_steps=args.decode_steps)
    except ValueError as err:
        parser.error(str(err))
    print(result["table"])
    if args.json:
        write_json(Path(args.json), result["probes"])
    print(f"probes in {out}/ (probes.md, probes.json, vzz_*.png)")
    return result["probes"]


__all__ = ["SUMMARY", "add_arguments", "run"]
