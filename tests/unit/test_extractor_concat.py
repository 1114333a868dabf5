"""include_state=True: [s, phi(s)] in an SB3 learner, frozen, saved and loaded without the checkpoint; the old
extractor_concat names still work, with a DeprecationWarning."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC

from sb3_icvf.data import PassiveDataset
from sb3_icvf.extractor import PretrainedFeaturesExtractor, pretrained_policy_kwargs
from sb3_icvf.icvf import ICVF

D = 8


@pytest.fixture(scope="module")
def pendulum_ckpt(tmp_path_factory) -> str:
    obs = (np.random.default_rng(1).standard_normal((160, 3)) * 0.2).astype(np.float32)
    ends = np.zeros(len(obs), dtype=bool)
    ends[39::40] = True
    path = tmp_path_factory.mktemp("pd") / "pendulum.pt"
    ICVF(PassiveDataset.from_arrays(obs, ends), {"hidden_dims": (32, D), "batch_size": 32}).fit(5).save(path)
    return str(path)


def test_features_are_the_state_then_phi_and_survive_save_load(pendulum_ckpt: str, tmp_path) -> None:
    import shutil

    ckpt = str(tmp_path / "icvf.pt")
    shutil.copy(pendulum_ckpt, ckpt)
    model = SAC("MlpPolicy", "Pendulum-v1", learning_starts=8, batch_size=8, seed=0, device="cpu",
                policy_kwargs=pretrained_policy_kwargs(ckpt, freeze=True, include_state=True,
                                                       share_features_extractor=True))
    model.learn(16)
    ext = model.actor.features_extractor
    assert isinstance(ext, PretrainedFeaturesExtractor) and ext.features_dim == 3 + D and ext.phi_dim == D
    obs = th.as_tensor(model.env.observation_space.sample()[None], dtype=th.float32)
    phi = PretrainedFeaturesExtractor(model.observation_space, ckpt)(obs)
    with th.no_grad():
        feats = ext(obs)
    assert th.allclose(feats[:, :3], obs) and th.allclose(feats[:, 3:], phi)  # frozen: phi is the checkpoint's
    model.save(tmp_path / "sac.zip")
    (tmp_path / "icvf.pt").unlink()  # the zip holds the architecture and the weights
    loaded = SAC.load(tmp_path / "sac.zip", device="cpu")
    with th.no_grad():
        assert th.allclose(loaded.actor.features_extractor(obs), feats)


def test_bad_spaces_and_kwargs_are_clear_errors(pendulum_ckpt: str) -> None:
    with pytest.raises(ValueError, match="flat Box"):
        PretrainedFeaturesExtractor(gym.spaces.Box(0, 255, (3, 8, 8), np.uint8), pendulum_ckpt, include_state=True)
    with pytest.raises(TypeError, match="sets"):
        pretrained_policy_kwargs(pendulum_ckpt, include_state=True, features_extractor_class=PretrainedFeaturesExtractor)


def test_standardize_applies_to_phi_only(pendulum_ckpt: str) -> None:
    space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
    stats = {"mean": [1.0] * D, "std": [2.0] * D}
    ext = PretrainedFeaturesExtractor(space, pendulum_ckpt, include_state=True, standardize=stats)
    obs = th.ones(2, 3)
    raw = PretrainedFeaturesExtractor(space, pendulum_ckpt)(obs)
    with th.no_grad():
        out = ext(obs)
    assert th.allclose(out[:, :3], obs) and th.allclose(out[:, 3:], (raw - 1.0) / 2.0)


def test_the_old_names_warn_and_still_work(pendulum_ckpt: str) -> None:
    import sb3_icvf.extractor_concat as old

    with pytest.warns(DeprecationWarning, match="include_state=True"):
        cls = old.StateAndPretrainedExtractor
    ext = cls(gym.spaces.Box(-np.inf, np.inf, (3,), np.float32), pendulum_ckpt)
    assert ext.include_state and ext.features_dim == 3 + D
    with pytest.warns(DeprecationWarning, match="pretrained_policy_kwargs"):
        kwargs = old.state_and_pretrained_policy_kwargs(pendulum_ckpt)
    assert kwargs["features_extractor_kwargs"]["include_state"] is True
    with pytest.raises(AttributeError, match="no attribute"):
        _ = old.nothing_here
