"""Single-process steps/s of the SweepToTop envs, against a bare physics loop.

    python scripts/bench_sweep.py                 # all embodiments, State and Pixels-64
    python scripts/bench_sweep.py --steps 500     # quicker
    python scripts/bench_sweep.py --json results/bench_sweep.json

"bare" steps only the physics, written the plain pymunk way: it applies the action to the control body
and runs the 10 substeps (no finger motors, observation, reward or bookkeeping): the ceiling the env's
overhead is measured against.
Random actions, uniform in the action box, drawn before timing; episodes reset at their time limit.
Each figure is the best of `--repeats` runs, the three kinds interleaved.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from envs.sweep.env import SweepToTopEnv
from envs.sweep.ids import EMBODIMENT_NAMES
from envs.sweep.world import DT, SUBSTEPS
from sb3_icvf.data.io import write_json


def _actions(env: SweepToTopEnv, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, size=(n, env.action_space.shape[0])).astype(np.float32)


def bench_env(env: SweepToTopEnv, steps: int) -> float:
    """Env steps/s with random actions (resets included, as an agent would see them)."""
    actions = _actions(env, steps)
    env.reset(seed=0)
    limit = env.max_episode_steps
    t0 = time.perf_counter()
    for i, a in enumerate(actions):
        env.step(a)
        if limit is not None and (i + 1) % limit == 0:
            env.reset()
    return steps / (time.perf_counter() - t0)


def bench_bare(env: SweepToTopEnv, steps: int) -> float:
    """Steps/s of the bare physics: control body update + 10 substeps, nothing else."""
    actions = _actions(env, steps)
    env.reset(seed=0)
    robot, space = env.world.robot, env.world.space
    body, control = robot.body, robot.control_body
    t0 = time.perf_counter()
    for a in actions:
        speed, turn = min(max(float(a[0]), -0.8), 0.8), min(max(float(a[1]), -1.5), 1.5)
        for _ in range(SUBSTEPS):
            control.angle = body.angle + turn
            c, s = body.rotation_vector
            control.velocity = (-s * speed, c * speed)
            space.step(DT)
    return steps / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=1000, help="env steps per measurement")
    parser.add_argument("--repeats", type=int, default=5, help="best of this many runs")
    parser.add_argument("--json", default=None, help="also write the results to this JSON file")
    args = parser.parse_args(argv)
    results: dict[str, dict[str, float]] = {}
    for emb in EMBODIMENT_NAMES:
        runs: dict[str, list[float]] = {"bare": [], "state": [], "pixels64": []}
        for _ in range(args.repeats):  # interleaved, so that a busy spell on the machine hits all three
            runs["bare"].append(bench_bare(SweepToTopEnv(emb), args.steps))
            runs["state"].append(bench_env(SweepToTopEnv(emb, "State"), args.steps))
            runs["pixels64"].append(bench_env(SweepToTopEnv(emb, "Pixels"), args.steps))
        row = {k: max(v) for k, v in runs.items()}
        row["state_over_bare"] = row["state"] / row["bare"]
        row["pixels_over_state"] = row["pixels64"] / row["state"]
        results[emb] = row
        print(
            f"{emb:12s} " + "  ".join(f"{k} {v:8.2f}" if v < 10 else f"{k} {v:8.0f}" for k, v in row.items())
        )
    if args.json:
        write_json(args.json, results)
    return results


if __name__ == "__main__":
    main()
