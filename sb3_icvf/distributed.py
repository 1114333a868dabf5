"""torch.distributed plumbing for the pretrainers: torchrun's environment, DDP, rank-0 I/O and clear failures.

A pretrainer started by ``torchrun`` reads the process group from torchrun's environment variables
(``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK``, ``MASTER_ADDR``, ``MASTER_PORT``) through
:func:`init_from_env`; without them (or with ``WORLD_SIZE=1``) nothing is set up and a run is the
single-process run it always was. Gradients are averaged by ``DistributedDataParallel`` around the
method's loss (:class:`DataParallel`, the one mechanism every pretrainer uses); everything else
(checkpoint broadcast, error agreement, the row exchange of sharded goal sampling) is one
``torch.distributed`` collective. Backends: gloo on CPUs, NCCL on GPUs.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from datetime import timedelta
from typing import Any, TypeVar

import torch as th
import torch.distributed as dist
from torch import nn
from torch.nn.parallel import DistributedDataParallel

from sb3_icvf._deprecation import deprecated_names

#: Environment variable holding the process-group timeout in seconds (a hung rank fails the run after it).
TIMEOUT_ENV = "SB3_ICVF_DIST_TIMEOUT"
DEFAULT_TIMEOUT_S = 300.0
T = TypeVar("T")
_timeout_used: float | None = None  # the timeout the process group was created with (for error messages)


@dataclass(frozen=True)
class DistInfo:
    """Where this process stands in the job: rank, world size, local rank (its GPU), backend."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    backend: str | None = None

    @property
    def enabled(self) -> bool:
        """True when more than one process trains (gradients are all-reduced)."""
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        """Rank 0: the only one that logs and writes checkpoints."""
        return self.rank == 0


class CollectiveError(RuntimeError):
    """A collective operation failed: another rank died, hung past the timeout or lost its connection."""


def current() -> DistInfo:
    """The process group this process belongs to, or a world of one when none is initialised."""
    if not (dist.is_available() and dist.is_initialized()):
        return DistInfo()
    return DistInfo(
        rank=dist.get_rank(),
        world_size=dist.get_world_size(),
        local_rank=int(os.environ.get("LOCAL_RANK", "0")),
        backend=str(dist.get_backend()),
    )


def timeout_s() -> float:
    """The process-group timeout: ``SB3_ICVF_DIST_TIMEOUT`` seconds, else the default (300 s)."""
    text = os.environ.get(TIMEOUT_ENV)
    if text is None:
        return DEFAULT_TIMEOUT_S
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{TIMEOUT_ENV} must be a number of seconds, got {text!r}") from None
    if value <= 0:
        raise ValueError(f"{TIMEOUT_ENV} must be positive, got {value}")
    return value


def init_from_env(backend: str | None = None, timeout: float | None = None) -> DistInfo:
    """Join the process group torchrun describes in the environment; a world of one sets up nothing.

    ``backend`` defaults to NCCL when CUDA is present, else gloo; with NCCL each process takes the GPU
    of its ``LOCAL_RANK``. ``timeout`` (seconds, default :func:`timeout_s`) bounds every collective, so a
    rank that hangs makes the others fail instead of waiting forever.
    """
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistInfo()
    if dist.is_initialized():
        return current()
    missing = [k for k in ("RANK", "MASTER_ADDR", "MASTER_PORT") if k not in os.environ]
    if missing:
        raise ValueError(f"WORLD_SIZE={world} but {missing} are not set: start the run with torchrun")
    backend = backend or ("nccl" if th.cuda.is_available() else "gloo")
    if backend == "nccl":
        th.cuda.set_device(int(os.environ.get("LOCAL_RANK", "0")))
    global _timeout_used
    seconds = timeout_s() if timeout is None else float(timeout)
    dist.init_process_group(backend, timeout=timedelta(seconds=seconds))
    _timeout_used = seconds
    return current()


def shutdown() -> None:
    """Leave the process group (if any), so the process exits without torch's teardown warning."""
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def resolve_device(device: th.device, info: DistInfo) -> th.device:
    """A CUDA device without an index becomes this rank's GPU (``cuda:LOCAL_RANK``) in a distributed run."""
    if device.type == "cuda" and device.index is None and info.enabled:
        return th.device("cuda", info.local_rank)
    return device


def per_rank_batch(global_batch: int, world_size: int) -> int:
    """The per-rank batch of a global batch; the world size must divide it."""
    if isinstance(global_batch, bool) or int(global_batch) != global_batch or global_batch < 1:
        raise ValueError(f"the global batch must be a positive integer, got {global_batch!r}")
    if global_batch % world_size:
        raise ValueError(
            f"a world size of {world_size} does not divide the global batch of {global_batch}: "
            f"choose a global batch that is a multiple of {world_size} (e.g. {world_size * max(1, global_batch // world_size)})"
        )
    return int(global_batch) // world_size


def agree(error: str | None, info: DistInfo | None = None) -> None:
    """Raise on every rank when any rank reports an error (e.g. it cannot read the dataset), naming the ranks.

    Without it a rank that fails early leaves the others waiting in their first collective.
    """
    info = info or current()
    if not info.enabled:
        if error:
            raise ValueError(error)
        return
    errors: list[str | None] = [None] * info.world_size
    dist.all_gather_object(errors, error)
    bad = [(r, e) for r, e in enumerate(errors) if e]
    if bad:
        raise ValueError("; ".join(f"rank {r}: {e}" for r, e in bad))


def on_every_rank(fn: Callable[[], T], what: str, info: DistInfo | None = None) -> T:
    """``fn()`` on every rank; when it fails on any rank, every rank raises one error naming each failure.

    For what every rank reads on its own (the dataset): a rank that cannot read it must not leave the
    others waiting in the first collective.
    """
    info = info or current()
    if not info.enabled:
        return fn()
    result, error = None, None
    try:
        result = fn()
    except (OSError, ValueError, KeyError, TypeError) as exc:
        error = f"{what}: {type(exc).__name__}: {exc}"
    agree(error, info)
    return result  # type: ignore[return-value]


def check_same(value: Any, what: str, info: DistInfo | None = None) -> None:
    """Raise on every rank unless ``value`` (picklable) is equal on all of them, e.g. a dataset's shape."""
    info = info or current()
    if not info.enabled:
        return
    values: list[Any] = [None] * info.world_size
    dist.all_gather_object(values, value)
    odd = [r for r, v in enumerate(values) if v != values[0]]
    if odd:
        raise ValueError(f"{what} differs between ranks: rank 0 has {values[0]!r}, rank {odd[0]} has {values[odd[0]]!r}")


def broadcast_object(obj: Any, src: int = 0, info: DistInfo | None = None) -> Any:
    """``obj`` of rank ``src`` on every rank (a checkpoint read by rank 0, so other nodes need no copy)."""
    info = info or current()
    if not info.enabled:
        return obj
    box = [obj if info.rank == src else None]
    dist.broadcast_object_list(box, src=src)
    return box[0]


def broadcast_module(module: nn.Module, src: int = 0, info: DistInfo | None = None) -> None:
    """Copy ``module``'s parameters and buffers from rank ``src`` to every rank, in place."""
    info = info or current()
    if not info.enabled:
        return
    with th.no_grad():
        for tensor in module.state_dict().values():
            dist.broadcast(tensor, src=src)


def all_reduce_mean(tensor: th.Tensor, info: DistInfo | None = None) -> th.Tensor:
    """The mean of ``tensor`` over ranks (a copy; the input is unchanged)."""
    info = info or current()
    if not info.enabled:
        return tensor
    out = tensor.detach().clone()
    dist.all_reduce(out, op=dist.ReduceOp.SUM)
    return out / info.world_size


def all_reduce_max(tensor: th.Tensor, info: DistInfo | None = None) -> th.Tensor:
    """The elementwise maximum of ``tensor`` over ranks (a copy), e.g. the slowest rank's timings."""
    info = info or current()
    if not info.enabled:
        return tensor
    out = tensor.detach().clone()
    dist.all_reduce(out, op=dist.ReduceOp.MAX)
    return out


def barrier(info: DistInfo | None = None) -> None:
    """Wait for every rank (e.g. until rank 0 has written the final checkpoint)."""
    info = info or current()
    if info.enabled:
        dist.barrier()


def flat_parameters(module: nn.Module) -> th.Tensor:
    """All parameters of ``module`` as one float64 CPU vector (to compare ranks or runs)."""
    return th.cat([p.detach().reshape(-1).double().cpu() for p in module.parameters()])


def gather_flat(tensor: th.Tensor, info: DistInfo | None = None) -> list[th.Tensor]:
    """``tensor`` of every rank, in rank order (equal shapes)."""
    info = info or current()
    if not info.enabled:
        return [tensor]
    out = [th.empty_like(tensor) for _ in range(info.world_size)]
    dist.all_gather(out, tensor)
    return out


def exchange_rows(send: th.Tensor, send_counts: list[int], recv_counts: list[int]) -> th.Tensor:
    """All-to-all of rows: rank r's ``send`` holds ``send_counts[q]`` rows for each rank q, in rank order.

    Returns the ``sum(recv_counts)`` rows received, ``recv_counts[s]`` from each rank s in rank order.
    """
    recv = send.new_empty((sum(recv_counts), *send.shape[1:]))
    dist.all_to_all_single(recv, send.contiguous(), recv_counts, send_counts)
    return recv


class _LossModule(nn.Module):
    """A pretrainer's update loss as the forward of a module that holds the online network, so
    DistributedDataParallel sees the pass whose gradients it averages."""

    def __init__(self, network: nn.Module, loss: Callable[[tuple[th.Tensor, th.Tensor]], Any]) -> None:
        super().__init__()
        self.network = network
        self._loss = loss  # a bound method (not a module): the loss reads the same network

    def forward(self, obs: th.Tensor, floats: th.Tensor) -> Any:
        """``loss((obs, floats))``: the loss and its diagnostics."""
        return self._loss((obs, floats))


class DataParallel:
    """The one distributed mechanism of the pretrainers: DistributedDataParallel around a method's loss.

    Built on the first step of a distributed run: every rank starts from rank 0's online network (DDP's
    constructor broadcasts it) and target network (broadcast here); calling it runs ``loss((obs, floats))``
    through DDP's forward, and the backward of its loss all-reduces (averages) the gradients in buckets, so a
    step of N ranks x b is a step on the global batch N x b and the parameters stay equal on every rank.
    Every parameter of ``network`` must receive a gradient from the loss (DDP's default; the methods here do).

    :param network: the online network (the optimiser's parameters).
    :param loss: ``(obs, floats) -> (loss, info)``, e.g. a pretrainer's ``update_loss``.
    :param device: the network's device (a CUDA device names this rank's GPU).
    :param target: a target network to start from rank 0's copy too, or None.
    """

    def __init__(
        self,
        network: nn.Module,
        loss: Callable[[tuple[th.Tensor, th.Tensor]], Any],
        device: th.device,
        target: nn.Module | None = None,
        info: DistInfo | None = None,
    ) -> None:
        info = info or current()
        if target is not None:
            broadcast_module(target, info=info)
        ids = [device.index] if device.type == "cuda" and device.index is not None else None
        self.ddp = DistributedDataParallel(_LossModule(network, loss), device_ids=ids, gradient_as_bucket_view=True)

    def __call__(self, batch: tuple[th.Tensor, th.Tensor]) -> Any:
        """The loss of ``batch`` through DDP's forward (its backward averages the gradients over ranks)."""
        return self.ddp(*batch)

    def no_sync(self) -> contextlib.AbstractContextManager:
        """DDP's ``no_sync``: backward passes inside it skip the all-reduce (to time it, or accumulate)."""
        return self.ddp.no_sync()


class _ValuesModule(nn.Module):
    """``network.values`` as a module's forward (the ICVF's former DDP wrapper; kept for :class:`_DDPValues`)."""

    def __init__(self, network: nn.Module) -> None:
        super().__init__()
        self.network = network

    def forward(self, sgz: th.Tensor) -> th.Tensor:
        """``V(s, s+, z)`` of rows packed ``[s; s+; s_z]``."""
        return self.network.values(sgz)


class _DDPValues:
    """Deprecated: the ICVF's former DDP wrapper of ``network.values``; the pretrainers use :class:`DataParallel`."""

    def __init__(self, network: nn.Module, device: th.device) -> None:
        ids = [device.index] if device.type == "cuda" and device.index is not None else None
        self.ddp = DistributedDataParallel(_ValuesModule(network), device_ids=ids, gradient_as_bucket_view=True)

    def values(self, sgz: th.Tensor) -> th.Tensor:
        """DDP's forward of ``network.values``."""
        return self.ddp(sgz)


@contextlib.contextmanager
def collective_errors(step: int, info: DistInfo) -> Iterator[None]:
    """Turn a failed collective into a :class:`CollectiveError` that says what probably happened."""
    if not info.enabled:
        yield
        return
    try:
        yield
    except CollectiveError:
        raise
    except RuntimeError as exc:
        seconds = _timeout_used if _timeout_used is not None else timeout_s()
        raise CollectiveError(
            f"rank {info.rank} of {info.world_size}: a collective operation failed at step {step}: another rank "
            f"probably died or hung (collectives wait {seconds:g} s, set by --dist-timeout or {TIMEOUT_ENV}; "
            f"torchrun's summary names the rank that exited first). Cause: {type(exc).__name__}: {exc}"
        ) from exc


# the ICVF-only DDP wrapper, replaced by the one mechanism every method shares -> (the object, its new spelling)
_DEPRECATED: dict[str, tuple[Any, str]] = {
    "DDPValues": (_DDPValues, "sb3_icvf.distributed.DataParallel"),
    "ValuesModule": (_ValuesModule, "sb3_icvf.distributed.DataParallel"),
}

__getattr__ = deprecated_names("sb3_icvf.distributed", _DEPRECATED)


__all__ = [
    "CollectiveError",
    "DataParallel",
    "DistInfo",
    "TIMEOUT_ENV",
    "agree",
    "all_reduce_max",
    "all_reduce_mean",
    "barrier",
    "broadcast_module",
    "broadcast_object",
    "check_same",
    "current",
    "exchange_rows",
    "flat_parameters",
    "gather_flat",
    "init_from_env",
    "on_every_rank",
    "per_rank_batch",
    "resolve_device",
    "shutdown",
]
