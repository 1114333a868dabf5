"""The comparison methods (VIP, CPC, CURL, APV) behind the ICVF's interface: training, checkpoints, the
features extractor under SB3, the regulariser, the registry, bad input, and a gridworld value probe."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

from envs.gridworld import FOUR_ROOMS, GridLayout, collect_passive, goal_values, one_hot
from sb3_icvf import IQL, OfflineDataset, PassiveDataset
from sb3_icvf.baselines import APV, CPC, CURL, VIP
from sb3_icvf.checkpoint import atomic_save, load_checkpoint
from sb3_icvf.extractor import NETWORK_BUILDERS, PretrainedFeaturesExtractor, pretrained_policy_kwargs
from sb3_icvf.methods import METHODS, PAPER_ALPHA, load_pretrainer, make_pretrainer, paper_alpha
from sb3_icvf.probes import linear_probe_rel_error
from sb3_icvf.regularizer import PretrainRegularizer

th.set_num_threads(1)

BASELINES = ["vip", "cpc", "curl", "apv"]
SMALL = {"hidden_dims": (32, 8), "batch_size": 32, "learning_rate": 1e-3}
TINY_IMPALA = {"encoder": "impala", "encoder_kwargs": {"stack_sizes": (4, 8)}, "hidden_dims": (16, 8), "batch_size": 8}


def _vector_dataset(n: int = 400, dim: int = 3, episode: int = 40, seed: int = 0) -> PassiveDataset:
    """Random walks in ``dim`` dimensions, cut into episodes (3-d: Pendulum's observation shape)."""
    rng = np.random.default_rng(seed)
    obs = np.cumsum(rng.standard_normal((n, dim)).astype(np.float32) * 0.1, axis=0)
    ends = np.zeros(n, dtype=bool)
    ends[episode - 1 :: episode] = True
    return PassiveDataset.from_arrays(obs, ends)


def _image_dataset(n: int = 48, size: int = 16, episode: int = 12) -> PassiveDataset:
    frames = np.random.default_rng(0).integers(0, 256, size=(n, size, size, 3), dtype=np.uint8)
    ends = np.zeros(n, dtype=bool)
    ends[episode - 1 :: episode] = True
    return PassiveDataset.from_arrays(frames, ends)


@pytest.fixture(scope="module")
def ds() -> PassiveDataset:
    return _vector_dataset()


@pytest.fixture(scope="module")
def checkpoints(ds: PassiveDataset, tmp_path_factory) -> dict[str, str]:
    """One briefly trained checkpoint per method (the ICVF's too), on 3-d vectors."""
    root = tmp_path_factory.mktemp("baselines")
    paths = {}
    for method in METHODS:
        path = str(root / f"{method}.pt")
        make_pretrainer(method, ds, SMALL, seed=1).fit(6, log_interval=0).save(path)
        paths[method] = path
    return paths


# ----------------------------------------------------------------------------------- training


@pytest.mark.parametrize("method", BASELINES)
def test_loss_falls_on_vectors(ds: PassiveDataset, method: str) -> None:
    model = make_pretrainer(method, ds, SMALL, seed=0).fit(120, log_interval=0)
    losses = np.asarray(model.loss_history)
    assert len(losses) == 120 and np.isfinite(losses).all()
    assert losses[-20:].mean() < losses[:20].mean(), (losses[:20].mean(), losses[-20:].mean())


@pytest.mark.parametrize("method", BASELINES)
def test_trains_on_images_with_impala_and_nature(method: str) -> None:
    small = _image_dataset()
    model = make_pretrainer(method, small, TINY_IMPALA, preset="image").fit(3, log_interval=0)
    assert model.config.encoder == "impala" and model.config.learning_rate == 5e-5  # the image preset, then overrides
    assert np.isfinite(model.loss_history).all()
    frames = small.get(np.arange(5))
    assert model.representation(frames).shape == (5, 8)
    nature = make_pretrainer(method, _image_dataset(n=24, size=36), encoder="nature", hidden_dims=(8,), batch_size=4)
    nature.fit(2, log_interval=0)
    assert np.isfinite(nature.loss_history).all()


@pytest.mark.parametrize("method", BASELINES)
def test_save_load_round_trip_and_exact_resume(ds: PassiveDataset, method: str, tmp_path) -> None:
    full = make_pretrainer(method, ds, SMALL, seed=3).fit(10, log_interval=0)
    path = tmp_path / f"{method}.pt"
    make_pretrainer(method, ds, SMALL, seed=3).fit(5, log_interval=0, checkpoint_path=path)
    resumed = make_pretrainer(method, ds, SMALL, seed=3).fit(10, log_interval=0, checkpoint_path=path)
    np.testing.assert_allclose(resumed.loss_history, full.loss_history, rtol=1e-5, atol=1e-6)
    loaded = load_pretrainer(path)
    assert type(loaded) is METHODS[method] and loaded.num_timesteps == 10
    obs = ds.get(np.arange(7))
    np.testing.assert_allclose(loaded.representation(obs), resumed.representation(obs), rtol=1e-6, atol=1e-6)
    assert loaded.config == resumed.config
    for a, b in zip(loaded.network.state_dict().values(), resumed.network.state_dict().values(), strict=True):
        assert th.equal(a, b)
    if loaded.target_network is not None:  # CURL's momentum key encoder comes back too
        for a, b in zip(loaded.target_network.state_dict().values(), resumed.target_network.state_dict().values(),
                        strict=True):
            assert th.equal(a, b)


def test_curl_views_are_augmented_and_keys_come_from_the_momentum_encoder(ds: PassiveDataset) -> None:
    model = CURL(ds, SMALL, noise_std=0.1)
    obs, _ = model.sample_batch(0)
    b = SMALL["batch_size"]
    assert obs.shape[0] == 2 * b and not th.equal(obs[:b], obs[b:])
    again, _ = model.sample_batch(0)
    assert th.equal(obs, again)  # a pure function of the step
    images = CURL(_image_dataset(), TINY_IMPALA, crop_pad=2)
    views, _ = images.sample_batch(0)
    assert views.shape[1:] == (3, 16, 16) and not th.equal(views[:8], views[8:])
    model.fit(3, log_interval=0)
    assert not any(p.requires_grad for p in model.target_network.parameters())
    online, key = model.network.phi.weight0, model.target_network.phi.weight0
    assert not th.equal(online, key)  # the key encoder lags (tau 0.05)


# ----------------------------------------------------------------------------------- downstream


@pytest.mark.parametrize("method", BASELINES)
def test_checkpoint_loads_into_the_extractor_under_an_sb3_algorithm(
    ds: PassiveDataset, checkpoints: dict[str, str], method: str, tmp_path
) -> None:
    pretrainer = load_pretrainer(checkpoints[method])
    model = PPO("MlpPolicy", "Pendulum-v1", n_steps=32, batch_size=16, n_epochs=1, seed=0,
                policy_kwargs=pretrained_policy_kwargs(checkpoints[method], freeze=True))
    extractor = model.policy.features_extractor
    assert isinstance(extractor, PretrainedFeaturesExtractor)
    obs = ds.get(np.arange(6))
    with th.no_grad():
        features = extractor(th.as_tensor(obs)).numpy()
    np.testing.assert_allclose(features, pretrainer.representation(obs), rtol=1e-5, atol=1e-6)
    model.learn(32)
    model.save(tmp_path / "ppo")
    loaded = PPO.load(tmp_path / "ppo")  # rebuilt from the zip's spec
    with th.no_grad():
        np.testing.assert_allclose(loaded.policy.features_extractor(th.as_tensor(obs)).numpy(), features,
                                   rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("method", BASELINES)
def test_regulariser_adds_a_finite_term_through_the_shared_encoder(
    ds: PassiveDataset, checkpoints: dict[str, str], method: str
) -> None:
    extractor = PretrainedFeaturesExtractor(ds.observation_space, checkpoint=checkpoints[method], freeze=False)
    alpha = paper_alpha(checkpoints[method], "xmagical")
    reg = PretrainRegularizer(extractor, ds, alpha)
    assert reg.method == method and reg.pretrainer.network.phi is extractor.phi
    term = reg.loss()
    assert term.ndim == 0 and th.isfinite(term)
    term.backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in extractor.parameters())
    before = [p.detach().clone() for p in reg.pretrainer.network.parameters()]
    reg.step()
    after = list(reg.pretrainer.network.parameters())
    if reg.heads_optimizer is not None:  # the heads learn with their own Adam
        assert any(not th.equal(a, b) for a, b in zip(before, after, strict=True))
    assert reg.steps == 1


@pytest.mark.parametrize("method", BASELINES)
def test_iql_learns_with_any_methods_regulariser(checkpoints: dict[str, str], method: str) -> None:
    rng = np.random.default_rng(0)
    n = 120
    obs = np.cumsum(rng.standard_normal((n, 3)).astype(np.float32) * 0.1, axis=0)
    actions = rng.uniform(-2, 2, size=(n, 1)).astype(np.float32)
    terminations = np.zeros(n, dtype=bool)
    terminations[39::40] = True
    data = OfflineDataset.from_arrays(obs, actions, rng.standard_normal(n).astype(np.float32), terminations,
                                      next_observations=np.roll(obs, -1, axis=0))
    model = IQL("MlpPolicy", "Pendulum-v1", dataset=data, batch_size=16, seed=0,
                policy_kwargs={"net_arch": [16], **pretrained_policy_kwargs(checkpoints[method], freeze=False)},
                passive_dataset=data.passive(), representation_alpha=paper_alpha(method, "antmaze"))
    assert model.regularizer is not None and model.regularizer.method == method
    model.learn(3)
    assert model.regularizer.steps == 3


# ----------------------------------------------------------------------------------- registry and bad input


def test_registry_alpha_table_and_extractor_builders() -> None:
    assert sorted(METHODS) == ["apv", "cpc", "curl", "icvf", "vip"]
    assert sorted(NETWORK_BUILDERS) == sorted(METHODS)
    assert (METHODS["vip"], METHODS["cpc"], METHODS["curl"], METHODS["apv"]) == (VIP, CPC, CURL, APV)
    table = {m: tuple(PAPER_ALPHA[m][d] for d in ("antmaze", "xmagical", "atari")) for m in PAPER_ALPHA}
    assert table == {"icvf": (100, 10, 10), "vip": (10, 10, 10), "cpc": (1, 1, 10), "curl": (1, 1, 10),
                     "apv": (1000, 1, 10)}
    assert paper_alpha("apv", "antmaze") == 1000.0
    with pytest.raises(ValueError, match="valid domains"):
        paper_alpha("vip", "mujoco")
    with pytest.raises(ValueError, match="valid methods"):
        paper_alpha("byol", "atari")


def test_make_pretrainer_seed_preset_and_config(ds: PassiveDataset) -> None:
    model = make_pretrainer("cpc", ds, {"gamma": 0.9}, preset="state", seed=7, hidden_dims=(8,))
    assert isinstance(model, CPC) and model.config.seed == 7 and model.config.gamma == 0.9
    assert model.representation(ds.get(np.arange(3))).shape == (3, 8)
    assert make_pretrainer("cpc", ds, model.config).config == model.config  # a config object of the method
    with pytest.raises(TypeError, match="takes a VIPConfig or a dict, got CPCConfig"):
        make_pretrainer("vip", ds, model.config)


def test_unknown_method_lists_the_valid_ones(ds: PassiveDataset, checkpoints: dict[str, str], tmp_path) -> None:
    with pytest.raises(ValueError, match=r"unknown method 'byol'; valid methods: \['apv', 'cpc', 'curl', 'icvf', 'vip'\]"):
        make_pretrainer("byol", ds)
    other = tmp_path / "other.pt"
    atomic_save({**load_checkpoint(checkpoints["vip"]), "method": "byol"}, other)
    with pytest.raises(ValueError, match="holds method 'byol', which has no pretrainer"):
        load_pretrainer(other)


@pytest.mark.parametrize("method", BASELINES)
def test_bad_config_keys_and_values_are_errors(ds: PassiveDataset, method: str) -> None:
    with pytest.raises(ValueError, match=rf"unknown {method} config keys \['learning_rat'\]; valid keys"):
        make_pretrainer(method, ds, learning_rat=1e-3)
    with pytest.raises(ValueError, match="unknown encoder"):
        make_pretrainer(method, ds, encoder="resnet")
    with pytest.raises(ValueError, match="batch_size"):
        make_pretrainer(method, ds, batch_size=1)
    with pytest.raises(ValueError, match="unknown preset"):
        make_pretrainer(method, ds, preset="pixels")
    with pytest.raises(ValueError, match="must be a float"):
        make_pretrainer(method, ds, learning_rate="fast")
    assert make_pretrainer(method, ds, learning_rate="1e-3").config.learning_rate == 1e-3  # YAML's string numbers


@pytest.mark.parametrize(
    ("method", "kwargs", "message"),
    [
        ("vip", {"gamma": 1.0}, "gamma"),
        ("cpc", {"gamma": 0.0}, "gamma"),
        ("cpc", {"logsumexp_penalty": -1.0}, "logsumexp_penalty"),
        ("curl", {"tau": 0.0}, "tau"),
        ("curl", {"noise_std": -0.1}, "noise_std"),
        ("apv", {"kl_balance": 1.5}, "kl_balance"),
        ("apv", {"latent_dim": 0}, "latent_dim"),
    ],
)
def test_bad_method_settings(ds: PassiveDataset, method: str, kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make_pretrainer(method, ds, **kwargs)


def test_a_checkpoint_of_one_method_loaded_as_another_is_a_clear_error(
    ds: PassiveDataset, checkpoints: dict[str, str]
) -> None:
    with pytest.raises(ValueError, match=r"holds method 'cpc', expected 'vip'.*load_pretrainer"):
        VIP.load(checkpoints["cpc"])
    with pytest.raises(ValueError, match="holds method 'icvf', expected 'apv'"):
        APV.load(checkpoints["icvf"])
    with pytest.raises(ValueError, match="holds method 'curl', expected 'cpc'"):  # resuming, too
        CPC(ds, SMALL).fit(2, checkpoint_path=checkpoints["curl"])
    with pytest.raises(ValueError, match="cannot resume"):
        VIP(ds, SMALL, gamma=0.9).fit(8, checkpoint_path=checkpoints["vip"])
    for method, path in checkpoints.items():  # and the right class comes back by name
        assert type(load_pretrainer(path)) is METHODS[method]


def test_the_image_preset_refuses_vectors_and_augmentation_needs_images(ds: PassiveDataset) -> None:
    with pytest.raises(ValueError, match="needs channel-first uint8 image observations"):
        make_pretrainer("apv", ds, preset="image")
    with pytest.raises(ValueError, match="augmentation needs image observations"):
        make_pretrainer("cpc", ds, augmentation={"pad": 2})


# ----------------------------------------------------------------------------------- gridworld value probe

_LAYOUT = GridLayout(FOUR_ROOMS)
# per method: observations (one-hot cells, or cells drawn 2x2 as a 26x26 frame, where CURL's crops shift the
# agent by a cell: its only signal), gradient steps and the settings that differ from the shared ones
PROBE = {
    "icvf": ("onehot", 300, {"gamma": 0.95, "tau": 0.05, "final_activation": False}),
    "vip": ("onehot", 500, {"learning_rate": 5e-3}),
    "cpc": ("onehot", 300, {}),
    "curl": ("image", 150, {"learning_rate": 5e-3, "batch_size": 64, "crop_pad": 2}),
    "apv": ("onehot", 300, {}),
}


def _cell_images(states: np.ndarray, k: int = 2) -> np.ndarray:
    """Each state drawn as its cell lit (``k x k`` pixels) in a one-channel frame of the layout, ``(N, H, W, 1)``."""
    frames = np.zeros((len(states), _LAYOUT.height * k, _LAYOUT.width * k, 1), dtype=np.uint8)
    rows, cols = _LAYOUT.cells[states, 0], _LAYOUT.cells[states, 1]
    for i in range(k):
        for j in range(k):
            frames[np.arange(len(states)), rows * k + i, cols * k + j, 0] = 255
    return frames


@pytest.fixture(scope="module")
def gridworld() -> dict[str, tuple[PassiveDataset, np.ndarray]]:
    n = _LAYOUT.n_states
    states, ends = collect_passive(_LAYOUT, 5000, noise=0.3, seed=0)
    images = PassiveDataset.from_arrays(_cell_images(states), ends)
    every_cell = np.ascontiguousarray(_cell_images(np.arange(n)).transpose(0, 3, 1, 2))
    return {
        "onehot": (PassiveDataset.from_arrays(one_hot(states, n), ends), np.eye(n, dtype=np.float32)),
        "image": (images, every_cell),
    }


@pytest.mark.parametrize("method", list(PROBE))
def test_representation_beats_a_random_network_on_the_gridworld_value_probe(gridworld, method: str) -> None:
    """Trained briefly on the exact-ICVF gridworld, each phi(s) decodes 20 goals' exact values better than
    the same network at its random initialisation (a mixed-up loss or representation would not)."""
    kind, steps, settings = PROBE[method]
    data, cells = gridworld[kind]
    config = {"hidden_dims": (64, 16), "batch_size": 128, "learning_rate": 2e-3, **settings}
    goals = np.random.default_rng(1).choice(_LAYOUT.n_states, size=20, replace=False)
    targets = goal_values(_LAYOUT, 0.95, goals).T
    random_net = make_pretrainer(method, None, config, observation_space=data.observation_space, seed=0)
    random_error = linear_probe_rel_error(random_net.representation(cells), targets)
    trained = make_pretrainer(method, data, config, seed=0).fit(steps, log_interval=0)
    error = linear_probe_rel_error(trained.representation(cells), targets)
    assert error < random_error - 0.03, (method, error, random_error)
