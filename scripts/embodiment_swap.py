"""Embodiment swap: pre-train on other bodies' passive frames, learn the Gripper offline; see
`sb3_icvf.experiments.embodiment_swap`. Usage:
`python scripts/embodiment_swap.py --config zoo_configs/experiments/embodiment_swap_state.yml [--out DIR]
[--set downstream.alpha=1 --set seeds=[100,101] --set name=my_variant]` (dotted keys, YAML values)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sb3_icvf.experiments.common import apply_overrides  # noqa: E402
from sb3_icvf.experiments.embodiment_swap import SwapConfig, run_embodiment_swap  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--config", required=True, help="experiment YAML (zoo_configs/experiments/embodiment_swap_*.yml)")
    parser.add_argument("--out", default=None, help="results folder (default results/<name>)")
    parser.add_argument("--workers", type=int, default=None, help="parallel processes (overrides the config)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config entry")
    args = parser.parse_args(argv)
    path = Path(args.config)
    if not path.is_file():
        parser.error(f"config {path} does not exist")
    try:
        cfg = SwapConfig.from_dict(apply_overrides(yaml.safe_load(path.read_text()) or {}, args.set))
    except ValueError as err:
        parser.error(str(err))
    if args.workers is not None:
        cfg.workers = args.workers
    out = args.out or f"results/{cfg.name}"
    result = run_embodiment_swap(cfg, out)
    print(result["table"])
    print(f"results in {out}/ (table.md, metrics.csv, summary.json, learning_curves.png, vzz_expert_episode.png)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
