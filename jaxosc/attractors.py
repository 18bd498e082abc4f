"""`python -m jaxosc.attractors`: the command in `jaxosc.cli.attractors`."""

import sys

from .cli import entry

main = entry("attractors")

if __name__ == "__main__":
    sys.exit(main())
