"""Make the PointMaze datasets (D4RL's maze2d recipe) and time them against the bare env.

    python scripts/make_maze_data.py --out results/maze                      # U, Medium, Large, 1M each
    python scripts/make_maze_data.py --mazes UMaze --transitions 20000 --out scratch/maze --json scratch/maze.json

Each maze gets one long walk of a noisy waypoint PD controller to random goals, no resets
(:mod:`sb3_icvf.collect.maze`), cut into episodes of ``--episode-steps``. ``--format npz`` writes
``OUT/pointmaze-{maze}-v0.npz``; ``--format minari`` the Minari dataset ``maze/pointmaze-{maze}-v0`` under
``MINARI_DATASETS_PATH``; ``both`` (default) writes the same walk both ways. ``env_steps_per_second`` is
the same env stepped with random actions drawn beforehand, timed in the same run right after the walk:
``collect_over_env`` is the share left after the controller, planner and bookkeeping (noisy on a busy machine).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from sb3_icvf.collect import check_output
from sb3_icvf.collect.maze import (
    PointMazeCollectConfig,
    collect_pointmaze_stream,
    make_collect_env,
    write_pointmaze,
)
from sb3_icvf.data.io import write_json

FORMATS = ("npz", "minari", "both")


def env_steps_per_second(cfg: PointMazeCollectConfig, steps: int) -> float:
    """Steps/s of the collection env itself (random actions drawn before timing, no controller)."""
    env = make_collect_env(cfg.validated())
    actions = np.random.default_rng(0).uniform(-1, 1, size=(steps, 2)).astype(np.float32)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mazes", nargs="+", default=["UMaze", "Medium", "Large"])
    parser.add_argument("--transitions", type=int, default=1_000_000)
    parser.add_argument("--episode-steps", type=int, default=1000)
    parser.add_argument("--noise-std", type=float, default=0.5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--format", default="both", choices=FORMATS)
    parser.add_argument("--out", default="results/maze", help="folder of the .npz files")
    parser.add_argument("--env-steps", type=int, default=20_000, help="steps of the bare-env timing")
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--json", default=None, help="also write the results to this JSON file")
    args = parser.parse_args(argv)

    results: dict[str, dict] = {}
    for maze in args.mazes:
        cfg = PointMazeCollectConfig(
            maze=maze,
            transitions=args.transitions,
            episode_steps=args.episode_steps,
            noise_std=args.noise_std,
            seed=args.seed,
        ).validated()
        targets = []
        if args.format in ("npz", "both"):
            targets.append(("npz", Path(args.out) / f"pointmaze-{cfg.maze.lower()}-v0.npz"))
        if args.format in ("minari", "both"):
            targets.append(("minari", f"maze/pointmaze-{cfg.maze.lower()}-v0"))
        for fmt, out in targets:
            check_output(out, fmt, args.overwrite)  # fail before the walk, not after it
        arrays, metadata, env = collect_pointmaze_stream(cfg, progress=not args.no_progress)
        keys = (
            "env_id",
            "num_transitions",
            "num_episodes",
            "seconds",
            "steps_per_second",
            "goals_reached",
            "cells_visited",
            "cells_free",
            "mean_speed",
            "replans",
        )
        row: dict = {k: metadata[k] for k in keys}
        try:
            for fmt, out in targets:
                summary = write_pointmaze(arrays, metadata, env, out, fmt, overwrite=args.overwrite)
                row[f"{fmt}_out"] = summary["out"]
                row[f"{fmt}_write_seconds"] = summary["write_seconds"]
        finally:
            env.close()
        row["env_steps_per_second"] = round(env_steps_per_second(cfg, args.env_steps), 1)
        row["collect_over_env"] = round(row["steps_per_second"] / row["env_steps_per_second"], 3)
        results[cfg.maze] = row

    header = f"{'maze':<8} {'steps':>9} {'seconds':>8} {'steps/s':>8} {'env/s':>8} {'ratio':>6} {'goals':>6} {'cells':>7} {'speed':>7}"
    print(header)
    for maze, r in results.items():
        print(
            f"{maze:<8} {r['num_transitions']:>9} {r['seconds']:>8.1f} {r['steps_per_second']:>8.0f} "
            f"{r['env_steps_per_second']:>8.0f} {r['collect_over_env']:>6.2f} {r['goals_reached']:>6} "
            f"{r['cells_visited']:>3}/{r['cells_free']:<3} {r['mean_speed']:>7.4f}"
        )
    if args.json:
        write_json(args.json, results)
    return results


if __name__ == "__main__":
    main()
