"""`python -m jaxosc.magnet`: the command in `jaxosc.cli.magnet`."""

import sys

from .cli import entry

main = entry("magnet")

if __name__ == "__main__":
    sys.exit(main())
