"""`python -m jaxosc.identify`: the command in `jaxosc.cli.identify`."""

import sys

from .cli import entry

main = entry("identify")

if __name__ == "__main__":
    sys.exit(main())
