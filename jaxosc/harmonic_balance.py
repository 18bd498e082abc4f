"""`python -m jaxosc.harmonic_balance`: the command in `jaxosc.cli.harmonic_balance`."""

import sys

from .cli import entry

main = entry("harmonic_balance")

if __name__ == "__main__":
    sys.exit(main())
