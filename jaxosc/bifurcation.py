"""`python -m jaxosc.bifurcation`: the command in `jaxosc.cli.bifurcation`."""

import sys

from .cli import entry

main = entry("bifurcation")

if __name__ == "__main__":
    sys.exit(main())
