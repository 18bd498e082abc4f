"""`python -m jaxosc <command> [flags]`: the same as the `jaxosc` console script."""

import sys

from .cli import main

sys.exit(main())
