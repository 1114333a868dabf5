"""Embodiment swap: pre-train on other bodies' passive frames, learn the Gripper offline; see
`sb3_icvf.experiments.embodiment_swap`. The same command as
`sb3-icvf experiment run embodiment_swap --config embodiment_swap_state [--out DIR] [--report-only]
[--set downstream.alpha=1 --set seeds=[100,101] --set name=my_variant]` (dotted keys, YAML values)."""

import sys

from sb3_icvf.cli import experiment_script


def main(argv: list[str] | None = None) -> int:
    return experiment_script("embodiment_swap", argv)


if __name__ == "__main__":
    sys.exit(main())
