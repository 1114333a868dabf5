"""What did each finished unit of an embodiment-swap run learn? Per (arm, seed), IQL: how its V tracks the
Gripper data's held-out returns, and the advantage weights its actor trained with (share clipped, effective
sample size); CQLSAC: the encoder's fit, the critic's ranking of the expert's actions and the actor's use of
them; see `embodiment_swap.trained_unit_probe`. The same command as
`sb3-icvf probe trained_unit --config zoo_configs/experiments/embodiment_swap_pixels_cpu.yml
[--arms none icvf_cross] [--seeds 0 1] [--rows 4096] [--against none] [--json PATH] [--set KEY=VALUE]`."""

import sys

from sb3_icvf.cli import main as cli
from sb3_icvf.experiments.probes import run_probe


def main(argv: list[str] | None = None) -> dict:
    """The probe's values, by name (from Python: ``main([...])``)."""
    return run_probe("trained_unit", argv)


if __name__ == "__main__":
    sys.exit(cli(["probe", "trained_unit", *sys.argv[1:]]))
