"""The Atari experiment (the paper's Figure 4): ICVF pre-trained on gameplay videos, CQL QR-DQN on 100k
labelled transitions; see `sb3_icvf.experiments.atari`. Usage:
`python scripts/atari_from_videos.py --config zoo_configs/experiments/atari_cpu.yml [--out DIR] [--workers N]
[--json PROBES.json] [--set downstream.alpha=1 --set videos.video_dir=my_videos/]` (dotted keys, YAML values)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sb3_icvf.experiments.atari import AtariConfig, run_atari  # noqa: E402
from sb3_icvf.experiments.common import run_experiment_script  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    return run_experiment_script(argv, __doc__, AtariConfig, run_atari,
                                 "table.md, metrics.csv, summary.json, probes.json, learning_curves.png, "
                                 "vzz_probe_episode.png", report_only=True, json_key="probes")


if __name__ == "__main__":
    raise SystemExit(main())
