"""IQL gradient steps/s with one shared Nature CNN on 48 x 48 RGB frames (the headroom scout's ``iql_shared``
learner: batch 256, net_arch 256 x 256, one thread), timed in this process for the sb3_icvf this interpreter imports; run it
alternately from two checkouts for an A/B. Prints one line and appends a JSON row to ``--json``.

Usage: ``python bench_iql_shared.py --label new --json ab.json [--steps 30] [--separate]``; then
``python bench_iql_shared.py --summarise ab.json`` writes ``ab_summary.json``: the paired new/old ratios of the
rows in order (old, new, old, new, ...) and their median.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.logger import Logger

from sb3_icvf.algos import IQL
from sb3_icvf.data.offline import OfflineDataset


class SpacesEnv(gym.Env):
    """Spaces only (the offline learner never steps it)."""

    observation_space = gym.spaces.Box(0, 255, (48, 48, 3), np.uint8)
    action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        return self.observation_space.sample(), 0.0, False, True, {}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--label", default="new")
    parser.add_argument("--json", default="ab.json")
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--separate", action="store_true", help="three CNNs (placement v_only) instead of one")
    parser.add_argument("--summarise", default=None, metavar="AB.json", help="pair the rows of an A/B file")
    args = parser.parse_args(argv)
    if args.summarise:
        rows = json.loads(Path(args.summarise).read_text())
        old = [r["steps_per_s"] for r in rows if r["label"] == "old"]
        new = [r["steps_per_s"] for r in rows if r["label"] == "new"]
        ratios = [b / a for a, b in zip(old, new, strict=True)]
        out = Path(args.summarise).with_name(Path(args.summarise).stem + "_summary.json")
        out.write_text(json.dumps({"old": old, "new": new, "ratios": ratios, "median_ratio": float(np.median(ratios))},
                                  indent=1))
        print(f"new/old steps/s, paired: {[round(r, 2) for r in ratios]}, median {np.median(ratios):.2f}")
        return 0
    th.set_num_threads(1)
    rng = np.random.default_rng(0)
    n = 4000
    ends = np.zeros(n, dtype=bool)
    ends[499::500] = True
    data = OfflineDataset.from_arrays(rng.integers(0, 256, (n, 48, 48, 3), dtype=np.uint8),
                                      rng.uniform(-1, 1, (n, 3)).astype(np.float32), rng.random(n).astype(np.float32),
                                      np.zeros(n, bool), episode_ends=ends, action_space=SpacesEnv.action_space)
    model = IQL("CnnPolicy", SpacesEnv(), dataset=data, seed=0, device="cpu", batch_size=256,
                policy_kwargs={"net_arch": {"pi": [256, 256], "qf": [256, 256], "vf": [256, 256]},
                               "share_features_extractor": not args.separate})
    model.set_logger(Logger(None, []))
    model.learn(3)  # warm-up
    t0 = time.perf_counter()
    model.learn(args.steps, reset_num_timesteps=False)
    rate = args.steps / (time.perf_counter() - t0)
    row = {"label": args.label, "shared": not args.separate, "steps": args.steps, "steps_per_s": rate}
    print(json.dumps(row))
    path = Path(args.json)
    rows = json.loads(path.read_text()) if path.is_file() else []
    path.write_text(json.dumps([*rows, row], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
