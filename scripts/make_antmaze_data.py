"""Make the AntMaze "play" and "diverse" datasets: the ant controller driven through the planner's waypoints.

    python scripts/make_antmaze_data.py                                  # Medium, Large x play, diverse; 1M each
    python scripts/make_antmaze_data.py --mazes Medium --kinds diverse --transitions 1000000 --minari
    python scripts/make_antmaze_data.py --transitions 2000 --out-dir /tmp/am --json /tmp/am.json   # quick

Each dataset is written as ``OUT_DIR/antmaze-{maze}-{kind}.npz`` (an OfflineDataset; PassiveDataset reads
its observations) and, with ``--minari``, as the local Minari dataset ``sb3_icvf/antmaze-{maze}-{kind}-v0``
(under ``MINARI_DATASETS_PATH``). Prints one row per dataset with its collection rate (env steps/s,
writing excluded) and goals reached.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from sb3_icvf.collect.ant_controller import DEFAULT_CONTROLLER_PATH, AntController
from sb3_icvf.collect.antmaze import DATASET_KINDS, PLAY_TASKS, AntMazeCollectConfig, collect_antmaze
from sb3_icvf.data.io import write_json


def dataset_name(maze: str, kind: str) -> str:
    """``antmaze-{maze}-{kind}`` in lower case, e.g. ``antmaze-medium-diverse``."""
    return f"antmaze-{maze.lower()}-{kind}"


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Collect each requested dataset, print a table and optionally write a JSON summary."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--mazes", nargs="+", default=["Medium", "Large"], help=f"of {list(PLAY_TASKS)}")
    p.add_argument("--kinds", nargs="+", default=list(DATASET_KINDS), choices=DATASET_KINDS)
    p.add_argument("--transitions", type=int, default=1_000_000)
    p.add_argument("--episode-steps", type=int, default=1000)
    p.add_argument("--noise", type=float, default=0.2, help="std of the Gaussian action noise")
    p.add_argument(
        "--smoothing", type=float, default=0.0, help="share of the last commanded direction kept each step"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--controller", type=Path, default=DEFAULT_CONTROLLER_PATH)
    p.add_argument("--out-dir", type=Path, default=Path("results/antmaze"))
    p.add_argument("--minari", action="store_true", help="also write local Minari datasets")
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)

    # Validate every config (unknown mazes, bad counts) before collecting anything.
    configs = []
    for maze in args.mazes:
        for kind in args.kinds:
            cfg = AntMazeCollectConfig(
                maze=maze,
                kind=kind,
                transitions=args.transitions,
                episode_steps=args.episode_steps,
                noise=args.noise,
                smoothing=args.smoothing,
                seed=args.seed,
                controller=str(args.controller),
            )
            try:
                configs.append(cfg.validated())
            except ValueError as exc:
                p.error(str(exc))
    controller = AntController.load(args.controller)

    rows = []
    print(
        f"{'dataset':<24} {'transitions':>11} {'episodes':>8} {'goals':>6} {'flipped':>7} {'steps/s':>8} {'write s':>8}"
    )
    for cfg in configs:
        name = dataset_name(cfg.maze, cfg.kind)
        t0 = time.perf_counter()
        summary = collect_antmaze(
            cfg,
            npz=args.out_dir / f"{name}.npz",
            minari_id=f"sb3_icvf/{name}-v0" if args.minari else None,
            overwrite=args.overwrite,
            progress=not args.no_progress,
            controller=controller,
        )
        total = time.perf_counter() - t0
        rate = summary["num_transitions"] / summary["collect_seconds"]
        row = {
            "dataset": name,
            **{
                k: summary[k]
                for k in (
                    "env_id",
                    "num_transitions",
                    "num_episodes",
                    "goals_reached",
                    "flipped_episodes",
                    "npz",
                    "minari",
                )
            },
            "collect_seconds": summary["collect_seconds"],
            "collect_steps_per_s": rate,
            "write_seconds": total - summary["collect_seconds"],
        }
        rows.append(row)
        print(
            f"{name:<24} {row['num_transitions']:>11} {row['num_episodes']:>8} {row['goals_reached']:>6} "
            f"{row['flipped_episodes']:>7} {rate:>8.0f} {row['write_seconds']:>8.1f}",
            flush=True,
        )
    result = {"controller": str(args.controller), "noise": args.noise, "seed": args.seed, "datasets": rows}
    if args.json is not None:
        write_json(args.json, result)
    return result


if __name__ == "__main__":
    main()
