"""Learning checks for the offline learners on real tasks with scripted, noisy behaviour data.

CartPole-v1 (CQLQRDQN): a linear balancing controller acting epsilon-randomly. Pendulum-v1 (IQL):
an energy-pumping swing-up with a PD stabiliser, with Gaussian action noise. Each task collects a
dataset, trains offline, and compares the learned policy's return with the behaviour's.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_icvf.algos import CQLQRDQN, IQL
from sb3_icvf.data.io import write_json
from sb3_icvf.data.offline import OfflineDataset

Policy = Callable[[np.ndarray, np.random.Generator], Any]


def cartpole_controller(epsilon: float) -> Policy:
    """Push towards the side the pole falls to (angle + angular velocity), random with prob. epsilon."""

    def act(obs: np.ndarray, rng: np.random.Generator) -> int:
        if rng.random() < epsilon:
            return int(rng.integers(2))
        return int(obs[2] + 0.5 * obs[3] + 0.05 * obs[1] > 0)

    return act


def pendulum_controller(noise: float) -> Policy:
    """Energy pumping far from upright, PD control near it, plus Gaussian torque noise."""

    def act(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        cos, sin, vel = obs
        theta = np.arctan2(sin, cos)  # 0 = upright
        if cos > 0.95:
            u = -10.0 * theta - 2.0 * vel
        else:  # a uniform rod: E = vel^2 / 6 + 5 cos(theta), 5 when at rest upright (g = 10, m = l = 1)
            energy = vel**2 / 6.0 + 5.0 * cos
            u = 2.0 * np.sign(vel + 1e-6) * (1.0 if energy < 5.0 else -1.0)
        u = u + noise * rng.standard_normal()
        return np.clip(np.array([u], dtype=np.float32), -2.0, 2.0)

    return act


def collect(env_id: str, policy: Policy, n_transitions: int, seed: int) -> tuple[OfflineDataset, float]:
    """Roll ``policy`` out for about ``n_transitions`` steps; returns the dataset and its mean episode return."""
    env = gym.make(env_id)
    rng = np.random.default_rng(seed)
    obs_rows, actions, rewards, terms, truncs, ends = [], [], [], [], [], []
    returns: list[float] = []
    steps, episode = 0, 0
    while steps < n_transitions:
        obs, _ = env.reset(seed=seed + episode)
        episode += 1
        ret, done = 0.0, False
        while not done:
            a = policy(obs, rng)
            nxt, r, term, trunc, _ = env.step(a)
            obs_rows.append(obs)
            ends.append(False)
            actions.append(a)
            rewards.append(r)
            terms.append(term)
            truncs.append(trunc)
            ret += float(r)
            steps += 1
            obs, done = nxt, term or trunc
        obs_rows.append(obs)  # the episode's final observation (no action)
        ends.append(True)
        actions.append(np.zeros_like(np.asarray(actions[-1])))
        rewards.append(0.0)
        terms.append(False)
        truncs.append(False)
        returns.append(ret)
    dataset = OfflineDataset.from_arrays(
        np.asarray(obs_rows, dtype=np.float32),
        np.asarray(actions),
        np.asarray(rewards, dtype=np.float32),
        np.asarray(terms),
        np.asarray(truncs),
        episode_ends=np.asarray(ends),
        action_space=env.action_space,
    )
    return dataset, float(np.mean(returns))


@dataclass
class SanityConfig:
    """Sizes of the checks; ``smoke()`` is the test-suite version."""

    cartpole_transitions: int = 50_000  #: CartPole behaviour transitions (the linear controller, epsilon-greedy)
    cartpole_epsilon: float = 0.4  #: the CartPole controller's chance of a random action
    cartpole_steps: int = 20_000  #: CQL QR-DQN gradient steps on CartPole
    #: Pendulum behaviour transitions (the energy controller with Gaussian action noise)
    pendulum_transitions: int = 50_000
    pendulum_noise: float = 2.5  #: the std of the noise added to the Pendulum controller's torque
    pendulum_steps: int = 20_000  #: IQL gradient steps on Pendulum
    eval_episodes: int = 10
    seed: int = 0
    tasks: tuple[str, ...] = ("cartpole", "pendulum")

    @classmethod
    def smoke(cls) -> SanityConfig:
        return cls(
            cartpole_transitions=3_000, cartpole_steps=300, pendulum_transitions=2_000, pendulum_steps=200,
            eval_episodes=2,
        )


def _evaluate(model: Any, env_id: str, episodes: int, seed: int) -> float:
    env = Monitor(gym.make(env_id))
    env.reset(seed=seed + 10_000)
    mean, _ = evaluate_policy(model, env, n_eval_episodes=episodes, deterministic=True)
    return float(mean)


def run_sanity(cfg: SanityConfig, out: str | Path | None = None) -> dict[str, float]:
    """Collect, train and evaluate each task; returns ``{task}_behaviour_return`` / ``_learned_return``."""
    results: dict[str, float] = {}
    if "cartpole" in cfg.tasks:
        t0 = time.perf_counter()
        data, behaviour = collect("CartPole-v1", cartpole_controller(cfg.cartpole_epsilon), cfg.cartpole_transitions, cfg.seed)
        model = CQLQRDQN(
            "MlpPolicy", gym.make("CartPole-v1"), dataset=data, learning_rate=1e-3, batch_size=256,
            target_update_interval=500, policy_kwargs=dict(n_quantiles=50, net_arch=[256, 256]), seed=cfg.seed,
        )
        model.learn(cfg.cartpole_steps)
        results["cartpole_behaviour_return"] = behaviour
        results["cartpole_learned_return"] = _evaluate(model, "CartPole-v1", cfg.eval_episodes, cfg.seed)
        results["cartpole_seconds"] = time.perf_counter() - t0
    if "pendulum" in cfg.tasks:
        t0 = time.perf_counter()
        data, behaviour = collect("Pendulum-v1", pendulum_controller(cfg.pendulum_noise), cfg.pendulum_transitions, cfg.seed)
        model = IQL("MlpPolicy", gym.make("Pendulum-v1"), dataset=data, seed=cfg.seed)
        model.learn(cfg.pendulum_steps)
        results["pendulum_behaviour_return"] = behaviour
        results["pendulum_learned_return"] = _evaluate(model, "Pendulum-v1", cfg.eval_episodes, cfg.seed)
        results["pendulum_seconds"] = time.perf_counter() - t0
    if out is not None:
        path = Path(out)
        path.mkdir(parents=True, exist_ok=True)
        write_json(path / "config.json", dataclasses.asdict(cfg))
        write_json(path / "metrics.json", results)
    return results


__all__ = [
    "Policy", "SanityConfig", "cartpole_controller", "collect", "pendulum_controller", "run_sanity"
]
