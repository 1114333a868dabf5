"""The memoryless SweepToTop expert: its action is a function of the current state alone, and it sweeps."""

from __future__ import annotations

import numpy as np
import pytest

from envs.sweep.env import SweepToTopEnv
from envs.sweep.experts import TURN_CAP, NoisyExpert, ReactiveExpert, SweepExpert


def test_action_depends_only_on_the_state() -> None:
    env = SweepToTopEnv(embodiment="Gripper", variant="TestLayout")
    obs, _ = env.reset(seed=3)
    expert = ReactiveExpert(env)
    for t in range(60):
        a = expert(obs)
        assert np.array_equal(a, ReactiveExpert(env)(obs)), t  # a fresh instance (no history) agrees
        assert np.array_equal(a, expert(obs)), t  # asking twice changes nothing
        assert abs(a[1]) <= TURN_CAP + 1e-7 and a[2] == -1.0
        obs, *_ = env.step(a)


def test_reactive_expert_sweeps_the_gripper_test_layouts() -> None:
    env = SweepToTopEnv(embodiment="Gripper", variant="TestLayout")
    scores = []
    for seed in range(5000, 5010):
        obs, _ = env.reset(seed=seed)
        expert, done = ReactiveExpert(env), False
        while not done:
            obs, _, term, trunc, info = env.step(expert(obs))
            done = term or trunc
        scores.append(info["eval_score"])
    assert np.mean(scores) >= 0.9


def test_reactive_expert_bodies_and_noisy_wrapper() -> None:
    with pytest.raises(ValueError, match="ReactiveExpert supports"):
        ReactiveExpert(SweepToTopEnv(embodiment="Longstick"))
    env = SweepToTopEnv(embodiment="Gripper")
    env.reset(seed=0)
    assert isinstance(NoisyExpert(env, expert="reactive").expert, ReactiveExpert)
    assert isinstance(NoisyExpert(env).expert, SweepExpert)
    with pytest.raises(ValueError, match="unknown expert 'oracle'"):
        NoisyExpert(env, expert="oracle")
