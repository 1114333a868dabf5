"""Embodiment swap: pre-train on other bodies' passive frames, learn the Gripper offline; see
`sb3_icvf.experiments.embodiment_swap`. Usage:
`python scripts/embodiment_swap.py --config zoo_configs/experiments/embodiment_swap_state.yml [--out DIR]
[--set downstream.alpha=1 --set seeds=[100,101] --set name=my_variant]` (dotted keys, YAML values)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sb3_icvf.experiments.common import run_experiment_script  # noqa: E402
from sb3_icvf.experiments.embodiment_swap import SwapConfig, run_embodiment_swap  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    return run_experiment_script(
        argv, __doc__, SwapConfig, run_embodiment_swap,
        "table.md, metrics.csv, summary.json, learning_curves.png, final_scores.png, vzz_expert_episode.png",
        report_only=True,
    )


if __name__ == "__main__":
    raise SystemExit(main())
