"""The CQLSAC check on Pendulum-v1: the same behaviour data as IQL's task (same controller, noise, size and
seed), CQLSAC trained offline and evaluated every ``eval_every`` steps."""

from __future__ import annotations

import time
from dataclasses import dataclass

import gymnasium as gym
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_icvf.experiments.offline_sanity.tasks import collect, pendulum_controller

CQLSAC_TASK = "pendulum_cqlsac"


@dataclass
class CQLSACSanity:
    """Sizes of the CQLSAC check on Pendulum-v1 (data as IQL's task); ``smoke()`` is the test-suite version.

    The critics are [128, 128] (not IQL's [256, 256]): the CQL term evaluates 3 x ``cql_n_actions`` extra
    actions per state, which at [256, 256] runs about 3 gradient steps/s on one busy CPU core.
    """

    transitions: int = 50_000
    noise: float = 2.5
    steps: int = 20_000  # CQL's Q is still propagating at 5k-11k steps (the return dips); stable from 13k
    net_arch: tuple[int, ...] = (128, 128)
    batch_size: int = 256
    cql_alpha: float = 5.0
    cql_n_actions: int = 10
    actor_learning_rate: float | None = None
    eval_every: int = 1_000
    eval_episodes: int = 10
    seed: int = 0

    @classmethod
    def smoke(cls) -> CQLSACSanity:
        return cls(transitions=2_000, steps=40, net_arch=(32, 32), batch_size=64, cql_n_actions=4, eval_every=20,
                   eval_episodes=1)


def _evaluate(model: object, episodes: int, seed: int) -> float:
    """Mean deterministic return over ``episodes`` Pendulum episodes (reset seeds as the other tasks)."""
    env = Monitor(gym.make("Pendulum-v1"))
    env.reset(seed=seed + 10_000)
    mean, _ = evaluate_policy(model, env, n_eval_episodes=episodes, deterministic=True)
    return float(mean)


def run_cqlsac_sanity(cfg: CQLSACSanity) -> dict[str, float]:
    """Collect Pendulum data, train CQLSAC offline, evaluate every ``eval_every`` steps; returns the returns."""
    import torch as th

    from sb3_icvf.algos import CQLSAC

    th.set_num_threads(1)
    t0 = time.perf_counter()
    data, behaviour = collect("Pendulum-v1", pendulum_controller(cfg.noise), cfg.transitions, cfg.seed)
    model = CQLSAC(
        "MlpPolicy", gym.make("Pendulum-v1"), dataset=data, batch_size=cfg.batch_size, cql_alpha=cfg.cql_alpha,
        cql_n_actions=cfg.cql_n_actions, actor_learning_rate=cfg.actor_learning_rate,
        policy_kwargs=dict(net_arch=list(cfg.net_arch)), seed=cfg.seed,
    )
    res: dict[str, float] = {f"{CQLSAC_TASK}_behaviour_return": behaviour}
    done = 0
    while done < cfg.steps:
        n = min(cfg.eval_every, cfg.steps - done)
        model.learn(n, reset_num_timesteps=done == 0, log_interval=0)  # keep the last step's train/ values
        done += n
        res[f"{CQLSAC_TASK}_return_at_{done}"] = _evaluate(model, cfg.eval_episodes, cfg.seed)
        logged = model.logger.name_to_value
        print(
            f"{CQLSAC_TASK}: {done} steps, return {res[f'{CQLSAC_TASK}_return_at_{done}']:.1f}, critic loss "
            f"{logged['train/critic_loss']:.3g}, cql gap {logged['train/cql_gap']:.3g}, ent_coef {logged['train/ent_coef']:.3g}",
            flush=True,
        )
    res[f"{CQLSAC_TASK}_learned_return"] = res[f"{CQLSAC_TASK}_return_at_{done}"]
    res[f"{CQLSAC_TASK}_seconds"] = time.perf_counter() - t0
    return res


__all__ = [
    "CQLSACSanity", "CQLSAC_TASK", "run_cqlsac_sanity"
]
