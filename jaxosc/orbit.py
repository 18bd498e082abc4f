"""`python -m jaxosc.orbit`: the command in `jaxosc.cli.orbit`."""

import sys

from .cli import entry

main = entry("orbit")

if __name__ == "__main__":
    sys.exit(main())
