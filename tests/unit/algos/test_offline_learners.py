"""Tests for the offline learners: IQL (Pendulum-v1) and CQLQRDQN (CartPole-v1).

The offline ``learn()`` contract (N gradient steps, no env steps, SB3 callbacks once per step,
save/load without the dataset), the losses against hand computations, the three ways of using a
pretrained ICVF representation, and clear errors on bad input. Datasets and networks are tiny.
"""

from __future__ import annotations

import copy
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from sb3_contrib import QRDQN
from sb3_contrib.common.utils import quantile_huber_loss
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor

from sb3_icvf.algos import CQLQRDQN, IQL, DatasetReplayBuffer
from sb3_icvf.checkpoint import load_checkpoint
from sb3_icvf.data import OfflineDataset, PassiveDataset
from sb3_icvf.experiments.offline_sanity import cartpole_controller, collect, pendulum_controller
from sb3_icvf.extractor import PretrainedFeaturesExtractor
from sb3_icvf.icvf import ICVF

ENV_IDS = {"iql": "Pendulum-v1", "cql": "CartPole-v1"}
BATCH = 32


# ------------------------------------------------------------------------------------------ helpers


class CountingEnv(gym.Wrapper):
    """Counts ``step`` and ``reset`` calls: offline learning may reset the env but never step it."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.n_steps = 0
        self.n_resets = 0

    def step(self, action: Any) -> Any:
        self.n_steps += 1
        return super().step(action)

    def reset(self, **kwargs: Any) -> Any:
        self.n_resets += 1
        return super().reset(**kwargs)


class StepRecorder(BaseCallback):
    """Records what a callback sees at each step (optionally stopping after ``stop_at`` steps)."""

    def __init__(self, probe: Any = None, stop_at: int | None = None) -> None:
        super().__init__()
        self.probe = probe
        self.stop_at = stop_at
        self.starts = 0
        self.ends = 0
        self.timesteps: list[int] = []
        self.values: list[Any] = []

    def _on_training_start(self) -> None:
        self.starts += 1

    def _on_step(self) -> bool:
        self.timesteps.append(self.num_timesteps)
        if self.probe is not None:
            self.values.append(self.probe(self.model))
        return self.stop_at is None or self.n_calls < self.stop_at

    def _on_training_end(self) -> None:
        self.ends += 1


class LinearExtractor(BaseFeaturesExtractor):
    """A features extractor with parameters (SB3's FlattenExtractor has none)."""

    def __init__(self, observation_space: spaces.Box, features_dim: int = 8) -> None:
        super().__init__(observation_space, features_dim)
        self.linear = th.nn.Linear(int(np.prod(observation_space.shape)), features_dim)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return th.relu(self.linear(observations.flatten(1)))


def make_model(algo: str, env: Any = None, dataset: Any = None, policy_kwargs: dict | None = None, **kw: Any) -> Any:
    """A tiny IQL or CQLQRDQN (batch 32, [32, 32] nets, 10 quantiles)."""
    env = gym.make(ENV_IDS[algo]) if env is None else env
    kw.setdefault("seed", 0)
    kw.setdefault("batch_size", BATCH)
    if algo == "iql":
        return IQL("MlpPolicy", env, dataset=dataset, policy_kwargs={"net_arch": [32, 32], **(policy_kwargs or {})}, **kw)
    kw.setdefault("learning_rate", 1e-3)
    kw.setdefault("target_update_interval", 10)
    pk = {"net_arch": [32, 32], "n_quantiles": 10, **(policy_kwargs or {})}
    return CQLQRDQN("MlpPolicy", env, dataset=dataset, policy_kwargs=pk, **kw)


def quiet(model: Any) -> Any:
    """Give a model a logger that keeps the recorded values (for calling ``train`` directly)."""
    model.set_logger(Logger(None, []))
    return model


def capture_batches(model: Any) -> list[Any]:
    """Record every batch ``train`` samples from the model's buffer."""
    batches: list[Any] = []
    sample = model.replay_buffer.sample

    def recording_sample(*args: Any, **kwargs: Any) -> Any:
        batches.append(sample(*args, **kwargs))
        return batches[-1]

    model.replay_buffer.sample = recording_sample
    return batches


def observations(env_id: str, n: int = 64) -> np.ndarray:
    space = gym.make(env_id).observation_space
    space.seed(0)
    return np.stack([space.sample() for _ in range(n)])


def representation_extractor(model: Any) -> Any:
    return model.policy.vf_features_extractor if isinstance(model, IQL) else model.quantile_net.features_extractor


def state(module: th.nn.Module) -> dict[str, th.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def changed(before: dict[str, th.Tensor], module: th.nn.Module) -> dict[str, bool]:
    after = module.state_dict()
    return {k: not th.equal(v, after[k]) for k, v in before.items()}


def vector_dataset(obs_dim: int, actions: np.ndarray, action_space: spaces.Space | None = None) -> OfflineDataset:
    """Random observations, two episodes, the given per-transition actions."""
    n = len(actions)
    rng = np.random.default_rng(0)
    half = n // 2
    ends = np.zeros(n + 2, dtype=bool)
    ends[half] = ends[-1] = True
    obs = rng.standard_normal((n + 2, obs_dim)).astype(np.float32)
    return OfflineDataset.from_arrays(
        obs, actions, np.zeros(n, np.float32), np.zeros(n, bool), episode_ends=ends, action_space=action_space
    )


# ------------------------------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module")
def datasets() -> dict[str, OfflineDataset]:
    pendulum, _ = collect("Pendulum-v1", pendulum_controller(1.0), 400, seed=0)
    cartpole, _ = collect("CartPole-v1", cartpole_controller(0.3), 400, seed=0)
    return {"iql": pendulum, "cql": cartpole}


@pytest.fixture(scope="module")
def checkpoints(datasets, tmp_path_factory) -> dict[str, Path]:
    """A tiny ICVF pretrained on each env's passive data (the offline dataset's frames)."""
    folder = tmp_path_factory.mktemp("icvf")
    out = {}
    for algo, data in datasets.items():
        out[algo] = ICVF(data.passive(), hidden_dims=(16, 8), batch_size=32).fit(20).save(folder / f"{algo}.pt")
    return out


@pytest.fixture(params=["iql", "cql"])
def algo(request) -> str:
    return request.param


def icvf_kwargs(checkpoint: Path, freeze: bool) -> dict[str, Any]:
    return {
        "features_extractor_class": PretrainedFeaturesExtractor,
        "features_extractor_kwargs": {"checkpoint": str(checkpoint), "freeze": freeze},
    }


# ------------------------------------------------------------------------------- the learn() contract


def test_learn_takes_n_gradient_steps_and_never_steps_the_env(algo, datasets):
    env = CountingEnv(gym.make(ENV_IDS[algo]))
    model = make_model(algo, env, datasets[algo])
    assert model.learn(total_timesteps=25) is model
    assert model._n_updates == 25
    assert model.num_timesteps == 25
    assert env.n_steps == 0
    # continuing counts on; the env is still never stepped
    model.learn(10, reset_num_timesteps=False)
    assert (model._n_updates, model.num_timesteps, env.n_steps) == (35, 35, 0)


def test_callback_fires_once_per_gradient_step(algo, datasets):
    model = make_model(algo, dataset=datasets[algo])
    cb = StepRecorder(probe=lambda m: m._n_updates)
    model.learn(12, callback=cb)
    assert cb.n_calls == 12
    assert (cb.starts, cb.ends) == (1, 1)
    assert cb.timesteps == list(range(1, 13))
    assert cb.values == list(range(1, 13))  # one gradient step before each call


def test_callback_returning_false_stops_learn(algo, datasets):
    model = make_model(algo, dataset=datasets[algo])
    cb = StepRecorder(stop_at=4)
    model.learn(20, callback=cb)
    assert model._n_updates == 4
    assert model.num_timesteps == 4
    assert cb.ends == 1


def test_eval_callback_evaluates_every_k_steps(algo, datasets, tmp_path):
    env = CountingEnv(gym.make(ENV_IDS[algo]))
    model = make_model(algo, env, datasets[algo])
    eval_cb = EvalCallback(
        Monitor(gym.make(ENV_IDS[algo])), eval_freq=5, n_eval_episodes=1, log_path=str(tmp_path), verbose=0
    )
    model.learn(20, callback=eval_cb)
    assert eval_cb.evaluations_timesteps == [5, 10, 15, 20]
    assert len(eval_cb.evaluations_results) == 20 // 5
    assert np.isfinite(eval_cb.last_mean_reward)
    assert (tmp_path / "evaluations.npz").exists()
    assert env.n_steps == 0  # only the separate eval env was stepped


def test_checkpoint_callback_writes_loadable_zips(algo, datasets, tmp_path):
    model = make_model(algo, dataset=datasets[algo])
    model.learn(10, callback=CheckpointCallback(save_freq=5, save_path=str(tmp_path), name_prefix="m"))
    zips = sorted(p.name for p in tmp_path.glob("*.zip"))
    assert zips == ["m_10_steps.zip", "m_5_steps.zip"]
    loaded = type(model).load(tmp_path / "m_10_steps.zip", env=gym.make(ENV_IDS[algo]))
    assert loaded.num_timesteps == 10


@pytest.mark.filterwarnings("ignore::tqdm.TqdmExperimentalWarning")  # SB3 uses tqdm.rich
def test_progress_bar(algo, datasets):
    model = make_model(algo, dataset=datasets[algo])
    model.learn(8, progress_bar=True)
    assert model._n_updates == 8


def test_tensorboard_log_writes_events(algo, datasets, tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = make_model(algo, dataset=datasets[algo], tensorboard_log=str(tmp_path))
    model.learn(10, log_interval=5, tb_log_name="offline")
    files = list((tmp_path / "offline_1").glob("events.out.tfevents.*"))
    assert len(files) == 1 and files[0].stat().st_size > 0
    events = EventAccumulator(str(files[0]))
    events.Reload()
    tags = events.Tags()["scalars"]
    loss_tag = "train/value_loss" if algo == "iql" else "train/cql_term"
    assert loss_tag in tags and "time/gradient_steps_per_s" in tags
    assert [e.step for e in events.Scalars(loss_tag)] == [5, 10]


def test_save_load_round_trip_without_the_dataset(algo, datasets, tmp_path):
    env = gym.make(ENV_IDS[algo])
    data = datasets[algo]
    model = make_model(algo, env, data)
    model.learn(10)
    model.save(tmp_path / "model")
    loaded = type(model).load(tmp_path / "model", env=env)

    obs = observations(ENV_IDS[algo])
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, loaded.policy.state_dict()[key]), key

    # the dataset is not in the zip: no such entry, and the zip is as big as a dataset-less model's
    assert loaded.dataset is None and loaded.passive_dataset is None
    with zipfile.ZipFile(tmp_path / "model.zip") as zf:
        saved = json.loads(zf.read("data"))
    assert not {"dataset", "passive_dataset", "regularizer", "replay_buffer"} & set(saved)
    make_model(algo, env).save(tmp_path / "fresh")
    make_model(algo, env, data).save(tmp_path / "fresh_with_data")
    with_data, without = (tmp_path / "fresh_with_data.zip").stat().st_size, (tmp_path / "fresh.zip").stat().st_size
    assert abs(with_data - without) < 1000 < data.observations.nbytes

    with pytest.raises(ValueError, match="set_dataset"):
        loaded.learn(5)
    loaded.set_dataset(data)
    loaded.learn(5)
    assert loaded.num_timesteps == 5 and loaded._n_updates == 15


def test_evaluate_policy_on_trained_model(algo, datasets):
    model = make_model(algo, dataset=datasets[algo])
    model.learn(10)
    mean, std = evaluate_policy(model, Monitor(gym.make(ENV_IDS[algo])), n_eval_episodes=2, deterministic=True)
    assert np.isfinite(mean) and np.isfinite(std)
    low, high = (-16.3 * 200, 0.0) if algo == "iql" else (1.0, 500.0)
    assert low <= mean <= high


def test_sb3_conventions():
    for cls in (IQL, CQLQRDQN):
        assert {"MlpPolicy", "CnnPolicy", "MultiInputPolicy"} <= set(cls.policy_aliases)
    model = make_model("iql")
    assert {"dataset", "passive_dataset", "regularizer"} <= set(model._excluded_save_params())
    torch_params, _ = model._get_torch_save_params()
    assert {"policy", "policy.actor_optimizer", "policy.critic_optimizer"} <= set(torch_params)
    assert {"dataset", "passive_dataset", "regularizer"} <= set(make_model("cql")._excluded_save_params())
    with pytest.raises(AssertionError, match="only supports"):
        IQL("MlpPolicy", gym.make("CartPole-v1"))  # continuous actions only


# ------------------------------------------------------------------------------------------ bad input


def test_learn_before_a_dataset_is_attached(algo):
    model = make_model(algo)
    with pytest.raises(ValueError, match="no offline dataset attached"):
        model.learn(5)
    with pytest.raises(ValueError, match="dataset is None"):
        model.set_dataset(None)


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_learn_needs_a_positive_integer(algo, datasets, bad):
    model = make_model(algo, dataset=datasets[algo])
    with pytest.raises(ValueError, match="positive integer"):
        model.learn(bad)
    assert model._n_updates == 0


@pytest.mark.parametrize(
    ("algo_name", "obs_dim", "actions", "action_space", "message"),
    [
        ("iql", 4, np.zeros((10, 1), np.float32), spaces.Box(-2, 2, (1,), np.float32), "observation space mismatch"),
        ("iql", 3, np.zeros(10, np.int64), spaces.Discrete(2), "action space mismatch"),
        ("iql", 3, np.zeros((10, 2), np.float32), spaces.Box(-2, 2, (2,), np.float32), "action space mismatch"),
        ("iql", 3, np.full((10, 1), 2.5, np.float32), spaces.Box(-3, 3, (1,), np.float32), "action space mismatch"),
        ("cql", 3, np.zeros(10, np.int64), spaces.Discrete(2), "observation space mismatch"),
        ("cql", 4, np.arange(10) % 3, spaces.Discrete(3), "action space mismatch"),
        ("cql", 4, np.zeros((10, 1), np.float32), spaces.Box(-1, 1, (1,), np.float32), "action space mismatch"),
    ],
)
def test_dataset_space_mismatch(algo_name, obs_dim, actions, action_space, message):
    data = vector_dataset(obs_dim, actions, action_space)
    with pytest.raises(ValueError, match=message):
        make_model(algo_name, dataset=data)
    model = make_model(algo_name)
    with pytest.raises(ValueError, match=message):
        model.set_dataset(data)
    assert model.dataset is None


def test_empty_one_transition_and_nan_reward_datasets():
    obs = np.zeros((3, 3), np.float32)
    with pytest.raises(ValueError, match="empty dataset"):
        OfflineDataset.from_arrays(obs[:1], np.zeros((0, 1), np.float32), np.zeros(0), np.zeros(0, bool),
                                   episode_ends=np.array([True]))
    with pytest.raises(ValueError, match="one-transition"):
        OfflineDataset.from_arrays(obs[:2], np.zeros((1, 1), np.float32), np.zeros(1), np.zeros(1, bool),
                                   episode_ends=np.array([False, True]))
    with pytest.raises(ValueError, match="NaN"):
        OfflineDataset.from_arrays(obs, np.zeros((2, 1), np.float32), np.array([0.0, np.nan]), np.zeros(2, bool),
                                   episode_ends=np.array([False, False, True]))


class _TinyDataset:
    """Anything dataset-like with fewer than two transitions is refused by the learners themselves."""

    def __init__(self, n: int, observation_space: spaces.Space) -> None:
        self.n, self.observation_space = n, observation_space

    def __len__(self) -> int:
        return self.n


@pytest.mark.parametrize("n", [0, 1])
def test_learner_refuses_datasets_under_two_transitions(algo, n):
    model = make_model(algo)
    with pytest.raises(ValueError, match="at least 2"):
        model.set_dataset(_TinyDataset(n, model.observation_space))


def test_bad_hyperparameters():
    with pytest.raises(ValueError, match="expectile"):
        make_model("iql", expectile=1.0)
    with pytest.raises(ValueError, match="actor_lr_schedule"):
        make_model("iql", actor_lr_schedule="linear")
    with pytest.raises(ValueError, match="unknown actor"):
        make_model("iql", policy_kwargs={"actor": "beta"})
    with pytest.raises(ValueError, match="cql_alpha"):
        make_model("cql", cql_alpha=-1.0)
    with pytest.raises(ValueError, match="eval_epsilon"):
        make_model("cql", eval_epsilon=1.5)


# ------------------------------------------------------------------------------------------------ IQL


def test_iql_defaults():
    model = IQL("MlpPolicy", gym.make("Pendulum-v1"))
    assert (model.learning_rate, model.batch_size, model.tau) == (3e-4, 256, 0.005)
    assert (model.expectile, model.temperature, model.max_weight) == (0.7, 3.0, 100.0)
    assert model.actor_lr_schedule == "constant"
    assert model.policy.actor_type == "deterministic" and model.policy.log_std is None


def test_buffer_rescales_box_actions_to_unit_range(datasets):
    data = datasets["iql"]
    space = gym.make("Pendulum-v1").action_space  # [-2, 2]
    batch = DatasetReplayBuffer(data, space, th.device("cpu"), seed=3).sample(50)
    idx = np.random.default_rng(3).integers(0, len(data), size=50)
    np.testing.assert_allclose(batch.actions.numpy(), data.actions[idx] / 2.0, rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(batch.next_observations.numpy(), data.get(idx)["next_observations"])
    assert batch.rewards.shape == batch.dones.shape == (50, 1)


@pytest.mark.parametrize("expectile", [0.7, 0.9])
def test_iql_value_loss_expectile_weights(expectile):
    model = make_model("iql", expectile=expectile)
    v = th.tensor([0.0, 1.0, 2.0, 3.0])
    target_q = th.tensor([1.0, 0.0, 2.0, 5.0])  # diff = +1, -1, 0, +2
    e = expectile
    expected = (e * 1.0 + (1 - e) * 1.0 + e * 0.0 + e * 4.0) / 4
    assert model.value_loss(v, target_q).item() == pytest.approx(expected)


def test_iql_critic_loss_target():
    model = make_model("iql", gamma=0.9)
    q = th.tensor([[1.0, 2.0, 0.0], [0.5, 1.0, -1.0]])  # (2 heads, B)
    rewards, dones, next_v = th.tensor([1.0, 0.0, 2.0]), th.tensor([0.0, 1.0, 0.0]), th.tensor([2.0, 5.0, -1.0])
    target = [1.0 + 0.9 * 2.0, 0.0, 2.0 - 0.9]  # the done transition does not bootstrap
    expected = sum(np.mean([(q[h, i].item() - target[i]) ** 2 for i in range(3)]) for h in range(2))
    assert model.critic_loss(q, rewards, dones, next_v).item() == pytest.approx(expected, rel=1e-6)


def test_iql_actor_loss_weights_clipped_at_max_weight():
    model = make_model("iql", temperature=3.0)
    obs = th.as_tensor(observations("Pendulum-v1", 4))
    actions = th.tensor([[0.5], [-0.5], [0.0], [0.9]])
    advantage = th.tensor([2.0, 0.0, -1.0, 1.0])  # exp(6) = 403 -> clipped to 100
    with th.no_grad():
        mean = model.policy.actor_mean(obs)
    bc = ((mean - actions) ** 2).sum(-1)
    weights = th.tensor([100.0, 1.0, math.exp(-3.0), math.exp(3.0)])
    expected = (weights * bc).mean()
    th.testing.assert_close(model.actor_loss(obs, actions, advantage).detach(), expected)
    model.max_weight = 10.0
    weights = th.tensor([10.0, 1.0, math.exp(-3.0), 10.0])
    th.testing.assert_close(model.actor_loss(obs, actions, advantage).detach(), (weights * bc).mean())


def test_iql_gaussian_actor_log_likelihood():
    model = make_model("iql", policy_kwargs={"actor": "gaussian"})
    policy = model.policy
    assert isinstance(policy.log_std, th.nn.Parameter) and policy.log_std.shape == (1,)  # state-independent
    with th.no_grad():
        policy.log_std.fill_(0.3)
    obs = th.as_tensor(observations("Pendulum-v1", 5))
    actions = th.tensor([[0.5], [-0.5], [0.0], [0.9], [-1.0]])
    advantage = th.tensor([0.1, -0.2, 0.0, 0.3, 5.0])
    with th.no_grad():
        mean = policy.actor_mean(obs)
    nll = -th.distributions.Normal(mean, math.exp(0.3)).log_prob(actions).sum(-1)
    weights = th.exp(3.0 * advantage).clamp(max=100.0)
    th.testing.assert_close(model.actor_loss(obs, actions, advantage).detach(), (weights * nll).mean())
    # the log-std gets a gradient; sampling is noisy, deterministic prediction is the mean
    model.actor_loss(obs, actions, advantage).backward()
    assert policy.log_std.grad is not None and policy.log_std.grad.abs().item() > 0
    det = model.predict(obs.numpy(), deterministic=True)[0]
    np.testing.assert_allclose(det, 2.0 * mean.numpy(), rtol=1e-5, atol=1e-6)  # [-1, 1] -> Pendulum's [-2, 2]
    assert not np.allclose(model.predict(obs.numpy(), deterministic=False)[0], det)


def test_iql_mixture_actor_log_likelihood_and_mode(tmp_path):
    """The mixture actor: its BC loss is the weighted negative log-likelihood of the Gaussian mixture (checked
    against torch.distributions), its deterministic action the mean of its most probable component, sampling
    draws a component and its Gaussian, and save/load keeps the head."""
    model = make_model("iql", policy_kwargs={"actor": "mixture", "n_components": 3})
    policy = model.policy
    assert policy.log_std is None and policy.n_components == 3
    obs = th.as_tensor(observations("Pendulum-v1", 5))
    actions = th.tensor([[0.5], [-0.5], [0.0], [0.9], [-1.0]])
    advantage = th.tensor([0.1, -0.2, 0.0, 0.3, 5.0])
    with th.no_grad():
        features = policy.extract_features(obs, policy.pi_features_extractor)
        log_w, means, log_std = policy.mixture_from_features(features)
    assert log_w.shape == (5, 3) and means.shape == log_std.shape == (5, 3, 1)
    mix = th.distributions.MixtureSameFamily(
        th.distributions.Categorical(logits=log_w),
        th.distributions.Independent(th.distributions.Normal(means, log_std.exp()), 1))
    weights = th.exp(3.0 * advantage).clamp(max=100.0)
    th.testing.assert_close(model.actor_loss(obs, actions, advantage).detach(), (weights * -mix.log_prob(actions)).mean())
    best = log_w.argmax(-1)
    mode = means[th.arange(5), best]
    th.testing.assert_close(policy.actor_mean(obs).detach(), mode)
    det = model.predict(obs.numpy(), deterministic=True)[0]
    np.testing.assert_allclose(det, 2.0 * mode.numpy(), rtol=1e-5, atol=1e-6)  # [-1, 1] -> Pendulum's [-2, 2]
    assert not np.allclose(model.predict(obs.numpy(), deterministic=False)[0], det)
    model.save(tmp_path / "mixture.zip")
    loaded = IQL.load(tmp_path / "mixture.zip", device="cpu")
    assert loaded.policy.actor_type == "mixture" and loaded.policy.n_components == 3
    th.testing.assert_close(loaded.policy.actor_mean(obs), policy.actor_mean(obs))
    with pytest.raises(ValueError, match="n_components must be a positive int"):
        make_model("iql", policy_kwargs={"actor": "mixture", "n_components": 0})


def test_iql_mixture_actor_picks_a_mode_where_the_deterministic_one_averages():
    """Where the data's actions split (the same state, half -0.8 and half +0.8), squared-error cloning learns
    their average, 0, and the mixture learns to act with one of the two."""
    from sb3_icvf.data.passive import PassiveDataset

    n = 512
    frames = PassiveDataset(np.zeros((n + 1, 3), np.float32), episode_ends=np.eye(1, n + 1, n, dtype=bool)[0])
    acts = np.where(np.arange(n) % 2 == 0, -1.6, 1.6).astype(np.float32)[:, None]  # Pendulum's [-2, 2]
    data = OfflineDataset(frames, acts, np.zeros(n, np.float32), np.zeros(n, bool),
                          action_space=gym.make("Pendulum-v1").action_space)
    obs = np.zeros((1, 3), np.float32)
    picked = {}
    for actor in ("deterministic", "mixture"):
        model = make_model("iql", dataset=data, temperature=0.0, train_critic=False, learning_rate=3e-3,
                           policy_kwargs={"actor": actor})
        model.learn(300)
        picked[actor] = float(model.predict(obs, deterministic=True)[0][0, 0])
    assert abs(picked["deterministic"]) < 0.3
    assert abs(abs(picked["mixture"]) - 1.6) < 0.3


def test_iql_train_uses_min_of_target_heads_and_v_of_next_obs(datasets):
    model = quiet(make_model("iql", dataset=datasets["iql"]))
    policy = model.policy
    with th.no_grad():  # make the two target heads clearly different
        for p in policy.q_net_target.parameters():
            p.add_(0.3 * th.randn_like(p))
    target_before = copy.deepcopy(policy.q_net_target)
    value_before = copy.deepcopy(policy.value_net)
    batches = capture_batches(model)
    seen: dict[str, Any] = {}
    value_loss, critic_loss = model.value_loss, model.critic_loss

    def record_value_loss(v: th.Tensor, target_q: th.Tensor) -> th.Tensor:
        seen["v"], seen["target_q"] = v.detach().clone(), target_q.clone()
        return value_loss(v, target_q)

    def record_critic_loss(q: th.Tensor, rewards: th.Tensor, dones: th.Tensor, next_v: th.Tensor) -> th.Tensor:
        seen["q"], seen["next_v"] = q.detach().clone(), next_v.clone()
        return critic_loss(q, rewards, dones, next_v)

    model.value_loss, model.critic_loss = record_value_loss, record_critic_loss
    model.train(1, BATCH)
    data = batches[0]
    with th.no_grad():
        heads = target_before(th.cat([data.observations, data.actions], dim=1)).squeeze(-1)  # (2, B)
        next_v = value_before(data.next_observations)[0, :, 0]  # a one-member EnsembleMLP: (1, B, 1)
    assert heads.shape == (2, BATCH)
    assert (heads[0] != heads[1]).all()
    th.testing.assert_close(seen["target_q"], heads.min(0).values)
    assert not th.allclose(seen["target_q"], heads.mean(0))
    th.testing.assert_close(seen["next_v"], next_v)
    assert seen["q"].shape == (2, BATCH)
    logged = model.logger.name_to_value
    assert logged["train/value_loss"] == pytest.approx(value_loss(seen["v"], seen["target_q"]).item(), rel=1e-5)
    assert logged["train/actor_action_std"] > 0  # the actor's action varies over the batch
    with th.no_grad():
        for param in policy.actor_net.parameters():  # a constant actor: tanh(0) for every frame
            param.zero_()
    model.train(1, BATCH)
    assert model.logger.name_to_value["train/actor_action_std"] == 0


def test_iql_target_polyak_update(datasets):
    model = quiet(make_model("iql", dataset=datasets["iql"], tau=0.1))
    policy = model.policy
    target_before = [p.detach().clone() for p in policy.q_net_target.parameters()]
    model.train(1, BATCH)
    for old, online, new in zip(target_before, policy.q_net.parameters(), policy.q_net_target.parameters(), strict=True):
        th.testing.assert_close(new, old + 0.1 * (online.detach() - old))
        assert not th.equal(new, old)
        assert not new.requires_grad


def test_iql_cosine_actor_lr_decays_to_zero(datasets):
    model = make_model("iql", dataset=datasets["iql"], actor_lr_schedule="cosine")
    cb = StepRecorder(
        probe=lambda m: (m.policy.actor_optimizer.param_groups[0]["lr"], m.policy.critic_optimizer.param_groups[0]["lr"])
    )
    n = 40
    model.learn(n, callback=cb)
    actor_lr = np.array([a for a, _ in cb.values])
    critic_lr = np.array([c for _, c in cb.values])
    assert actor_lr[0] == pytest.approx(3e-4)
    assert actor_lr[n // 2] == pytest.approx(3e-4 * 0.5, rel=1e-6)
    assert np.all(np.diff(actor_lr) < 0)
    assert actor_lr[-1] < 1e-2 * 3e-4
    assert model.policy.actor_optimizer.param_groups[0]["lr"] < 1e-2 * 3e-4
    np.testing.assert_allclose(critic_lr, 3e-4)
    # the constant schedule leaves the actor's lr alone
    model = make_model("iql", dataset=datasets["iql"])
    cb = StepRecorder(probe=lambda m: m.policy.actor_optimizer.param_groups[0]["lr"])
    model.learn(10, callback=cb)
    np.testing.assert_allclose(cb.values, 3e-4)


def test_iql_features_extractor_goes_to_v_only(datasets, checkpoints):
    model = make_model("iql", policy_kwargs=icvf_kwargs(checkpoints["iql"], freeze=True))
    p = model.policy
    assert isinstance(p.vf_features_extractor, PretrainedFeaturesExtractor)
    assert isinstance(p.qf_features_extractor, FlattenExtractor)
    assert isinstance(p.pi_features_extractor, FlattenExtractor)
    assert p.qf_features_extractor is not p.pi_features_extractor


def test_iql_shared_extractor_is_not_moved_by_the_actor(datasets):
    pk = {"features_extractor_class": LinearExtractor, "share_features_extractor": True}
    model = quiet(make_model("iql", dataset=datasets["iql"], policy_kwargs=pk))
    p = model.policy
    extractor = p.vf_features_extractor
    assert isinstance(extractor, LinearExtractor)
    assert p.qf_features_extractor is extractor and p.pi_features_extractor is extractor
    ext_ids = {id(q) for q in extractor.parameters()}
    actor_ids = {id(q) for g in p.actor_optimizer.param_groups for q in g["params"]}
    critic_ids = {id(q) for g in p.critic_optimizer.param_groups for q in g["params"]}
    assert not ext_ids & actor_ids
    assert ext_ids <= critic_ids

    data = model.replay_buffer.sample(BATCH)
    before = state(extractor)
    model.actor_loss(data.observations, data.actions, th.randn(BATCH)).backward()
    for q in extractor.parameters():
        assert q.grad is None or not q.grad.any()
    assert any(q.grad is not None and q.grad.any() for q in p.actor_net.parameters())
    p.actor_optimizer.step()
    assert not any(changed(before, extractor).values())
    # the critic's loss does train it
    model.learn(3)
    assert all(changed(before, extractor).values())


def assert_step_matches_reference(model: IQL, seed: int) -> Any:
    """``model.train(1)`` against one IQL step written out with a separate encoder pass for V on the batch (the
    reference, on a copy and the same sampled batch); returns the batch."""
    reference = copy.deepcopy(model)
    np.random.seed(seed)
    th.manual_seed(seed)
    model.train(1, BATCH)
    np.random.seed(seed)
    th.manual_seed(seed)
    r, p = reference, reference.policy
    data = r.replay_buffer.sample(BATCH)
    rewards, dones = data.rewards.squeeze(1), data.dones.squeeze(1)
    q_features = p.q_features(data.observations)
    with th.no_grad():
        target_q = p.q_values(q_features, data.actions, target=True).min(0).values
        next_v = p.value(data.next_observations)
    v = p.value(data.observations)
    loss = (r.value_loss(v, target_q) + r.critic_loss(p.q_values(q_features, data.actions), rewards, dones, next_v)
            + r.actor_loss(data.observations, data.actions, (target_q - v).detach()))
    p.critic_optimizer.zero_grad(set_to_none=True)
    p.actor_optimizer.zero_grad(set_to_none=True)
    loss.backward()
    p.critic_optimizer.step()
    p.actor_optimizer.step()
    for (name, a), b in zip(model.policy.named_parameters(), p.parameters(), strict=True):
        if "target" not in name:
            th.testing.assert_close(a, b, rtol=1e-5, atol=1e-7, msg=name)
    return data


def test_iql_shared_extractor_step_equals_three_passes(datasets):
    """With one shared encoder a step computes its features once for V, Q and the actor (detached); the update
    equals the one made by three separate passes of the encoder (the reference written out here)."""
    pk = {"features_extractor_class": LinearExtractor, "share_features_extractor": True}
    model = quiet(make_model("iql", dataset=datasets["iql"], policy_kwargs=pk))
    assert_step_matches_reference(model, 3)


def test_iql_critic_shared_extractor_layout_and_step(datasets, tmp_path):
    """``share_critic_features_extractor``: V and Q read one extractor (trained by the critic's optimiser only),
    the actor its own (in the actor's optimiser only); a step equals the reference with V's pass written out, and
    the layout survives save/load."""

    pk = {"features_extractor_class": LinearExtractor, "default_features_extractor_class": LinearExtractor,
          "share_critic_features_extractor": True}
    model = quiet(make_model("iql", dataset=datasets["iql"], policy_kwargs=pk))
    p = model.policy
    assert p.qf_features_extractor is p.vf_features_extractor
    assert p.pi_features_extractor is not p.vf_features_extractor and p.shares_critic_features
    critic_ids = {id(q) for g in p.critic_optimizer.param_groups for q in g["params"]}
    actor_ids = {id(q) for g in p.actor_optimizer.param_groups for q in g["params"]}
    assert {id(q) for q in p.vf_features_extractor.parameters()} <= critic_ids
    assert {id(q) for q in p.pi_features_extractor.parameters()} <= actor_ids
    assert not critic_ids & actor_ids
    assert len(critic_ids) == len({id(q) for m in (p.value_net, p.q_net, p.vf_features_extractor)
                                   for q in m.parameters()})
    data = assert_step_matches_reference(model, 4)
    model.save(tmp_path / "critic_shared.zip")
    loaded = IQL.load(tmp_path / "critic_shared.zip", device="cpu")
    assert loaded.policy.qf_features_extractor is loaded.policy.vf_features_extractor
    assert loaded.policy.pi_features_extractor is not loaded.policy.vf_features_extractor
    obs = data.observations[:5]
    th.testing.assert_close(loaded.policy.actor_mean(obs), model.policy.actor_mean(obs))
    with pytest.raises(ValueError, match="already gives V and Q one extractor"):
        make_model("iql", policy_kwargs={**pk, "share_features_extractor": True})


def test_iql_actor_only_behaviour_cloning_equals_the_full_step(datasets, tmp_path):
    """``train_critic=False`` at temperature 0 leaves V and Q at their initial values, and the actor learns
    exactly what it learns beside the critic (its weights are 1 either way)."""
    full = quiet(make_model("iql", dataset=datasets["iql"], temperature=0.0))
    bc = quiet(make_model("iql", dataset=datasets["iql"], temperature=0.0, train_critic=False))
    critic_before = {n: q.detach().clone() for n, q in bc.policy.named_parameters() if not n.startswith("actor")}
    full.learn(15)
    bc.learn(15)
    actor_names = [n for n, _ in bc.policy.named_parameters() if n.startswith("actor")]
    assert actor_names
    full_params, bc_params = dict(full.policy.named_parameters()), dict(bc.policy.named_parameters())
    for name in actor_names:
        th.testing.assert_close(bc_params[name], full_params[name], rtol=1e-5, atol=1e-7, msg=name)
    for name, before in critic_before.items():
        assert th.equal(bc_params[name], before), name  # V, Q and Q's target never move
    assert any(not th.equal(full_params[n], b) for n, b in critic_before.items() if "target" not in n)
    bc.save(tmp_path / "bc.zip")
    assert IQL.load(tmp_path / "bc.zip", device="cpu").train_critic is False


def test_iql_actor_only_needs_temperature_zero_and_its_own_encoder(datasets):
    with pytest.raises(ValueError, match="train_critic=False needs temperature 0"):
        make_model("iql", temperature=3.0, train_critic=False)
    pk = {"features_extractor_class": LinearExtractor, "share_features_extractor": True}
    with pytest.raises(ValueError, match="shared encoder is trained only by V's and Q's losses"):
        make_model("iql", temperature=0.0, train_critic=False, policy_kwargs=pk)
    with pytest.raises(ValueError, match="regulariser is added to V's loss, which is not trained"):
        make_model("iql", temperature=0.0, train_critic=False, representation_alpha=1.0)


# ------------------------------------------------------------------------------------------------ CQL


def test_cql_defaults():
    model = CQLQRDQN("MlpPolicy", gym.make("CartPole-v1"))
    assert (model.cql_alpha, model.eval_epsilon, model.exploration_rate) == (4.0, 0.001, 0.001)


def test_cql_update_matches_hand_computed_loss(datasets):
    model = quiet(make_model("cql", dataset=datasets["cql"], cql_alpha=4.0, gamma=0.9))
    net, target_net = model.quantile_net, model.quantile_net_target
    model.policy.optimizer = th.optim.SGD(net.parameters(), lr=model.learning_rate)  # update = -lr * grad
    with th.no_grad():  # a target unlike the online net
        for q in target_net.parameters():
            q.add_(0.1 * th.randn_like(q))
    net_before, target_before = copy.deepcopy(net), copy.deepcopy(target_net)
    batches = capture_batches(model)
    model.train(1, BATCH)
    data = batches[0]

    n_q = model.n_quantiles
    actions = data.actions.long()
    with th.no_grad():
        nxt = target_before(data.next_observations)  # (B, n_quantiles, n_actions)
        greedy = nxt.mean(1).argmax(1)
        target = data.rewards + 0.9 * (1 - data.dones) * nxt[th.arange(BATCH), :, greedy]
    quantiles = net_before(data.observations)
    current = quantiles[th.arange(BATCH), :, actions[:, 0]]
    assert current.shape == (BATCH, n_q)
    quantile_loss = quantile_huber_loss(current, target, sum_over_quantiles=True)
    q = quantiles.mean(1)
    cql = (th.log(th.exp(q).sum(1)) - q[th.arange(BATCH), actions[:, 0]]).mean()
    (quantile_loss + 4.0 * cql).backward()

    logged = model.logger.name_to_value
    assert logged["train/cql_term"] == pytest.approx(cql.item(), rel=1e-5)
    assert logged["train/loss"] == pytest.approx(quantile_loss.item(), rel=1e-5)
    assert logged["rollout/exploration_rate"] == 0.001
    for old, new in zip(net_before.parameters(), net.parameters(), strict=True):
        th.testing.assert_close(new.detach(), old.detach() - model.learning_rate * old.grad, rtol=1e-5, atol=1e-7)


def _qrdqn_twin(model: CQLQRDQN, **kw: Any) -> QRDQN:
    """A plain sb3-contrib QRDQN with the same weights and settings as ``model``."""
    qr = QRDQN(
        "MlpPolicy", gym.make("CartPole-v1"), learning_rate=model.learning_rate, learning_starts=0, buffer_size=10,
        batch_size=BATCH, gamma=model.gamma, max_grad_norm=model.max_grad_norm,
        policy_kwargs={"net_arch": [32, 32], "n_quantiles": 10}, seed=0, **kw,
    )
    qr.policy.load_state_dict(model.policy.state_dict())
    return quiet(qr)


@pytest.mark.parametrize("max_grad_norm", [None, 0.5])
def test_cql_alpha_zero_is_qrdqn(datasets, max_grad_norm):
    data = datasets["cql"]
    model = quiet(make_model("cql", dataset=data, cql_alpha=0.0, max_grad_norm=max_grad_norm))
    regularised = quiet(make_model("cql", dataset=data, cql_alpha=4.0, max_grad_norm=max_grad_norm))
    qr = _qrdqn_twin(model)
    batches = [model.replay_buffer.sample(BATCH) for _ in range(3)]
    for m in (model, regularised, qr):
        it = iter(batches)
        m.replay_buffer.sample = lambda *a, it=it, **k: next(it)
        m.train(3, BATCH)
    assert model.logger.name_to_value["train/loss"] == pytest.approx(qr.logger.name_to_value["train/loss"], rel=1e-6)
    for key, value in qr.policy.quantile_net.state_dict().items():
        th.testing.assert_close(model.policy.quantile_net.state_dict()[key], value)
    assert any(
        not th.allclose(a, b)
        for a, b in zip(regularised.quantile_net.parameters(), qr.quantile_net.parameters(), strict=True)
    )


def test_cql_target_synced_every_interval(datasets):
    model = make_model("cql", dataset=datasets["cql"], tau=1.0, target_update_interval=4)

    def synced(m: CQLQRDQN) -> bool:
        pairs = zip(m.quantile_net.parameters(), m.quantile_net_target.parameters(), strict=True)
        return all(th.equal(a, b) for a, b in pairs)

    assert synced(model)
    cb = StepRecorder(probe=synced)
    model.learn(10, callback=cb)
    assert cb.values == [False, False, False, True, False, False, False, True, False, False]

    # a soft update moves the target part of the way, only at the interval
    model = quiet(make_model("cql", dataset=datasets["cql"], tau=0.5, target_update_interval=2))
    target0 = [q.detach().clone() for q in model.quantile_net_target.parameters()]
    model.train(1, BATCH)
    assert all(th.equal(a, b) for a, b in zip(target0, model.quantile_net_target.parameters(), strict=True))
    model.train(1, BATCH)
    for old, online, new in zip(target0, model.quantile_net.parameters(), model.quantile_net_target.parameters(),
                                strict=True):
        th.testing.assert_close(new, 0.5 * old + 0.5 * online.detach())


def test_cql_exploration_rate_is_eval_epsilon(datasets, tmp_path):
    env = gym.make("CartPole-v1")
    model = make_model("cql", env, datasets["cql"])
    assert model.exploration_rate == 0.001
    model.learn(10)
    assert model.exploration_rate == 0.001
    model.save(tmp_path / "m")
    loaded = CQLQRDQN.load(tmp_path / "m", env=env)
    assert loaded.exploration_rate == loaded.eval_epsilon == 0.001

    custom = make_model("cql", env, datasets["cql"], eval_epsilon=0.25)
    custom.learn(5)
    assert custom.exploration_rate == 0.25
    # epsilon = 1: predict(deterministic=False) acts uniformly, deterministic=True stays greedy
    always = make_model("cql", env, eval_epsilon=1.0)
    obs = observations("CartPole-v1", 1)[0]
    greedy = {int(always.predict(obs, deterministic=True)[0]) for _ in range(20)}
    assert len(greedy) == 1
    np.random.seed(0)
    random_actions = {int(always.predict(obs, deterministic=False)[0]) for _ in range(50)}
    assert random_actions == {0, 1}


# ----------------------------------------------------------------------------------- representations


def test_frozen_representation_is_unchanged(algo, datasets, checkpoints):
    model = make_model(algo, dataset=datasets[algo], policy_kwargs=icvf_kwargs(checkpoints[algo], freeze=True))
    extractor = representation_extractor(model)
    assert isinstance(extractor, PretrainedFeaturesExtractor) and extractor.phi is not None
    ckpt = load_checkpoint(checkpoints[algo])["network"]
    for key, value in extractor.phi.state_dict().items():  # the pretrained phi, loaded
        assert th.equal(value, ckpt[f"phi.{key}"])
    assert not any(q.requires_grad for q in extractor.parameters())
    before = state(extractor)
    model.learn(10)
    assert not any(changed(before, extractor).values())


def test_finetuned_representation_changes(algo, datasets, checkpoints):
    model = make_model(algo, dataset=datasets[algo], policy_kwargs=icvf_kwargs(checkpoints[algo], freeze=False))
    extractor = representation_extractor(model)
    assert model.regularizer is None
    before = state(extractor)
    model.learn(10)
    assert any(changed(before, extractor).values())


def test_regularised_finetuning(algo, datasets, checkpoints):
    data = datasets[algo]
    pk = icvf_kwargs(checkpoints[algo], freeze=False)
    model = make_model(algo, dataset=data, policy_kwargs=pk, passive_dataset=data.passive(), representation_alpha=10.0)
    extractor = representation_extractor(model)
    reg = model.regularizer
    assert reg is not None and reg.alpha == 10.0
    network = reg.icvf.network
    assert network.encoder is extractor.encoder and network.phi is extractor.phi

    # the heads and their target copy come from the checkpoint
    ckpt = load_checkpoint(checkpoints[algo])
    for key, value in network.state_dict().items():
        if key.startswith(("psi.", "T.", "A.", "B.")):
            assert th.equal(value, ckpt["network"][key]), key
    for key, value in reg.icvf.target_network.state_dict().items():
        assert th.equal(value, ckpt["target_network"][key]), key

    # the regulariser's loss flows into the learner's encoder parameters
    reg.loss().backward()
    assert all(q.grad is not None and q.grad.any() for q in extractor.phi.parameters())
    for q in extractor.parameters():
        q.grad = None

    heads_before = state(network.psi)
    target_before = state(reg.icvf.target_network)
    extractor_before = state(extractor)
    model.learn(10)
    assert reg.steps == 10
    assert all(changed(heads_before, network.psi).values())
    assert any(changed(target_before, reg.icvf.target_network).values())
    assert all(not q.requires_grad and q.grad_fn is None for q in reg.icvf.target_network.parameters())
    assert any(changed(extractor_before, extractor).values())

    # same seed, no regulariser: the encoder ends elsewhere, so the ICVF term did move it
    plain = make_model(algo, dataset=data, policy_kwargs=pk)
    for key, value in extractor_before.items():
        assert th.equal(representation_extractor(plain).state_dict()[key], value)
    plain.learn(10)
    ours, theirs = extractor.state_dict(), representation_extractor(plain).state_dict()
    assert any(not th.allclose(ours[k], theirs[k]) for k in ours)


def test_iql_logs_the_representation_loss(datasets, checkpoints):
    data = datasets["iql"]
    model = quiet(make_model("iql", dataset=data, policy_kwargs=icvf_kwargs(checkpoints["iql"], freeze=False),
                             passive_dataset=data.passive(), representation_alpha=10.0))
    model.train(1, BATCH)
    assert model.logger.name_to_value["train/representation_loss"] > 0


def test_regulariser_after_load_needs_the_passive_data_again(algo, datasets, checkpoints, tmp_path):
    data = datasets[algo]
    env = gym.make(ENV_IDS[algo])
    model = make_model(algo, env, data, policy_kwargs=icvf_kwargs(checkpoints[algo], freeze=False),
                       passive_dataset=data.passive(), representation_alpha=10.0)
    model.learn(5)
    model.save(tmp_path / "m")
    loaded = type(model).load(tmp_path / "m", env=env)
    assert loaded.regularizer is None and loaded.representation_alpha == 10.0
    loaded.set_dataset(data)
    with pytest.raises(ValueError, match="set_passive_dataset"):
        loaded.learn(5)  # must not silently drop the regulariser
    loaded.set_passive_dataset(data.passive())
    assert loaded.regularizer.icvf.network.encoder is representation_extractor(loaded).encoder
    loaded.learn(5)
    assert loaded.regularizer.steps == 5
    # or switch the regulariser off explicitly
    loaded.set_passive_dataset(None, representation_alpha=0.0)
    assert loaded.regularizer is None
    loaded.learn(3)
    assert loaded.num_timesteps == 3


def test_pretrainer_target_stays_out_of_autograd(datasets):
    model = ICVF(datasets["cql"].passive(), hidden_dims=(16, 8), batch_size=32).fit(3)
    assert all(not q.requires_grad and q.grad_fn is None for q in model.target_network.parameters())


def test_representation_alpha_without_passive_data(algo, datasets, checkpoints):
    with pytest.raises(ValueError, match="passive_dataset"):
        make_model(algo, dataset=datasets[algo], policy_kwargs=icvf_kwargs(checkpoints[algo], freeze=False),
                   representation_alpha=10.0)


def test_representation_alpha_needs_an_icvf_extractor(algo, datasets):
    data = datasets[algo]
    with pytest.raises(TypeError, match="PretrainedFeaturesExtractor"):
        make_model(algo, dataset=data, passive_dataset=data.passive(), representation_alpha=10.0)
    with pytest.raises(TypeError, match="PretrainedFeaturesExtractor"):
        make_model(algo, dataset=data, policy_kwargs={"features_extractor_class": LinearExtractor},
                   passive_dataset=data.passive(), representation_alpha=10.0)


def test_passive_dataset_must_be_passive(algo, datasets, checkpoints):
    data = datasets[algo]
    model = make_model(algo, dataset=data, policy_kwargs=icvf_kwargs(checkpoints[algo], freeze=False))
    with pytest.raises(TypeError, match="PassiveDataset"):
        model.set_passive_dataset(data, representation_alpha=10.0)
    other = PassiveDataset.from_arrays(np.zeros((40, 7), np.float32), np.arange(40) % 20 == 19)
    with pytest.raises(ValueError, match="observation space mismatch"):
        model.set_passive_dataset(other, representation_alpha=10.0)


def test_cqlqrdqn_uses_fused_adam_with_qrdqns_eps_unless_told_otherwise():
    env = gym.make("CartPole-v1")
    model = CQLQRDQN("MlpPolicy", env, batch_size=64)
    opt = model.policy.optimizer
    assert isinstance(opt, th.optim.Adam) and opt.defaults["fused"] and opt.defaults["eps"] == 0.01 / 64
    mine = CQLQRDQN("MlpPolicy", env, policy_kwargs={"optimizer_class": th.optim.SGD, "optimizer_kwargs": {"momentum": 0.5}})
    assert isinstance(mine.policy.optimizer, th.optim.SGD) and mine.policy.optimizer.defaults["momentum"] == 0.5
    unfused = CQLQRDQN("MlpPolicy", env, policy_kwargs={"optimizer_kwargs": {"fused": False}})
    assert not unfused.policy.optimizer.defaults["fused"]
