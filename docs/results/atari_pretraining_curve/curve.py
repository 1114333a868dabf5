"""ICVF pre-training on the Atari videos, watched as it goes on: continue a checkpoint to each of ``--targets``
gradient steps and, at each, measure on the held-out probe episodes (the controller at epsilon 0) the action
probe (the Atari experiment's linear probe), phi's feature spread, and V(s, z, z) along a contiguous window
of one held-out episode with the intention at its middle frame: its range and how far its maximum lies from
the intention (issue target: range >= 1, maximum within 20 frames). One row per target, with the wall time
spent training so far, into ``OUT/curve.csv`` and ``OUT/curve.json``; the checkpoint is saved at every
target and every 500 steps, so a stopped run resumes. Steps a stopped invocation trained past its last row
were not timed: the next row says how many (``untimed_steps``), so the wall time reads as a lower bound there.

Usage: ``python curve.py --passive PASSIVE.npz --probe PROBE.npz --checkpoint CKPT.pt --out DIR
--targets 4500 6000 ... [--lr LR]`` (CKPT is trained on in place: pass a copy). ``--lr`` continues the
checkpoint at another Adam learning rate (set before the first target, saved into the checkpoint, so a
stopped run resumes at it); every row records the rate it trained at.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np
import torch as th

from sb3_icvf.data.io import write_json
from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.experiments.atari import linear_probe_accuracy, probe_split
from sb3_icvf.icvf import ICVF
from sb3_icvf.probes import feature_spread


def episode_window(data: OfflineDataset, test: np.ndarray, width: int) -> np.ndarray:
    """Indices of ``width`` consecutive transitions of one episode in the held-out part (the first such run:
    their rows follow one another, so no episode boundary lies between them)."""
    step = np.diff(np.asarray(data.transition_rows)) == 1  # transition i -> i + 1 within one episode
    for s in range(int(np.argmax(test)), len(test) - width + 1):
        if step[s:s + width - 1].all():
            return np.arange(s, s + width)
    raise ValueError(f"no held-out probe episode has {width} consecutive frames")


def measure(model: ICVF, obs: np.ndarray, actions: np.ndarray, test: np.ndarray, n_actions: int,
            window: np.ndarray) -> dict[str, float]:
    """The action probe, the spread over 500 evenly spaced frames, and V(s, z, z) along the window."""
    x = model.representation(obs)
    idx = np.linspace(0, len(obs) - 1, 500).round().astype(np.int64)
    frames = obs[window]
    mid = len(window) // 2
    z = np.repeat(frames[mid][None], len(frames), axis=0)
    v = np.asarray(model.value(frames, z, z), dtype=np.float64).ravel()
    return {"action_probe": linear_probe_accuracy(x, actions, test, n_actions), "feature_spread": feature_spread(x[idx]),
            "vzz_range": float(v.max() - v.min()), "vzz_argmax_offset": int(abs(int(np.argmax(v)) - mid)),
            "vzz_at_intention": float(v[mid]), "vzz_mean": float(v.mean())}


def plot(rows: list[dict], path: Path, random_probe: float | None) -> None:
    """Three panels against pre-training wall time (hours of one core): V(s, z, z)'s range along the window,
    phi's feature spread, and the action probe (with the random initialisation's, when given)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hours = [r["train_seconds"] / 3600 for r in rows]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    panels = (("vzz_range", "V(s, z, z) range along the episode"), ("feature_spread", "phi feature spread"),
              ("action_probe", "action probe (held-out accuracy)"))
    for ax, (key, title) in zip(axes, panels, strict=True):
        ax.plot(hours, [r[key] for r in rows], "o-")
        for h, r in zip(hours, rows, strict=True):
            ax.annotate(f"{r['steps'] / 1000:g}k", (h, r[key]), fontsize=7, textcoords="offset points", xytext=(2, 4))
        ax.set_title(title, fontsize=9)
        start = rows[0]["steps"]
        ax.set_xlabel(f"pre-training hours (one core, after the first {start:,} steps)" if start
                      else "pre-training hours (one core)")
    if random_probe is not None:
        axes[2].axhline(random_probe, color="grey", ls="--", label="random initialisation")
        axes[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def untimed_note(row: dict) -> str:
    """The table's mark for a row whose wall time leaves out steps a stopped invocation trained."""
    return f" (+{row['untimed_steps']} steps untimed)" if row.get("untimed_steps") else ""


def write_table(rows: list[dict], path: Path) -> None:
    """The curve as a Markdown table (one row per target)."""
    lines = ["| steps | training wall time (s) | action probe | feature spread | V(s, z, z) range | argmax offset (frames) |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['steps']} | {r['train_seconds']:.0f}{untimed_note(r)} | {r['action_probe']:.3f} | {r['feature_spread']:.2e} | "
              f"{r['vzz_range']:.2e} | {r['vzz_argmax_offset']} |" for r in rows]
    path.write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--passive", required=True)
    parser.add_argument("--probe", required=True)
    parser.add_argument("--checkpoint", required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--targets", type=int, nargs="+", required=True)
    parser.add_argument("--window", type=int, default=400)
    parser.add_argument("--random-probe", type=float, default=None,
                        help="the random initialisation's action-probe accuracy, drawn as a line")
    parser.add_argument("--lr", type=float, default=None,
                        help="continue at this learning rate (written into the checkpoint before training)")
    parser.add_argument("--plot-only", action="store_true", help="redraw curve.png and table.md from curve.json")
    args = parser.parse_args(argv)
    if args.plot_only:
        rows = json.loads((Path(args.out) / "curve.json").read_text())
        plot(rows, Path(args.out) / "curve.png", args.random_probe)
        write_table(rows, Path(args.out) / "table.md")
        return 0
    th.set_num_threads(1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = OfflineDataset.from_npz(args.probe)
    obs, actions, test = probe_split(data, 0.3)
    window = episode_window(data, test, args.window)
    model = ICVF.load(args.checkpoint, dataset=PassiveDataset.from_npz(args.passive), device="cpu")
    if args.lr is not None and args.lr != model.config.learning_rate:
        if args.lr <= 0:
            raise ValueError(f"--lr must be positive, got {args.lr}")
        model.config.learning_rate = args.lr
        for group in model.optimizer.param_groups:
            group["lr"] = args.lr
        model.save(args.checkpoint)  # so that fit's resume from the checkpoint finds the new rate
    rows_path = out / "curve.json"
    rows = json.loads(rows_path.read_text()) if rows_path.is_file() else []
    trained_s = rows[-1]["train_seconds"] if rows else 0.0
    # steps a stopped invocation trained past the last row (to its last checkpoint): their time was not timed
    untimed = int(model.num_timesteps) - rows[-1]["steps"] if rows else 0
    if not rows:
        rows.append({"steps": int(model.num_timesteps), "train_seconds": 0.0,
                     "learning_rate": model.config.learning_rate, **measure(model, obs, actions, test, int(data.action_space.n), window)})
    for target in args.targets:
        if target <= model.num_timesteps:
            continue
        t0 = time.perf_counter()
        model.fit(total_steps=target, checkpoint_path=args.checkpoint, checkpoint_interval=500, log_interval=500)
        trained_s += time.perf_counter() - t0
        rows.append({"steps": int(model.num_timesteps), "train_seconds": round(trained_s, 1),
                     "learning_rate": model.config.learning_rate, **measure(model, obs, actions, test, int(data.action_space.n), window)})
        if untimed > 0:
            rows[-1]["untimed_steps"] = untimed
            untimed = 0
        print(json.dumps(rows[-1]), flush=True)
        write_json(rows_path, rows)
        with open(out / "curve.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for r in rows for k in r)), restval="")
            writer.writeheader()
            writer.writerows(rows)
        plot(rows, out / "curve.png", args.random_probe)
        write_table(rows, out / "table.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
