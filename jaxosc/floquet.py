"""`python -m jaxosc.floquet`: the command in `jaxosc.cli.floquet`."""

import sys

from .cli import entry

main = entry("floquet")

if __name__ == "__main__":
    sys.exit(main())
