"""The maze experiment (the paper's Table 3, and PointMaze): pre-train on 1M observation-only frames,
learn one goal with IQL from 250k labelled transitions; see `sb3_icvf.experiments.maze`. The same command as
`sb3-icvf experiment run maze --config antmaze_cpu [--out DIR] [--workers N]
[--set downstream.alpha=10 --set seeds=[100] --set name=my_variant] [--report-only [--allow-missing]]`
(dotted keys, YAML values)."""

import sys

from sb3_icvf.cli import experiment_script


def main(argv: list[str] | None = None) -> int:
    return experiment_script("maze", argv)


if __name__ == "__main__":
    sys.exit(main())
