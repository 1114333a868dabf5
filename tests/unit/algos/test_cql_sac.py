"""Tests for CQLSAC: the offline learn() contract, the CQL(H) term, Lagrange alpha, save/load, the shared
encoder's gradient stop and clear errors on bad input. Data are tiny Pendulum-v1-shaped arrays made here."""

from __future__ import annotations

import json
import math
import zipfile
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sb3_icvf import CQLSAC as TopLevelCQLSAC
from sb3_icvf.algos import CQLSAC
from sb3_icvf.data import OfflineDataset
from sb3_icvf.extractor import PretrainedFeaturesExtractor
from sb3_icvf.icvf import ICVF

th.set_num_threads(1)
BATCH = 32
ENV_ID = "Pendulum-v1"  # obs Box(3,), actions Box(-2, 2, (1,))


class CountingEnv(gym.Wrapper):
    """Counts ``step`` calls: offline learning never steps the env."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.n_steps = 0

    def step(self, action: Any) -> Any:
        self.n_steps += 1
        return super().step(action)


class Counter(BaseCallback):
    """Counts the steps a callback sees."""

    def _on_step(self) -> bool:
        return True


class LinearExtractor(BaseFeaturesExtractor):
    """A features extractor with parameters (SB3's FlattenExtractor has none)."""

    def __init__(self, observation_space: spaces.Box, features_dim: int = 8) -> None:
        super().__init__(observation_space, features_dim)
        self.linear = th.nn.Linear(int(np.prod(observation_space.shape)), features_dim)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return th.relu(self.linear(observations.flatten(1)))


def pendulum_like(n: int = 400, action: float | None = None, seed: int = 0) -> OfflineDataset:
    """Random Pendulum-shaped transitions (4 episodes); actions all ``action`` (or uniform), rewards -|a| - |obs|."""
    rng = np.random.default_rng(seed)
    obs = rng.uniform(-1, 1, (n + 4, 3)).astype(np.float32)
    ends = np.zeros(n + 4, dtype=bool)
    ends[np.arange(1, 5) * (n + 4) // 4 - 1] = True
    acts = np.full((n + 4, 1), action, np.float32) if action is not None else rng.uniform(-2, 2, (n + 4, 1))
    rewards = -np.abs(obs).sum(1) - np.abs(acts[:, 0])
    return OfflineDataset.from_arrays(
        obs, acts.astype(np.float32), rewards.astype(np.float32), np.zeros(n + 4, bool), episode_ends=ends,
        action_space=spaces.Box(-2.0, 2.0, (1,), np.float32),
    )


@pytest.fixture(scope="module")
def data() -> OfflineDataset:
    return pendulum_like()


def make(dataset: Any = None, env: Any = None, policy_kwargs: dict | None = None, **kw: Any) -> CQLSAC:
    """A tiny CQLSAC ([32, 32] nets, batch 32, 4 actions per CQL sample) with a quiet logger."""
    kw.setdefault("seed", 0)
    kw.setdefault("batch_size", BATCH)
    kw.setdefault("cql_n_actions", 4)
    model = CQLSAC("MlpPolicy", env or gym.make(ENV_ID), dataset=dataset,
                   policy_kwargs={"net_arch": [32, 32], **(policy_kwargs or {})}, **kw)
    model.set_logger(Logger(None, []))
    return model


def state(module: th.nn.Module) -> dict[str, th.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def q_mean(model: CQLSAC, obs: th.Tensor, actions: th.Tensor) -> float:
    """Mean over heads and states of Q(s, a), actions in the policy's [-1, 1] scale."""
    with th.no_grad():
        features = model.critic.extract_features(obs, model.critic.features_extractor)
        return float(model.policy.q_heads(features, actions).mean())


# ------------------------------------------------------------------------------- the learn() contract


def test_learn_takes_n_gradient_steps_and_never_steps_the_env(data):
    env = CountingEnv(gym.make(ENV_ID))
    model = make(data, env)
    cb = Counter()
    assert model.learn(12, callback=cb) is model
    assert (model._n_updates, model.num_timesteps, cb.n_calls, env.n_steps) == (12, 12, 12, 0)
    model.learn(5, reset_num_timesteps=False)
    assert (model._n_updates, model.num_timesteps, env.n_steps) == (17, 17, 0)
    logged = model.logger.name_to_value
    for key in ("train/critic_loss", "train/actor_loss", "train/cql_gap", "train/cql_alpha", "train/ent_coef",
                "train/actor_action_std"):
        assert math.isfinite(logged[key]), key
    assert logged["train/cql_alpha"] == 5.0
    assert TopLevelCQLSAC is CQLSAC
    action, _ = model.predict(data.get(np.arange(3))["observations"], deterministic=True)
    assert action.shape == (3, 1) and np.all(np.abs(action) <= 2.0)


def test_set_dataset_after_construction(data):
    model = make()
    with pytest.raises(ValueError, match="set_dataset"):
        model.learn(2)
    model.set_dataset(data)
    model.learn(2)
    assert model._n_updates == 2


def test_defaults():
    model = CQLSAC("MlpPolicy", ENV_ID)
    assert (model.cql_alpha, model.cql_n_actions, model.cql_temp, model.with_lagrange) == (5.0, 10, 1.0, False)
    assert model.ent_coef_optimizer is not None and model.target_entropy == -1.0  # SAC's auto entropy
    assert model.log_cql_alpha is None and model.cql_importance_sample and not model.backup_entropy


# ------------------------------------------------------------------------------------------ the CQL term


def test_cql_lowers_q_of_out_of_distribution_actions():
    """Data actions are all 0: with the CQL term, random actions end up with lower Q than the data action."""
    data = pendulum_like(action=0.0)
    obs = th.as_tensor(data.get(np.arange(200))["observations"])
    rand = th.empty(200, 1).uniform_(-1, 1, generator=th.Generator().manual_seed(0))
    zero = th.zeros(200, 1)
    gaps = {}
    for alpha in (0.0, 5.0):
        model = make(data, cql_alpha=alpha, learning_rate=1e-3)
        model.learn(150)
        gaps[alpha] = q_mean(model, obs, rand) - q_mean(model, obs, zero)
    assert gaps[5.0] < -0.5, gaps
    assert gaps[5.0] < gaps[0.0] - 0.5, gaps


def test_cql_gap_without_importance_sampling_is_temp_log_count(data):
    """Constant Q heads: the plain logsumexp over 3n sampled actions and the data action is temp * log(3n + 1)."""
    for temp in (1.0, 0.5):
        model = make(data, cql_importance_sample=False, cql_temp=temp)
        with th.no_grad():
            for q in model.critic.q_networks:
                q[-1].weight.zero_()
                q[-1].bias.fill_(3.0)
        batch = model.replay_buffer.sample(BATCH)
        features = model.critic.extract_features(batch.observations, model.critic.features_extractor)
        q_data = model.policy.q_heads(features, batch.actions)
        mean, log_std, _ = model.actor.get_action_dist_params(batch.observations)
        gap = model.cql_gap(features, q_data, (mean, log_std), (mean, log_std))
        assert gap.shape == (2,)
        th.testing.assert_close(gap, th.full((2,), temp * math.log(3 * 4 + 1)))


def test_cql_gap_importance_weights(data, monkeypatch):
    """Importance sampling divides by each sample's density: uniform 0.5**A, the policy's own log-density."""
    model = make(data)
    with th.no_grad():
        for q in model.critic.q_networks:
            q[-1].weight.zero_()
            q[-1].bias.fill_(-2.0)
    n = model.cql_n_actions

    def fixed(mean: th.Tensor, log_std: th.Tensor, k: int) -> tuple[th.Tensor, th.Tensor]:
        return th.zeros(len(mean), k, 1), th.full((len(mean), k), 1.5)

    monkeypatch.setattr(model, "_sample_policy", fixed)
    batch = model.replay_buffer.sample(BATCH)
    features = model.critic.extract_features(batch.observations, model.critic.features_extractor)
    q_data = model.policy.q_heads(features, batch.actions)
    params = (th.zeros(BATCH, 1), th.zeros(BATCH, 1))
    gap = model.cql_gap(features, q_data, params, params)
    # Q = -2 everywhere: logsumexp of (-2 + log 2) n times and (-2 - 1.5) 2n times, minus Q(data) = -2
    expected = math.log(n * math.exp(math.log(2.0)) + 2 * n * math.exp(-1.5))
    th.testing.assert_close(gap, th.full((2,), expected))


# ------------------------------------------------------------------------------------------ Lagrange


@pytest.mark.parametrize(("target_gap", "direction"), [(1e3, -1), (-1e3, 1)])
def test_lagrange_alpha_follows_the_gap(data, target_gap, direction):
    """alpha' shrinks while the gap is below its target and grows while it is above."""
    model = make(data, cql_target_action_gap=target_gap)
    assert model.with_lagrange and model.log_cql_alpha is not None
    assert float(model.current_cql_alpha()) == pytest.approx(5.0)
    seen = []
    for _ in range(3):
        model.learn(5, reset_num_timesteps=False)
        seen.append(float(model.log_cql_alpha.detach()))
    assert all(direction * v > 0 for v in seen)
    assert direction * (seen[-1] - seen[0]) > 0
    # the logged weight is the one the last step used, before that step's dual update
    assert model.logger.name_to_value["train/cql_alpha"] == pytest.approx(5.0 * math.exp(seen[-1]), rel=1e-2)


def test_fixed_alpha_does_not_change(data):
    model = make(data, cql_alpha=7.0)
    model.learn(5)
    assert model.log_cql_alpha is None and float(model.current_cql_alpha()) == 7.0


# ------------------------------------------------------------------------------------------ save/load


@pytest.mark.parametrize("lagrange", [False, True])
def test_save_load_round_trip(data, tmp_path, lagrange):
    env = gym.make(ENV_ID)
    kw = {"cql_target_action_gap": 2.0} if lagrange else {}
    model = make(data, env, cql_temp=0.7, **kw)
    model.learn(6)
    model.save(tmp_path / "m")
    with zipfile.ZipFile(tmp_path / "m.zip") as zf:
        saved = json.loads(zf.read("data"))
    assert "dataset" not in saved
    assert "_critic_params" not in saved and "_critic_target_params" not in saved  # no pickled weight copies
    loaded = CQLSAC.load(tmp_path / "m", env=env)
    assert loaded.dataset is None
    assert (loaded.cql_temp, loaded.cql_n_actions, loaded.with_lagrange) == (0.7, 4, lagrange)
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, loaded.policy.state_dict()[key]), key
    assert th.equal(model.log_ent_coef, loaded.log_ent_coef)
    if lagrange:
        assert th.equal(model.log_cql_alpha, loaded.log_cql_alpha)
        assert loaded.cql_alpha_optimizer.state_dict()["state"]  # Adam moments restored
        assert loaded.cql_alpha_optimizer.param_groups[0]["params"][0] is loaded.log_cql_alpha
    obs = data.get(np.arange(5))["observations"]
    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    with pytest.raises(ValueError, match="set_dataset"):
        loaded.learn(2)
    loaded.set_dataset(data)
    loaded.learn(2, reset_num_timesteps=False)
    assert loaded._n_updates == 8


def test_shared_encoder_survives_save_load(data, tmp_path):
    model = make(data, policy_kwargs={"features_extractor_class": LinearExtractor, "share_features_extractor": True})
    model.save(tmp_path / "m")
    loaded = CQLSAC.load(tmp_path / "m", env=gym.make(ENV_ID))
    assert loaded.policy.share_features_extractor
    assert loaded.actor.features_extractor is loaded.critic.features_extractor


# ------------------------------------------------------------------------------------------ shared encoder


def test_shared_encoder_gradient_stops_at_the_actor(data):
    model = make(data, policy_kwargs={"features_extractor_class": LinearExtractor, "share_features_extractor": True})
    p = model.policy
    encoder = p.critic.features_extractor
    assert isinstance(encoder, LinearExtractor) and p.actor.features_extractor is encoder
    assert p.critic_target.features_extractor is not encoder  # the target keeps its own copy
    enc_ids = {id(q) for q in encoder.parameters()}
    actor_ids = {id(q) for g in p.actor.optimizer.param_groups for q in g["params"]}
    critic_ids = {id(q) for g in p.critic.optimizer.param_groups for q in g["params"]}
    assert not enc_ids & actor_ids and enc_ids <= critic_ids

    batch = model.replay_buffer.sample(BATCH)
    mean, log_std, _ = model.actor.get_action_dist_params(batch.observations)
    actions_pi, log_prob = model.actor.action_dist.log_prob_from_params(mean, log_std)
    model.actor_loss(batch.observations, actions_pi, log_prob.reshape(-1, 1), th.tensor([0.1])).backward()
    for q in encoder.parameters():
        assert q.grad is None or not q.grad.any()
    assert all(q.grad is not None and q.grad.any() for q in p.actor.mu.parameters())

    # the critic's loss does train it, and the target's copy follows by Polyak averaging
    before, target_before = state(encoder), state(p.critic_target.features_extractor)
    model.learn(3)
    after = encoder.state_dict()
    assert all(not th.equal(v, after[k]) for k, v in before.items())
    target_after = p.critic_target.features_extractor.state_dict()
    assert all(not th.equal(v, target_after[k]) for k, v in target_before.items())


def test_separate_encoders_by_default(data):
    model = make(data, policy_kwargs={"features_extractor_class": LinearExtractor})
    assert model.actor.features_extractor is not model.critic.features_extractor
    assert not model.actor.detach_features


def test_icvf_regulariser_goes_through_the_critic_encoder(data, tmp_path):
    ckpt = ICVF(data.passive(), hidden_dims=(16, 8), batch_size=32).fit(3).save(tmp_path / "icvf.pt")
    pk = {"features_extractor_class": PretrainedFeaturesExtractor,
          "features_extractor_kwargs": {"checkpoint": str(ckpt), "freeze": False}, "share_features_extractor": True}
    model = make(data, policy_kwargs=pk, passive_dataset=data.passive(), representation_alpha=10.0)
    assert model.regularizer.icvf.network.encoder is model.critic.features_extractor.encoder
    model.learn(3)
    assert model.regularizer.steps == 3
    assert model.logger.name_to_value["train/representation_loss"] > 0


# ------------------------------------------------------------------------------------------ bad input


def test_discrete_action_space_is_refused(data):
    with pytest.raises(ValueError, match=r"continuous \(Box\) action space.*Discrete\(2\).*CQLQRDQN"):
        CQLSAC("MlpPolicy", "CartPole-v1")
    with pytest.raises(ValueError, match="Discrete"):
        CQLSAC("MlpPolicy", gym.make("CartPole-v1"))
    discrete = OfflineDataset.from_arrays(
        np.zeros((20, 3), np.float32), np.zeros(20, np.int64), np.zeros(20, np.float32), np.zeros(20, bool),
        episode_ends=np.arange(20) == 19,
    )
    with pytest.raises(ValueError, match=r"the offline dataset has Discrete\(1\)"):
        make(discrete)
    model = make(data)
    with pytest.raises(ValueError, match="Discrete"):
        model.set_env(gym.make("CartPole-v1"))


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"cql_alpha": -1.0}, "cql_alpha"),
        ({"cql_n_actions": 0}, "cql_n_actions"),
        ({"cql_temp": 0.0}, "cql_temp"),
        ({"with_lagrange": True}, "cql_target_action_gap"),
        ({"with_lagrange": False, "cql_target_action_gap": 1.0}, "with_lagrange"),
        ({"actor_learning_rate": 0.0}, "actor_learning_rate"),
        ({"bc_steps": -1}, "bc_steps"),
        ({"bc_steps": 2.5}, "bc_steps"),
    ],
)
def test_bad_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        CQLSAC("MlpPolicy", ENV_ID, **kw)


def test_actor_learning_rate_is_fixed(data):
    model = make(data, learning_rate=1e-3, actor_learning_rate=1e-5)
    model.learn(2)
    assert model.actor.optimizer.param_groups[0]["lr"] == 1e-5
    assert model.critic.optimizer.param_groups[0]["lr"] == 1e-3


def test_bc_steps_clone_the_data_then_hand_over_to_sacs_loss(data, monkeypatch, tmp_path):
    """For its first bc_steps updates (counted across learn calls, kept through save/load) the actor maximises
    the data actions' likelihood: on data of one constant action its deterministic action goes there."""
    const = pendulum_like(action=1.0)  # 0.5 on the policy's [-1, 1] scale
    obs = th.as_tensor(const.get(np.arange(64))["observations"])
    cloned = make(const, bc_steps=300, ent_coef=0.01, learning_rate=3e-3)
    cloned.learn(300)
    with th.no_grad():
        act = cloned.actor(obs, deterministic=True)
    assert (act - 0.5).abs().max() < 0.1
    calls: list[str] = []
    for name in ("bc_actor_loss", "actor_loss"):
        real = getattr(CQLSAC, name)
        monkeypatch.setattr(CQLSAC, name, lambda self, *a, _real=real, _name=name: calls.append(_name) or _real(self, *a))
    model = make(data, bc_steps=3)
    model.learn(2)
    model.learn(3, reset_num_timesteps=False)
    assert calls == ["bc_actor_loss"] * 3 + ["actor_loss"] * 2
    model.save(tmp_path / "m.zip")
    assert CQLSAC.load(tmp_path / "m.zip", device="cpu").bc_steps == 3


# ------------------------------------------------------------------------------------------ sanity script


def test_sanity_script_smoke(tmp_path):
    from scripts.offline_sanity import main

    res = main(["--smoke", "--tasks", "pendulum_cqlsac", "--out", str(tmp_path / "run")])
    for key in ("pendulum_cqlsac_behaviour_return", "pendulum_cqlsac_learned_return"):
        assert -16.3 * 200 <= res[key] <= 0.0
    assert res["pendulum_cqlsac_learned_return"] == res["pendulum_cqlsac_return_at_40"]
