"""Gridworld proof that the ICVF learns: learned vs exact values and linear probes of phi(s).

    python scripts/gridworld_icvf.py --out results/gridworld          # full run (< 5 min, 2 cores)
    python scripts/gridworld_icvf.py --smoke --out results/gridworld_smoke   # seconds

The last line of output is one JSON object with the metrics.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

from sb3_icvf.data.io import write_json
from sb3_icvf.experiments.gridworld import GridworldConfig, run_gridworld


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="results/gridworld", help="folder for the PNG, config and metrics")
    parser.add_argument("--smoke", action="store_true", help="a small config for tests")
    parser.add_argument("--json", default=None, help="also write the metrics to this JSON file")
    for f in dataclasses.fields(GridworldConfig):
        if f.type in ("int", "float"):
            parser.add_argument(f"--{f.name.replace('_', '-')}", type={"int": int, "float": float}[f.type], default=None)
    args = parser.parse_args(argv)
    cfg = GridworldConfig.smoke() if args.smoke else GridworldConfig()
    overrides = {f.name: getattr(args, f.name) for f in dataclasses.fields(cfg) if getattr(args, f.name, None) is not None}
    cfg = dataclasses.replace(cfg, **overrides)
    results = run_gridworld(cfg, args.out)
    if args.json:
        write_json(args.json, results)
    print(json.dumps(results))
    return results


if __name__ == "__main__":
    main()
