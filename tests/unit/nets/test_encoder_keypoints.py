"""The keypoint encoder ("spatial_softmax"): each map's softmax-weighted (x, y), and the extractor that hands any
named encoder to an SB3 policy."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from sb3_icvf.nets.encoders import ENCODERS, EncoderFeaturesExtractor, SpatialSoftmaxEncoder, build_encoder


def test_keypoints_are_the_expected_position_of_each_map() -> None:
    """A map peaked at one pixel gives that pixel's coordinates in [-1, 1]: x by column, y by row."""
    enc = SpatialSoftmaxEncoder(3, keypoints=2)
    maps = th.full((1, 2, 5, 7), -1e4)
    maps[0, 0, 0, 6] = 0.0  # top right
    maps[0, 1, 4, 3] = 0.0  # bottom centre
    enc.convs = th.nn.Identity()  # the maps themselves, to check the expectation alone
    out = enc(maps)
    th.testing.assert_close(out, th.tensor([[1.0, 0.0, -1.0, 1.0]]))  # (x0, x1, y0, y1)
    flat = enc(th.zeros((1, 2, 5, 7)))  # a flat map: the centre
    th.testing.assert_close(flat, th.zeros((1, 4)), atol=1e-6, rtol=0)


def test_keypoint_encoder_shapes_range_gradients_and_errors() -> None:
    space = gym.spaces.Box(0, 255, (3, 64, 64), np.uint8)
    assert "spatial_softmax" in ENCODERS
    module, dim = build_encoder("spatial_softmax", space, keypoints=5)
    assert dim == 10
    x = th.rand(4, 3, 64, 64)
    out = module(x)
    assert out.shape == (4, 10) and out.abs().max() <= 1.0
    out.sum().backward()
    assert module.log_beta.grad is not None and all(p.grad is not None for p in module.parameters())
    with pytest.raises(ValueError, match="keypoints > 0"):
        SpatialSoftmaxEncoder(3, keypoints=0)
    with pytest.raises(ValueError, match="three conv channels"):
        SpatialSoftmaxEncoder(3, channels=(8, 8))


@pytest.mark.parametrize("name", ["nature", "impala", "spatial_softmax"])
def test_encoder_features_extractor_is_the_named_encoder(name: str) -> None:
    space = gym.spaces.Box(0, 255, (3, 64, 64), np.uint8)
    ext = EncoderFeaturesExtractor(space, encoder=name)
    module, dim = build_encoder(name, space)
    assert ext.features_dim == dim and type(ext.encoder) is type(module)
    assert ext(th.rand(2, 3, 64, 64)).shape == (2, dim)
    with pytest.raises(ValueError, match="unknown encoder"):
        EncoderFeaturesExtractor(space, encoder="resnet")
