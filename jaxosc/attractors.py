"""`python -m jaxosc.attractors`: the command in `jaxosc.cli.attractors`."""

import sys

from .cli.attractors import main as main

if __name__ == "__main__":
    sys.exit(main())
