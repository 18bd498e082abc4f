"""`python -m jaxosc.stability_chart`: the command in `jaxosc.cli.stability_chart`."""

import sys

from .cli.stability_chart import main as main

if __name__ == "__main__":
    sys.exit(main())
