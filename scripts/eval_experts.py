"""Evaluate the scripted SweepToTop experts on TestLayout (State observations), one row per embodiment.

Usage: `python -m scripts.eval_experts --episodes 100 --json scores.json` runs seeds 0..episodes-1 and
writes `{embodiment}_eval_score` (lower-case names) with the mean final `info["eval_score"]`, and
`{embodiment}_reactive_eval_score` for the memoryless `ReactiveExpert` (Gripper, Shortstick).
`--seed-offset K` runs seeds K..K+episodes-1 instead.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import envs.sweep  # noqa: F401  (registers the ids)
from envs.sweep.experts import REACTIVE, ReactiveExpert, SweepExpert
from envs.sweep.ids import EMBODIMENT_NAMES, env_id
from sb3_icvf.data.io import write_json


def evaluate(embodiment: str, episodes: int, reactive: bool = False, offset: int = 0) -> float:
    """Mean final eval score of `embodiment`'s expert over TestLayout seeds offset..offset+episodes-1."""
    env = gym.make(env_id(embodiment, "State", "Allo", "TestLayout"))
    expert = ReactiveExpert(env) if reactive else SweepExpert(env)
    scores = []
    for seed in range(offset, offset + episodes):
        obs, info = env.reset(seed=seed)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(expert(obs))
            done = terminated or truncated
        scores.append(float(info["eval_score"]))
    env.close()
    return float(np.mean(scores))


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Run every embodiment's expert, print a table and optionally write the scores as JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--json", type=Path, default=None, help="where to write the scores")
    parser.add_argument("--seed-offset", type=int, default=0, help="first TestLayout seed")
    args = parser.parse_args(argv)
    results: dict[str, float] = {}
    print(f"{'embodiment':<12} {'eval_score':>10}  (TestLayout, {args.episodes} episodes)")
    for name in EMBODIMENT_NAMES:
        score = evaluate(name, args.episodes, offset=args.seed_offset)
        results[f"{name.lower()}_eval_score"] = score
        print(f"{name:<12} {score:>10.3f}")
        if name in REACTIVE:
            score = evaluate(name, args.episodes, reactive=True, offset=args.seed_offset)
            results[f"{name.lower()}_reactive_eval_score"] = score
            print(f"{name + ' (reactive)':<12} {score:>10.3f}")
    if args.json is not None:
        write_json(args.json, results)
    return results


if __name__ == "__main__":
    main()
