"""The action probe's floor: the held-out accuracy of always predicting the training part's most common action
(the probe's split: the last ``--test-fraction`` of the probe episodes' transitions held out), per game.

Usage: ``python majority.py GAME=PROBE.npz [GAME=PROBE.npz ...] --out majority.json``
"""

from __future__ import annotations

import argparse

import numpy as np

from sb3_icvf.data.io import write_json
from sb3_icvf.data.offline import OfflineDataset


def majority_accuracy(actions: np.ndarray, test_fraction: float) -> tuple[float, list[float]]:
    """Held-out accuracy of the training part's most common action, and the held-out action shares."""
    a = np.asarray(actions).astype(np.int64).ravel()
    if len(a) < 2:
        raise ValueError(f"need at least 2 actions, got {len(a)}")
    test = np.zeros(len(a), dtype=bool)
    test[int(round((1.0 - test_fraction) * len(a))):] = True
    if test.all() or not test.any():
        raise ValueError(f"test_fraction {test_fraction} leaves no training or no held-out part")
    shares = np.bincount(a[test], minlength=int(a.max()) + 1) / test.sum()
    return float(shares[np.bincount(a[~test]).argmax()]), [float(s) for s in shares]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("probes", nargs="+", help="GAME=PROBE.npz")
    parser.add_argument("--out", required=True)
    parser.add_argument("--test-fraction", type=float, default=0.3)
    args = parser.parse_args(argv)
    out = {}
    for item in args.probes:
        game, sep, path = item.partition("=")
        if not sep:
            parser.error(f"expected GAME=PROBE.npz, got {item!r}")
        acc, shares = majority_accuracy(OfflineDataset.from_npz(path).actions, args.test_fraction)
        out[game] = {"majority_accuracy": acc, "test_action_shares": shares}
        print(game, out[game])
    write_json(args.out, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
