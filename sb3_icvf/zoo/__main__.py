"""Entry point of ``python -m sb3_icvf.zoo``: configuration and data errors end in one line, exit status 2."""

import sys

from sb3_icvf.zoo.cli import main
from sb3_icvf.zoo.datasets import ZooError

if __name__ == "__main__":
    try:
        sys.exit(main())
    except ZooError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
