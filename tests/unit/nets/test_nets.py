"""Networks against plain per-member torch arithmetic: ensembles, ICVF heads, encoders, init."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from torch import nn

from sb3_icvf.nets import (
    ImpalaEncoder,
    MonolithicICVF,
    MultilinearICVF,
    build_encoder,
    build_value_network,
)
from sb3_icvf.nets.ensemble import EnsembleLinear, EnsembleMLP

ATOL = 1e-5
#: gradients sum many float32 terms in another order per path (batched einsum against per-member matmuls): their
#: rounding differs by CPU, up to about 2e-5 on some, so their check is looser than the forward's
GRAD_ATOL = 1e-4


def _member_mlp(mlp: EnsembleMLP, x: th.Tensor, k: int) -> th.Tensor:
    """Member ``k`` of ``mlp`` with plain ops on weight slices (reference implementation)."""
    d0 = mlp.dims[0]
    layers = [(mlp.weight0[:, k * d0 : (k + 1) * d0], mlp.bias0[k * d0 : (k + 1) * d0])]
    layers += [(w[k], b[k, 0]) for w, b in zip(mlp.weights, mlp.biases, strict=True)]
    h = x
    for j, (w, b) in enumerate(layers):
        h = h @ w + b
        if j < len(layers) - 1 or mlp.final_activation:
            if mlp.layer_norm:  # the release's LayerNormMLP: Dense, GELU, LayerNorm (flax eps 1e-6)
                h = th.nn.functional.gelu(h)
                mean, var = h.mean(-1, keepdim=True), h.var(-1, unbiased=False, keepdim=True)
                h = (h - mean) / th.sqrt(var + 1e-6) * mlp.norm_weights[j][k, 0] + mlp.norm_biases[j][k, 0]
            else:
                h = th.relu(h)
    return h


def _member_linear(lin: EnsembleLinear, x: th.Tensor, k: int) -> th.Tensor:
    return x @ lin.weight[k] + lin.bias[k, 0]


def _randomise(module: nn.Module, seed: int = 0) -> None:
    """Non-zero biases everywhere, so a dropped bias term cannot go unnoticed."""
    g = th.Generator().manual_seed(seed)
    with th.no_grad():
        for p in module.parameters():
            p.add_(0.1 * th.randn(p.shape, generator=g))


def _value_by_hand(net: MultilinearICVF, s: th.Tensor, g: th.Tensor, sz: th.Tensor, k: int) -> th.Tensor:
    """The facts file's formula for member ``k``: sum((A(Tz*phi)+a) * (B(Tz*psi)+b)), z = psi(s_z)."""
    phi = _member_mlp(net.phi, net.encoder(s), k)
    psi = _member_mlp(net.psi, net.encoder(g), k)
    z = _member_mlp(net.psi, net.encoder(sz), k)
    tz = th.ones_like(z) if net.T is None else _member_mlp(net.T, z, k)
    return (_member_linear(net.A, tz * phi, k) * _member_linear(net.B, tz * psi, k)).sum(-1)


# ------------------------------------------------------------------------------------- EnsembleMLP


@pytest.mark.parametrize("final_activation", [True, False])
@pytest.mark.parametrize("dims", [(7,), (16, 8), (16, 12, 8)])
def test_ensemble_mlp_matches_members(dims: tuple[int, ...], final_activation: bool) -> None:
    th.manual_seed(0)
    e, b, d_in = 3, 5, 6
    mlp = EnsembleMLP(d_in, dims, e, final_activation)
    _randomise(mlp)
    x = th.randn(b, d_in)
    out = mlp(x)
    assert out.shape == (e, b, dims[-1])
    xs = th.randn(e, b, d_in)
    out_per = mlp(xs)
    assert out_per.shape == (e, b, dims[-1])
    for k in range(e):
        th.testing.assert_close(out[k], _member_mlp(mlp, x, k), atol=ATOL, rtol=0)
        th.testing.assert_close(out_per[k], _member_mlp(mlp, xs[k], k), atol=ATOL, rtol=0)
        th.testing.assert_close(mlp.forward_member(x, k), out[k], atol=ATOL, rtol=0)
    if not final_activation:
        assert (out < 0).any()
    else:
        assert (out >= 0).all()


@pytest.mark.parametrize("final_activation", [True, False])
@pytest.mark.parametrize("dims", [(7,), (16, 8), (16, 12, 8)])
def test_layer_norm_mlp_matches_members(dims: tuple[int, ...], final_activation: bool) -> None:
    """GELU + LayerNorm layers with per-member affine, batched, against the release's per-member formula."""
    th.manual_seed(0)
    e, b, d_in = 3, 5, 6
    mlp = EnsembleMLP(d_in, dims, e, final_activation, layer_norm=True)
    n_norms = len(dims) if final_activation else len(dims) - 1
    assert len(mlp.norm_weights) == n_norms
    assert all((w == 1).all() for w in mlp.norm_weights) and all((b == 0).all() for b in mlp.norm_biases)
    _randomise(mlp)  # scales and shifts off 1 and 0, per member
    x, xs = th.randn(b, d_in), th.randn(e, b, d_in)
    out, out_per = mlp(x), mlp(xs)
    assert out.shape == out_per.shape == (e, b, dims[-1])
    for k in range(e):
        th.testing.assert_close(out[k], _member_mlp(mlp, x, k), atol=ATOL, rtol=0)
        th.testing.assert_close(out_per[k], _member_mlp(mlp, xs[k], k), atol=ATOL, rtol=0)
        th.testing.assert_close(mlp.forward_member(x, k), out[k], atol=ATOL, rtol=0)
    mlp(x).square().sum().backward()
    batched = [p.grad.clone() for p in mlp.parameters()]
    mlp.zero_grad()
    sum(_member_mlp(mlp, x, k).square().sum() for k in range(e)).backward()
    for g_batched, p in zip(batched, mlp.parameters(), strict=True):
        th.testing.assert_close(g_batched, p.grad, atol=GRAD_ATOL, rtol=1e-5)


def test_layer_norm_fixes_each_frames_scale() -> None:
    """At initialisation (scale 1, shift 0) a final LayerNorm leaves every row at mean 0 and unit variance,
    however small the input; without the option the state dict has no extra entries (old checkpoints load)."""
    th.manual_seed(0)
    mlp = EnsembleMLP(4, (16, 8), 2, layer_norm=True)
    out = mlp(1e-3 * th.randn(10, 4))
    th.testing.assert_close(out.mean(-1), th.zeros(2, 10), atol=1e-5, rtol=0)
    th.testing.assert_close(out.var(-1, unbiased=False), th.ones(2, 10), atol=1e-3, rtol=0)
    plain = EnsembleMLP(4, (16, 8), 2)
    assert set(plain.state_dict()) == {"weight0", "bias0", "weights.0", "biases.0"}
    assert set(mlp.state_dict()) - set(plain.state_dict()) == {
        "norm_weights.0", "norm_weights.1", "norm_biases.0", "norm_biases.1"}


def test_ensemble_members_are_independent() -> None:
    th.manual_seed(0)
    mlp = EnsembleMLP(4, (8, 8), 2)
    x = th.randn(3, 4)
    before = mlp(x).detach()
    with th.no_grad():
        mlp.weight0[:, 8:].add_(1.0)  # member 1's first layer only
        mlp.weights[0][1].mul_(2.0)
    after = mlp(x).detach()
    th.testing.assert_close(after[0], before[0])
    assert not th.allclose(after[1], before[1])


def test_ensemble_mlp_gradients_match_members() -> None:
    th.manual_seed(1)
    mlp = EnsembleMLP(5, (8, 4), 2)
    _randomise(mlp)
    x = th.randn(6, 5)
    mlp(x).square().sum().backward()
    batched = [p.grad.clone() for p in mlp.parameters()]
    mlp.zero_grad()
    sum(_member_mlp(mlp, x, k).square().sum() for k in range(2)).backward()
    for g_batched, p in zip(batched, mlp.parameters(), strict=True):
        th.testing.assert_close(g_batched, p.grad, atol=GRAD_ATOL, rtol=1e-5)


def test_xavier_bound_and_zero_biases() -> None:
    th.manual_seed(0)
    mlp = EnsembleMLP(40, (64, 32), 2)
    bound0 = math.sqrt(6.0 / (40 + 64))
    assert mlp.weight0.abs().max() <= bound0
    assert mlp.weight0.abs().max() > 0.95 * bound0  # uniform over the whole interval, not narrower
    bound1 = math.sqrt(6.0 / (64 + 32))
    assert mlp.weights[0].abs().max() <= bound1
    assert mlp.weights[0].abs().max() > 0.95 * bound1
    # uniform on [-a, a] has standard deviation a / sqrt(3)
    assert abs(mlp.weight0.std().item() - bound0 / math.sqrt(3)) < 0.05 * bound0
    assert (mlp.bias0 == 0).all() and all((b == 0).all() for b in mlp.biases)
    lin = EnsembleLinear(32, 32, 2)
    assert lin.weight.abs().max() <= math.sqrt(6.0 / 64)
    assert (lin.bias == 0).all()


def test_ensemble_mlp_needs_a_layer() -> None:
    with pytest.raises(ValueError, match="at least one layer"):
        EnsembleMLP(3, (), 2)


# ------------------------------------------------------------------------------------ ICVF heads


def _multilinear(intent: bool = True, e: int = 2, d_in: int = 5, dims=(16, 8)) -> MultilinearICVF:
    th.manual_seed(0)
    net = build_value_network("multilinear" if intent else "no_intent", nn.Flatten(), d_in, dims, e, True)
    _randomise(net)
    return net


@pytest.mark.parametrize("intent", [True, False])
def test_multilinear_values_match_formula(intent: bool) -> None:
    net = _multilinear(intent)
    assert isinstance(net, MultilinearICVF) and net.intent is intent
    assert (net.T is None) is (not intent)
    b = 7
    s, g, sz = th.randn(b, 5), th.randn(b, 5), th.randn(b, 5)
    v = net.values(th.cat([s, g, sz]))
    assert v.shape == (2, b)
    th.testing.assert_close(net(s, g, sz), v)
    for k in range(2):
        th.testing.assert_close(v[k], _value_by_hand(net, s, g, sz, k), atol=ATOL, rtol=1e-5)


def test_no_intent_ignores_the_intention() -> None:
    net = _multilinear(intent=False)
    s, g = th.randn(4, 5), th.randn(4, 5)
    th.testing.assert_close(net(s, g, th.randn(4, 5)), net(s, g, th.randn(4, 5)))
    net = _multilinear(intent=True)
    assert not th.allclose(net(s, g, th.randn(4, 5)), net(s, g, th.randn(4, 5)))


@pytest.mark.parametrize("intent", [True, False])
def test_multilinear_target_values(intent: bool) -> None:
    net = _multilinear(intent)
    b = 6
    s, g, sz, nxt = (th.randn(b, 5) for _ in range(4))
    v_next_g, v_next_z, v_z = net.target_values(th.cat([s, g, sz, nxt]))
    th.testing.assert_close(v_next_g, net(nxt, g, sz), atol=ATOL, rtol=1e-5)
    th.testing.assert_close(v_next_z, net(nxt, sz, sz), atol=ATOL, rtol=1e-5)
    th.testing.assert_close(v_z, net(s, sz, sz), atol=ATOL, rtol=1e-5)
    for k in range(2):
        th.testing.assert_close(v_next_g[k], _value_by_hand(net, nxt, g, sz, k), atol=ATOL, rtol=1e-5)
    only, none1, none2 = net.target_values(th.cat([s, g, sz, nxt]), need_intent=False)
    assert none1 is None and none2 is None
    th.testing.assert_close(only, v_next_g, atol=ATOL, rtol=1e-5)


def test_multilinear_representation_is_phi_of_one_member() -> None:
    net = _multilinear()
    s = th.randn(9, 5)
    for k in range(2):
        rep = net.representation(s, k)
        assert rep.shape == (9, net.features_dim) == (9, 8)
        th.testing.assert_close(rep, _member_mlp(net.phi, s, k), atol=ATOL, rtol=0)
    assert (net.representation(s) >= 0).all()  # final ReLU on, as the release


def test_multilinear_with_image_encoder_shares_it() -> None:
    th.manual_seed(0)
    space = gym.spaces.Box(0, 255, (3, 16, 16), np.uint8)
    enc, dim = build_encoder("impala", space)
    net = build_value_network("multilinear", enc, dim, (16, 8), 2, True)
    assert dim == 32 * 2 * 2
    # one encoder for every head and member
    assert sum(isinstance(m, ImpalaEncoder) for m in net.modules()) == 1
    x = th.rand(3 * 4, 3, 16, 16)
    v = net.values(x)
    s, g, sz = x[:4], x[4:8], x[8:]
    for k in range(2):
        th.testing.assert_close(v[k], _value_by_hand(net, s, g, sz, k), atol=1e-4, rtol=1e-4)


def test_monolithic_shapes_and_targets() -> None:
    th.manual_seed(0)
    net = build_value_network("monolithic", nn.Flatten(), 5, (16, 8), 3, True)
    assert isinstance(net, MonolithicICVF)
    assert net.features_dim == 8  # phi(s): an MLP on the encoder output, the paper's f(phi(s), s+, z)
    b = 4
    s, g, sz, nxt = (th.randn(b, 5) for _ in range(4))
    v = net.values(th.cat([s, g, sz]))
    assert v.shape == (3, b)
    th.testing.assert_close(net(s, g, sz), v)
    ps = net.phi(s)  # (E, B, d)
    ref = net.net(th.cat([ps, th.cat([g, sz], 1).expand(3, b, 10)], 2)).squeeze(-1)
    th.testing.assert_close(v, ref)
    v_next_g, v_next_z, v_z = net.target_values(th.cat([s, g, sz, nxt]))
    for got, want in ((v_next_g, net(nxt, g, sz)), (v_next_z, net(nxt, sz, sz)), (v_z, net(s, sz, sz))):
        assert got.shape == (3, b)
        th.testing.assert_close(got, want, atol=ATOL, rtol=1e-5)
    th.testing.assert_close(net.representation(s, 1), ps[1])
    only, none1, none2 = net.target_values(th.cat([s, g, sz, nxt]), need_intent=False)
    assert none1 is None and none2 is None


def test_unknown_variant() -> None:
    with pytest.raises(ValueError, match="unknown ICVF variant 'bilinear'"):
        build_value_network("bilinear", nn.Flatten(), 4, (8,), 2, True)


# -------------------------------------------------------------------------------------- encoders


def test_impala_encoder_64x64_gives_2048_features() -> None:
    space = gym.spaces.Box(0, 255, (3, 64, 64), np.uint8)
    enc, dim = build_encoder("impala", space)
    assert isinstance(enc, ImpalaEncoder)
    assert dim == 2048
    out = enc(th.rand(2, 3, 64, 64))
    assert out.shape == (2, 2048)
    assert (out >= 0).all()  # ReLU before flatten
    convs = [m for m in enc.modules() if isinstance(m, nn.Conv2d)]
    assert len(convs) == 3 * 5  # per stack: one conv and two residual blocks of two convs
    assert [c.out_channels for c in convs[::5]] == [16, 32, 32]


def test_nature_cnn_on_stacked_frames() -> None:
    space = gym.spaces.Box(0, 255, (4, 84, 84), np.uint8)
    enc, dim = build_encoder("nature", space)
    assert dim == 512
    assert enc(th.rand(2, 4, 84, 84)).shape == (2, 512)
    enc, dim = build_encoder("nature", space, features_dim=64)
    assert dim == 64


def test_mlp_encoder_flattens() -> None:
    space = gym.spaces.Box(-1, 1, (2, 3), np.float32)
    enc, dim = build_encoder("mlp", space)
    assert dim == 6
    assert enc(th.zeros(4, 2, 3)).shape == (4, 6)
    with pytest.raises(ValueError, match="takes no encoder_kwargs"):
        build_encoder("mlp", space, features_dim=3)


def test_encoder_errors() -> None:
    vec = gym.spaces.Box(-1, 1, (8,), np.float32)
    with pytest.raises(ValueError, match="unknown encoder 'resnet'"):
        build_encoder("resnet", vec)
    for name in ("impala", "nature"):
        with pytest.raises(ValueError, match="needs channel-first uint8 image"):
            build_encoder(name, vec)
