"""ICVF value networks: the multilinear head (with its no-intent variant) and the monolithic one.

Both map encoded ``(s, s+, s_z)`` to an ensemble of values ``(E, B)``. ``target_values`` computes
the three target-network values the loss needs while computing each side of ``V`` once per
distinct input (phi of s and s', psi of s+ and s_z, T of psi(s_z)).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch as th
from torch import nn

from sb3_icvf.nets.ensemble import EnsembleLinear, EnsembleMLP

VARIANTS = ("multilinear", "no_intent", "monolithic")


class MultilinearICVF(nn.Module):
    """``V(s, s+, z) = sum((A(T(z) * phi(s)) + a) * (B(T(z) * psi(s+)) + b))`` with ``z = psi(s_z)``.

    As the authors' release: phi, psi and T are ReLU MLPs (``hidden_dims``, d = last entry), A and
    B dense ``d x d`` layers with bias, all per ensemble member. ``intent=False`` gives the
    no-intent ablation (T(z) fixed to ones, no T network); ``layer_norm=True`` the release's
    ``use_layer_norm`` (phi, psi and T as GELU + LayerNorm MLPs).
    """

    def __init__(
        self,
        encoder: nn.Module,
        encoder_dim: int,
        hidden_dims: Sequence[int],
        ensemble_size: int = 2,
        final_activation: bool = True,
        intent: bool = True,
        layer_norm: bool = False,
    ) -> None:
        super().__init__()
        self.encoder = encoder
        self.ensemble_size = ensemble_size
        self.intent = intent
        d = int(hidden_dims[-1])
        self.features_dim = d
        self.phi = EnsembleMLP(encoder_dim, hidden_dims, ensemble_size, final_activation, layer_norm)
        self.psi = EnsembleMLP(encoder_dim, hidden_dims, ensemble_size, final_activation, layer_norm)
        self.T = EnsembleMLP(d, hidden_dims, ensemble_size, final_activation, layer_norm) if intent else None
        self.A = EnsembleLinear(d, d, ensemble_size)
        self.B = EnsembleLinear(d, d, ensemble_size)

    def _tz(self, psi_z: th.Tensor) -> th.Tensor:
        if self.T is None:
            return th.ones_like(psi_z)
        return self.T(psi_z)

    def representation(self, obs: th.Tensor, member: int = 0) -> th.Tensor:
        """phi(s) of one ensemble member, ``(B, d)``: what the downstream learner receives."""
        return self.phi.forward_member(self.encoder(obs), member)

    def forward(self, s: th.Tensor, g: th.Tensor, z: th.Tensor) -> th.Tensor:
        """``V(s, s+ = g, z = psi(z))`` for every member, ``(E, B)``."""
        return self.values(th.cat([s, g, z]))

    def values(self, sgz: th.Tensor) -> th.Tensor:
        """``V(s, s+, z)`` from rows packed as ``[s; s+; s_z]`` (one encoder pass), ``(E, B)``."""
        b = sgz.shape[0] // 3
        enc = self.encoder(sgz)
        ph = self.phi(enc[:b])
        ps = self.psi(enc[b:])  # psi(s+), psi(s_z)
        tz = self._tz(ps[:, b:])
        return (self.A(tz * ph) * self.B(tz * ps[:, :b])).sum(-1)

    def target_values(
        self, sgzn: th.Tensor, need_intent: bool = True
    ) -> tuple[th.Tensor, th.Tensor | None, th.Tensor | None]:
        """``V(s', s+, z)``, ``V(s', s_z, z)``, ``V(s, s_z, z)`` from rows packed as ``[s; s+; s_z; s']``.

        Each side of ``V`` is computed once per distinct input and shared between the three
        values. With ``need_intent=False`` (no advantage needed) only ``V(s', s+, z)`` is computed.
        """
        b = sgzn.shape[0] // 4
        if not need_intent:
            v = self.values(th.cat([sgzn[3 * b :], sgzn[b : 3 * b]]))
            return v, None, None
        enc = self.encoder(sgzn)
        ph = self.phi(th.cat([enc[:b], enc[3 * b :]]))  # phi(s), phi(s')
        ps = self.psi(enc[b : 3 * b])  # psi(s+), psi(s_z)
        tz = self._tz(ps[:, b:])
        e, d = tz.shape[0], tz.shape[-1]
        tz2 = tz.unsqueeze(1)  # broadcast T(z) over both halves without copying it
        left = self.A((tz2 * ph.view(e, 2, b, d)).view(e, 2 * b, d))
        right = self.B((tz2 * ps.view(e, 2, b, d)).view(e, 2 * b, d))
        l_s, l_next = left[:, :b], left[:, b:]
        r_g, r_z = right[:, :b], right[:, b:]
        return (l_next * r_g).sum(-1), (l_next * r_z).sum(-1), (l_s * r_z).sum(-1)


class MonolithicICVF(nn.Module):
    """The paper's black-box ablation ``V(s, s+, z) = f(phi(s), s+, z)``: phi(s) an MLP on the encoder
    output (the representation handed downstream), f one MLP per member on ``concat(phi(s), enc(s+),
    enc(s_z))`` -> scalar. ``layer_norm`` applies to phi only."""

    def __init__(
        self,
        encoder: nn.Module,
        encoder_dim: int,
        hidden_dims: Sequence[int],
        ensemble_size: int = 2,
        final_activation: bool = True,
        layer_norm: bool = False,
    ) -> None:
        super().__init__()
        self.encoder = encoder
        self.ensemble_size = ensemble_size
        self.phi = EnsembleMLP(encoder_dim, hidden_dims, ensemble_size, final_activation, layer_norm)
        self.features_dim = self.phi.out_dim
        self.net = EnsembleMLP(self.features_dim + 2 * encoder_dim, [*hidden_dims, 1], ensemble_size,
                               final_activation=False)

    def representation(self, obs: th.Tensor, member: int = 0) -> th.Tensor:
        """phi(s) of one ensemble member, ``(B, d)``."""
        return self.phi.forward_member(self.encoder(obs), member)

    def _value(self, es: th.Tensor, eg: th.Tensor, ez: th.Tensor) -> th.Tensor:
        ps = self.phi(es)  # (E, B, d)
        e, b = ps.shape[0], ps.shape[1]
        rest = th.cat([eg, ez], dim=1).unsqueeze(0).expand(e, b, -1)
        return self.net(th.cat([ps, rest], dim=2)).squeeze(-1)

    def forward(self, s: th.Tensor, g: th.Tensor, z: th.Tensor) -> th.Tensor:
        """``V(s, s+ = g, z)`` for every member, ``(E, B)``."""
        return self.values(th.cat([s, g, z]))

    def values(self, sgz: th.Tensor) -> th.Tensor:
        """``V`` from rows packed as ``[s; s+; s_z]``, ``(E, B)``."""
        b = sgz.shape[0] // 3
        enc = self.encoder(sgz)
        return self._value(enc[:b], enc[b : 2 * b], enc[2 * b :])

    def target_values(
        self, sgzn: th.Tensor, need_intent: bool = True
    ) -> tuple[th.Tensor, th.Tensor | None, th.Tensor | None]:
        """The three target values from rows packed as ``[s; s+; s_z; s']`` (see the multilinear head)."""
        b = sgzn.shape[0] // 4
        enc = self.encoder(sgzn)
        es, eg, ez, en = enc[:b], enc[b : 2 * b], enc[2 * b : 3 * b], enc[3 * b :]
        v_next_g = self._value(en, eg, ez)
        if not need_intent:
            return v_next_g, None, None
        return v_next_g, self._value(en, ez, ez), self._value(es, ez, ez)


def build_value_network(
    variant: str,
    encoder: nn.Module,
    encoder_dim: int,
    hidden_dims: Sequence[int],
    ensemble_size: int,
    final_activation: bool,
    layer_norm: bool = False,
) -> MultilinearICVF | MonolithicICVF:
    """Construct the ICVF value network named by ``variant``."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown ICVF variant {variant!r}; valid variants: {VARIANTS}")
    if variant == "monolithic":
        return MonolithicICVF(encoder, encoder_dim, hidden_dims, ensemble_size, final_activation, layer_norm)
    return MultilinearICVF(
        encoder, encoder_dim, hidden_dims, ensemble_size, final_activation, intent=variant == "multilinear",
        layer_norm=layer_norm,
    )


__all__ = ["VARIANTS", "MonolithicICVF", "MultilinearICVF", "build_value_network"]
