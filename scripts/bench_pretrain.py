"""Benchmark ICVF update steps/s and their utilisation of this machine's float32 GEMM rate, and each
comparison method's steps/s on the same two configs (``{method}_state_steps_per_s``, ``{method}_image_steps_per_s``).

The GEMM rate is the best of 10 2048x2048 float32 matmuls, measured before and after the
configs (the higher is used), at the bench's thread count.

    python scripts/bench_pretrain.py --json results/bench_pretrain.json
    python scripts/bench_pretrain.py --smoke            # a few steps, for tests
    python scripts/bench_pretrain.py --methods vip,cpc  # only these comparison methods (--methods "" for none)
    python scripts/bench_pretrain.py --device cuda --mixed-precision-check   # the GPU path
    python scripts/bench_pretrain.py --compile state    # torch.compile of the update against eager

``--device cuda`` also reports the GPU-memory high-water mark of each config (``{config}_gpu_peak_mib``) and
the share of a step's wall time the GPU is busy with kernels (``{config}_gpu_busy_fraction``, from the
profiler); batches reach the GPU as uint8 through pinned memory and are normalised there.
``--mixed-precision-check`` trains a float32 and a ``mixed_precision="bf16"`` copy of each config from the
same start on the same batches and reports both steps/s and the final losses (``{config}_bf16_*``).

utilisation = steps/s x W / GEMM rate, W the useful FLOPs of one update as the reference facts
count them (state config 2.16 GFLOP, image config 54.6 GFLOP).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch as th

from sb3_icvf.baselines import METHODS, make_pretrainer
from sb3_icvf.benchmarks import image_dataset, image_model, state_dataset, state_model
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


def time_steps(model: Pretrainer, steps: int, warmup: int, blocks: int = 3, device: str = "cpu") -> float:
    """Steps/s of ``model.train_step`` after ``warmup`` untimed steps (best of ``blocks`` blocks)."""
    for _ in range(warmup):
        model.train_step()
    best = 0.0
    for _ in range(blocks):
        _sync(device)
        t = time.perf_counter()
        for _ in range(steps):
            model.train_step()
        _sync(device)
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


def method_model(method: str, config: str, dataset: PassiveDataset, seed: int = 0, device: str = "cpu") -> Pretrainer:
    """A comparison method on config (a) or (b): the same data, encoder, phi sizes ([256, 256]) and batch."""
    batch = {"batch_size": 256} if config == "state" else {}
    return make_pretrainer(method, dataset, preset=config, hidden_dims=(256, 256), seed=seed, device=device, **batch)


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        th.cuda.synchronize()


def gpu_profile(model: Pretrainer, steps: int) -> dict[str, float]:
    """GPU-memory high-water mark (MiB) over ``steps`` steps and the share of their wall time in GPU kernels."""
    from torch.profiler import ProfilerActivity, profile

    th.cuda.synchronize()
    th.cuda.reset_peak_memory_stats()
    with profile(activities=[ProfilerActivity.CPU, ProfilerActivity.CUDA]) as prof:
        t = time.perf_counter()
        for _ in range(steps):
            model.train_step()
        th.cuda.synchronize()
        wall = time.perf_counter() - t
    busy_us = sum(getattr(e, "self_device_time_total", getattr(e, "self_cuda_time_total", 0.0))
                  for e in prof.key_averages())
    return {"gpu_peak_mib": th.cuda.max_memory_allocated() / 2**20, "gpu_busy_fraction": busy_us / 1e6 / wall}


def mixed_precision_check(make: object, steps: int, device: str) -> dict[str, float]:
    """float32 against bf16 autocast from one start on the same batches: steps/s and the mean loss of the last
    quarter of ``steps`` each, and their relative difference."""
    out: dict[str, float] = {}
    for mode in ("no", "bf16"):
        model = make(mixed_precision=mode)  # type: ignore[operator]
        model.train_step()
        _sync(device)
        t = time.perf_counter()
        losses = [float(model.train_step()["loss"]) for _ in range(steps)]
        _sync(device)
        key = "fp32" if mode == "no" else "bf16"
        out[f"{key}_steps_per_s"] = steps / (time.perf_counter() - t)
        out[f"{key}_final_loss"] = float(np.mean(losses[-max(1, steps // 4):]))
    out["bf16_loss_rel_diff"] = abs(out["bf16_final_loss"] - out["fp32_final_loss"]) / max(abs(out["fp32_final_loss"]), 1e-12)
    return out


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", default=None, help="write the flat results object here")
    parser.add_argument("--smoke", action="store_true", help="two timed steps per config (for tests)")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    parser.add_argument("--breakdown", action="store_true", help="also profile the share of time in GEMM/conv")
    parser.add_argument("--state-steps", type=int, default=30)
    parser.add_argument("--image-steps", type=int, default=3)
    parser.add_argument("--device", default="cpu", help="cpu (default) or cuda")
    parser.add_argument("--mixed-precision-check", nargs="*", default=None, choices=["state", "image"],
                        help="also train float32 and bf16-autocast copies of these configs (none named: both) "
                             "and report steps/s and losses")
    parser.add_argument("--compile", nargs="*", default=None, choices=["state", "image"],
                        help="also time compile=True copies of these configs (none named: both): compile seconds "
                             "(the first step) and steps/s")
    parser.add_argument("--methods", default=",".join(BASELINES),
                        help=f"comma-separated comparison methods to time too (default: all of {BASELINES})")
    args = parser.parse_args(argv)
    methods = [m for m in args.methods.split(",") if m]
    unknown = sorted(set(methods) - set(BASELINES))
    if unknown:
        parser.error(f"unknown methods {unknown}; valid methods: {list(BASELINES)}")
    if args.threads:
        th.set_num_threads(args.threads)
    device = args.device
    if device.startswith("cuda") and not th.cuda.is_available():
        parser.error("--device cuda: no CUDA device is visible to torch here")
    s_steps, i_steps, warm = (2, 1, 1) if args.smoke else (args.state_steps, args.image_steps, 3)
    gemm = gemm_gflops(512 if args.smoke else 2048, 2 if args.smoke else 10)
    datasets = {"state": state_dataset(), "image": image_dataset()}
    builders = {"state": lambda **kw: state_model(dataset=datasets["state"], device=device, **kw),
                "image": lambda **kw: image_model(dataset=datasets["image"], device=device, **kw)}
    models = {name: make() for name, make in builders.items()}
    state = time_steps(models["state"], s_steps, warm, device=device)
    image = time_steps(models["image"], i_steps, 1, device=device)
    # smoke: one untimed and one timed step per method and config, to keep the test short
    m_warm, m_blocks = (1, 1) if args.smoke else (warm, 3)
    method_rates = {
        (m, c): time_steps(method_model(m, c, datasets[c], device=device), s_steps if c == "state" else i_steps,
                           m_warm if c == "state" else 1, m_blocks, device=device)
        for m in methods
        for c in ("state", "image")
    }
    # the rate fluctuates on shared machines: take the best of before and after (the stricter ratio)
    gemm = max(gemm, gemm_gflops(512 if args.smoke else 2048, 2 if args.smoke else 10))
    res = {
        "device": device,
        "threads": th.get_num_threads(),
        "gemm_gflops": gemm,
        "state_steps_per_s": state,
        "state_utilisation": state * STATE_GFLOP / gemm,
        "image_steps_per_s": image,
        "image_utilisation": image * IMAGE_GFLOP / gemm,
        **{f"{m}_{c}_steps_per_s": rate for (m, c), rate in method_rates.items()},
    }
    if device.startswith("cuda"):
        for name, model in models.items():
            for key, value in gpu_profile(model, s_steps if name == "state" else i_steps).items():
                res[f"{name}_{key}"] = value
    if args.mixed_precision_check is not None:
        for name in args.mixed_precision_check or list(builders):
            make = builders[name]
            n = (4 if args.smoke else 40) if name == "state" else (2 if args.smoke else max(4, i_steps))
            for key, value in mixed_precision_check(make, n, device).items():
                res[f"{name}_{key}"] = value
    if args.compile is not None:
        for name in args.compile or list(builders):
            model = builders[name](compile=True)
            _sync(device)
            t = time.perf_counter()
            model.train_step()  # compiles
            _sync(device)
            res[f"{name}_compile_seconds"] = time.perf_counter() - t
            n = s_steps if name == "state" else i_steps
            res[f"{name}_compiled_steps_per_s"] = time_steps(model, n, 1, device=device)
            res[f"{name}_eager_steps_per_s_after"] = time_steps(models[name], n, 1, device=device)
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
        if f"{name}_gpu_peak_mib" in res:
            print(f"{name}: GPU memory high-water {res[f'{name}_gpu_peak_mib']:.0f} MiB, GPU busy "
                  f"{res[f'{name}_gpu_busy_fraction']:.0%} of the step")
        if f"{name}_bf16_loss_rel_diff" in res:
            print(f"{name}: float32 {res[f'{name}_fp32_steps_per_s']:.2f} steps/s, loss {res[f'{name}_fp32_final_loss']:.4f}; "
                  f"bf16 {res[f'{name}_bf16_steps_per_s']:.2f} steps/s, loss {res[f'{name}_bf16_final_loss']:.4f} "
                  f"(relative difference {res[f'{name}_bf16_loss_rel_diff']:.3f})")
        if f"{name}_compile_seconds" in res:
            print(f"{name}: compile=True {res[f'{name}_compiled_steps_per_s']:.2f} steps/s after "
                  f"{res[f'{name}_compile_seconds']:.0f} s of compiling; eager {res[f'{name}_eager_steps_per_s_after']:.2f}")
        if f"{name}_gemm_time_fraction" in res:
            print(f"{name}: {res[f'{name}_gemm_time_fraction']:.0%} of step time in matmul/conv kernels")
    if args.json:
        write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
