"""`python -m jaxosc.simulate`: the command in `jaxosc.cli.simulate`."""

import sys

from .cli import entry

main = entry("simulate")

if __name__ == "__main__":
    sys.exit(main())
