"""Measure ICVF pre-training at world sizes 1 and 2 on CPU (gloo, one thread per rank): steps/s, samples/s, all-reduce share.

Each world size runs in freshly forked ranks with torchrun's environment variables (the code path
torchrun uses), on the configs of ``bench_pretrain.py`` (:mod:`sb3_icvf.benchmarks`). Per row: steps/s (best of 3 timed blocks,
slowest rank), samples/s = steps/s x global batch, and the all-reduce share of a step measured two
ways: ``1 - t(no_sync) / t(step)`` (the step with DDP's gradient all-reduce switched off) and
``t(all_reduce of one gradient-sized buffer) / t(step)``.

    python scripts/bench_distributed.py --json results/bench_distributed.json
    python scripts/bench_distributed.py --smoke            # a few steps, for tests

A 2-core machine shows the overhead of data parallelism, not its speed-up: two ranks share the
cores that one rank's kernels would otherwise have to themselves only when the machine is idle.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing as mp
import os
import socket
import time
from typing import Any

import torch as th

from sb3_icvf import distributed
from sb3_icvf.benchmarks import image_model, state_model
from sb3_icvf.data.io import write_json


def _block(model: Any, steps: int, no_sync: bool = False) -> float:
    """Seconds per step of ``steps`` train steps (optionally without DDP's all-reduce)."""
    ctx = model._ddp.ddp.no_sync() if no_sync and model._ddp is not None else contextlib.nullcontext()
    sync = th.cuda.synchronize if model.device.type == "cuda" else (lambda: None)  # GPU kernels run async
    sync()
    distributed.barrier(model.dist)
    t = time.perf_counter()
    with ctx:
        for _ in range(steps):
            model.train_step()
    sync()
    return (time.perf_counter() - t) / steps


def _allreduce_s(model: Any, repeats: int) -> float:
    """Seconds of one all-reduce of a buffer the size of the gradients (0 in one process)."""
    if not model.dist.enabled:
        return 0.0
    buf = th.zeros(sum(p.numel() for p in model.network.parameters()), device=model.device)
    th.distributed.all_reduce(buf)
    t = time.perf_counter()
    for _ in range(repeats):
        th.distributed.all_reduce(buf)
    return (time.perf_counter() - t) / repeats


def _measure(rank: int, config: str, batch: int | None, steps: int, warmup: int) -> dict[str, float]:
    """One rank's timings (slowest rank reported by the caller)."""
    model = state_model() if config == "state" else image_model()
    if batch is not None:
        model = type(model)(model.dataset, {**model.config.to_dict(), "batch_size": batch})
    for _ in range(warmup):
        model.train_step()
    step_times, nosync_times = [], []
    for _ in range(3):  # interleaved, so a change in the machine's load hits both alike
        step_times.append(_block(model, steps))
        if model.dist.enabled:
            nosync_times.append(_block(model, steps, no_sync=True))
    step = min(step_times)
    nosync = min(nosync_times) if nosync_times else step
    reduce_s = _allreduce_s(model, max(steps, 5))
    step, nosync, reduce_s = distributed.all_reduce_max(th.tensor([step, nosync, reduce_s]), model.dist).tolist()
    return {
        "step_s": step,
        "nosync_s": nosync,
        "allreduce_s": reduce_s,
        "per_rank_batch": model.config.batch_size,
        "params": sum(p.numel() for p in model.network.parameters()),
    }


def _rank(rank: int, world: int, port: int, queue: Any, args: tuple) -> None:
    os.environ.update(
        MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank), WORLD_SIZE=str(world),
        LOCAL_RANK=str(rank), LOCAL_WORLD_SIZE=str(world),
    )
    th.set_num_threads(1)
    try:
        distributed.init_from_env(timeout=120)
        out = _measure(rank, *args)
        if rank == 0:
            queue.put(out)
    except BaseException as exc:
        queue.put({"error": f"{type(exc).__name__}: {exc}"})
    finally:
        with contextlib.suppress(Exception):
            distributed.shutdown()
        os._exit(0)


def run_world(world: int, config: str, batch: int | None, steps: int, warmup: int) -> dict[str, Any]:
    """Fork ``world`` gloo ranks (one thread each) and return rank 0's summary of the slowest rank."""
    ctx = mp.get_context("fork")
    queue = ctx.SimpleQueue()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    procs = [ctx.Process(target=_rank, args=(r, world, port, queue, (config, batch, steps, warmup))) for r in range(world)]
    for p in procs:
        p.start()
    out = queue.get()
    for p in procs:
        p.join()
    if "error" in out:
        raise RuntimeError(f"world size {world}: {out['error']}")
    step = out["step_s"]
    return {
        "config": config,
        "world_size": world,
        "per_rank_batch": out["per_rank_batch"],
        "global_batch": out["per_rank_batch"] * world,
        "steps_per_s": 1 / step,
        "samples_per_s": out["per_rank_batch"] * world / step,
        "step_s": step,
        "nosync_step_s": out["nosync_s"],
        "allreduce_share_nosync": 1 - out["nosync_s"] / step,  # negative: within the machine's noise
        "allreduce_share_direct": out["allreduce_s"] / step,
        "params": out["params"],
    }


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", default=None, help="write the rows here")
    parser.add_argument("--smoke", action="store_true", help="a few steps of the state config (for tests)")
    parser.add_argument("--configs", nargs="+", default=["state"], choices=["state", "image"])
    parser.add_argument("--world-sizes", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--state-steps", type=int, default=30)
    parser.add_argument("--image-steps", type=int, default=3)
    args = parser.parse_args(argv)
    rows = []
    for config in args.configs:
        steps = 2 if args.smoke else (args.state_steps if config == "state" else args.image_steps)
        warmup = 1 if args.smoke or config == "image" else 3
        for world in args.world_sizes:
            rows.append(run_world(world, config, None, steps, warmup))  # per-rank batch fixed (the default)
            if world > 1:  # the same global batch split over the ranks
                base = rows[-1]["per_rank_batch"]
                if base % world == 0:
                    rows.append(run_world(world, config, base // world, steps, warmup))
    print(f"{'config':<7}{'world':>6}{'batch':>12}{'steps/s':>10}{'samples/s':>11}{'all-reduce share':>24}")
    for r in rows:
        batch = f"{r['world_size']}x{r['per_rank_batch']}"
        share = f"{r['allreduce_share_nosync']:.0%} / {r['allreduce_share_direct']:.0%}"
        print(f"{r['config']:<7}{r['world_size']:>6}{batch:>12}{r['steps_per_s']:>10.2f}{r['samples_per_s']:>11.0f}{share:>24}")
    print("all-reduce share: 1 - t(no_sync)/t(step) / t(all_reduce of the gradients)/t(step); one torch thread per rank")
    print("(a negative or zero no_sync share is below the noise of a loaded machine)")
    if args.json:
        write_json(args.json, {"rows": rows, "cpu_count": os.cpu_count(), "torch": th.__version__})
    return rows


if __name__ == "__main__":
    main()
