"""What did each finished IQL unit of an embodiment-swap run learn? Per (arm, seed): how its V tracks the
Gripper data's held-out returns, and the advantage weights its actor trained with (share clipped, effective
sample size); see `embodiment_swap.trained_unit_probe`. Usage:
`python scripts/trained_unit_probe.py --config zoo_configs/experiments/embodiment_swap_pixels_cpu.yml
[--arms none icvf_cross] [--seeds 0 1] [--rows 4096] [--against none] [--json PATH] [--set KEY=VALUE]`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sb3_icvf.data.io import write_json  # noqa: E402
from sb3_icvf.experiments import embodiment_swap as es  # noqa: E402
from sb3_icvf.experiments.common import apply_overrides  # noqa: E402

COLUMNS = ("v_return_r2", "advantage_std", "advantage_q10", "advantage_q90", "weight_mean", "share_clipped",
           "ess_fraction", "expert_share", "expert_weight_share", "actor_gap")


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    import yaml

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--config", required=True, help="embodiment-swap YAML whose units have run")
    parser.add_argument("--arms", nargs="+", default=None, help="arms to read (default: the config's IQL arms)")
    parser.add_argument("--seeds", nargs="+", type=int, default=None, help="seeds (default: the config's)")
    parser.add_argument("--rows", type=int, default=4096, help="labelled rows for the advantage statistics")
    parser.add_argument("--against", default=None, help="an arm whose actor each unit's is compared with (same seed)")
    parser.add_argument("--json", default=None, help="also write the values here")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config entry")
    args = parser.parse_args(argv)
    if not Path(args.config).is_file():
        parser.error(f"config {args.config} does not exist")
    if args.rows <= 0:
        parser.error(f"--rows must be positive, got {args.rows}")
    try:
        cfg = es.SwapConfig.from_dict(apply_overrides(yaml.safe_load(Path(args.config).read_text()) or {}, args.set))
    except ValueError as err:
        parser.error(str(err))
    arms = args.arms or [a for a in cfg.arms if es.ARMS[a].learner != "bc"]
    unknown = sorted(set(arms) - set(es.ARMS))
    if unknown:
        parser.error(f"unknown arms {unknown}; valid: {sorted(es.ARMS)}")
    if args.against is not None and args.against not in es.ARMS:
        parser.error(f"unknown --against arm {args.against!r}; valid: {sorted(es.ARMS)}")
    values: dict[str, dict[str, float]] = {}
    missing: list[str] = []
    for arm in arms:
        for seed in args.seeds or cfg.seeds:
            try:
                values[f"{arm}-s{seed}"] = es.trained_unit_probe(cfg, arm, seed, rows=args.rows, against=args.against)
            except FileNotFoundError:  # not run, or run before finished models were kept
                missing.append(f"{arm}-s{seed}")
            except ValueError as err:
                parser.error(str(err))
    if missing:
        print(f"no finished model for {missing} in {cfg.cache_dir}/iql (not run with this config and code)")
    if not values:
        parser.error("none of the requested units has a finished model; run the experiment first")
    print(f"{cfg.name}: trained IQL units (V against held-out returns; actor weights on {args.rows} labelled rows)")
    print("| unit | " + " | ".join(COLUMNS) + " |\n|---|" + "---|" * len(COLUMNS))
    for unit, v in values.items():
        print(f"| {unit} | " + " | ".join(f"{v[c]:.3f}" if c in v else "-" for c in COLUMNS) + " |")
    if args.json:
        write_json(Path(args.json), values)
    return values


if __name__ == "__main__":
    main()
