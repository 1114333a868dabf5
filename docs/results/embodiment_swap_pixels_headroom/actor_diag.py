"""What a trained pixel unit's actor and critic learned, on frames of the Gripper's expert: per action
dimension the correlation and mean absolute gap between the actor's deterministic action and the expert's
(against the gap of always acting 0), and the critic's mean Q of the expert's actions, of the actor's and
of uniform random ones (CQLSAC units: which link of critic -> actor fails).

Usage: ``python actor_diag.py MODEL.zip EXPERT.npz OUT.json [--frames 1500]`` (a CQLSAC unit's saved model,
e.g. a finished or partial unit under the run's cache; EXPERT one of its Gripper expert datasets).
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch as th

from sb3_icvf.algos import CQLSAC
from sb3_icvf.data.offline import OfflineDataset


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("expert")
    parser.add_argument("out")
    parser.add_argument("--frames", type=int, default=1500)
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    model = CQLSAC.load(args.model, device="cpu")
    data = OfflineDataset.from_npz(args.expert)
    idx = np.random.default_rng(0).choice(len(data), min(args.frames, len(data)), replace=False)
    batch = data.get(idx)
    obs, act = batch["observations"], batch["actions"].astype(np.float64)
    pred = model.predict(obs, deterministic=True)[0].astype(np.float64)
    dims = {}
    for j in range(act.shape[1]):
        constant = act[:, j].std() == 0 or pred[:, j].std() == 0
        dims[str(j)] = {"expert_std": float(act[:, j].std()), "actor_std": float(pred[:, j].std()),
                        "corr": None if constant else float(np.corrcoef(pred[:, j], act[:, j])[0, 1]),
                        "mean_abs_gap": float(np.abs(pred[:, j] - act[:, j]).mean()),
                        "mean_abs_gap_of_zero": float(np.abs(act[:, j]).mean())}
    with th.no_grad():
        o = model.policy.obs_to_tensor(obs[:256])[0]
        a = th.as_tensor(act[:256], dtype=th.float32)
        gen = th.Generator().manual_seed(0)
        q = {name: float(th.cat(model.critic(o, x), 1).mean()) for name, x in (
            ("expert", a), ("actor", model.actor(o, deterministic=True)),
            ("random", th.rand(a.shape, generator=gen) * 2 - 1))}
    result = {"model_steps": int(model.num_timesteps), "frames": len(idx), "action_dims": dims, "mean_q": q}
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
