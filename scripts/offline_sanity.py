"""Offline learners on real tasks: scripted noisy behaviour data -> CQLQRDQN (CartPole), IQL and CQLSAC (Pendulum).

    python scripts/offline_sanity.py --json results/offline_sanity.json
    python scripts/offline_sanity.py --tasks pendulum_cqlsac --json results/offline_sanity_cqlsac.json
    python scripts/offline_sanity.py --smoke

Writes ``{task}_behaviour_return`` and ``{task}_learned_return`` for each task. ``pendulum_cqlsac`` trains
CQLSAC on the same Pendulum behaviour data as IQL's task (same controller, noise, size and seed). The checks
live in :mod:`sb3_icvf.experiments.offline_sanity`.
"""

from __future__ import annotations

import argparse
import json

from sb3_icvf.data.io import write_json
from sb3_icvf.experiments.offline_sanity import TASKS, OfflineSanityConfig, run_offline_sanity


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--smoke", action="store_true", help="tiny sizes, for tests")
    parser.add_argument("--json", default=None, help="write the results here")
    parser.add_argument("--out", default=None, help="results folder (config and metrics)")
    parser.add_argument("--tasks", nargs="+", default=None, choices=list(TASKS))
    parser.add_argument("--cartpole-steps", type=int, default=None)
    parser.add_argument("--pendulum-steps", type=int, default=None)
    parser.add_argument("--cqlsac-steps", type=int, default=None)
    args = parser.parse_args(argv)
    cfg = OfflineSanityConfig.smoke() if args.smoke else OfflineSanityConfig()
    if args.tasks:
        cfg.tasks = list(args.tasks)
    if args.cartpole_steps:
        cfg.sanity.cartpole_steps = args.cartpole_steps
    if args.pendulum_steps:
        cfg.sanity.pendulum_steps = args.pendulum_steps
    if args.cqlsac_steps:
        cfg.cqlsac.steps = args.cqlsac_steps
    result = run_offline_sanity(cfg, args.out)
    res = result["summary"]
    print(result["table"])
    if args.json:
        write_json(args.json, res)
    print(json.dumps(res))
    return res


if __name__ == "__main__":
    main()
