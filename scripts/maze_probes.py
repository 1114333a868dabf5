"""Probes of each maze arm's frozen phi(s) (the paper's AntMaze appendix): value probe against the exact
V*, state decoding and V(s, z, z) heatmaps; see `sb3_icvf.experiments.maze.probes`. The same command as
`sb3-icvf probe maze --config zoo_configs/experiments/antmaze_cpu.yml [--out DIR] [--json PATH]
[--goals 10] [--states 20000] [--set KEY=VALUE]`."""

import sys

from sb3_icvf.cli import main as cli


def main(argv: list[str] | None = None) -> int:
    return cli(["probe", "maze", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
