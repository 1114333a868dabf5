"""How much each checkpoint's phi(s) moves between the states of a dataset (a collapsed representation
is one constant vector), and for ICVF checkpoints the range of V(s, z, z) along them. The same command as
`sb3-icvf probe representation_spread --data frames.npz CKPT.pt [CKPT.pt ...] [--frames 500] [--json PATH]`."""

import sys

from sb3_icvf.cli import main as cli
from sb3_icvf.experiments.probes import run_probe


def main(argv: list[str] | None = None) -> dict:
    """The probe's values, by name (from Python: ``main([...])``)."""
    return run_probe("representation_spread", argv)


if __name__ == "__main__":
    sys.exit(cli(["probe", "representation_spread", *sys.argv[1:]]))
