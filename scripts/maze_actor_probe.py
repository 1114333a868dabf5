"""Why a maze IQL actor does or does not move (see `sb3_icvf.experiments.maze.actor_probe`): its advantage
weights on the arm's labelled data and its walk from the start cell. The same command as
`sb3-icvf probe maze_actor --config RUN/config.yaml --model MODEL.zip [--dataset NAME] [--arm oracle]
[--seed 100] [--json PATH] [--set KEY=VALUE]` (the model: a unit's checkpoint, saved at each evaluation)."""

import sys

from sb3_icvf.cli import main as cli


def main(argv: list[str] | None = None) -> int:
    return cli(["probe", "maze_actor", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
