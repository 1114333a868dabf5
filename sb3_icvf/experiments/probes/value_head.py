"""Can V's head read the value from a frozen phi in IQL's budget? For an embodiment-swap config whose
representations are pre-trained (its cache holds them), fit V-shaped MLP heads to the Gripper data's discounted
returns from each phi at its own scale and standardised; see ``embodiment_swap.value_head_probe``. Usage:
``sb3-icvf probe value_head --config zoo_configs/experiments/embodiment_swap_pixels_cpu.yml
[--steps 5000] [--end-to-end] [--json PATH] [--set KEY=VALUE]``."""

from __future__ import annotations

import argparse
from pathlib import Path

from sb3_icvf.experiments.probes import add_config_arguments, config_path, load_experiment_config

SUMMARY = "embodiment swap: can V's MLP head read the Gripper returns from each frozen phi?"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser, "embodiment-swap YAML")
    parser.add_argument("--steps", type=int, default=None, help="head training steps (default: downstream.steps)")
    parser.add_argument("--end-to-end", action="store_true",
                        help="Pixels: also a Nature CNN trained with the head (the from-scratch arm's V)")
    parser.add_argument("--json", default=None, help="also write the values here")


def run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> dict[str, float]:
    from sb3_icvf.data.io import write_json
    from sb3_icvf.experiments import embodiment_swap as es

    path = config_path(args.config, parser)
    if args.steps is not None and args.steps <= 0:
        parser.error(f"--steps must be positive, got {args.steps}")
    try:
        cfg = load_experiment_config(es.SwapConfig, path, args.set)
    except ValueError as err:
        parser.error(str(err))
    if args.end_to_end and cfg.data.obs != "Pixels":
        parser.error(f"--end-to-end trains a CNN on frames; this config's data.obs is {cfg.data.obs!r}")
    wanted = {a: es.pretrain_path(cfg, a, cfg.seeds[0]) for a in cfg.arms
              if es.pretrains(a) and not es.ARMS[a].pretrain_from}
    missing = sorted(a for a, p in wanted.items() if not p.with_suffix(".done").exists())
    if missing:
        parser.error(f"the representations of {missing} are not pre-trained in {cfg.cache_dir}; run the experiment first")
    values = es.value_head_probe(cfg, {a: str(p) for a, p in wanted.items()}, steps=args.steps,
                                 end_to_end=args.end_to_end)
    names = list(dict.fromkeys(k[: -len("_abs_mean")] for k in values if k.endswith("_abs_mean")))
    print(f"{cfg.name}: V-shaped MLP heads on the Gripper returns, {int(values['steps'])} steps, "
          f"{int(values['rows'])} rows (a fifth of the episodes held out)")
    print("| features | mean abs | feature std | R^2 as is | R^2 standardised |\n|---|---|---|---|---|")
    for n in names:
        print(f"| {n} | {values[n + '_abs_mean']:.4f} | {values[n + '_feature_std']:.4f} | "
              f"{values[n + '_mlp_return_r2']:.3f} | {values[n + '_mlp_return_r2_standardised']:.3f} |")
    if "cnn_end_to_end_mlp_return_r2" in values:
        print(f"| cnn_end_to_end | - | - | {values['cnn_end_to_end_mlp_return_r2']:.3f} | - |")
        for n in names:
            if f"{n}_finetuned_mlp_return_r2" in values:
                print(f"| {n}, finetuned with the head | - | - | {values[n + '_finetuned_mlp_return_r2']:.3f} | - |")
    if args.json:
        write_json(Path(args.json), values)
    return values


__all__ = ["SUMMARY", "add_arguments", "run"]
