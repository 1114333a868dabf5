"""Gridworld proof that the ICVF learns: learned vs exact values and linear probes of phi(s); see
`sb3_icvf.experiments.gridworld`. The same command as `sb3-icvf experiment run gridworld`:

    python scripts/gridworld_icvf.py --out results/gridworld          # full run (< 5 min, 2 cores)
    python scripts/gridworld_icvf.py --out results/gridworld_smoke --set steps=1500 --set n_transitions=20000 \
        --set workers=1                                                # seconds

The metrics are in OUT/summary.json (and OUT/metrics.json).
"""

import sys

from sb3_icvf.cli import experiment_script


def main(argv: list[str] | None = None) -> int:
    return experiment_script("gridworld", argv)


if __name__ == "__main__":
    sys.exit(main())
