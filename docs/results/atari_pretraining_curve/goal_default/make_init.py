"""A step-0 ICVF checkpoint with a checkpoint's settings but the default goal mixture instead of the Atari rule
(the same seed, hence the same initialisation), for ``curve.py`` to train and measure from step 0.

Usage: ``python make_init.py SCOUT.pt PASSIVE.npz OUT.pt``
"""

from __future__ import annotations

import sys

from sb3_icvf.checkpoint import load_checkpoint
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.icvf import ICVF


def main(argv: list[str]) -> int:
    scout, passive, out = argv
    config = dict(load_checkpoint(scout)["config"], goal_mode="default")
    model = ICVF(PassiveDataset.from_npz(passive), config, device="cpu")
    model.save(out)
    print(model.config)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
