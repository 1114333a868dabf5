"""What does a pixel unit do in its own rollouts? A montage of its frames: one row per evaluation episode (the
evaluation seeds, in order), every ``--every`` steps, upscaled; the printed log gives, per shown step, the unit's
speed and turn and the expert's label there, and each episode's score.

Usage: ``python rollout_montage.py --config CONFIG [--set KEY=VALUE ...] --unit MODEL.zip [--episodes 3]
[--every 10] --png OUT.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import torch as th

from sb3_icvf.collect.sweep import make_policy
from sb3_icvf.experiments import embodiment_swap as es
from sb3_icvf.experiments.framework.config import load_config
from sb3_icvf.experiments.probes import config_path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--unit", required=True)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--every", type=int, default=10)
    parser.add_argument("--png", required=True)
    args = parser.parse_args(argv)
    if args.episodes <= 0 or args.every <= 0:
        parser.error("--episodes and --every must be positive")
    if not Path(args.unit).is_file():
        parser.error(f"no model at {args.unit}")
    th.set_num_threads(1)
    from sb3_icvf.algos import IQL

    cfg = load_config(es.SwapConfig, config_path(args.config, parser), args.overrides)
    if cfg.data.obs != "Pixels":
        parser.error("a montage shows frames: the config's data.obs must be Pixels")
    env = es.make_env(cfg.data)
    model = IQL.load(args.unit, env=env, device="cpu")
    rows = []
    for ep in range(args.episodes):
        obs, _ = env.reset(seed=cfg.downstream.eval_seed + ep)
        expert = make_policy(cfg.data.experts.get(es.TARGET, "expert"), env, seed=ep)
        frames, log, t, done, info = [], [], 0, False, {}
        while not done:
            label = expert(obs)
            action = model.predict(obs[None], deterministic=True)[0][0]
            if t % args.every == 0:
                frames.append(obs.copy())
                log.append(f"t={t} unit {action[0]:+.2f} {action[1]:+.2f} expert {label[0]:+.2f} {label[1]:+.2f}")
            obs, _, term, trunc, info = env.step(action)
            done, t = term or trunc, t + 1
        print(f"episode {ep}: score {info['eval_score']:.3f}; " + "; ".join(log))
        rows.append(np.concatenate(frames, 1))
    env.close()
    width = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
    image = np.concatenate(rows, 0)[..., ::-1]  # RGB -> BGR for opencv
    Path(args.png).parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(args.png, cv2.resize(image, None, fx=3, fy=3, interpolation=cv2.INTER_NEAREST))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
