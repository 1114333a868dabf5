"""What did each finished unit of an embodiment-swap run learn? Per (arm, seed), for IQL: how its V tracks the
Gripper data's held-out returns, and the advantage weights its actor trained with (share clipped, effective
sample size); for CQLSAC: which link fails (the encoder's fit to the returns, the critic's ranking of the
expert's actions, the actor's use of them); for behaviour cloning its actor alone; for every unit how its actor
follows the data's and the expert's actions; see ``embodiment_swap.trained_unit_probe``. Usage:
``sb3-icvf probe trained_unit --config zoo_configs/experiments/embodiment_swap_pixels_cpu.yml
[--arms none icvf_cross] [--seeds 0 1] [--rows 4096] [--against none] [--latest] [--json PATH] [--set KEY=VALUE]``
(``--latest``: a unit still training, or stopped, is read at its last evaluation's save)."""

from __future__ import annotations

import argparse
from pathlib import Path

from sb3_icvf.experiments.probes import add_config_arguments, config_path, load_experiment_config

SUMMARY = "embodiment swap: what each finished unit learned (IQL: V and advantage weights; CQLSAC: encoder, critic, actor)"
COLUMNS = ("steps", "v_return_r2", "v_std", "advantage_std", "advantage_q10", "advantage_q90", "weight_mean",
           "share_clipped", "ess_fraction", "expert_share", "expert_weight_share", "actor_action_std",
           "actor_features_varying", "actor_gap")
#: a CQLSAC unit's columns (see ``embodiment_swap.cqlsac_unit_links``)
CQLSAC_COLUMNS = ("steps", "encoder_return_r2", "q_return_r2", "data_over_random", "data_over_actor", "actor_q_gain",
                  "actor_gap_data", "zero_gap_data", "actor_action_std", "actor_features_varying", "actor_gap")
#: every unit's actor (behaviour cloning's too): does it vary, and does it follow the data's and the expert's actions
#: (speed and turn; the expert's rows carry no action noise)
ACTOR_COLUMNS = ("steps", "actor_action_std", "data_action_std", "actor_features_varying", "actor_data_corr_0",
                 "actor_data_corr_1", "actor_expert_corr_0", "actor_expert_corr_1")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser, "embodiment-swap YAML whose units have run")
    parser.add_argument("--arms", nargs="+", default=None, help="arms to read (default: the config's IQL arms)")
    parser.add_argument("--seeds", nargs="+", type=int, default=None, help="seeds (default: the config's)")
    parser.add_argument("--rows", type=int, default=4096, help="labelled rows for the advantage statistics")
    parser.add_argument("--against", default=None, help="an arm whose actor each unit's is compared with (same seed)")
    parser.add_argument("--latest", action="store_true",
                        help="read an unfinished unit at its last evaluation's save (the row's steps say which)")
    parser.add_argument("--json", default=None, help="also write the values here")


def run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> dict[str, dict[str, float]]:
    from sb3_icvf.data.io import write_json
    from sb3_icvf.experiments import embodiment_swap as es

    path = config_path(args.config, parser)
    if args.rows <= 0:
        parser.error(f"--rows must be positive, got {args.rows}")
    try:
        cfg = load_experiment_config(es.SwapConfig, path, args.set)
    except ValueError as err:
        parser.error(str(err))
    arms = args.arms or list(cfg.arms)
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
                values[f"{arm}-s{seed}"] = es.trained_unit_probe(cfg, arm, seed, rows=args.rows, against=args.against,
                                                                  latest=args.latest)
            except FileNotFoundError:  # not run, or run before finished models were kept
                missing.append(f"{arm}-s{seed}")
            except ValueError as err:
                parser.error(str(err))
    if missing:
        print(f"no finished model for {missing} in {cfg.cache_dir} (not run with this config and code)")
    if not values:
        parser.error("none of the requested units has a finished model; run the experiment first")
    print(f"{cfg.name}: trained units (held-out returns; labelled statistics on {args.rows} rows)")
    # one table per learner (IQL units have V, CQLSAC units do not), then every unit's actor
    for columns in (COLUMNS, CQLSAC_COLUMNS, ACTOR_COLUMNS):
        units = {u: v for u, v in values.items() if columns[1] in v}  # (columns[0]: steps, in every row)
        if units:
            print("| unit | " + " | ".join(columns) + " |\n|---|" + "---|" * len(columns))
            for unit, v in units.items():
                print(f"| {unit} | " + " | ".join(f"{v[c]:.3f}" if c in v else "-" for c in columns) + " |")
    if args.json:
        write_json(Path(args.json), values)
    return values


__all__ = ["ACTOR_COLUMNS", "COLUMNS", "CQLSAC_COLUMNS", "SUMMARY", "add_arguments", "run"]
