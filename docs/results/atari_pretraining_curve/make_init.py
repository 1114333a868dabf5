"""A step-0 ICVF checkpoint with a scout checkpoint's settings and the given ones changed (the same seed, hence
the same initialisation of every part both networks have), on PASSIVE's frames (another game's too), for
``curve.py`` to train and measure from step 0: the default goal mixture instead of the Atari rule
(``goal_mode=default``), phi, psi and T with LayerNorm (``layer_norm=true``), or no change (the scout's settings
from step 0 on another game).

Usage: ``python make_init.py SCOUT.pt PASSIVE.npz OUT.pt [KEY=VALUE ...]`` (values read as YAML)
"""

from __future__ import annotations

import sys

import yaml

from sb3_icvf.checkpoint import load_checkpoint
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.icvf import ICVF, ICVFConfig


def overrides(items: list[str]) -> dict[str, object]:
    """``KEY=VALUE`` items as a dict (values as YAML); a key ICVFConfig does not have is an error naming it."""
    known = set(ICVFConfig.__dataclass_fields__)
    out: dict[str, object] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"expected KEY=VALUE, got {item!r}")
        if key not in known:
            raise SystemExit(f"unknown ICVF setting {key!r}; valid settings: {sorted(known)}")
        out[key] = yaml.safe_load(text)
    return out


def main(argv: list[str]) -> int:
    if len(argv) < 3:
        raise SystemExit(__doc__.strip().splitlines()[-1])
    scout, passive, out, *items = argv
    config = dict(load_checkpoint(scout)["config"], **overrides(items))
    model = ICVF(PassiveDataset.from_npz(passive), config, device="cpu")
    model.save(out)
    print(model.config)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
