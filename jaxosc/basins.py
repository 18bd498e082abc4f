"""`python -m jaxosc.basins`: the command in `jaxosc.cli.basins`."""

import sys

from .cli import entry

main = entry("basins")

if __name__ == "__main__":
    sys.exit(main())
