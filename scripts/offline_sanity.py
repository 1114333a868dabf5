"""Offline learners on real tasks: scripted noisy behaviour data -> CQLQRDQN (CartPole), IQL (Pendulum).

    python scripts/offline_sanity.py --json results/offline_sanity.json
    python scripts/offline_sanity.py --smoke

Writes ``{task}_behaviour_return`` and ``{task}_learned_return`` for each task.
"""

from __future__ import annotations

import argparse
import json

from sb3_icvf.data.io import write_json
from sb3_icvf.experiments.offline_sanity import SanityConfig, run_sanity


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--smoke", action="store_true", help="tiny sizes, for tests")
    parser.add_argument("--json", default=None, help="write the results here")
    parser.add_argument("--out", default=None, help="results folder (config and metrics)")
    parser.add_argument("--tasks", nargs="+", default=None, choices=["cartpole", "pendulum"])
    parser.add_argument("--cartpole-steps", type=int, default=None)
    parser.add_argument("--pendulum-steps", type=int, default=None)
    args = parser.parse_args(argv)
    cfg = SanityConfig.smoke() if args.smoke else SanityConfig()
    if args.tasks:
        cfg.tasks = tuple(args.tasks)
    if args.cartpole_steps:
        cfg.cartpole_steps = args.cartpole_steps
    if args.pendulum_steps:
        cfg.pendulum_steps = args.pendulum_steps
    res = run_sanity(cfg, args.out)
    print(f"{'task':<10}{'behaviour':>12}{'learned':>12}")
    for task in cfg.tasks:
        print(f"{task:<10}{res[f'{task}_behaviour_return']:>12.1f}{res[f'{task}_learned_return']:>12.1f}")
    if args.json:
        write_json(args.json, res)
    print(json.dumps(res))
    return res


if __name__ == "__main__":
    main()
