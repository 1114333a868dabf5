"""The maze experiment (the paper's Table 3, and PointMaze): pre-train on 1M observation-only frames,
learn one goal with IQL from 250k labelled transitions; see `sb3_icvf.experiments.maze`. Usage:
`python scripts/maze_icvf.py --config zoo_configs/experiments/antmaze_cpu.yml [--out DIR] [--workers N]
[--set downstream.alpha=10 --set seeds=[100] --set name=my_variant]` (dotted keys, YAML values)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sb3_icvf.experiments.common import apply_overrides  # noqa: E402
from sb3_icvf.experiments.maze import MazeConfig, run_maze  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--config", required=True, help="experiment YAML (zoo_configs/experiments/antmaze_*.yml)")
    parser.add_argument("--out", default=None, help="results folder (default results/<name>)")
    parser.add_argument("--workers", type=int, default=None, help="parallel processes (overrides the config)")
    parser.add_argument("--report-only", action="store_true",
                        help="rebuild the report from the finished units in OUT/runs (no training)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config entry")
    args = parser.parse_args(argv)
    path = Path(args.config)
    if not path.is_file():
        parser.error(f"config {path} does not exist")
    try:
        cfg = MazeConfig.from_dict(apply_overrides(yaml.safe_load(path.read_text()) or {}, args.set))
    except ValueError as err:
        parser.error(str(err))
    if args.workers is not None:
        cfg.workers = args.workers
    out = args.out or f"results/{cfg.name}"
    result = run_maze(cfg, out, report_only=args.report_only)
    print(result["table"])
    print(f"results in {out}/ (table.md, metrics.csv, summary.json, learning_curves.png)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
