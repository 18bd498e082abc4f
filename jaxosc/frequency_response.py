"""`python -m jaxosc.frequency_response`: the command in `jaxosc.cli.frequency_response`."""

import sys

from .cli import entry

main = entry("frequency_response")

if __name__ == "__main__":
    sys.exit(main())
