"""`python -m jaxosc.info`: the command in `jaxosc.cli.info` (also `python -m jaxosc info`)."""

import sys

from .cli import entry

main = entry("info")

if __name__ == "__main__":
    sys.exit(main())
