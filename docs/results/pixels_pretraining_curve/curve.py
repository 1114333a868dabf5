"""What each CPU-hour of Pixels ICVF pre-training buys: pre-train an embodiment-swap arm's representation (the
config's ``pretrain`` settings, e.g. ``--set pretrain.icvf.learning_rate=3e-4``) to each of ``--targets``
gradient steps and, at each, run the swap's own probes on the Gripper data: the value-head probe (an MLP shaped
like V's head, trained for ``--probe-steps`` on the discounted returns from frozen phi, raw and standardised)
and ridge probes of the returns and of the state a policy must read (debris to goal, robot position, heading,
debris positions: for frames, from the State twin of the Gripper data, the same episodes collected as State),
for phi and for an untrained encoder of the same shape. One row per target, with
the wall time spent training so far, into ``OUT/curve.csv`` and ``OUT/curve.json``; the checkpoint is saved
at every target (and every 500 steps), so a stopped run resumes, and copied to ``CKPT-<steps>.pt`` at each.

Usage: ``python curve.py --config embodiment_swap_pixels_headroom --out DIR --checkpoint CKPT.pt
--targets 2500 5000 10000 [--arm icvf_cross] [--set KEY=VALUE ...]`` (the data is collected into the config's
cache when absent); ``--plot-only`` redraws ``curve.png`` and ``table.md`` from ``curve.json``, overlaying
other runs' folders given with ``--compare LABEL=DIR`` (into ``--figure PATH`` when given).
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import time
from pathlib import Path

import torch as th

from sb3_icvf.cli import resolve_experiment_config
from sb3_icvf.experiments.embodiment_swap import (
    ARMS,
    TARGET,
    SwapConfig,
    collect_one,
    collect_specs,
    passive_frames,
    pretrains,
    run_probes,
    value_head_layers,
    value_head_probe,
)
from sb3_icvf.experiments.framework.config import load_config

STATE_TARGETS = ("debris_to_goal", "robot_xy", "heading", "debris_xy")


def measure(cfg: SwapConfig, arm: str, ckpt: str, probe_steps: int) -> dict[str, float]:
    """The value-head and ridge return probes of ``arm``'s phi at ``ckpt`` and of the untrained encoder."""
    head = value_head_probe(cfg, {arm: ckpt}, steps=probe_steps)
    ridge = run_probes(cfg, {arm: ckpt}, pixel_state_targets=True)
    row = {"value_head_r2": head[f"{arm}_mlp_return_r2"],
           "value_head_r2_standardised": head[f"{arm}_mlp_return_r2_standardised"],
           "random_value_head_r2": head["random_init_mlp_return_r2"],
           "random_value_head_r2_standardised": head["random_init_mlp_return_r2_standardised"],
           "feature_std": head[f"{arm}_feature_std"], "random_feature_std": head["random_init_feature_std"]}
    for target in ("return", *STATE_TARGETS):  # the ridge probes: returns, and the state a policy must read
        row[f"ridge_{target}_r2"] = ridge[f"{arm}_{target}_r2"]
        row[f"random_ridge_{target}_r2"] = ridge[f"random_init_{target}_r2"]
    return row


def plot(runs: dict[str, list[dict]], path: Path) -> None:
    """The value-head probe (standardised and as is), the ridge return probe and (frames) the heading probe
    against training hours (one core), one line per run, the untrained encoder's as a dashed line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("value_head_r2_standardised", "value-head probe R^2 (standardised phi)"),
              ("value_head_r2", "value-head probe R^2 (phi as is)"), ("ridge_return_r2", "ridge return probe R^2")]
    first = next(iter(runs.values()))
    if "ridge_heading_r2" in first[0]:
        panels.append(("ridge_heading_r2", "ridge heading probe R^2"))
    cols = 2 if len(panels) > 2 else len(panels)
    rows_ = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows_, cols, figsize=(5.2 * cols, 3.6 * rows_), squeeze=False)
    axes = axes.ravel()
    for ax, (key, title) in zip(axes, panels, strict=True):
        for label, rows in runs.items():
            hours = [r["train_seconds"] / 3600 for r in rows]
            ax.plot(hours, [r[key] for r in rows], "o-", label=label)
            for h, r in zip(hours, rows, strict=True):
                ax.annotate(f"{r['steps'] / 1000:g}k", (h, r[key]), fontsize=7, textcoords="offset points",
                            xytext=(2, 4))
        ax.axhline(first[0]["random_" + key], color="grey", ls="--", label="untrained encoder")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("pre-training hours (one core)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_table(rows: list[dict], path: Path) -> None:
    """The curve as a Markdown table (one row per target)."""
    lines = ["| steps | training wall time (s) | value head R^2 (standardised) | untrained | value head R^2 (raw) | "
             "untrained | ridge return R^2 | untrained |", "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['steps']} | {r['train_seconds']:.0f} | {r['value_head_r2_standardised']:.3f} | "
              f"{r['random_value_head_r2_standardised']:.3f} | {r['value_head_r2']:.3f} | "
              f"{r['random_value_head_r2']:.3f} | {r['ridge_return_r2']:.3f} | {r['random_ridge_return_r2']:.3f} |"
              for r in rows]
    path.write_text("\n".join(lines) + "\n")
    if f"ridge_{STATE_TARGETS[0]}_r2" in rows[0]:  # the state probes: phi / the untrained encoder, per target
        lines = ["| steps | " + " | ".join(t.replace("_", " ") for t in STATE_TARGETS) + " |",
                 "|---|" + "---|" * len(STATE_TARGETS)]
        lines += [f"| {r['steps']} | " + " | ".join(f"{r[f'ridge_{t}_r2']:.3f} / {r[f'random_ridge_{t}_r2']:.3f}"
                                                    for t in STATE_TARGETS) + " |" for r in rows]
        path.with_name("state_probes.md").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="embodiment_swap_pixels_headroom")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--arm", default="icvf_cross")
    parser.add_argument("--checkpoint", default=None, help="where the pre-training is checkpointed")
    parser.add_argument("--out", required=True)
    parser.add_argument("--targets", type=int, nargs="+", default=None)
    parser.add_argument("--probe-steps", type=int, default=5000)
    parser.add_argument("--plot-only", action="store_true")
    parser.add_argument("--compare", action="append", default=[], metavar="LABEL=DIR",
                        help="with --plot-only: another run's folder drawn beside this one")
    parser.add_argument("--figure", default=None, help="with --plot-only: draw here instead of OUT/curve.png "
                        "(and leave OUT's table alone)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if args.plot_only:
        runs = {out.name: json.loads((out / "curve.json").read_text())["rows"]}
        for item in args.compare:
            label, _, folder = item.partition("=")
            runs[label] = json.loads((Path(folder) / "curve.json").read_text())["rows"]
        plot(runs, Path(args.figure) if args.figure else out / "curve.png")
        if not args.figure:
            write_table(runs[out.name], out / "table.md")
        return 0
    if not args.targets or args.checkpoint is None:
        parser.error("--targets and --checkpoint are needed to train")
    if args.arm not in ARMS or not pretrains(args.arm):
        raise ValueError(f"arm {args.arm!r} pre-trains nothing; pre-training arms: "
                         f"{sorted(a for a in ARMS if pretrains(a))}")
    th.set_num_threads(1)
    cfg = load_config(SwapConfig, resolve_experiment_config(args.config), args.overrides)
    value_head_layers(cfg)  # a config without V's head fails here, not after the first target's training
    bodies = sorted({TARGET, *(ARMS[args.arm].passive or ())})
    for body in bodies:
        for spec in collect_specs(cfg.data, body):
            collect_one(Path(cfg.cache_dir), spec)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = Path(args.checkpoint)
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    from sb3_icvf.baselines import load_pretrainer, make_pretrainer

    method = ARMS[args.arm].method
    settings = cfg.pretrain.method_settings(method)
    passive = passive_frames(cfg, ARMS[args.arm].passive or ())
    model = (load_pretrainer(ckpt, dataset=passive, device="cpu") if ckpt.is_file() else
             make_pretrainer(method, passive, settings, preset=cfg.pretrain.preset, seed=0, device="cpu"))
    rows_path = out / "curve.json"
    state = json.loads(rows_path.read_text()) if rows_path.is_file() else {
        "config": args.config, "overrides": args.overrides, "arm": args.arm, "settings": settings, "rows": []}
    rows = state["rows"]
    # training time so far: the last row's, or the one written when a target was reached but not yet measured
    trained_s = rows[-1]["train_seconds"] if rows else 0.0
    pending = state.get("trained")
    if pending and pending["steps"] == model.num_timesteps and pending["seconds"] > trained_s:
        trained_s = pending["seconds"]
    for target in args.targets:
        if (rows and rows[-1]["steps"] >= target) or model.num_timesteps > target:
            continue  # measured already, or passed (a checkpoint beyond it)
        if model.num_timesteps < target:
            t0 = time.perf_counter()
            model.fit(total_steps=target, checkpoint_path=ckpt, checkpoint_interval=500, log_interval=500)
            trained_s += time.perf_counter() - t0
            state["trained"] = {"steps": int(model.num_timesteps), "seconds": round(trained_s, 1)}
            rows_path.write_text(json.dumps(state, indent=1))  # so a crash while measuring keeps the time
            shutil.copyfile(ckpt, ckpt.with_name(f"{ckpt.stem}-{model.num_timesteps}{ckpt.suffix}"))  # per target
        rows.append({"steps": int(model.num_timesteps), "train_seconds": round(trained_s, 1),
                     **measure(cfg, args.arm, str(ckpt), args.probe_steps)})
        print(json.dumps(rows[-1]), flush=True)
        rows_path.write_text(json.dumps(state, indent=1))
        with open(out / "curve.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[-1]))
            writer.writeheader()
            writer.writerows(rows)
        plot({out.name: rows}, out / "curve.png")
        write_table(rows, out / "table.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
