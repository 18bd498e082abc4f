"""`python -m jaxosc.params`: the command in `jaxosc.cli.params`."""

import sys

from .cli import entry

main = entry("params")

if __name__ == "__main__":
    sys.exit(main())
