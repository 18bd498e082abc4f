"""`python -m jaxosc.stability_chart`: the command in `jaxosc.cli.stability_chart`."""

import sys

from .cli import entry

main = entry("stability_chart")

if __name__ == "__main__":
    sys.exit(main())
