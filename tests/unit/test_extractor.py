"""PretrainedFeaturesExtractor inside SB3 / sb3-contrib algorithms: freezing, finetuning, save/load, errors."""

from __future__ import annotations

import base64
import io
import json
import pickle
import shutil
import warnings
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from sb3_contrib import QRDQN
from stable_baselines3 import DQN, PPO, SAC

from sb3_icvf.checkpoint import dict_to_space, load_checkpoint
from sb3_icvf.data import PassiveDataset
from sb3_icvf.extractor import PretrainedFeaturesExtractor, pretrained_policy_kwargs
from sb3_icvf.icvf import ICVF

D = 8  # representation size of the test checkpoints
SMALL = {"hidden_dims": (32, D), "batch_size": 32}


def _train_checkpoint(path, obs: np.ndarray, episode: int, **config) -> str:
    ends = np.zeros(len(obs), dtype=bool)
    ends[episode - 1 :: episode] = True
    ICVF(PassiveDataset.from_arrays(obs, ends), {**SMALL, **config}).fit(5).save(path)
    return str(path)


def _vectors(n: int, dim: int, seed: int = 0) -> np.ndarray:
    return (np.random.default_rng(seed).standard_normal((n, dim)) * 0.2).astype(np.float32)


@pytest.fixture(scope="module")
def cartpole_ckpt(tmp_path_factory) -> str:
    return _train_checkpoint(tmp_path_factory.mktemp("cp") / "cartpole.pt", _vectors(160, 4), 40)


@pytest.fixture(scope="module")
def pendulum_ckpt(tmp_path_factory) -> str:
    return _train_checkpoint(tmp_path_factory.mktemp("pd") / "pendulum.pt", _vectors(160, 3, 1), 40)


def _copy(src: str, tmp_path) -> str:
    """A private copy of a checkpoint, which the test may delete."""
    dst = tmp_path / "icvf.pt"
    shutil.copy(src, dst)
    return str(dst)


def _extractors(model, targets: bool = True) -> list[PretrainedFeaturesExtractor]:
    found = [
        m
        for name, m in model.policy.named_modules()
        if isinstance(m, PretrainedFeaturesExtractor) and (targets or "target" not in name)
    ]
    assert found, "the policy holds no ICVF features extractor"
    return found


def _target_extractors(model) -> list[PretrainedFeaturesExtractor]:
    return [
        m
        for name, m in model.policy.named_modules()
        if isinstance(m, PretrainedFeaturesExtractor) and "target" in name
    ]


def _ckpt_phi(path: str) -> dict[str, th.Tensor]:
    weights = load_checkpoint(path)["network"]
    return {k.removeprefix("phi."): v for k, v in weights.items() if k.startswith("phi.")}


def _same_phi(extractor: PretrainedFeaturesExtractor, phi: dict[str, th.Tensor]) -> bool:
    state = extractor.phi.state_dict()
    assert state.keys() == phi.keys()
    return all(th.equal(state[k].cpu(), phi[k]) for k in phi)


def _policy_kwargs(ckpt: str, freeze: bool = True, *, by_hand: bool = False) -> dict:
    """The one-line drop-in (the spec recorded up front), or the hand-written dict (no spec)."""
    if not by_hand:
        return pretrained_policy_kwargs(ckpt, freeze=freeze, net_arch=[16])
    return {
        "features_extractor_class": PretrainedFeaturesExtractor,
        "features_extractor_kwargs": {"checkpoint": ckpt, "freeze": freeze},
        "net_arch": [16],
    }


def _make(algo: type, env_id: str, ckpt: str, freeze: bool = True, *, by_hand: bool = False):
    common = {"policy_kwargs": _policy_kwargs(ckpt, freeze, by_hand=by_hand), "seed": 0, "device": "cpu"}
    if algo is PPO:
        return PPO("MlpPolicy", env_id, n_steps=32, batch_size=32, n_epochs=2, **common)
    if algo is SAC:
        return SAC("MlpPolicy", env_id, learning_starts=16, batch_size=32, buffer_size=1000, **common)
    return algo(
        "MlpPolicy",
        env_id,
        learning_starts=16,
        batch_size=32,
        buffer_size=1000,
        train_freq=4,
        target_update_interval=8,
        **common,
    )


def _obs_batch(env_id: str, n: int = 16) -> np.ndarray:
    """Real observations from random play."""
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    out = []
    for _ in range(n):
        out.append(obs)
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            obs, _ = env.reset()
    return np.stack(out).astype(np.float32)


CASES = [
    (PPO, "CartPole-v1", "cartpole_ckpt"),
    (SAC, "Pendulum-v1", "pendulum_ckpt"),
    (DQN, "CartPole-v1", "cartpole_ckpt"),
    (QRDQN, "CartPole-v1", "cartpole_ckpt"),
]


@pytest.mark.parametrize(("algo", "env_id", "ckpt_name"), CASES, ids=[c[0].__name__ for c in CASES])
def test_frozen_extractor_trains_saves_and_loads_without_the_checkpoint(
    algo: type, env_id: str, ckpt_name: str, request, tmp_path
) -> None:
    ckpt = _copy(request.getfixturevalue(ckpt_name), tmp_path)
    phi = _ckpt_phi(ckpt)
    model = _make(algo, env_id, ckpt, freeze=True)
    extractors = _extractors(model)
    for ex in extractors:
        assert ex.features_dim == D
        assert not any(p.requires_grad for p in ex.parameters())
        assert _same_phi(ex, phi)
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.learn(total_timesteps=64)
    after = model.policy.state_dict()
    # the policy learned, the representation did not move
    assert any(not th.equal(before[k], after[k]) for k in before if "features_extractor" not in k)
    for ex in _extractors(model, targets=False):
        assert _same_phi(ex, phi)
    # target networks get SB3's Polyak average of two equal tensors, ``(1 - tau) x + tau x``, which is
    # x up to float rounding (exact for DQN's tau = 1): equal to within a few ulps, never trained
    for ex in _target_extractors(model):
        state = ex.phi.state_dict()
        for k, v in phi.items():
            th.testing.assert_close(state[k], v, atol=1e-6, rtol=1e-6)
        if algo in (DQN, QRDQN):
            assert _same_phi(ex, phi)

    obs = _obs_batch(env_id)
    actions, _ = model.predict(obs, deterministic=True)
    # the features are the pretrainer's representation of the same observations
    icvf = ICVF.load(ckpt)
    with th.no_grad():
        feats = model.policy.extract_features(th.as_tensor(obs), extractors[0])
    np.testing.assert_allclose(feats.numpy(), icvf.representation(obs), atol=1e-6)

    zip_path = tmp_path / "model.zip"
    model.save(zip_path)
    (tmp_path / "icvf.pt").unlink()
    loaded = algo.load(zip_path, device="cpu")
    loaded_actions, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(loaded_actions, actions)
    for k, v in model.policy.state_dict().items():
        assert th.equal(loaded.policy.state_dict()[k], v), k
    for ex in _extractors(loaded):
        assert ex.features_dim == D
        assert ex.freeze and not any(p.requires_grad for p in ex.parameters())
    for ex in _extractors(loaded, targets=False):
        assert _same_phi(ex, phi)


@pytest.mark.parametrize("algo", [PPO, DQN], ids=["PPO", "DQN"])
def test_unfrozen_extractor_is_finetuned(algo: type, cartpole_ckpt: str, tmp_path) -> None:
    ckpt = _copy(cartpole_ckpt, tmp_path)
    phi = _ckpt_phi(ckpt)
    model = _make(algo, "CartPole-v1", ckpt, freeze=False)
    online = model.policy.q_net.features_extractor if algo is DQN else model.policy.features_extractor
    assert all(p.requires_grad for p in online.parameters())
    assert _same_phi(online, phi)
    model.learn(total_timesteps=64)
    assert not _same_phi(online, phi)
    obs = _obs_batch("CartPole-v1")
    actions, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "model.zip")
    (tmp_path / "icvf.pt").unlink()
    loaded = algo.load(tmp_path / "model.zip", device="cpu")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], actions)
    # the finetuned weights came from the zip, not from a fresh network
    loaded_online = (
        loaded.policy.q_net.features_extractor if algo is DQN else loaded.policy.features_extractor
    )
    for k, v in online.state_dict().items():
        assert th.equal(loaded_online.state_dict()[k], v)


def _zip_policy_kwargs(zip_path) -> bytes:
    """The pickled ``policy_kwargs`` in an SB3 zip (cloudpickle, base64 in the ``data`` JSON)."""
    with zipfile.ZipFile(zip_path) as zf:
        return base64.b64decode(json.loads(zf.read("data"))["policy_kwargs"][":serialized:"])


class _OldNamePickler(pickle.Pickler):
    """Pickles the extractor class under its old name, as zips saved before the rename hold it."""

    def reducer_override(self, obj):
        return "ICVFFeaturesExtractor" if obj is PretrainedFeaturesExtractor else NotImplemented


def _as_old_zip(model, src, dst) -> None:
    """Copy of the zip ``src`` whose ``policy_kwargs`` name ``sb3_icvf.extractor.ICVFFeaturesExtractor``."""
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # pickling looks the old name up
        _OldNamePickler(buf, protocol=pickle.DEFAULT_PROTOCOL).dump(model.policy_kwargs)
    old = buf.getvalue()
    assert b"ICVFFeaturesExtractor" in old and b"PretrainedFeaturesExtractor" not in old
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            content = zin.read(item.filename)
            if item.filename == "data":
                data = json.loads(content)
                data["policy_kwargs"][":serialized:"] = base64.b64encode(old).decode()
                content = json.dumps(data).encode()
            zout.writestr(item, content)


def test_saved_zip_names_the_canonical_class_and_loads_without_a_deprecation(cartpole_ckpt: str,
                                                                             tmp_path) -> None:
    model = _make(DQN, "CartPole-v1", _copy(cartpole_ckpt, tmp_path))
    model.save(tmp_path / "model.zip")
    raw = _zip_policy_kwargs(tmp_path / "model.zip")
    assert b"sb3_icvf.extractor" in raw and b"PretrainedFeaturesExtractor" in raw and b"ICVF" not in raw
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        loaded = DQN.load(tmp_path / "model.zip", device="cpu")
    assert not [w for w in seen if "sb3_icvf" in str(w.message) and issubclass(w.category, DeprecationWarning)]
    assert type(loaded.policy.q_net.features_extractor) is PretrainedFeaturesExtractor


def test_zip_saved_under_the_old_class_name_still_loads(cartpole_ckpt: str, tmp_path) -> None:
    model = _make(DQN, "CartPole-v1", _copy(cartpole_ckpt, tmp_path))
    model.save(tmp_path / "new.zip")
    _as_old_zip(model, tmp_path / "new.zip", tmp_path / "old.zip")
    (tmp_path / "icvf.pt").unlink()  # the zip alone rebuilds the extractor
    with pytest.warns(DeprecationWarning, match=r"ICVFFeaturesExtractor is deprecated; use sb3_icvf\.Pretrained"):
        loaded = DQN.load(tmp_path / "old.zip", device="cpu")
    assert type(loaded.policy.q_net.features_extractor) is PretrainedFeaturesExtractor
    obs = _obs_batch("CartPole-v1")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    for k, v in model.policy.state_dict().items():
        assert th.equal(loaded.policy.state_dict()[k], v), k


def test_checkpoint_file_still_present_at_load_time(cartpole_ckpt: str, tmp_path) -> None:
    """With the checkpoint still there, the zip's (finetuned) weights win over the file's."""
    ckpt = _copy(cartpole_ckpt, tmp_path)
    model = _make(PPO, "CartPole-v1", ckpt, freeze=False)
    model.learn(total_timesteps=64)
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip", device="cpu")
    for k, v in model.policy.state_dict().items():
        assert th.equal(loaded.policy.state_dict()[k], v), k


def test_policy_kwargs_record_the_spec_up_front(cartpole_ckpt: str, tmp_path) -> None:
    """The spec is in the kwargs before SB3 sees them; the extractor rebuilds from it, however it is called."""
    ckpt = _copy(cartpole_ckpt, tmp_path)
    kwargs = pretrained_policy_kwargs(ckpt, freeze=False, member=0, net_arch=[16])
    raw = load_checkpoint(ckpt)
    extractor_kwargs = kwargs["features_extractor_kwargs"]
    assert kwargs["features_extractor_class"] is PretrainedFeaturesExtractor and kwargs["net_arch"] == [16]
    spec = extractor_kwargs["spec"]
    assert sorted(spec) == ["config", "features_dim", "method", "observation_space"]
    assert (spec["method"], spec["config"], spec["features_dim"]) == (raw["method"], raw["config"], D)
    assert dict_to_space(spec["observation_space"]) == dict_to_space(raw["observation_space"])
    assert extractor_kwargs["freeze"] is False and extractor_kwargs["member"] == 0
    space = gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)
    first = PretrainedFeaturesExtractor(space, **extractor_kwargs)
    (tmp_path / "icvf.pt").unlink()
    rebuilt = PretrainedFeaturesExtractor(space, **extractor_kwargs)  # no file, no SB3 policy around it
    assert rebuilt.features_dim == first.features_dim == D and rebuilt.spec is extractor_kwargs["spec"]
    assert {k: v.shape for k, v in rebuilt.state_dict().items()} == {k: v.shape for k, v in first.state_dict().items()}
    with pytest.raises(TypeError, match="sets .*features_extractor_class"):
        pretrained_policy_kwargs(cartpole_ckpt, features_extractor_class=PretrainedFeaturesExtractor)
    with pytest.raises(FileNotFoundError, match="checkpoint not found"):
        pretrained_policy_kwargs(tmp_path / "icvf.pt")


def test_hand_written_kwargs_need_the_checkpoint_to_load(cartpole_ckpt: str, tmp_path) -> None:
    """The hand-written dict still trains, saves and loads; once the file is gone the error names the fix."""
    ckpt = _copy(cartpole_ckpt, tmp_path)
    model = _make(PPO, "CartPole-v1", ckpt, by_hand=True)
    model.learn(total_timesteps=64)
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip", device="cpu")
    for k, v in model.policy.state_dict().items():
        assert th.equal(loaded.policy.state_dict()[k], v), k
    (tmp_path / "icvf.pt").unlink()
    with pytest.raises(FileNotFoundError, match=r"checkpoint not found.*pretrained_policy_kwargs"):
        PPO.load(tmp_path / "model.zip", device="cpu")


def test_mismatched_observation_space(pendulum_ckpt: str) -> None:
    with pytest.raises(ValueError, match=r"observation space mismatch.*\(3,\).*\(4,\)"):
        _make(PPO, "CartPole-v1", pendulum_ckpt)
    with pytest.raises(ValueError, match="observation space mismatch"):
        PretrainedFeaturesExtractor(gym.spaces.Box(0, 255, (3, 16, 16), np.uint8), checkpoint=pendulum_ckpt)


def test_missing_checkpoint_without_spec(tmp_path) -> None:
    space = gym.spaces.Box(-1, 1, (4,), np.float32)
    with pytest.raises(FileNotFoundError, match="checkpoint not found"):
        PretrainedFeaturesExtractor(space, checkpoint=str(tmp_path / "gone.pt"))
    with pytest.raises(FileNotFoundError, match="checkpoint not found"):
        PPO("MlpPolicy", "CartPole-v1", policy_kwargs=_policy_kwargs(str(tmp_path / "gone.pt"), by_hand=True), device="cpu")


def test_corrupt_checkpoint(tmp_path) -> None:
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00" * 100)
    with pytest.raises(ValueError, match="checkpoint .*bad.pt is truncated or corrupt"):
        PretrainedFeaturesExtractor(gym.spaces.Box(-1, 1, (4,), np.float32), checkpoint=str(bad))


def test_member_choice(cartpole_ckpt: str) -> None:
    space = gym.spaces.Box(-1, 1, (4,), np.float32)
    icvf = ICVF.load(cartpole_ckpt)
    obs = _vectors(6, 4, seed=5)
    for member in (0, 1):
        ex = PretrainedFeaturesExtractor(space, checkpoint=cartpole_ckpt, member=member)
        with th.no_grad():
            np.testing.assert_allclose(
                ex(th.as_tensor(obs)).numpy(), icvf.representation(obs, member=member), atol=1e-6
            )
    with pytest.raises(ValueError, match=r"member must lie in \[0, 2\)"):
        PretrainedFeaturesExtractor(space, checkpoint=cartpole_ckpt, member=2)


class _TinyImageEnv(gym.Env):
    """16x16 RGB frames (HWC, as most image envs), two actions, 20-step episodes."""

    observation_space = gym.spaces.Box(0, 255, (16, 16, 3), np.uint8)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return self._frame(), {}

    def step(self, action):
        self._t += 1
        return self._frame(), float(action), False, self._t >= 20, {}

    def _frame(self) -> np.ndarray:
        return self.np_random.integers(0, 256, (16, 16, 3), dtype=np.uint8)


def test_image_env_with_impala_checkpoint(tmp_path) -> None:
    frames = np.random.default_rng(0).integers(0, 256, (32, 16, 16, 3), dtype=np.uint8)
    ckpt = _train_checkpoint(
        tmp_path / "img.pt", frames, 16, encoder="impala", batch_size=8, hidden_dims=(16, D)
    )
    model = PPO(
        "CnnPolicy",
        _TinyImageEnv(),
        n_steps=16,
        batch_size=16,
        n_epochs=1,
        policy_kwargs=_policy_kwargs(ckpt),
        seed=0,
        device="cpu",
    )
    extractor = model.policy.features_extractor
    assert extractor.features_dim == D
    # PPO's orthogonal init (ortho_init=True) must not overwrite the pretrained conv encoder
    weights = load_checkpoint(ckpt)["network"]
    encoder = {k.removeprefix("encoder."): v for k, v in weights.items() if k.startswith("encoder.")}
    assert encoder and encoder.keys() == extractor.encoder.state_dict().keys()
    for k, v in extractor.encoder.state_dict().items():
        assert th.equal(v, encoder[k]), k
    model.learn(total_timesteps=16)
    obs = frames[:4].transpose(0, 3, 1, 2)  # the policy sees channel-first frames (VecTransposeImage)
    with th.no_grad():
        feats = model.policy.extract_features(
            th.as_tensor(obs), model.policy.features_extractor
        )  # SB3 divides by 255 here, as the pretrainer does
    np.testing.assert_allclose(feats.numpy(), ICVF.load(ckpt).representation(obs), atol=1e-5)
    actions, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "img.zip")
    (tmp_path / "img.pt").unlink()
    loaded = PPO.load(tmp_path / "img.zip", device="cpu")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], actions)


def test_apply_still_applies_other_functions(cartpole_ckpt: str) -> None:
    ex = PretrainedFeaturesExtractor(gym.spaces.Box(-1, 1, (4,), np.float32), checkpoint=cartpole_ckpt)
    seen = []
    ex.apply(seen.append)
    assert ex in seen and ex.phi in seen


def test_monolithic_checkpoint_gives_its_phi(tmp_path) -> None:
    ckpt = _train_checkpoint(tmp_path / "mono.pt", _vectors(160, 4), 40, variant="monolithic")
    ex = PretrainedFeaturesExtractor(gym.spaces.Box(-1, 1, (4,), np.float32), checkpoint=ckpt)
    model = ICVF.load(ckpt)
    assert ex.features_dim == model.features_dim == model.config.hidden_dims[-1] and ex.phi is not None
    obs = _vectors(5, 4, seed=9)
    np.testing.assert_allclose(ex(th.as_tensor(obs)).detach().numpy(), model.representation(obs), atol=1e-6)


def test_layer_norm_checkpoint_gives_its_phi_and_survives_save_and_load(tmp_path) -> None:
    """A GELU + LayerNorm ICVF (``layer_norm``) reaches a learner with its norms, through a saved zip too."""
    ckpt = _train_checkpoint(tmp_path / "ln.pt", _vectors(160, 3), 40, layer_norm=True)
    model = ICVF.load(ckpt)
    assert model.config.layer_norm and len(model.network.phi.norm_weights) == len(model.config.hidden_dims)
    ex = PretrainedFeaturesExtractor(gym.spaces.Box(-1, 1, (3,), np.float32), checkpoint=ckpt)
    obs = _vectors(5, 3, seed=9)
    np.testing.assert_allclose(ex(th.as_tensor(obs)).detach().numpy(), model.representation(obs), atol=1e-6)
    assert any("norm_weights" in k for k in ex.state_dict())
    sac = SAC("MlpPolicy", "Pendulum-v1", policy_kwargs=pretrained_policy_kwargs(ckpt), learning_starts=0,
              buffer_size=200, batch_size=16, device="cpu")
    sac.learn(8)
    sac.save(tmp_path / "sac.zip")
    loaded = SAC.load(tmp_path / "sac.zip", device="cpu")
    x = th.as_tensor(_vectors(5, 3, seed=2))
    th.testing.assert_close(loaded.policy.actor.features_extractor(x), sac.policy.actor.features_extractor(x))


def test_standardized_features_have_unit_scale_and_survive_save_and_load(tmp_path) -> None:
    """feature_statistics + standardize: phi over the given frames comes out with mean 0 and std 1 per
    feature (images preprocessed as SB3 does), kept in the saved model, equal after a load without the file."""
    from sb3_icvf.extractor import feature_statistics

    frames = np.random.default_rng(0).integers(0, 256, (32, 16, 16, 3), dtype=np.uint8)
    ckpt = _train_checkpoint(tmp_path / "img.pt", frames, 16, encoder="impala", batch_size=8, hidden_dims=(16, D))
    obs = frames.transpose(0, 3, 1, 2)  # channel-first, as the policy sees them
    space = gym.spaces.Box(0, 255, obs.shape[1:], np.uint8)
    stats = feature_statistics(ckpt, obs, space)
    raw = ICVF.load(ckpt).representation(obs)
    np.testing.assert_allclose(stats["mean"], raw.mean(0), rtol=1e-4, atol=1e-6)
    model = PPO("CnnPolicy", _TinyImageEnv(), n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu",
                policy_kwargs=pretrained_policy_kwargs(ckpt, net_arch=[16], standardize=stats))
    with th.no_grad():
        feats = model.policy.extract_features(th.as_tensor(obs), model.policy.features_extractor).numpy()
    np.testing.assert_allclose(feats.mean(0), 0.0, atol=1e-3)
    live = raw.std(0) > 1e-4  # features that vary over these frames; dead ReLU units stay 0
    assert live.any()
    np.testing.assert_allclose(feats.std(0, ddof=1)[live], 1.0, atol=2e-2)
    np.testing.assert_allclose(feats[:, ~live], 0.0, atol=1e-3)
    actions, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "img.zip")
    (tmp_path / "img.pt").unlink()
    loaded = PPO.load(tmp_path / "img.zip", device="cpu")
    assert th.equal(loaded.policy.features_extractor.feature_mean, model.policy.features_extractor.feature_mean)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], actions)


def test_bad_standardize_entries_are_named(cartpole_ckpt: str) -> None:
    from sb3_icvf.extractor import feature_statistics

    space = gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)
    good = {"mean": [0.0] * D, "std": [1.0] * D}
    for bad, match in [({"mean": [0.0] * D}, "keys 'mean' and 'std'"),
                       ({**good, "mean": [0.0] * (D - 1)}, "has 7 entries; the representation has 8"),
                       ({**good, "std": [float("nan")] * D}, "NaN or infinite"),
                       ({**good, "std": [0.0] * D}, "must be positive")]:
        with pytest.raises(ValueError, match=match):
            PretrainedFeaturesExtractor(space, cartpole_ckpt, standardize=bad)
    with pytest.raises(ValueError, match="at least 2 observations"):
        feature_statistics(cartpole_ckpt, np.zeros((1, 4), np.float32), space)
    plain = PretrainedFeaturesExtractor(space, cartpole_ckpt)
    assert plain.feature_mean is None and "feature_mean" not in plain.state_dict()
