"""How much each checkpoint's phi(s) moves between the states of a dataset (a collapsed representation
is one constant vector), and for ICVF checkpoints the range of V(s, z, z) along them. Usage:
``sb3-icvf probe representation_spread --data frames.npz CKPT.pt [CKPT.pt ...] [--frames 500] [--json PATH]``."""

from __future__ import annotations

import argparse
from pathlib import Path

SUMMARY = "any checkpoints: how far phi(s) moves over a dataset's states (collapse), and an ICVF's V(s, z, z) range"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("checkpoints", nargs="+", help="pretrainer checkpoints (any method)")
    parser.add_argument("--data", required=True, help="a passive or offline .npz whose observations are probed")
    parser.add_argument("--frames", type=int, default=500, help="observations probed, evenly spaced (>= 2)")
    parser.add_argument("--json", default=None, help="also write the table here")


def run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> dict[str, dict[str, float]]:
    import numpy as np

    from sb3_icvf.data.io import write_json
    from sb3_icvf.data.passive import PassiveDataset
    from sb3_icvf.methods import load_pretrainer
    from sb3_icvf.probes import feature_spread

    if args.frames < 2:
        parser.error(f"--frames must be at least 2, got {args.frames}")
    for path in [args.data, *args.checkpoints]:
        if not Path(path).is_file():
            parser.error(f"{path} does not exist")
    data = PassiveDataset.from_npz(args.data)
    idx = np.linspace(0, len(data) - 1, min(args.frames, len(data))).round().astype(np.int64)
    obs = data.get(idx)
    rows: dict[str, dict[str, float]] = {}
    print(f"{'checkpoint':48s} {'method':6s} {'steps':>7s} {'spread':>9s} {'V(s,z,z) range':>15s}")
    for path in args.checkpoints:
        model = load_pretrainer(path, device="cpu")
        row: dict[str, float] = {"steps": int(model.num_timesteps),
                                 "feature_spread": feature_spread(model.representation(obs))}
        if hasattr(model, "value"):  # the ICVF: V(s, z, z) along the frames for the middle frame as intention
            z = np.repeat(obs[len(obs) // 2][None], len(obs), axis=0)
            v = model.value(obs, z, z)
            row["vzz_range"] = float(v.max() - v.min())
            row["vzz_mean"] = float(v.mean())
        rows[str(path)] = row
        print(f"{str(path)[-48:]:48s} {model.METHOD:6s} "
              f"{row['steps']:7d} {row['feature_spread']:9.2e} {row.get('vzz_range', float('nan')):15.4g}")
    if args.json:
        write_json(args.json, rows)
    return rows


__all__ = ["SUMMARY", "add_arguments", "run"]
