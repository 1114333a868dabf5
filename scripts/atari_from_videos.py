"""The Atari experiment (the paper's Figure 4): ICVF pre-trained on gameplay videos, CQL QR-DQN on 100k
labelled transitions; see `sb3_icvf.experiments.atari`. The same command as
`sb3-icvf experiment run atari --config atari_cpu [--out DIR] [--workers N] [--json PROBES.json]
[--set downstream.alpha=1 --set videos.video_dir=my_videos/]` (dotted keys, YAML values)."""

import sys

from sb3_icvf.cli import experiment_script


def main(argv: list[str] | None = None) -> int:
    return experiment_script("atari", argv)


if __name__ == "__main__":
    sys.exit(main())
