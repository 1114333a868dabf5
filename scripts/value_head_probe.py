"""Can V's head read the value from a frozen phi in IQL's budget? For an embodiment-swap config whose
representations are pre-trained (its cache holds them), fit V-shaped MLP heads to the Gripper data's discounted
returns from each phi at its own scale and standardised; see `embodiment_swap.value_head_probe`. The same
command as `sb3-icvf probe value_head --config zoo_configs/experiments/embodiment_swap_pixels_cpu.yml
[--steps 5000] [--end-to-end] [--json PATH] [--set KEY=VALUE]`."""

import sys

from sb3_icvf.cli import main as cli
from sb3_icvf.experiments.probes import run_probe


def main(argv: list[str] | None = None) -> dict:
    """The probe's values, by name (from Python: ``main([...])``)."""
    return run_probe("value_head", argv)


if __name__ == "__main__":
    sys.exit(cli(["probe", "value_head", *sys.argv[1:]]))
