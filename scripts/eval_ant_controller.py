"""Evaluate the ant controller as a goal reacher: planner waypoints to far goals in the AntMaze mazes.

    python scripts/eval_ant_controller.py --episodes 50 --json results/ant/eval.json
    python scripts/eval_ant_controller.py --controller results/ant/ant_controller.pt --mazes UMaze

Per maze, episode ``i`` (seed ``seed + i``) starts in a random free cell and is given a random free goal
cell at least half the maze's largest BFS distance from it; success is reaching it (within 0.45, the
env's radius) inside the env's time limit (UMaze 700 steps, Medium and Large 1000) or ``--budget``.
Writes ``{maze}_goal_success`` (``umaze_goal_success``, ``medium_goal_success``, ``large_goal_success``)
with the per-maze details.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from sb3_icvf.collect.ant_controller import DEFAULT_CONTROLLER_PATH, AntController
from sb3_icvf.collect.antmaze import evaluate_goal_reaching
from sb3_icvf.data.io import write_json

EVAL_MAZES: tuple[str, ...] = ("UMaze", "Medium", "Large")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the evaluation, print a table and optionally write JSON."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--controller", type=Path, default=DEFAULT_CONTROLLER_PATH)
    p.add_argument("--mazes", nargs="+", default=list(EVAL_MAZES), help=f"subset of {EVAL_MAZES}")
    p.add_argument("--budget", type=int, default=None, help="step budget (default: the env's time limit)")
    p.add_argument("--noise", type=float, default=0.0, help="action noise std during evaluation")
    p.add_argument(
        "--smoothing", type=float, default=0.0, help="share of the last commanded direction kept each step"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    if args.episodes <= 0:
        p.error(f"--episodes must be positive, got {args.episodes}")
    if not 0.0 <= args.smoothing < 1.0:
        p.error(f"--smoothing must be in [0, 1), got {args.smoothing}")
    if args.budget is not None and args.budget <= 0:
        p.error(f"--budget must be positive, got {args.budget}")
    unknown = [m for m in args.mazes if m.lower() not in {e.lower() for e in EVAL_MAZES}]
    if unknown:
        p.error(f"unknown mazes {unknown}; valid: {', '.join(EVAL_MAZES)}")
    mazes = [next(e for e in EVAL_MAZES if e.lower() == m.lower()) for m in args.mazes]

    controller = AntController.load(args.controller)
    result: dict[str, Any] = {
        "controller": str(args.controller),
        "controller_info": controller.info,
        "episodes": args.episodes,
        "seed": args.seed,
        "noise": args.noise,
        "smoothing": args.smoothing,
    }
    print(f"{'maze':<8} {'success':>8} {'episodes':>8} {'budget':>7} {'flipped':>7} {'steps':>7} {'s':>6}")
    for maze in mazes:
        t0 = time.perf_counter()
        r = evaluate_goal_reaching(
            controller,
            maze,
            args.episodes,
            seed=args.seed,
            budget=args.budget,
            noise=args.noise,
            smoothing=args.smoothing,
        )
        r["seconds"] = time.perf_counter() - t0
        result[f"{maze.lower()}_goal_success"] = r["goal_success"]
        result[maze.lower()] = r
        steps = f"{r['mean_steps_to_goal']:.0f}" if r["mean_steps_to_goal"] is not None else "-"
        print(
            f"{maze:<8} {r['goal_success']:>8.2f} {r['episodes']:>8} {r['budget']:>7} {r['flipped']:>7} "
            f"{steps:>7} {r['seconds']:>6.0f}",
            flush=True,
        )
    if args.json is not None:
        write_json(args.json, result)
    return result


if __name__ == "__main__":
    main()
