"""Gradient steps/s of the offline learners beside their SB3 peers, on the same sizes and data.

    python scripts/bench_offline.py --json results/bench_offline.json
    python scripts/bench_offline.py --smoke

IQL (29-d observations, 8-d actions, [256, 256], batch 256) against SB3's SAC ``train()``;
CQLQRDQN ((4, 84, 84) uint8, Nature CNN, 200 quantiles, 6 actions, batch 32) against
sb3-contrib's QRDQN ``train()``. Both peers sample from an SB3 ReplayBuffer filled from the
same OfflineDataset; the ratios are measured in one run, interleaved.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import gymnasium as gym
import numpy as np
from sb3_contrib import QRDQN
from stable_baselines3 import SAC
from stable_baselines3.common.logger import Logger

from sb3_icvf.algos import CQLQRDQN, IQL
from sb3_icvf.data.io import write_json
from sb3_icvf.data.offline import OfflineDataset


class SpacesEnv(gym.Env):
    """An environment that only carries spaces (the offline learners never step it)."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        return self.observation_space.sample(), 0.0, False, True, {}


def _dataset(obs: np.ndarray, actions: np.ndarray, space: gym.Space, episode: int) -> OfflineDataset:
    n = len(obs)
    ends = np.zeros(n, dtype=bool)
    ends[episode - 1 :: episode] = True
    ends[-1] = True
    rewards = np.random.default_rng(1).standard_normal(n).astype(np.float32)
    return OfflineDataset.from_arrays(obs, actions, rewards, np.zeros(n, bool), episode_ends=ends, action_space=space)


def compare(train_a: Any, train_b: Any, steps: int, repeats: int = 5) -> tuple[float, float]:
    """Best-of-``repeats`` steps/s of two ``train(steps)`` callables, timed in alternation.

    Alternating the blocks exposes both learners to the same machine load, so their ratio is
    steadier than either rate on a shared machine.
    """
    train_a(2)
    train_b(2)
    best = [0.0, 0.0]
    for _ in range(repeats):
        for i, train in enumerate((train_a, train_b)):
            t = time.perf_counter()
            train(steps)
            best[i] = max(best[i], steps / (time.perf_counter() - t))
    return best[0], best[1]


def bench_iql(steps: int, n: int = 20_000) -> tuple[float, float]:
    rng = np.random.default_rng(0)
    obs_space = gym.spaces.Box(-np.inf, np.inf, (29,), np.float32)
    act_space = gym.spaces.Box(-1.0, 1.0, (8,), np.float32)
    data = _dataset(rng.standard_normal((n, 29)).astype(np.float32),
                    rng.uniform(-1, 1, (n, 8)).astype(np.float32), act_space, 1000)
    env = SpacesEnv(obs_space, act_space)
    iql = IQL("MlpPolicy", env, dataset=data, batch_size=256, policy_kwargs=dict(net_arch=[256, 256]), seed=0)
    sac = SAC("MlpPolicy", env, batch_size=256, learning_starts=0, policy_kwargs=dict(net_arch=[256, 256]), seed=0,
              buffer_size=len(data))
    sac.replay_buffer = data.to_replay_buffer(device=sac.device)
    for model in (iql, sac):
        model.set_logger(Logger(None, []))
    return compare(lambda k: iql.train(k, 256), lambda k: sac.train(k, 256), steps)


def bench_cql(steps: int, n: int = 2_000) -> tuple[float, float]:
    rng = np.random.default_rng(0)
    obs_space = gym.spaces.Box(0, 255, (4, 84, 84), np.uint8)
    act_space = gym.spaces.Discrete(6)
    data = _dataset(rng.integers(0, 256, (n, 4, 84, 84), dtype=np.uint8), rng.integers(0, 6, n), act_space, 200)
    env = SpacesEnv(obs_space, act_space)
    kwargs = dict(batch_size=32, policy_kwargs=dict(n_quantiles=200), seed=0)
    cql = CQLQRDQN("CnnPolicy", env, dataset=data, **kwargs)
    qr = QRDQN("CnnPolicy", env, learning_starts=0, buffer_size=len(data), **kwargs)
    qr.replay_buffer = data.to_replay_buffer(device=qr.device)
    for model in (cql, qr):
        model.set_logger(Logger(None, []))
    return compare(lambda k: cql.train(k, 32), lambda k: qr.train(k, 32), steps)


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", default=None)
    parser.add_argument("--smoke", action="store_true")
    parser.add_argument("--iql-steps", type=int, default=100)
    parser.add_argument("--cql-steps", type=int, default=20)
    args = parser.parse_args(argv)
    iql_steps, cql_steps = (4, 2) if args.smoke else (args.iql_steps, args.cql_steps)
    iql, sac = bench_iql(iql_steps, 2_000 if args.smoke else 20_000)
    cql, qrdqn = bench_cql(cql_steps, 300 if args.smoke else 2_000)
    res = {
        "iql_steps_per_s": iql,
        "sac_steps_per_s": sac,
        "iql_ratio_vs_sb3_sac": iql / sac,
        "cql_qrdqn_steps_per_s": cql,
        "qrdqn_steps_per_s": qrdqn,
        "cql_qrdqn_ratio_vs_sb3_qrdqn": cql / qrdqn,
    }
    print(f"{'learner':<12}{'steps/s':>10}{'peer':>10}{'peer steps/s':>14}{'ratio':>8}")
    print(f"{'IQL':<12}{iql:>10.1f}{'SAC':>10}{sac:>14.1f}{iql / sac:>8.2f}")
    print(f"{'CQLQRDQN':<12}{cql:>10.1f}{'QRDQN':>10}{qrdqn:>14.1f}{cql / qrdqn:>8.2f}")
    if args.json:
        write_json(args.json, res)
    return res


if __name__ == "__main__":
    main()
