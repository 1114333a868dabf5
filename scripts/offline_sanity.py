"""Offline learners on real tasks: scripted noisy behaviour data -> CQLQRDQN (CartPole), IQL and CQLSAC (Pendulum).

    python scripts/offline_sanity.py --json results/offline_sanity.json
    python scripts/offline_sanity.py --tasks pendulum_cqlsac --json results/offline_sanity_cqlsac.json
    python scripts/offline_sanity.py --smoke

Writes ``{task}_behaviour_return`` and ``{task}_learned_return`` for each task. ``pendulum_cqlsac`` trains
CQLSAC on the same Pendulum behaviour data as IQL's task (same controller, noise, size and seed).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import torch as th
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_icvf.algos import CQLSAC
from sb3_icvf.data.io import write_json
from sb3_icvf.experiments.offline_sanity import SanityConfig, collect, pendulum_controller, run_sanity

TASKS = ("cartpole", "pendulum", "pendulum_cqlsac")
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


def _evaluate(model: CQLSAC, episodes: int, seed: int) -> float:
    """Mean deterministic return over ``episodes`` Pendulum episodes (reset seeds as the other tasks)."""
    env = Monitor(gym.make("Pendulum-v1"))
    env.reset(seed=seed + 10_000)
    mean, _ = evaluate_policy(model, env, n_eval_episodes=episodes, deterministic=True)
    return float(mean)


def run_cqlsac_sanity(cfg: CQLSACSanity) -> dict[str, float]:
    """Collect Pendulum data, train CQLSAC offline, evaluate every ``eval_every`` steps; returns the returns."""
    th.set_num_threads(1)
    t0 = time.perf_counter()
    data, behaviour = collect("Pendulum-v1", pendulum_controller(cfg.noise), cfg.transitions, cfg.seed)
    model = CQLSAC(
        "MlpPolicy", gym.make("Pendulum-v1"), dataset=data, batch_size=cfg.batch_size, cql_alpha=cfg.cql_alpha,
        cql_n_actions=cfg.cql_n_actions, actor_learning_rate=cfg.actor_learning_rate, policy_kwargs=dict(net_arch=list(cfg.net_arch)), seed=cfg.seed,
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


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--smoke", action="store_true", help="tiny sizes, for tests")
    parser.add_argument("--json", default=None, help="write the results here")
    parser.add_argument("--out", default=None, help="results folder (config and metrics)")
    parser.add_argument("--tasks", nargs="+", default=None, choices=list(TASKS))
    parser.add_argument("--cartpole-steps", type=int, default=None)
    parser.add_argument("--pendulum-steps", type=int, default=None)
    parser.add_argument("--cqlsac-steps", type=int, default=None)
    args = parser.parse_args(argv)
    cfg = SanityConfig.smoke() if args.smoke else SanityConfig()
    cql_cfg = CQLSACSanity.smoke() if args.smoke else CQLSACSanity()
    tasks = tuple(args.tasks) if args.tasks else TASKS
    cfg.tasks = tuple(t for t in tasks if t != CQLSAC_TASK)
    if args.cartpole_steps:
        cfg.cartpole_steps = args.cartpole_steps
    if args.pendulum_steps:
        cfg.pendulum_steps = args.pendulum_steps
    if args.cqlsac_steps:
        cql_cfg.steps = args.cqlsac_steps
    res = run_sanity(cfg, None) if cfg.tasks else {}
    if CQLSAC_TASK in tasks:
        res.update(run_cqlsac_sanity(cql_cfg))
    if args.out is not None:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        config = {**dataclasses.asdict(cfg), "tasks": list(tasks)}
        if CQLSAC_TASK in tasks:
            config[CQLSAC_TASK] = dataclasses.asdict(cql_cfg)
        write_json(out / "config.json", config)
        write_json(out / "metrics.json", res)
    print(f"{'task':<16}{'behaviour':>12}{'learned':>12}")
    for task in tasks:
        print(f"{task:<16}{res[f'{task}_behaviour_return']:>12.1f}{res[f'{task}_learned_return']:>12.1f}")
    if args.json:
        write_json(args.json, res)
    print(json.dumps(res))
    return res


if __name__ == "__main__":
    main()
