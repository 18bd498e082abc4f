"""`python -m jaxosc.lyapunov`: the command in `jaxosc.cli.lyapunov`."""

import sys

from .cli import entry

main = entry("lyapunov")

if __name__ == "__main__":
    sys.exit(main())
