"""The trained-unit probe's actor check: a constant actor, or an actor whose encoder died, is named as such."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sb3_icvf.algos import CQLSAC, IQL
from sb3_icvf.experiments.embodiment_swap import actor_responsiveness


class ReluExtractor(BaseFeaturesExtractor):
    """A linear layer and a ReLU: its units die when every pre-activation is negative."""

    def __init__(self, observation_space: gym.spaces.Box, features_dim: int = 8) -> None:
        super().__init__(observation_space, features_dim)
        self.linear = th.nn.Linear(int(np.prod(observation_space.shape)), features_dim)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return th.relu(self.linear(observations))


def test_a_live_actor_a_constant_actor_and_a_dead_encoder() -> None:
    env = gym.make("Pendulum-v1")
    obs = np.random.default_rng(0).uniform(-1, 1, (64, 3)).astype(np.float32)
    actions = np.random.default_rng(1).uniform(-2, 2, (64, 1))
    kw = {"features_extractor_class": ReluExtractor, "default_features_extractor_class": ReluExtractor}
    model = IQL("MlpPolicy", env, seed=0, device="cpu", policy_kwargs=kw)
    live = actor_responsiveness(model, obs, actions, env.action_space)
    assert live["actor_action_std"] > 0 and live["actor_features_varying"] > 0.5
    assert abs(live["data_action_std"] - (actions / 2).std()) < 1e-9  # [-2, 2] read as [-1, 1]
    assert "actor_expert_corr_0" not in live  # no expert mask given
    # the expert's rows alone: labels equal to the actor's own actions there correlate exactly
    expert = np.arange(64) < 20
    own = model.policy.actor_mean(th.as_tensor(obs)).detach().numpy() * 2.0  # [-1, 1] back to Pendulum's [-2, 2]
    labels = np.where(expert[:, None], own, actions)
    clean = actor_responsiveness(model, obs, labels, env.action_space, expert=expert)
    assert clean["expert_rows"] == 20 and abs(clean["actor_expert_corr_0"] - 1.0) < 1e-6
    assert clean["actor_data_corr_0"] < clean["actor_expert_corr_0"]
    with th.no_grad():  # every actor unit dead: one action for every frame
        model.policy.pi_features_extractor.linear.weight.zero_()
        model.policy.pi_features_extractor.linear.bias.fill_(-1.0)
    dead = actor_responsiveness(model, obs, actions, env.action_space)
    assert dead["actor_action_std"] == 0 and dead["actor_features_varying"] == 0
    assert "actor_data_corr_0" in live and "actor_data_corr_0" not in dead  # a constant correlates with nothing
    assert -1 <= live["actor_data_corr_0"] <= 1
    sac = CQLSAC("MlpPolicy", env, seed=0, device="cpu")
    assert actor_responsiveness(sac, obs, actions, env.action_space, cqlsac=True)["actor_features_varying"] == 1
