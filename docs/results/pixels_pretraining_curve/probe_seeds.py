"""How much of the value-head probe's movement is its own noise: the probe (V's head shape, IQL's budget, on the
curve's held-out Gripper rows) refitted with several head seeds on given checkpoints and on the untrained
encoder, phi as is and standardised. Writes ``OUT.json`` (per features: the R^2 of each seed, mean and std).

Usage: ``python probe_seeds.py --config embodiment_swap_pixels_cpu --seeds 0 1 2 --out probe_seeds.json
LABEL=CKPT.pt [...]`` (``--set`` as the curve's).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch as th

from sb3_icvf.cli import resolve_experiment_config
from sb3_icvf.data.io import write_json
from sb3_icvf.experiments.embodiment_swap import (
    SwapConfig,
    discounted_returns,
    probe_rows,
    random_init_features,
    value_head_layers,
)
from sb3_icvf.experiments.framework.config import load_config
from sb3_icvf.methods import load_pretrainer
from sb3_icvf.probes import mlp_probe_r2


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="embodiment_swap_pixels_cpu")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--out", required=True)
    parser.add_argument("checkpoints", nargs="+", metavar="LABEL=CKPT")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    cfg = load_config(SwapConfig, resolve_experiment_config(args.config), args.overrides)
    ckpts = dict(item.split("=", 1) for item in args.checkpoints)
    mixed, keep, test, raw = probe_rows(cfg)
    returns = discounted_returns(mixed, 0.99)[keep]
    feats = {"random_init": random_init_features({"icvf_cross": next(iter(ckpts.values()))},
                                                  mixed.observation_space, raw)}
    for label, path in ckpts.items():
        feats[label] = load_pretrainer(path, device="cpu").representation(raw)
    lr = float(cfg.downstream.iql.get("learning_rate", 3e-4))
    out: dict[str, dict] = {}
    for name, x in feats.items():
        for std in (False, True):
            r2 = [mlp_probe_r2(x, returns, test, hidden=value_head_layers(cfg), steps=args.steps, lr=lr,
                               standardize=std, seed=s) for s in args.seeds]
            out[f"{name}{'_standardised' if std else ''}"] = {"r2": r2, "mean": float(np.mean(r2)),
                                                              "std": float(np.std(r2))}
            print(name, "standardised" if std else "as is", [round(v, 3) for v in r2], flush=True)
    write_json(args.out, {"seeds": args.seeds, "steps": args.steps, "probes": out})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
