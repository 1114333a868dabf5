"""Ensembles of MLPs evaluated as one batched module (stacked weights, one GEMM per layer).

An ensemble of ``E`` MLPs keeps its layer weights as stacked tensors: the first layer as one wide
``(in, E * out)`` matrix so that a shared input needs a single matmul for every member, the later
layers as ``(E, in, out)`` for ``baddbmm``. No Python loop over members.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch as th
import torch.nn.functional as F
from torch import nn

#: LayerNorm epsilon of the release's ``LayerNormMLP`` (flax's default)
LAYER_NORM_EPS = 1e-6


class EnsembleMLP(nn.Module):
    """``E`` independent MLPs with ReLU, Xavier-uniform weights and zero biases (as the release).

    ``forward(x)`` takes a shared input ``(B, in)`` or per-member inputs ``(E, B, in)`` and returns
    ``(E, B, out)``; ``forward_member(x, k)`` runs member ``k`` alone on views of the same weights.
    ``layer_norm=True`` is the release's ``LayerNormMLP``: every activated layer is GELU then a LayerNorm
    with its own per-member scale (init 1) and shift (init 0), so every activated layer's output has a
    fixed scale per input.
    """

    def __init__(
        self, in_dim: int, dims: Sequence[int], ensemble_size: int, final_activation: bool = True,
        layer_norm: bool = False,
    ) -> None:
        super().__init__()
        if len(dims) == 0:
            raise ValueError("an MLP needs at least one layer")
        self.in_dim, self.dims, self.ensemble_size = in_dim, tuple(int(d) for d in dims), ensemble_size
        self.final_activation = final_activation
        self.layer_norm = layer_norm
        e = ensemble_size
        self.weight0 = nn.Parameter(th.empty(in_dim, e * self.dims[0]))
        self.bias0 = nn.Parameter(th.zeros(e * self.dims[0]))
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for d_in, d_out in zip(self.dims[:-1], self.dims[1:], strict=True):
            self.weights.append(nn.Parameter(th.empty(e, d_in, d_out)))
            self.biases.append(nn.Parameter(th.zeros(e, 1, d_out)))
        # LayerNorm scale and shift of every activated layer, (E, 1, d) each (empty without layer_norm)
        self.norm_weights = nn.ParameterList()
        self.norm_biases = nn.ParameterList()
        if layer_norm:
            n_norms = len(self.dims) if final_activation else len(self.dims) - 1
            for d in self.dims[:n_norms]:
                self.norm_weights.append(nn.Parameter(th.ones(e, 1, d)))
                self.norm_biases.append(nn.Parameter(th.zeros(e, 1, d)))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Xavier-uniform per member (every member shares the bound, so one draw per tensor)."""
        bound = math.sqrt(6.0 / (self.in_dim + self.dims[0]))
        nn.init.uniform_(self.weight0, -bound, bound)
        nn.init.zeros_(self.bias0)
        for w, b in zip(self.weights, self.biases, strict=True):
            bound = math.sqrt(6.0 / (w.shape[1] + w.shape[2]))
            nn.init.uniform_(w, -bound, bound)
            nn.init.zeros_(b)
        for w, b in zip(self.norm_weights, self.norm_biases, strict=True):
            nn.init.ones_(w)
            nn.init.zeros_(b)

    @property
    def out_dim(self) -> int:
        return self.dims[-1]

    def _act(self, h: th.Tensor, last: bool) -> th.Tensor:
        # in place: h is a fresh GEMM output that no backward needs (saves a pass over memory)
        return th.relu_(h) if (not last or self.final_activation) else h

    def _norm_act(self, h: th.Tensor, layer: int, member: int | None = None) -> th.Tensor:
        """GELU then LayerNorm with layer ``layer``'s per-member affine (``member`` alone, or every member
        of an ``(E, B, d)`` ``h``); the last layer passes through untouched without ``final_activation``."""
        if layer == len(self.dims) - 1 and not self.final_activation:
            return h
        h = F.layer_norm(F.gelu(h), (h.shape[-1],), eps=LAYER_NORM_EPS)
        w, b = self.norm_weights[layer], self.norm_biases[layer]
        if member is not None:
            w, b = w[member, 0], b[member, 0]
        return th.addcmul(b, h, w)

    def forward(self, x: th.Tensor) -> th.Tensor:
        if self.layer_norm:
            return self._forward_layer_norm(x)
        e, d0 = self.ensemble_size, self.dims[0]
        n_layers = len(self.dims)
        # GEMM then an in-place bias add: cheaper on CPU than addmm/baddbmm's broadcast-copy of the bias
        if x.dim() == 2:
            # activation on the contiguous (B, E * d0) product, then a free transposed view
            h = self._act(th.mm(x, self.weight0).add_(self.bias0), n_layers == 1)
            h = h.view(x.shape[0], e, d0).transpose(0, 1)
        else:
            w0 = self.weight0.view(self.in_dim, e, d0).transpose(0, 1)
            h = self._act(th.bmm(x, w0).add_(self.bias0.view(e, 1, d0)), n_layers == 1)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = self._act(th.bmm(h, w).add_(b), i == n_layers - 2)
        return h

    def _forward_layer_norm(self, x: th.Tensor) -> th.Tensor:
        """``forward`` with GELU + LayerNorm layers (GELU's backward needs its input, so nothing in place)."""
        e, d0 = self.ensemble_size, self.dims[0]
        if x.dim() == 2:
            h = th.mm(x, self.weight0).add_(self.bias0).view(x.shape[0], e, d0).transpose(0, 1)
        else:
            h = th.bmm(x, self.weight0.view(self.in_dim, e, d0).transpose(0, 1)).add_(self.bias0.view(e, 1, d0))
        h = self._norm_act(h, 0)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = self._norm_act(th.bmm(h, w).add_(b), i + 1)
        return h

    def forward_member(self, x: th.Tensor, k: int) -> th.Tensor:
        """Member ``k`` alone on a ``(B, in)`` input: the representation path used downstream."""
        d0 = self.dims[0]
        n_layers = len(self.dims)
        h = th.mm(x, self.weight0[:, k * d0 : (k + 1) * d0]).add_(self.bias0[k * d0 : (k + 1) * d0])
        if self.layer_norm:
            h = self._norm_act(h, 0, k)
            for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
                h = self._norm_act(th.mm(h, w[k]).add_(b[k, 0]), i + 1, k)
            return h
        h = self._act(h, n_layers == 1)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = self._act(th.mm(h, w[k]).add_(b[k, 0]), i == n_layers - 2)
        return h


class EnsembleLinear(nn.Module):
    """``E`` dense ``d -> d`` layers with bias on per-member inputs ``(E, B, d)`` (one ``baddbmm``)."""

    def __init__(self, in_dim: int, out_dim: int, ensemble_size: int) -> None:
        super().__init__()
        bound = math.sqrt(6.0 / (in_dim + out_dim))
        self.weight = nn.Parameter(th.empty(ensemble_size, in_dim, out_dim).uniform_(-bound, bound))
        self.bias = nn.Parameter(th.zeros(ensemble_size, 1, out_dim))

    def forward(self, x: th.Tensor) -> th.Tensor:
        return th.bmm(x, self.weight).add_(self.bias)


__all__ = ["EnsembleLinear", "EnsembleMLP"]
