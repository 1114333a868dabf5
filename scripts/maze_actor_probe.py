"""Why a maze IQL actor does or does not move (see `sb3_icvf.experiments.maze.actor_probe`): its advantage
weights on the arm's labelled data and its walk from the start cell. Usage:
`python scripts/maze_actor_probe.py --config RUN/config.yaml --model MODEL.zip [--dataset NAME] [--arm oracle]
[--seed 100] [--json PATH] [--set KEY=VALUE]` (the model: a unit's checkpoint, saved at each evaluation)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sb3_icvf.data.io import write_json  # noqa: E402
from sb3_icvf.experiments.common import apply_overrides  # noqa: E402
from sb3_icvf.experiments.maze import ARMS, TASKS, MazeConfig, actor_probe, labelled_data, make_eval_env  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--config", required=True, help="the run's config.yaml (or a maze experiment YAML)")
    parser.add_argument("--model", required=True, help="a saved IQL model (.zip)")
    parser.add_argument("--dataset", default=None, help="dataset name (default: the config's first)")
    parser.add_argument("--arm", default="oracle", help="whose labelled data the weights are computed on")
    parser.add_argument("--seed", type=int, default=100, help="the unit's seed (picks its subsample)")
    parser.add_argument("--json", default=None, help="also write the numbers here")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config entry")
    args = parser.parse_args(argv)
    for what, path in (("config", Path(args.config)), ("model", Path(args.model))):
        if not path.is_file():
            parser.error(f"{what} {path} does not exist")
    try:
        from sb3_icvf.algos import IQL

        cfg = MazeConfig.from_dict(apply_overrides(yaml.safe_load(Path(args.config).read_text()) or {}, args.set))
        name = args.dataset or cfg.datasets[0]
        if name not in TASKS:
            raise ValueError(f"unknown dataset {name!r}; valid: {', '.join(sorted(TASKS))}")
        if args.arm not in ARMS:
            raise ValueError(f"unknown arm {args.arm!r}; valid: {', '.join(sorted(ARMS))}")
        model = IQL.load(args.model, env=make_eval_env(cfg, TASKS[name]), device="cpu")
        result = actor_probe(model, cfg, name, labelled_data(cfg, name, args.arm, args.seed))
    except (ValueError, KeyError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2))
    if args.json:
        write_json(Path(args.json), result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
