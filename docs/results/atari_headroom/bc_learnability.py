"""BC learnability diagnostic (a cleaned copy of the script that ran: the same logic and settings, its inputs now
arguments): held-out accuracy of CQLQRDQN(td_weight 0) on the last 10% of the Pong labelled transitions, trained
on the first 90%.

Usage: ``python bc_learnability.py LABELLED.npz VARIANT STEPS OUT.json`` (LABELLED.npz: the Atari experiment's
``<cache_dir>/data/pong-labelled-*.npz``; ``bc_learnability.json`` here collects the runs). VARIANT: ``nature`` (the ICVF's network randomly
initialised, as the Atari arms without pre-training use it), ``release`` (its nature_release encoder) or ``sb3``
(SB3's own QR-DQN CnnPolicy); ``_std``: phi standardised; ``_frozen``: phi frozen; ``_mlp``: a 256-unit hidden
layer; ``_lr3``: learning rate 1e-3 (else 1e-4). Prints (steps, accuracy, distinct actions predicted, seconds).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch as th

from sb3_icvf.algos import CQLQRDQN
from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.experiments.atari import AtariConfig, make_eval_env
from sb3_icvf.extractor import feature_statistics, pretrained_policy_kwargs
from sb3_icvf.methods import make_pretrainer


class FirstPart:
    """A generator drawing transition indices from the first ``split`` only (the rest is held out)."""

    def __init__(self, rng: np.random.Generator, split: int) -> None:
        self.rng, self.split = rng, split

    def integers(self, low: int, high: int, size: int | None = None) -> np.ndarray:
        return self.rng.integers(0, self.split, size=size)


def main(labelled: str, variant: str, steps: int, out_json: str) -> None:
    th.set_num_threads(1)
    root = Path(__file__).resolve().parents[3]
    cfg = AtariConfig.from_yaml(root / "zoo_configs" / "experiments" / "atari_headroom.yml")
    env = make_eval_env(cfg, "Pong")
    data = OfflineDataset.from_npz(labelled)
    split = int(0.9 * len(data))
    test = data.get(np.arange(split, len(data))[::20])
    kwargs = {"td_weight": 0.0, "cql_alpha": 1.0, "learning_rate": 1e-3 if "lr3" in variant else 1e-4,
              "batch_size": 32, "seed": 100, "device": "cpu"}
    if variant.startswith("sb3"):
        policy_kwargs: dict = {"n_quantiles": 50}
    else:
        encoder = "nature_release" if "release" in variant else "nature"
        over = {"encoder": encoder, "augmentation": {"pad": 8, "contrast": 0.1, "brightness": 0.1}, "batch_size": 32,
                "learning_rate": 1e-4, "goal_mode": "atari"}
        ckpt = str(Path(tempfile.mkdtemp()) / f"init_{variant}.pt")
        make_pretrainer("icvf", data.passive(), over, preset="image", seed=100, device="cpu").save(ckpt)
        standardize = None
        if "std" in variant:
            frames = np.sort(np.random.default_rng(100).choice(split, 2000, replace=False))
            standardize = feature_statistics(ckpt, data.get(frames)["observations"], env.observation_space)
        policy_kwargs = pretrained_policy_kwargs(ckpt, freeze="frozen" in variant, n_quantiles=50,
                                                 standardize=standardize, net_arch=[256] if "mlp" in variant else [])
    model = CQLQRDQN("CnnPolicy", env, dataset=data, policy_kwargs=policy_kwargs, **kwargs)
    model.replay_buffer.rng = FirstPart(model.replay_buffer.rng, split)
    t0, out = time.time(), []
    for _ in range(steps // 500):
        model.learn(500, reset_num_timesteps=False)
        pred, _ = model.predict(test["observations"], deterministic=True)
        out.append((model.num_timesteps, float(np.mean(pred == test["actions"])), len(set(pred.tolist())),
                    round(time.time() - t0)))
        print(variant, out[-1], flush=True)
    with open(out_json, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4])
