"""Scripted SweepToTop experts: they solve TestLayout episodes; noisy and random policies act validly."""

from __future__ import annotations

import json

import numpy as np
import pytest

from envs.sweep.env import SweepToTopEnv
from envs.sweep.experts import NoisyExpert, RandomPolicy, SweepExpert, expert_policy
from envs.sweep.ids import EMBODIMENT_NAMES
from scripts import eval_experts


def _run(env: SweepToTopEnv, policy, seed: int) -> float:
    obs, info = env.reset(seed=seed)
    done = False
    while not done:
        action = policy(obs)
        assert env.action_space.contains(action)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return float(info["eval_score"])


@pytest.mark.parametrize("embodiment", EMBODIMENT_NAMES)
def test_expert_scores(embodiment: str) -> None:
    env = SweepToTopEnv(embodiment=embodiment, variant="TestLayout")
    expert = expert_policy(env)
    scores = [_run(env, expert, seed) for seed in range(10)]
    assert np.mean(scores) >= 0.9  # the 100-episode means are 0.98-1.0


@pytest.mark.parametrize("embodiment", ["Mediumstick", "Gripper"])
def test_expert_replans_each_episode(embodiment: str) -> None:
    env = SweepToTopEnv(embodiment=embodiment, variant="TestLayout")
    expert = SweepExpert(env)
    first = _run(env, expert, 1)
    assert _run(env, expert, 1) == first  # deterministic, and the plan is rebuilt on reset


@pytest.mark.parametrize("embodiment", ["Gripper", "Shortstick"])
def test_noisy_and_random_actions_valid(embodiment: str) -> None:
    env = SweepToTopEnv(embodiment=embodiment, variant="TestLayout", max_episode_steps=30)
    for policy in (NoisyExpert(env, noise_std=0.5, pause_prob=0.3, seed=0), RandomPolicy(env, seed=0)):
        score = _run(env, policy, 0)
        assert 0.0 <= score <= 1.0
    paused = NoisyExpert(env, noise_std=0.0, pause_prob=1.0, seed=0)
    env.reset(seed=0)
    action = paused.act()
    assert np.allclose(action[:2], 0.0)


def test_eval_script_smoke(tmp_path) -> None:
    out = tmp_path / "scores.json"
    eval_experts.main(["--episodes", "2", "--json", str(out)])
    scores = json.loads(out.read_text())
    reactive = {"gripper_reactive_eval_score", "shortstick_reactive_eval_score"}
    assert set(scores) == {f"{name.lower()}_eval_score" for name in EMBODIMENT_NAMES} | reactive
    assert all(0.0 <= v <= 1.0 for v in scores.values())
