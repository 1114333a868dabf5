"""Where one ICVF pre-training step's time goes, part by part, at the Pixels swap's setting (Nature CNN, 48 x 48
RGB frames, batch 64, pad-4 shift; ``--size``, ``--batch``, ``--pad``, ``--encoder`` change it).

Each step is the pre-trainer's own ``train_step`` cut at its seams and timed with ``perf_counter``: drawing and
gathering the batch (``sample``: goal indices, the uint8 rows, ``/ 255``), the augmentation (``augment``),
forward and backward (``loss_backward``), and the target update with Adam (``update``). Shares come from one
run, so they hold on a noisy machine where a steps/s A/B does not; the parts run in the order ``train_step``
runs them, on one torch thread unless ``--threads`` says otherwise.

    python scripts/bench_step_parts.py --json results/bench_step_parts.json
    python scripts/bench_step_parts.py --smoke
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch as th

from sb3_icvf.data.io import write_json
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.icvf import ICVF

PARTS = ("sample", "augment", "loss_backward", "update")


def frames_dataset(size: int, n: int = 4000, episode: int = 500, seed: int = 0) -> PassiveDataset:
    """Random uint8 RGB frames ``(n, 3, size, size)`` in episodes of ``episode`` (the timing needs no content)."""
    rng = np.random.default_rng(seed)
    ends = np.zeros(n, dtype=bool)
    ends[episode - 1 :: episode] = True
    return PassiveDataset.from_arrays(rng.integers(0, 256, (n, 3, size, size), dtype=np.uint8), ends)


def time_parts(model: ICVF, steps: int, warmup: int) -> dict[str, float]:
    """Median seconds per step of each part over ``steps`` steps after ``warmup`` untimed ones."""
    times: dict[str, list[float]] = {p: [] for p in PARTS}
    for i in range(warmup + steps):
        t0 = time.perf_counter()
        obs, floats = model.sample_batch()
        t1 = time.perf_counter()
        obs = model.augment_batch(obs, model.num_timesteps)
        t2 = time.perf_counter()
        model.optimizer.zero_grad(set_to_none=True)
        model.loss_backward((obs, floats))
        t3 = time.perf_counter()
        model.update_target()
        model.optimizer.step()
        t4 = time.perf_counter()
        model.num_timesteps += 1
        if i >= warmup:
            for part, dt in zip(PARTS, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
                times[part].append(dt)
    return {part: float(np.median(v)) for part, v in times.items()}


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=48)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--pad", type=int, default=4)
    parser.add_argument("--encoder", default="nature")
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--json", default=None)
    parser.add_argument("--smoke", action="store_true", help="a few steps on small frames, for tests")
    args = parser.parse_args(argv)
    if args.smoke:
        args.size, args.steps = 36, 3
    th.set_num_threads(args.threads)
    model = ICVF(frames_dataset(args.size, n=600 if args.smoke else 4000, episode=100 if args.smoke else 500),
                 preset="image", encoder=args.encoder, batch_size=args.batch,
                 augmentation={"pad": args.pad} if args.pad else {}, seed=0)
    parts = time_parts(model, args.steps, warmup=1 if args.smoke else 5)
    total = sum(parts.values())
    res: dict[str, float] = {"size": args.size, "batch": args.batch, "pad": args.pad, "threads": args.threads,
                             "steps": args.steps, "step_ms": total * 1e3}
    print(f"ICVF step parts ({args.encoder}, {args.size}px, batch {args.batch}, pad {args.pad}, "
          f"{args.threads} thread(s), median of {args.steps} steps)")
    print(f"{'part':<14} {'ms':>8} {'share':>7}")
    for part, sec in parts.items():
        res[f"{part}_ms"], res[f"{part}_share"] = sec * 1e3, sec / total
        print(f"{part:<14} {sec * 1e3:8.2f} {sec / total:7.1%}")
    print(f"{'step':<14} {total * 1e3:8.2f}")
    if args.json:
        write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
