"""The maze experiment (the paper's Table 3, and PointMaze): pre-train on 1M observation-only frames,
learn one goal with IQL from 250k labelled transitions; see `sb3_icvf.experiments.maze`. Usage:
`python scripts/maze_icvf.py --config zoo_configs/experiments/antmaze_cpu.yml [--out DIR] [--workers N]
[--set downstream.alpha=10 --set seeds=[100] --set name=my_variant] [--report-only [--allow-missing]]`
(dotted keys, YAML values)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sb3_icvf.experiments.common import run_experiment_script  # noqa: E402
from sb3_icvf.experiments.maze import MazeConfig, run_maze  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    return run_experiment_script(argv, __doc__, MazeConfig, run_maze,
                                 "table.md, metrics.csv, summary.json, learning_curves.png", report_only=True,
                                 allow_missing=True)


if __name__ == "__main__":
    raise SystemExit(main())
