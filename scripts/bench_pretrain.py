"""Benchmark ICVF update steps/s and their utilisation of this machine's float32 GEMM rate, and each
comparison method's steps/s on the same two configs (``{method}_state_steps_per_s``, ``{method}_image_steps_per_s``).

The GEMM rate is the best of 10 2048x2048 float32 matmuls, measured before and after the
configs (the higher is used), at the bench's thread count.

    python scripts/bench_pretrain.py --json results/bench_pretrain.json
    python scripts/bench_pretrain.py --smoke            # a few steps, for tests
    python scripts/bench_pretrain.py --methods vip,cpc  # only these comparison methods (--methods "" for none)

utilisation = steps/s x W / GEMM rate, W the useful FLOPs of one update as the reference facts
count them (state config 2.16 GFLOP, image config 54.6 GFLOP).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch as th

from sb3_icvf.baselines import METHODS, make_pretrainer
from sb3_icvf.data.io import write_json
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.icvf import ICVF
from sb3_icvf.pretrainer import Pretrainer

BASELINES = tuple(m for m in METHODS if m != "icvf")

STATE_GFLOP = 2.16
IMAGE_GFLOP = 54.6


def gemm_gflops(n: int = 2048, repeats: int = 10) -> float:
    """Best-of-``repeats`` float32 ``n x n`` matmul rate at the current thread count."""
    a, b = th.randn(n, n), th.randn(n, n)
    out = th.empty(n, n)
    th.matmul(a, b, out=out)
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        th.matmul(a, b, out=out)
        best = min(best, time.perf_counter() - t)
    return 2 * n**3 / best / 1e9


def _episodes(n: int, length: int) -> np.ndarray:
    ends = np.zeros(n, dtype=bool)
    ends[length - 1 :: length] = True
    return ends


def time_steps(model: Pretrainer, steps: int, warmup: int, blocks: int = 3) -> float:
    """Steps/s of ``model.train_step`` after ``warmup`` untimed steps (best of ``blocks`` blocks)."""
    for _ in range(warmup):
        model.train_step()
    best = 0.0
    for _ in range(blocks):
        t = time.perf_counter()
        for _ in range(steps):
            model.train_step()
        best = max(best, steps / (time.perf_counter() - t))
    return best


def gemm_fraction(model: ICVF, steps: int = 3) -> float:
    """Share of a training step's CPU time spent in matmul/conv kernels (torch profiler)."""
    from torch.profiler import profile

    with profile() as prof:
        for _ in range(steps):
            model.train_step()
    events = prof.key_averages()
    kernels = ("aten::mm", "aten::bmm", "aten::addmm", "aten::baddbmm", "aten::mkldnn_convolution",
               "aten::convolution_backward")
    total = sum(e.self_cpu_time_total for e in events)
    return sum(e.self_cpu_time_total for e in events if e.key in kernels) / max(total, 1e-9)


def state_dataset(seed: int = 0) -> PassiveDataset:
    """100k 29-d observations in 1000-step episodes."""
    obs = np.random.default_rng(seed).standard_normal((100_000, 29)).astype(np.float32)
    return PassiveDataset.from_arrays(obs, _episodes(len(obs), 1000))


def image_dataset(seed: int = 0) -> PassiveDataset:
    """5k 64x64x3 uint8 frames in 100-step episodes."""
    frames = np.random.default_rng(seed).integers(0, 256, size=(5_000, 64, 64, 3), dtype=np.uint8)
    return PassiveDataset.from_arrays(frames, _episodes(len(frames), 100))


def state_model(seed: int = 0, dataset: PassiveDataset | None = None) -> ICVF:
    """(a) 29-d observations, [256, 256], d 256, ensemble 2, batch 256."""
    ds = state_dataset(seed) if dataset is None else dataset
    return ICVF(ds, preset="state", hidden_dims=(256, 256), ensemble_size=2, batch_size=256, seed=seed)


def image_model(seed: int = 0, dataset: PassiveDataset | None = None) -> ICVF:
    """(b) 64x64x3 uint8 frames, IMPALA encoder, batch 64."""
    ds = image_dataset(seed) if dataset is None else dataset
    return ICVF(ds, preset="image", hidden_dims=(256, 256), ensemble_size=2, seed=seed)


def method_model(method: str, config: str, dataset: PassiveDataset, seed: int = 0) -> Pretrainer:
    """A comparison method on config (a) or (b): the same data, encoder, phi sizes ([256, 256]) and batch."""
    batch = {"batch_size": 256} if config == "state" else {}
    return make_pretrainer(method, dataset, preset=config, hidden_dims=(256, 256), seed=seed, **batch)


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", default=None, help="write the flat results object here")
    parser.add_argument("--smoke", action="store_true", help="two timed steps per config (for tests)")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    parser.add_argument("--breakdown", action="store_true", help="also profile the share of time in GEMM/conv")
    parser.add_argument("--state-steps", type=int, default=30)
    parser.add_argument("--image-steps", type=int, default=3)
    parser.add_argument("--methods", default=",".join(BASELINES),
                        help=f"comma-separated comparison methods to time too (default: all of {BASELINES})")
    args = parser.parse_args(argv)
    methods = [m for m in args.methods.split(",") if m]
    unknown = sorted(set(methods) - set(BASELINES))
    if unknown:
        parser.error(f"unknown methods {unknown}; valid methods: {list(BASELINES)}")
    if args.threads:
        th.set_num_threads(args.threads)
    s_steps, i_steps, warm = (2, 1, 1) if args.smoke else (args.state_steps, args.image_steps, 3)
    gemm = gemm_gflops(512 if args.smoke else 2048, 2 if args.smoke else 10)
    datasets = {"state": state_dataset(), "image": image_dataset()}
    models = {"state": state_model(dataset=datasets["state"]), "image": image_model(dataset=datasets["image"])}
    state = time_steps(models["state"], s_steps, warm)
    image = time_steps(models["image"], i_steps, 1)
    # smoke: one untimed and one timed step per method and config, to keep the test short
    m_warm, m_blocks = (1, 1) if args.smoke else (warm, 3)
    method_rates = {
        (m, c): time_steps(method_model(m, c, datasets[c]), s_steps if c == "state" else i_steps,
                           m_warm if c == "state" else 1, m_blocks)
        for m in methods
        for c in ("state", "image")
    }
    # the rate fluctuates on shared machines: take the best of before and after (the stricter ratio)
    gemm = max(gemm, gemm_gflops(512 if args.smoke else 2048, 2 if args.smoke else 10))
    res = {
        "threads": th.get_num_threads(),
        "gemm_gflops": gemm,
        "state_steps_per_s": state,
        "state_utilisation": state * STATE_GFLOP / gemm,
        "image_steps_per_s": image,
        "image_utilisation": image * IMAGE_GFLOP / gemm,
        **{f"{m}_{c}_steps_per_s": rate for (m, c), rate in method_rates.items()},
    }
    if args.breakdown:
        for name, model in models.items():
            res[f"{name}_gemm_time_fraction"] = gemm_fraction(model, 1 if args.smoke or name == "image" else 5)
    print(f"{'config':<8}{'steps/s':>12}{'GFLOP/step':>12}{'GFLOP/s':>10}{'utilisation':>13}")
    for name, sps, w in (("state", state, STATE_GFLOP), ("image", image, IMAGE_GFLOP)):
        print(f"{name:<8}{sps:>12.2f}{w:>12.2f}{sps * w:>10.1f}{sps * w / gemm:>13.3f}")
    print(f"float32 GEMM rate: {gemm:.1f} GFLOP/s on {res['threads']} threads")
    if methods:
        print(f"{'method':<8}{'state steps/s':>15}{'image steps/s':>15}")
        print(f"{'icvf':<8}{state:>15.2f}{image:>15.2f}")
        for m in methods:
            print(f"{m:<8}{method_rates[m, 'state']:>15.2f}{method_rates[m, 'image']:>15.2f}")
    for name in ("state", "image"):
        if f"{name}_gemm_time_fraction" in res:
            print(f"{name}: {res[f'{name}_gemm_time_fraction']:.0%} of step time in matmul/conv kernels")
    if args.json:
        write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
