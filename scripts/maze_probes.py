"""Probes of each maze arm's frozen phi(s) (the paper's AntMaze appendix): value probe against the exact
V*, state decoding and V(s, z, z) heatmaps; see `sb3_icvf.experiments.maze_probes`. Usage:
`python scripts/maze_probes.py --config zoo_configs/experiments/antmaze_cpu.yml [--out DIR] [--json PATH]
[--goals 10] [--states 20000] [--set KEY=VALUE]`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sb3_icvf.data.io import write_json  # noqa: E402
from sb3_icvf.experiments.common import apply_overrides  # noqa: E402
from sb3_icvf.experiments.maze import MazeConfig  # noqa: E402
from sb3_icvf.experiments.maze_probes import run_maze_probes  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--config", required=True, help="maze experiment YAML")
    parser.add_argument("--out", default=None, help="folder for probes.md, probes.json and heatmaps (default results/<name>)")
    parser.add_argument("--json", default=None, help="also write the probe values here")
    parser.add_argument("--goals", type=int, default=10, help="random goals of the value probe (>= 1)")
    parser.add_argument("--states", type=int, default=20_000, help="dataset states probed (a fifth held out)")
    parser.add_argument("--decode-steps", type=int, default=3000, help="gradient steps of the state decoder")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config entry")
    args = parser.parse_args(argv)
    path = Path(args.config)
    if not path.is_file():
        parser.error(f"config {path} does not exist")
    if args.goals < 1 or args.states < 10:
        parser.error("--goals must be >= 1 and --states >= 10")
    try:
        cfg = MazeConfig.from_dict(apply_overrides(yaml.safe_load(path.read_text()) or {}, args.set))
        out = args.out or f"results/{cfg.name}"
        result = run_maze_probes(cfg, out, goals=args.goals, states=args.states, decode_steps=args.decode_steps)
    except ValueError as err:
        parser.error(str(err))
    print(result["table"])
    if args.json:
        write_json(Path(args.json), result["probes"])
    print(f"probes in {out}/ (probes.md, probes.json, vzz_*.png)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
