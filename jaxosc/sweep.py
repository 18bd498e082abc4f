"""`python -m jaxosc.sweep`: the command in `jaxosc.cli.sweep`."""

import sys

from .cli import entry

main = entry("sweep")

if __name__ == "__main__":
    sys.exit(main())
