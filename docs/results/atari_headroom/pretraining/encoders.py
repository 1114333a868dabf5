"""The two Atari encoders after 3k ICVF steps, against the random initialisation: feature spread and the range
of V(s, z, z) over 500 evenly spaced probe frames, the middle one the intention (``scripts/representation_spread.py``'s
measures), and the action probe (the Atari experiment's
linear probe), on the held-out probe episodes of the controller at epsilon 0.

Usage: ``python encoders.py PROBE.npz OUT.json NAME=CHECKPOINT [NAME=CHECKPOINT ...]``.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.experiments.atari import linear_probe_accuracy, probe_split
from sb3_icvf.icvf import ICVF
from sb3_icvf.methods import load_pretrainer
from sb3_icvf.probes import feature_spread


def main(probe: str, out: str, named: list[str]) -> None:
    data = OfflineDataset.from_npz(probe)
    obs, actions, test = probe_split(data, 0.3)
    n_actions = int(data.action_space.n)
    rows: dict[str, dict[str, float]] = {
        "majority_class": {"action_probe": float(np.mean(actions[test] == np.bincount(actions[~test]).argmax()))}}
    idx = np.linspace(0, len(obs) - 1, 500).round().astype(np.int64)
    for item in named:
        name, path = item.split("=", 1)
        model = load_pretrainer(path, device="cpu")
        x = model.representation(obs)
        row = {"steps": int(model.num_timesteps), "action_probe": linear_probe_accuracy(x, actions, test, n_actions),
               "feature_spread": feature_spread(x[idx])}
        if isinstance(model, ICVF):  # V(s, z, z) along the frames, the middle one the intention
            frames = obs[idx]
            z = np.repeat(frames[len(frames) // 2][None], len(frames), axis=0)
            v = model.value(frames, z, z)
            row["vzz_range"] = float(np.max(v) - np.min(v))
        rows[name] = row
        print(name, row, flush=True)
    with open(out, "w") as f:
        json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3:])
