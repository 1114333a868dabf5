"""The release's Atari encoder ("nature_release"): shapes, lecun-normal init, the ICVF on it, and its extractor."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.preprocessing import preprocess_obs

from sb3_icvf.checkpoint import load_checkpoint
from sb3_icvf.data import PassiveDataset
from sb3_icvf.extractor import PretrainedFeaturesExtractor, pretrained_extractor_kwargs
from sb3_icvf.icvf import ICVF, ICVFConfig
from sb3_icvf.methods import make_pretrainer
from sb3_icvf.nets.encoders import ENCODERS, NatureReleaseEncoder, build_encoder


def _space(c: int = 4, h: int = 84, w: int = 84) -> gym.spaces.Box:
    return gym.spaces.Box(0, 255, (c, h, w), np.uint8)


def _convs(encoder: th.nn.Module) -> list[th.nn.Conv2d]:
    return [m for m in encoder.modules() if isinstance(m, th.nn.Conv2d)]


def test_layers_and_output_size_at_84x84() -> None:
    th.manual_seed(0)
    encoder, dim = build_encoder("nature_release", _space())
    assert isinstance(encoder, NatureReleaseEncoder) and dim == 3136 == encoder.features_dim
    convs = _convs(encoder)
    assert [(c.in_channels, c.out_channels, c.kernel_size, c.stride, c.padding) for c in convs] == [
        (4, 32, (8, 8), (4, 4), (0, 0)),
        (32, 64, (4, 4), (2, 2), (0, 0)),
        (64, 64, (3, 3), (1, 1), (0, 0)),
    ]
    assert not any(isinstance(m, th.nn.Linear) for m in encoder.modules())  # flattened straight into the heads
    assert sum(isinstance(m, th.nn.ReLU) for m in encoder.modules()) == 3
    x = th.rand((2, 4, 84, 84))
    hidden = x
    for conv in convs:
        hidden = th.relu(conv(hidden))
    assert tuple(hidden.shape) == (2, 64, 7, 7)
    th.testing.assert_close(encoder(x), hidden.flatten(1))  # conv, ReLU, x3, then flatten in (C, H, W) order


def test_zero_biases_and_lecun_normal_kernels() -> None:
    th.manual_seed(0)
    encoder, _ = build_encoder("nature_release", _space())
    for conv in _convs(encoder):
        assert th.count_nonzero(conv.bias) == 0
        fan_in = conv.in_channels * conv.kernel_size[0] * conv.kernel_size[1]
        weight = conv.weight.detach().double()
        assert abs(weight.mean().item()) < 0.05 / fan_in**0.5
        assert weight.var().item() == pytest.approx(1.0 / fan_in, rel=0.15)
        std = (1.0 / fan_in) ** 0.5 / 0.87962566103423978  # JAX's lecun_normal: truncated at two of these
        assert weight.abs().max().item() <= 2.0 * std + 1e-7


def test_forward_on_uint8_frames() -> None:
    th.manual_seed(0)
    space = _space()
    encoder, dim = build_encoder("nature_release", space)
    frames = th.as_tensor(np.random.default_rng(0).integers(0, 256, (5, 4, 84, 84), dtype=np.uint8))
    with th.no_grad():
        feats = encoder(preprocess_obs(frames, space))  # what the pretrainer and SB3 hand it: frames / 255
        direct = encoder(frames)  # a uint8 batch is divided by 255 first, as the release does
    assert feats.shape == (5, dim) and feats.dtype == th.float32 and th.isfinite(feats).all()
    assert (feats >= 0).all() and (feats > 0).any()  # ReLU output, not all dead
    th.testing.assert_close(direct, feats)


def test_same_padding_is_the_flax_default_output() -> None:
    encoder, dim = build_encoder("nature_release", _space(), padding="same")
    assert dim == 64 * 11 * 11  # flax "SAME": ceil(84 / 4) = 21, ceil(21 / 2) = 11, 11
    assert encoder(th.rand((1, 4, 84, 84))).shape == (1, dim)
    assert build_encoder("nature_release", _space(1, 20, 20), padding="same")[1] == 64 * 3 * 3


def test_errors_name_the_valid_choices() -> None:
    assert "nature_release" in ENCODERS
    with pytest.raises(ValueError, match=r"unknown encoder 'nature_releas'; valid encoders: \(.*'nature_release'"):
        build_encoder("nature_releas", _space())
    with pytest.raises(ValueError, match="unknown encoder 'resnet'; valid encoders"):
        ICVFConfig(encoder="resnet")
    with pytest.raises(ValueError, match=r"at least 36x36 pixels.*got 35x84"):
        build_encoder("nature_release", _space(4, 35, 84))
    assert build_encoder("nature_release", _space(4, 36, 36))[1] == 64  # the smallest frame: 1x1 after conv 3
    with pytest.raises(ValueError, match=r"unknown padding 'full'.*valid: \('valid', 'same'\)"):
        build_encoder("nature_release", _space(), padding="full")
    with pytest.raises(ValueError, match="needs channel-first uint8 image observations"):
        build_encoder("nature_release", gym.spaces.Box(-1.0, 1.0, (4, 84, 84), np.float32))


# ------------------------------------------------------------------------------- ICVF and the extractor


def _frames(n: int = 48, size: int = 44, episode: int = 24) -> PassiveDataset:
    frames = np.random.default_rng(0).integers(0, 256, size=(n, size, size), dtype=np.uint8)
    ends = np.zeros(n, dtype=bool)
    ends[episode - 1 :: episode] = True
    return PassiveDataset(frames, ends, frame_stack=2)


def test_icvf_checkpoint_loads_into_the_features_extractor(tmp_path) -> None:
    ds = _frames()
    model = ICVF(ds, encoder="nature_release", hidden_dims=(16, 8), batch_size=4, ensemble_size=2, device="cpu")
    assert isinstance(model.network.encoder, NatureReleaseEncoder)
    model.fit(2, log_interval=0)
    assert np.isfinite(model.loss_history).all()
    path = model.save(tmp_path / "release.pt")
    assert load_checkpoint(path)["config"]["encoder"] == "nature_release"

    space = model.observation_space  # (2, 44, 44) uint8: frame stack of 2
    extractor = PretrainedFeaturesExtractor(space, checkpoint=path)
    # the extractor hands downstream phi(encoder(s)): d = hidden_dims[-1] features, not the encoder's 64 * 2 * 2
    assert isinstance(extractor.encoder, NatureReleaseEncoder) and extractor.encoder.features_dim == 256
    assert extractor.features_dim == 8
    saved = load_checkpoint(path)["network"]
    for key, value in extractor.encoder.state_dict().items():
        assert th.equal(value, saved[f"encoder.{key}"]), key
    obs = ds.get(np.arange(6))
    with th.no_grad():
        feats = extractor(preprocess_obs(th.as_tensor(obs), space))
    assert feats.shape == (6, 8) and th.isfinite(feats).all()
    np.testing.assert_allclose(feats.numpy(), ICVF.load(path).representation(obs), atol=1e-5)

    # rebuilt from the recorded spec alone (what Algo.load does once the checkpoint file is gone)
    kwargs = pretrained_extractor_kwargs(path)
    path.unlink()
    rebuilt = PretrainedFeaturesExtractor(space, **kwargs)
    assert isinstance(rebuilt.encoder, NatureReleaseEncoder) and rebuilt.features_dim == 8


def test_baseline_configs_accept_the_encoder() -> None:
    model = make_pretrainer("vip", _frames(), encoder="nature_release", hidden_dims=(8,), batch_size=4, device="cpu")
    assert isinstance(model.network.encoder, NatureReleaseEncoder)
    model.fit(1, log_interval=0)
    assert np.isfinite(model.loss_history).all()
